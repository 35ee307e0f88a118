"""``sa-compare`` end to end at the smoke preset: every subcommand, its JSON, resume, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from baselines.compare.cli import main
from baselines.compare.experiments import EXPERIMENTS, Job
from baselines.compare.presets import PRESETS
from baselines.compare.runner import RESULT_FORMAT, job_path, load_job

D1 = "sa_envs/UGV-Terrain-D1-v0"
QUAD = "sa_envs/QuadX-GatesWind-E1-v0"

#: Metric -> (low, high) every value must lie in (NaN allowed only where stated).
RANGES = {
    "success_rate": (0, 1),
    "pair_success": (0, 1),
    "pair_steps": (1, math.inf),
    "pair_goal_distance": (0, math.inf),
    "precision": (0, 1),
    "recall": (0, 1),
    "f1": (0, 1),
    "nmi": (0, 1),
    "test_nmi": (0, 1),
    "position_jerk": (0, math.inf),
    "orientation_vibration": (0, math.inf),
    "orientation_jerk": (0, math.inf),
    "control_inconsistency": (0, math.inf),
    "plan_ms": (0, math.inf),
    "mse": (0, math.inf),
    "situations": (0, math.inf),
    "gates_reached": (0, 5),
    "waypoints": (0, 5),
}
MAY_BE_NAN = {"time_to_goal_s", "median_lag", "control_inconsistency", "nll"}  # nll: Dubins


def _run(tmp_path, *args: str) -> dict:
    out = tmp_path / args[0]
    code = main([*args, "--preset", "smoke", "--out", str(out), "--no-progress"])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert res["format"] == "sa-compare.results" and res["experiment"] == args[0]
    assert (out / "table.md").read_text().strip()
    assert list((out / "figures").glob("*.png"))
    for r in res["rows"]:
        assert {"experiment", "method", "env", "seed", "metric", "value"} <= set(r)
        v = r["value"]
        if math.isnan(v):
            assert r["metric"] in MAY_BE_NAN, r
            continue
        lo, hi = RANGES.get(r["metric"], (-math.inf, math.inf))
        assert lo <= v <= hi, r
    return res


def _metrics(res: dict, method: str) -> dict:
    return {r["metric"]: r["value"] for r in res["rows"] if r["method"] == method
            and "episode" not in r and "pair" not in r}  # fmt: skip


def test_navigate_smoke_and_resume(tmp_path, capsys):
    res = _run(tmp_path, "navigate", "--env", D1, "--methods", "SA-PETS,PETS,Dubins,PPO+SA")
    assert set(res["methods"]) == {"SA-PETS", "PETS", "Dubins", "PPO+SA"}
    for m in ("SA-PETS", "PETS", "Dubins"):
        got = _metrics(res, m)
        assert set(EXPERIMENTS["navigate"].metrics) <= set(got)
        assert math.isfinite(got["control_inconsistency"])  # model-based: predicts poses
    assert math.isnan(_metrics(res, "PPO+SA")["control_inconsistency"])  # model-free
    printed = capsys.readouterr().out
    assert "| SA-PETS |" in printed
    # one row per start/goal pair and per-pair metric; their mean is the success rate
    pairs = PRESETS["smoke"].pairs
    for m in ("SA-PETS", "PETS", "Dubins", "PPO+SA"):
        mine = [r for r in res["rows"] if r["method"] == m and "pair" in r]
        for metric in ("pair_success", "pair_steps", "pair_goal_distance"):
            assert sorted(r["pair"] for r in mine if r["metric"] == metric) == list(range(pairs))
        ok = [r["value"] for r in mine if r["metric"] == "pair_success"]
        assert np.mean(ok) == _metrics(res, m)["success_rate"]
    # and SA-PETS against each other method on the same trials, in the JSON and the table
    assert [(c["other"], c["n"]) for c in res["paired"]] == [
        ("PETS", pairs), ("Dubins", pairs), ("PPO+SA", pairs)
    ]  # fmt: skip
    for c in res["paired"]:
        assert c["both"] + c["neither"] + c["only_first"] + c["only_other"] == c["n"]
    assert "against each method on the same (seed, start/goal pair) trials" in printed
    # resume: the same command runs nothing again
    out = tmp_path / "navigate"
    before = {p.name: p.stat().st_mtime_ns for p in (out / "jobs").glob("*.json")}
    assert len(before) == 4
    main(["navigate", "--env", D1, "--methods", "SA-PETS,PETS,Dubins,PPO+SA", "--preset",
          "smoke", "--out", str(out), "--no-progress"])  # fmt: skip
    after = {p.name: p.stat().st_mtime_ns for p in (out / "jobs").glob("*.json")}
    assert after == before
    assert json.loads((out / "results.json").read_text())["skipped"] == 4


def test_a_corrupt_job_file_is_rerun(tmp_path):
    job = Job("navigate", "Dubins", D1, 0)
    path = job_path(tmp_path / "navigate", job)
    path.parent.mkdir(parents=True)
    path.write_text("{not json")
    assert load_job(path) is None
    _run(tmp_path, "navigate", "--env", D1, "--methods", "Dubins")
    assert load_job(path)["format"] == RESULT_FORMAT


def test_curves_quadx_predict_detect_smoke(tmp_path):
    res = _run(tmp_path, "curves", "--methods", "SA-PETS,Dubins")
    eps = {r["episode"] for r in res["rows"] if r["metric"] == "waypoints"}
    assert eps == set(range(PRESETS["smoke"].curve_episodes))
    res = _run(tmp_path, "quadx", "--env", QUAD, "--methods", "SA-PETS,PETS")
    assert _metrics(res, "PETS")["train_transitions"] >= PRESETS["smoke"].quad_budget
    res = _run(tmp_path, "predict", "--env", D1, "--methods", "SA-PETS,PETS,Dubins")
    assert math.isfinite(_metrics(res, "SA-PETS")["nll"])
    assert math.isnan(_metrics(res, "Dubins")["nll"])  # a point model has no density
    res = _run(tmp_path, "detect", "--env", D1)
    detectors = {"joint", "conditional", "dynamics", "filter", "oracle"}
    assert {r["method"] for r in res["rows"]} == detectors


def test_report_remakes_the_table(tmp_path, capsys):
    _run(tmp_path, "detect", "--env", D1, "--methods", "joint")
    (tmp_path / "detect" / "table.md").unlink()
    assert main(["report", "--out", str(tmp_path / "detect")]) == 0
    assert "| joint |" in (tmp_path / "detect" / "table.md").read_text()


def test_workers_pool_matches_serial(tmp_path):
    args = ["detect", "--env", D1, "--methods", "joint", "--seeds", "2", "--preset", "smoke",
            "--no-progress"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b"), "--workers", "2"]) == 0
    rows = [json.loads((tmp_path / d / "results.json").read_text())["rows"] for d in "ab"]
    key = lambda r: (r["seed"], r["metric"])  # noqa: E731
    assert sorted(rows[0], key=key) == sorted(rows[1], key=key)  # seeded: same numbers


@pytest.mark.parametrize(
    "args, message",
    [
        (["navigate", "--methods", "NoSuch"], "unknown method"),
        (["navigate", "--env", "sa_envs/Nope-v0"], "unknown env"),
        (["predict", "--methods", "PPO"], "no"),
        (["detect", "--methods", "SA-PETS"], "unknown detector or identifier preset 'SA-PETS'"),
        (["navigate", "--set", "pairs=two"], "JSON"),
        (["navigate", "--set", "colour=1"], "--set takes"),
        (["navigate", "--pairs", "0"], "--pairs"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path, capsys, args, message):
    assert main([*args, "--preset", "smoke", "--out", str(tmp_path), "--no-progress"]) == 2
    assert message in capsys.readouterr().err


def test_report_of_a_stopped_run_is_made_from_its_finished_jobs(tmp_path, capsys):
    _run(tmp_path, "detect", "--env", D1, "--methods", "joint,filter")
    out = tmp_path / "detect"
    full = json.loads((out / "results.json").read_text())
    (out / "results.json").unlink()  # stopped before the end: only jobs/ is there
    (out / "table.md").unlink()
    assert main(["report", "--out", str(out), "--methods", "filter,joint"]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["partial"] is True and res["jobs"] == 2 and res["preset"] == "smoke"
    assert res["experiment"] == "detect" and res["methods"] == ["filter", "joint"]
    assert sorted(map(json.dumps, res["rows"])) == sorted(map(json.dumps, full["rows"]))
    assert sorted(map(json.dumps, res["summary"])) == sorted(map(json.dumps, full["summary"]))
    table = (out / "table.md").read_text()
    assert table.index("| filter |") < table.index("| joint |")
    assert main(["report", "--out", str(out), "--methods", "joint,PETS"]) == 2
    assert "--methods ['PETS']: no rows of them in" in capsys.readouterr().err


def test_report_rejects_a_folder_without_results(tmp_path, capsys):
    assert main(["report", "--out", str(tmp_path)]) == 2
    assert "results.json" in capsys.readouterr().err


def test_every_other_method_runs_navigate_and_predict(tmp_path):
    others = "SA-PETS-dyn,PE-Y,PE-RPY-VW,Full,PE+LSTM,CaDM,PPO,SAC,TD3,SAC+SA"
    res = _run(tmp_path, "navigate", "--env", D1, "--methods", others)
    assert {r["method"] for r in res["rows"]} == set(others.split(","))
    res = _run(tmp_path, "predict", "--env", D1, "--methods", "PE-Y,PE+LSTM,CaDM")
    for m in ("PE-Y", "PE+LSTM", "CaDM"):
        assert math.isfinite(_metrics(res, m)["nll"]) and _metrics(res, m)["mse"] > 0


class _FakeRay:
    """Just enough of Ray's task API to run the backend in-process; it records what the
    backend asked for (``init`` arguments, most tasks in flight)."""

    def __init__(self):
        self.submitted = 0
        self.in_flight = 0
        self.most_in_flight = 0
        self.init_kwargs = None
        self.shut_down = False

    def is_initialized(self):
        return False

    def init(self, address=None, **kwargs):
        self.address, self.init_kwargs = address, kwargs

    def remote(self, num_cpus=1, max_retries=0):
        fake = self

        def wrap(fn):
            class Remote:
                @staticmethod
                def remote(*args):
                    fake.submitted += 1
                    fake.in_flight += 1
                    fake.most_in_flight = max(fake.most_in_flight, fake.in_flight)
                    try:
                        return ("ok", fn(*args))
                    except Exception as e:  # noqa: BLE001
                        return ("err", e)

            return Remote

        return wrap

    def wait(self, pending, num_returns=1, timeout=None):
        return pending[:num_returns], pending[num_returns:]

    def get(self, ref):
        self.in_flight -= 1
        kind, value = ref
        if kind == "err":
            raise value
        return value

    def cancel(self, ref, force=False):
        raise AssertionError("nothing to cancel: every task finished")

    def shutdown(self):
        self.shut_down = True


def test_ray_backend_runs_the_same_jobs(tmp_path, monkeypatch):
    import sys

    fake = _FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    args = ["detect", "--env", D1, "--methods", "joint", "--preset", "smoke", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    assert fake.submitted == 1 and fake.shut_down
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    rows = [json.loads((tmp_path / d / "results.json").read_text())["rows"]
            for d in ("ray", "local")]  # fmt: skip
    assert rows[0] == rows[1]


@pytest.mark.parametrize("workers", [1, 3])
def test_ray_backend_uses_as_many_workers_as_asked(tmp_path, monkeypatch, workers):
    import sys

    fake = _FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    args = ["detect", "--env", D1, "--methods", "joint,filter", "--seeds", "2", "--set",
            "detect_steps=20", "--preset", "smoke", "--no-progress", "--out", str(tmp_path),
            "--backend", "ray", "--workers", str(workers)]  # fmt: skip
    assert main(args) == 0
    assert fake.init_kwargs["num_cpus"] == workers  # a local Ray of that many CPUs
    assert fake.submitted == 4 and fake.most_in_flight == min(workers, 4)


def test_ray_backend_without_ray_is_a_clear_error(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    args = ["detect", "--env", D1, "--methods", "joint", "--preset", "smoke", "--no-progress"]
    assert main([*args, "--out", str(tmp_path), "--backend", "ray"]) == 2
    assert "pip install" in capsys.readouterr().err


def test_resume_reruns_jobs_of_other_preset_settings(tmp_path):
    args = ["detect", "--env", D1, "--methods", "joint", "--preset", "smoke", "--no-progress",
            "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    assert main(args) == 0
    assert json.loads((tmp_path / "results.json").read_text())["skipped"] == 1
    assert main([*args, "--set", "detect_steps=120"]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["skipped"] == 0 and res["preset_config"]["detect_steps"] == 120
