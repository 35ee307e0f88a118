"""The experiments of ``sa-compare``: one function per experiment, one call per job.

A job is ``(experiment, method, env, seed)``; it builds everything it needs, runs, and
returns plain rows ``{experiment, method, env, seed, metric, value[, episode]}``. Tables
and figures are made from those rows afterwards (:mod:`baselines.compare.report`), never
inside a job, so an interrupted comparison resumes from the jobs already written.

Seeds: training episodes of seed ``k`` reset with ``1000 k + i``; evaluation start/goal
pairs use ``PAIR_SEED + i`` for every method and seed, so all methods face the same pairs.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from baselines.compare.presets import Preset
from baselines.dubins import control_dt
from baselines.methods import METHODS, PlanningMethod, build_method
from sa_agents.rollout import Episode, ExplorerPolicy, run_episode, run_steps

PAIR_SEED = 100_000
QUAD_EVAL_SEED = 200_000
POSE = slice(0, 6)  # x, y, z, roll, pitch, yaw in the ground layout
#: detect's "methods": the paper's joint detector, the conditional (dynamics-only) one, the
#: "dynamics" identifier preset (conditional on the entries a condition acts on), the
#: "filter" preset (dynamics models + sticky-HMM filter, learned online) and its "oracle"
#: (the same entries fitted on info["latent"] of another stream, the same filter).
DETECTORS = ("joint", "conditional", "dynamics", "filter", "oracle")


@dataclass(frozen=True)
class Job:
    """One unit of work; ``key`` names its result file (resume skips finished keys)."""

    experiment: str
    method: str
    env: str
    seed: int

    @property
    def key(self) -> str:
        env = self.env.replace("sa_envs/", "").replace("/", "_")
        method = self.method.replace("+", "plus").replace("/", "_")
        return f"{self.experiment}__{method}__{env}__s{self.seed}"

    def to_dict(self) -> dict:
        return asdict(self)


def _log(job: Job, msg: str) -> None:
    """One progress line per episode on stderr (workers share the terminal)."""
    if _VERBOSE[0]:
        print(f"[{job.key}] {msg}", file=sys.stderr, flush=True)


_VERBOSE = [True]


def set_verbose(on: bool) -> None:
    """Per-episode progress lines on (default) or off (``--no-progress``)."""
    _VERBOSE[0] = bool(on)


_DATA_CACHE: list[str | None] = [None]


def set_data_cache(path: str | None) -> None:
    """Where this worker caches passive training datasets (:mod:`.data_cache`); ``None``
    (default) simulates every job's data itself."""
    _DATA_CACHE[0] = None if path is None else str(path)


def _row(job: Job, metric: str, value: float, **extra) -> dict:
    v = float(value) if value is not None else float("nan")
    return {**job.to_dict(), "metric": metric, "value": v, **extra}


def _mean(xs) -> float:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.mean(xs)) if xs else float("nan")


def _train_planning(
    env: gym.Env, method: PlanningMethod, job: Job, episodes: int, max_steps: int, dt: float,
    budget: int | None = None,
) -> list[Episode]:  # fmt: skip
    """Active training episodes (Algorithm 1); with ``budget``, until that many transitions."""
    eps = []
    i = 0
    while (budget is None and i < episodes) or (budget is not None and method.transitions < budget):
        cap = max_steps if budget is None else min(max_steps, budget - method.transitions)
        eps.append(run_episode(env, method, True, 1000 * job.seed + i, cap, dt))
        e = eps[-1]
        _log(job, f"train episode {i}: return {e.ret:.2f}, {e.steps} steps, "
                  f"{method.transitions} transitions, {e.wall_s:.0f} s")  # fmt: skip
        i += 1
    return eps


def _train(job: Job, preset: Preset, env: gym.Env, method, dt: float, budget=None):
    """Train ``method``; returns (env to evaluate on, training rows)."""
    rows = []
    if method.trains_by == "nothing":  # Sim-MPC: its model is the simulator
        return env, rows
    if method.trains_by == "timesteps":
        curve = method.fit_timesteps(budget or preset.sb3_timesteps)
        rows += [_row(job, "train_return", r["return"], episode=i) for i, r in enumerate(curve)]
        return method.env, rows
    eps = _train_planning(env, method, job, preset.train_episodes, preset.train_max_steps, dt,
                          budget)  # fmt: skip
    rows += [_row(job, "train_return", e.ret, episode=i) for i, e in enumerate(eps)]
    return env, rows


# ------------------------------------------------------------------------- navigation
def navigate(job: Job, preset: Preset) -> list[dict]:
    """Train on the world, then drive ``preset.pairs`` seeded start/goal pairs (test phase).

    Per job: success rate, and over the pairs the mean position jerk, orientation vibration,
    orientation jerk (:mod:`baselines.metrics`), control inconsistency (model-based methods),
    time to goal over the successful pairs, plan time per step. Per pair (rows with a
    ``pair`` key, the pair's index: the same start and goal for every method and seed):
    ``pair_success`` (1 or 0), ``pair_steps`` and ``pair_goal_distance`` (m, at the end), so
    that methods can be compared pair by pair (:func:`~baselines.compare.report.paired`).
    """
    from baselines.metrics import control_inconsistency, success_rate, trajectory_metrics

    env = gym.make(job.env)
    dt = control_dt(env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    env, rows = _train(job, preset, env, method, dt)
    successes, per_pair, ci, goal_t, plan = [], [], [], [], []
    for p in range(preset.pairs):
        ep = run_episode(env, method, False, PAIR_SEED + p, preset.eval_max_steps, dt)
        _log(job, f"pair {p + 1}/{preset.pairs}: {'reached' if ep.success else 'failed'} "
                  f"in {ep.steps} steps, {ep.wall_s:.0f} s")  # fmt: skip
        successes.append(ep.success)
        rows.append(_row(job, "pair_success", float(ep.success), pair=p))
        rows.append(_row(job, "pair_steps", ep.steps, pair=p))
        rows.append(_row(job, "pair_goal_distance", ep.final_info["distance_to_goal"], pair=p))
        per_pair.append(
            trajectory_metrics(ep.states, dt, ep.success, layout=env.unwrapped.state_layout)
        )
        if ep.predicted is not None and np.isfinite(ep.predicted).all():
            ci.append(control_inconsistency(ep.predicted[:, POSE], ep.states[1:, POSE],
                                            angle_columns=(3, 4, 5)))  # fmt: skip
        if ep.success:
            goal_t.append(ep.sim_time)
        plan.append(ep.plan_ms)
    env.close()
    rows.append(_row(job, "success_rate", success_rate(successes)))
    for k in ("position_jerk", "orientation_vibration", "orientation_jerk"):
        rows.append(_row(job, k, _mean(m[k] for m in per_pair)))
    rows.append(_row(job, "control_inconsistency", _mean(ci)))
    rows.append(_row(job, "time_to_goal_s", _mean(goal_t)))
    rows.append(_row(job, "plan_ms", _mean(plan)))
    rows.append(_row(job, "situations", method.situations))
    return rows


# ---------------------------------------------------------------- training curves
def curves(job: Job, preset: Preset) -> list[dict]:
    """Inspection World learning curves: waypoints reached and time to each, per episode."""
    env = gym.make(job.env)
    dt = control_dt(env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    rows = []
    if method.trains_by == "timesteps":  # SB3: Monitor returns (= waypoints reached here)
        for i, r in enumerate(method.fit_timesteps(preset.sb3_timesteps)):
            rows.append(_row(job, "waypoints", r["return"], episode=i))
        return rows
    for i in range(preset.curve_episodes):
        ep = run_episode(env, method, True, 1000 * job.seed + i, preset.curve_max_steps, dt)
        _log(job, f"episode {i + 1}/{preset.curve_episodes}: {ep.ret:.0f} waypoints, "
                  f"{ep.steps} steps")  # fmt: skip
        rows.append(_row(job, "waypoints", ep.final_info["targets_reached"], episode=i))
        rows.append(_row(job, "return", ep.ret, episode=i))
        rows.append(_row(job, "episode_time_s", ep.sim_time, episode=i))
        for k, t in enumerate(ep.waypoint_times):
            rows.append(_row(job, f"time_to_waypoint_{k + 1}_s", t, episode=i))
    env.close()
    rows.append(_row(job, "situations", method.situations))
    return rows


# ------------------------------------------------------------------------- quadrotor
def quadx(job: Job, preset: Preset) -> list[dict]:
    """Train on ``preset.quad_budget`` transitions, then the task reward over test episodes.

    Model-based methods learn passively, as in the paper: one dataset (the same for every
    method of a seed, :func:`_quad_data`) is fed in order through the identifier, then the
    model is trained. SB3 methods get the same number of environment steps in their own loop;
    PID trains on nothing.
    """
    env = gym.make(job.env)
    dt = control_dt(env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    cap = min(int(env.unwrapped.max_steps), preset.eval_max_steps)
    if method.trains_by in ("timesteps", "nothing"):
        env, rows = _train(job, preset, env, method, dt, budget=preset.quad_budget)
    else:  # the paper's quadrotor protocol: passive, from a dataset of transitions
        data = _quad_data(job.env, preset.quad_budget, 1000 * job.seed + 1, preset)
        method.agent.train_passive(data)
        _log(job, f"trained passively on {len(data)} {preset.quad_data} transitions")
        rows = []
    rewards, gates, done, steps = [], [], [], []
    for i in range(preset.quad_eval_episodes):
        ep = run_episode(env, method, False, QUAD_EVAL_SEED + i, cap, dt)
        _log(job, f"test episode {i + 1}/{preset.quad_eval_episodes}: reward {ep.ret:.1f}")
        rewards.append(ep.ret)
        gates.append(ep.final_info["targets_reached"])
        done.append(ep.success)
        steps.append(ep.steps)
    env.close()
    rows += [
        _row(job, "reward", _mean(rewards)),
        _row(job, "reward_std", float(np.std(rewards))),
        _row(job, "gates_reached", _mean(gates)),
        _row(job, "success_rate", _mean(done)),
        _row(job, "episode_steps", _mean(steps)),
        _row(job, "train_transitions", method.transitions),
        _row(job, "situations", method.situations),
    ]
    return rows


def _quad_data(env_id: str, steps: int, seed: int, preset: Preset):
    """The quadrotor's passive training data, by ``preset.quad_data``: ``"explore"`` (the
    platform's exploratory stream, :func:`_stream`) or ``"gates"`` (the noisy PID flying the
    course with exploratory segments, :func:`baselines.gate_flight.collect_gate_flight`).
    Read from the run's dataset cache when another job of the seed made it already."""
    from baselines.compare.data_cache import cached_dataset

    spec = {"source": preset.quad_data, "env_id": env_id, "steps": int(steps), "seed": int(seed)}
    if preset.quad_data == "explore":
        platform = sa_envs.platform_for(env_id)
        spec.update(explore=preset.explore_for(platform.name), cap=platform.episode_cap)
        return cached_dataset(_DATA_CACHE[0], spec, lambda: _stream(env_id, steps, seed, preset))
    if preset.quad_data == "gates":
        from baselines.gate_flight import GENERATOR, GateFlightConfig, collect_gate_flight

        spec.update(generator=GENERATOR, config=GateFlightConfig().to_dict())
        return cached_dataset(
            _DATA_CACHE[0], spec, lambda: collect_gate_flight(env_id, steps, seed=seed)
        )
    raise ValueError(f"quad_data must be 'explore' or 'gates', got {preset.quad_data!r}")


# ------------------------------------------------------------------------ prediction
def _stream(env_id: str, steps: int, seed: int, preset: Preset):
    """Exploratory transitions under the platform's explorer (``preset.explore``), episodes
    of at most ``platform.episode_cap`` steps."""
    from sa_agents.pets.buffer import collect
    from sa_envs.exploration import explorer_for

    platform = sa_envs.platform_for(env_id)
    policy = explorer_for(platform, **preset.explore_for(platform.name))
    return collect(env_id, steps, policy, seed=seed, max_episode_steps=platform.episode_cap)


def predict(job: Job, preset: Preset) -> list[dict]:
    """Held-out one-step NLL and MSE after passive training on an exploratory stream.

    ``mse``: the squared error of the ensemble mean of each target's change ``s' - s`` (in
    its physical units, angles wrapped), averaged over the target dims (all 12 state entries
    on the quadrotor, the pose on the ground layouts): dims of large variance dominate it.
    ``mse_normalized``: each target's MSE divided by the variance of its change on the test
    stream, averaged (1: no better than predicting the mean change); ``mse_<target>``: each
    target's MSE alone. Training stream: env seeds from ``1000 seed + 1``; test stream from
    ``1000 seed + 500`` (other episodes, switch times, terrain draws). The identifier labels
    the test stream with its library frozen; the situation ids are scored against the true
    latent (NMI). ``SA-PETS-oracle``'s entries are fitted on the training stream's labels.
    """
    from sa_agents.pets.buffer import annotate_situations
    from sa_agents.pets.model import DynamicsModel
    from sa_agents.situation.metrics import normalized_mutual_information

    env = gym.make(job.env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    if not isinstance(method, PlanningMethod):
        raise ValueError(f"{job.method} has no dynamics model to score")
    agent = method.agent
    train = _stream(job.env, preset.predict_train_steps, 1000 * job.seed + 1, preset)
    test = _stream(job.env, preset.predict_test_steps, 1000 * job.seed + 500, preset)
    agent.train_passive(train)
    agent.identifier.set_training(False)
    feat = agent.tracker.featurizer  # the one the identifier reads
    test_a, _ = annotate_situations(test, agent.layout, agent.identifier, feat)
    model = agent.model
    extra: list[dict] = []
    if hasattr(agent, "kinematics"):  # Dubins: a point prediction, no density
        scores = {"nll": float("nan"), "mse": _point_mse(agent, test, model.spec.targets)}
    elif isinstance(model, DynamicsModel):
        sym = test_a.symbols if model.spec.uses_symbol else None
        scores = model.evaluate(test.states, test.actions, test.next_states, sym)
    else:
        scores = model.evaluate(test)
    env.close()
    if "mse_per_dim" in scores:
        # each target's MSE over the variance of its change on the test stream: the same
        # scale for every method, and dims in different units weigh alike
        var = _delta_variance(agent.layout, tuple(scores["mse_per_dim"]), test)
        per_dim = np.array(list(scores["mse_per_dim"].values()))
        extra = [_row(job, "mse_normalized", float(np.mean(per_dim / np.maximum(var, 1e-12))))]
        extra += [_row(job, f"mse_{k}", v) for k, v in scores["mse_per_dim"].items()]
    known = test_a.situation_ids >= 0
    nmi = (
        normalized_mutual_information(test_a.latents[known], test_a.situation_ids[known])
        if known.any()
        else 0.0
    )
    return [
        _row(job, "nll", scores["nll"]),
        _row(job, "mse", scores["mse"]),
        _row(job, "situations", len(agent.identifier.library)),
        _row(job, "test_nmi", nmi),
        *extra,
    ]


def _delta_variance(layout, targets: tuple[str, ...], ds) -> np.ndarray:
    """Per-target variance of the change ``s' - s`` over a dataset (angles wrapped)."""
    idx = layout.indices(*targets)
    d = ds.next_states[:, idx] - ds.states[:, idx]
    ang = [j for j, i in enumerate(idx) if i in set(layout.angles)]
    d[:, ang] = np.arctan2(np.sin(d[:, ang]), np.cos(d[:, ang]))
    return d.var(axis=0)


def _point_mse(agent, ds, targets: tuple[str, ...]) -> float:
    idx = agent.layout.indices(*targets)
    ang = set(agent.layout.angles)
    errs = []
    for s, a, s2 in zip(ds.states, ds.actions, ds.next_states, strict=True):
        d = agent.predict_next(s, a)[idx] - s2[idx]
        for j, i in enumerate(idx):
            if i in ang:
                d[j] = math.atan2(math.sin(d[j]), math.cos(d[j]))
        errs.append(d**2)
    return float(np.mean(errs))


# ------------------------------------------------------------------------- detection
def detect(job: Job, preset: Preset) -> list[dict]:
    """Changepoint F1 (+-10 steps), median lag and NMI of situation ids vs the true latent.

    ``job.method``: "joint" or "conditional" (the paper's identifier settings with that
    detector) or "dynamics" (``identifier_defaults(env, "dynamics")``); the stream is
    exploratory driving / flying (:mod:`sa_envs.exploration`), episodes reset on termination
    (a reset is not a hidden switch).
    """
    if job.method not in DETECTORS:
        raise ValueError(f"detect runs the detectors {DETECTORS}, not {job.method!r}")
    sc = detection_scores(job.env, job.method, preset.detect_steps, job.seed, preset)
    metrics = ("true_switches", "detections", "precision", "recall", "f1", "median_lag",
               "situations", "nmi")  # fmt: skip
    return [_row(job, k, sc[k]) for k in metrics]


def _detector_env(
    env_id: str, detector: str, steps: int = 0, seed: int = 0, preset: Preset | None = None
) -> gym.Env:
    """The env wrapped with the identifier of one of :data:`DETECTORS`."""
    from sa_agents.wrappers import SituationObservationWrapper

    if detector in ("dynamics", "filter"):
        return SituationObservationWrapper(gym.make(env_id), preset=detector)
    if detector == "oracle":
        ident = _oracle(env_id, steps, seed, preset)
        feat = _filter_probe(env_id)[0]  # the featurizer the oracle's entries read
        return SituationObservationWrapper(gym.make(env_id), identifier=ident, featurizer=feat)
    return SituationObservationWrapper(gym.make(env_id), preset="paper", detector=detector)


def _oracle(env_id: str, steps: int, seed: int, preset: Preset | None):
    """The "filter" preset's identifier with entries fitted on the true labels of a separate
    exploratory stream (env seeds from ``1000 seed + 700``), frozen."""
    return oracle_identifier_for(env_id, max(int(steps), 500), 1000 * seed + 700, preset)


def _filter_probe(env_id: str):
    """(featurizer, identifier settings, metadata) the "filter" preset's wrapper builds for
    ``env_id`` (``ValueError`` where the platform has no such preset)."""
    from sa_agents.wrappers import SituationObservationWrapper

    probe = SituationObservationWrapper(gym.make(env_id), preset="filter")
    try:
        return probe.featurizer, dict(probe.identifier.config), probe.identifier.metadata
    finally:
        probe.close()


def oracle_identifier_for(env_id: str, steps: int, stream_seed: int, preset: Preset | None):
    """The "filter" preset's identifier for ``env_id`` with one entry per true condition,
    fitted on ``info["latent"]`` of ``steps`` exploratory transitions (:func:`_stream`, env
    seeds from ``stream_seed``), frozen (:func:`~sa_agents.situation.oracle.oracle_identifier`).
    ``ValueError`` for an env without a ``"filter"`` identifier preset or one that reports
    no ``info["latent"]``."""
    from sa_agents.situation.oracle import oracle_identifier

    if preset is None:
        from baselines.compare.presets import PRESETS

        preset = PRESETS["smoke"]
    if isinstance(steps, bool) or int(steps) < 2:
        raise ValueError(f"the oracle needs at least 2 labelled transitions, got steps={steps!r}")
    feat, cfg, meta = _filter_probe(env_id)
    data = _stream(env_id, int(steps), stream_seed, preset)
    if (data.latents < 0).any():
        raise ValueError(
            f"{env_id} does not report info['latent'] on every step: the oracle fits its "
            "entries on those labels"
        )
    rows = zip(data.states, data.actions, data.next_states, strict=True)
    X = np.array([feat(s, a, s2) for s, a, s2 in rows])
    sel, ni = cfg.pop("select"), cfg.pop("n_inputs")
    return oracle_identifier(
        X, data.latents, X.shape[1], ni, select=sel, episodes=data.episodes, metadata=meta, **cfg
    )


class _Detection(ExplorerPolicy):
    """The platform's explorer, scoring ``info["situation"]`` against ``info["latent"]``."""

    def __init__(self, env_id: str, rng: np.random.Generator):
        from sa_agents.situation.evaluation import DetectionLog
        from sa_envs.exploration import explorer_for

        super().__init__(explorer_for(env_id), rng)
        self.log = DetectionLog()

    def start_episode(self, train: bool) -> None:
        super().start_episode(train)
        self.log.reset()  # a reset is not a hidden switch

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        self.log.step(info["latent"], info["situation"])


def detection_scores(
    env_id: str, detector: str, steps: int, seed: int, preset: Preset | None = None
) -> dict:
    """One of :data:`DETECTORS` on ``steps`` steps of the platform's exploratory stream
    (episode ``e`` reset with ``1000 seed + e``, explorer RNG seeded ``seed``): the
    :class:`~sa_agents.situation.evaluation.DetectionLog` scores within 10 steps, and the
    number of situations the library grew (the oracle's: the conditions of its stream)."""
    env = _detector_env(env_id, detector, steps, seed, preset)
    policy = _Detection(env_id, np.random.default_rng(seed))
    try:
        run_steps(env, policy, steps, 1000 * seed)
    finally:
        env.close()
    return {**policy.log.scores(margin=10), "situations": len(env.identifier.library)}


@dataclass(frozen=True)
class Experiment:
    """A subcommand: its job function, defaults, and the metrics its table shows."""

    name: str
    run: Callable[[Job, Preset], list[dict]]
    envs: tuple[str, ...]
    methods: tuple[str, ...]
    metrics: tuple[str, ...]
    help: str


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            "navigate", navigate,
            tuple(f"sa_envs/UGV-Terrain-D{i}-v0" for i in range(1, 5)),
            ("SA-PETS", "PETS", "Dubins"),
            ("success_rate", "position_jerk", "orientation_vibration", "orientation_jerk",
             "control_inconsistency", "time_to_goal_s", "plan_ms"),
            "goal reaching over seeded start/goal pairs on the difficulty worlds",
        ),
        Experiment(
            "curves", curves, ("sa_envs/UGV-InspectionWorld-v0",), ("SA-PETS", "PETS"),
            ("waypoints", "episode_time_s", "situations"),
            "learning curves in the Inspection World (waypoints, time to each)",
        ),
        Experiment(
            "quadx", quadx, ("sa_envs/QuadX-GatesWind-E3-v0",), ("SA-PETS", "PETS"),
            ("reward", "gates_reached", "success_rate", "episode_steps", "situations"),
            "quadrotor gates task reward after a fixed transition budget",
        ),
        Experiment(
            "predict", predict,
            ("sa_envs/QuadX-GatesWind-E3-v0", "sa_envs/UGV-Terrain-D4-v0"),
            ("SA-PETS", "PETS"),
            ("nll", "mse", "mse_normalized", "situations", "test_nmi"),
            "held-out one-step NLL / MSE on switching data",
        ),
        Experiment(
            "detect", detect,
            ("sa_envs/UGV-Terrain-D4-v0", "sa_envs/QuadX-GatesWind-E3-v0",
             "sa_envs/ASV-LakeWaves-v0"),
            DETECTORS,
            ("true_switches", "detections", "precision", "recall", "f1", "median_lag",
             "situations", "nmi"),
            "situation detection against info['latent'] (F1, lag, NMI)",
        ),
    )
}  # fmt: skip


def check_methods(experiment: str, methods: list[str]) -> None:
    """``ValueError`` for a method the experiment cannot run (before any job starts)."""
    if not methods:
        raise ValueError(f"{experiment}: no method given")
    twice = sorted({m for m in methods if methods.count(m) > 1})
    if twice:
        raise ValueError(f"{experiment}: method(s) {twice} given more than once")
    known = DETECTORS if experiment == "detect" else tuple(METHODS)
    bad = [m for m in methods if m not in known]
    if bad:
        raise ValueError(f"{experiment}: unknown method(s) {bad}; choose from {', '.join(known)}")
    if experiment == "predict":
        free = [m for m in methods if METHODS[m].family == "model-free"]
        if free:
            raise ValueError(f"predict scores dynamics models; {free} have none")
        privileged = [m for m in methods if METHODS[m].family == "privileged"]
        if privileged:
            raise ValueError(f"predict scores learned models from the identifier's symbols; "
                             f"{privileged} are privileged closed-loop references")  # fmt: skip
