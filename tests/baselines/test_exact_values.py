"""Exact values of the ``sa-compare`` harness: the report's numbers from hand-made rows and
the start/goal pairs every method is evaluated on."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import baselines.compare.experiments.navigation as navigation
from baselines.compare.experiments import PAIR_SEED, Job, JobContext
from baselines.compare.presets import PRESETS
from baselines.compare.report import curve_summary, markdown_table, paired, paired_table, summarize
from sa_agents.rollout import run_episode as real_run_episode

D1 = "sa_envs/UGV-Terrain-D1-v0"
NAN = float("nan")


# ------------------------------------------------------------------------ report
def _row(method: str, metric: str, value, seed: int, **extra) -> dict:
    return {"experiment": "navigate", "method": method, "env": "E", "seed": seed,
            "metric": metric, "value": value, **extra}  # fmt: skip


ROWS = [
    _row("A", "success_rate", 0.5, 0),
    _row("A", "success_rate", 1.0, 1),
    _row("A", "success_rate", NAN, 2),  # a failed value: counted in n_total only
    _row("B", "success_rate", 0.2, 0),
    _row("B", "success_rate", 0.4, 1),
    _row("A", "plan_ms", 10.0, 0),
    _row("A", "plan_ms", 20.0, 1),
    _row("B", "plan_ms", 4.0, 0),
    _row("B", "plan_ms", 4.0, 1),
    _row("C", "plan_ms", 7.0, 0),
    _row("C", "plan_ms", None, 1),
    _row("A", "situations", 3.0, 0),
    _row("B", "situations", 5.0, 0),
    # per-episode rows: learning curves, never part of the summary
    _row("A", "train_return", 1.0, 0, episode=0),
    _row("A", "train_return", 3.0, 1, episode=0),
    _row("A", "train_return", 5.0, 0, episode=1),
    _row("A", "train_return", NAN, 1, episode=1),
]


def test_summary_numbers_from_hand_made_rows():
    got = {(s["method"], s["metric"]): s for s in summarize(ROWS)}
    assert set(got) == {("A", "success_rate"), ("B", "success_rate"), ("A", "plan_ms"),
                        ("B", "plan_ms"), ("C", "plan_ms"), ("A", "situations"),
                        ("B", "situations")}  # fmt: skip
    expect = {  # (mean, population std over seeds, finite n, n_total)
        ("A", "success_rate"): (0.75, 0.25, 2, 3),
        ("B", "success_rate"): (0.3, 0.1, 2, 2),
        ("A", "plan_ms"): (15.0, 5.0, 2, 2),
        ("B", "plan_ms"): (4.0, 0.0, 2, 2),
        ("C", "plan_ms"): (7.0, 0.0, 1, 2),
        ("A", "situations"): (3.0, 0.0, 1, 1),
        ("B", "situations"): (5.0, 0.0, 1, 1),
    }
    for key, (mean, std, n, n_total) in expect.items():
        s = got[key]
        assert s["env"] == "E"
        assert s["mean"] == pytest.approx(mean, abs=1e-12), key
        assert s["std"] == pytest.approx(std, abs=1e-12), key
        assert (s["n"], s["n_total"]) == (n, n_total), key


def test_summary_of_only_failed_values_is_nan_with_n_zero():
    (s,) = summarize([_row("A", "nll", NAN, 0), _row("A", "nll", None, 1)])
    assert math.isnan(s["mean"]) and math.isnan(s["std"])
    assert (s["n"], s["n_total"]) == (0, 2)


def test_curve_summary_numbers_from_hand_made_rows():
    assert curve_summary(ROWS) == {("E", "A", "train_return"): {0: (2.0, 1.0, 2), 1: (5.0, 0.0, 1)}}


def test_markdown_table_from_hand_made_rows():
    table = markdown_table(
        summarize(ROWS), ("success_rate", "plan_ms", "situations"), ["A", "B", "C"]
    )
    # best mean in bold: success rate higher is better, plan time lower; counts never bold
    assert table == "\n".join(
        [
            "**E**",
            "",
            "| method | success_rate | plan_ms | situations |",
            "|---|---|---|---|",
            "| A | **0.75 ± 0.25** | 15 ± 5 | 3 |",
            "| B | 0.3 ± 0.1 | **4 ± 0** | 5 |",
            "| C | – | 7 | – |",
            "",
        ]
    )


# ------------------------------------------------------------------ paired trials
def _pairs(method: str, seed: int, outcomes: list[int], env: str = "E") -> list[dict]:
    return [{**_row(method, "pair_success", float(v), seed, pair=p), "env": env}
            for p, v in enumerate(outcomes)]  # fmt: skip


PAIR_ROWS = [
    *_pairs("A", 0, [1, 1, 1, 0, 0]),
    *_pairs("A", 1, [1, 1, 1, 1, 0]),
    *_pairs("B", 0, [1, 0, 0, 0, 1]),
    *_pairs("B", 1, [1, 0, 0, 0, 0]),
    *_pairs("C", 0, [1, 1, 1, 0, 0]),  # C ran seed 0 only: 5 trials
    *_pairs("A", 0, [1], env="F"),  # no other method on F: no comparison there
    _row("A", "pair_steps", 7.0, 0, pair=0),  # another per-pair metric: not read
]


def test_paired_counts_and_sign_test_from_hand_made_rows():
    got = paired(PAIR_ROWS, ["A", "B", "C"])
    # A vs B over 10 trials: both reached (0,0) (1,0); only A (0,1) (0,2) (1,1) (1,2) (1,3);
    # only B (0,4); neither (0,3) (1,4). Sign test: 5 against 1, p = 2 (1 + 6) / 64 = 0.21875
    assert got == [
        {"env": "E", "first": "A", "other": "B", "n": 10, "both": 2, "neither": 2,
         "only_first": 5, "only_other": 1, "p": 0.21875},
        {"env": "E", "first": "A", "other": "C", "n": 5, "both": 3, "neither": 2,
         "only_first": 0, "only_other": 0, "p": 1.0},
    ]  # fmt: skip
    assert paired(PAIR_ROWS, ["A"]) == []
    # rows with a pair key stay out of the seed summary and the curves
    assert summarize(PAIR_ROWS) == [] and curve_summary(PAIR_ROWS) == {}


def test_paired_sign_test_matches_scipy_and_is_symmetric():
    from scipy.stats import binomtest

    rows = [*_pairs("A", 0, [1] * 9 + [0] * 3), *_pairs("B", 0, [0] * 9 + [1] * 3)]
    (ab,) = paired(rows, ["A", "B"])
    (ba,) = paired(rows, ["B", "A"])
    assert (ab["only_first"], ab["only_other"]) == (9, 3) == (ba["only_other"], ba["only_first"])
    assert ab["p"] == ba["p"] == binomtest(9, 12, 0.5).pvalue
    assert ab["p"] == pytest.approx(2 * sum(math.comb(12, k) for k in range(4)) / 2**12, rel=1e-12)


def test_paired_rejects_a_success_that_is_not_zero_or_one():
    rows = [*_pairs("A", 0, [1]), _row("B", "pair_success", 0.5, 0, pair=0)]
    with pytest.raises(ValueError, match="pair_success must be 0 or 1, got 0.5"):
        paired(rows, ["A", "B"])


def test_paired_table_from_hand_made_rows():
    assert paired_table([]) == ""
    assert paired_table(paired(PAIR_ROWS, ["A", "B"])) == "\n".join(
        [
            "**A against each method on the same (seed, start/goal pair) trials**",
            "",
            "| env | method | trials | both reached | only A | only the method | neither "
            "| sign test p |",
            "|---|---|---|---|---|---|---|---|",
            "| E | B | 10 | 2 | 5 | 1 | 2 | 0.219 |",
            "",
        ]
    )


# ------------------------------------------------------------ start / goal pairs
class _StubMethod:
    """An episode policy that drives straight and notes where each episode began."""

    trains_by = "episodes"
    situations = 0
    transitions = 0

    def __init__(self):
        self.starts: list[tuple[np.ndarray, np.ndarray]] = []
        self._first = False

    def begin_episode(self, train: bool) -> dict:
        return {}

    def start_episode(self, train: bool) -> None:
        self._first = not train

    def act(self, obs, info: dict) -> np.ndarray:
        if self._first:  # a test episode's reset: its start pose and its goal
            self.starts.append((np.array(info["state"][:6]), np.array(info["goal"])))
            self._first = False
        return np.array([0.5, 0.0])

    def observe(self, s, a, s2, info) -> None:
        pass

    def end_episode(self) -> None:
        pass

    def predict_next(self, s, a):
        return None


def test_every_method_and_seed_is_evaluated_on_the_same_start_goal_pairs(monkeypatch):
    preset = dataclasses.replace(
        PRESETS["smoke"], pairs=3, train_episodes=1, train_max_steps=2, eval_max_steps=2
    )
    built: dict[tuple[str, int], _StubMethod] = {}
    seeds: dict[tuple[str, int], list[int]] = {}

    def build(name, env, env_id, seed, preset):
        built[(name, seed)] = _StubMethod()
        seeds[(name, seed)] = []
        return built[(name, seed)]

    def recording_run_episode(env, method, train, seed=None, *args, **kwargs):
        if not train:
            key = next(k for k, v in built.items() if v is method)
            seeds[key].append(seed)
        return real_run_episode(env, method, train, seed, *args, **kwargs)

    monkeypatch.setattr(navigation, "build_method", build)
    monkeypatch.setattr(navigation, "run_episode", recording_run_episode)
    quiet = JobContext(verbose=False)
    for method in ("SA-PETS", "PETS", "Dubins"):
        for seed in (0, 1):
            rows = navigation.navigate(Job("navigate", method, D1, seed), preset, quiet)
            assert any(r["metric"] == "success_rate" for r in rows)
    assert len(built) == 6
    for key, method in built.items():
        assert seeds[key] == [PAIR_SEED + i for i in range(3)], key
        assert len(method.starts) == 3, key
    ref = built[("SA-PETS", 0)].starts
    for key, method in built.items():
        for (pose, goal), (pose0, goal0) in zip(method.starts, ref, strict=True):
            np.testing.assert_array_equal(pose, pose0, err_msg=str(key))
            np.testing.assert_array_equal(goal, goal0, err_msg=str(key))
    # the pairs differ from each other (a constant seed would also give "the same pairs")
    assert len({tuple(np.round(g, 6)) for _, g in ref}) == 3
