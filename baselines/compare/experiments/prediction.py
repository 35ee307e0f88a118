"""``sa-compare predict``: held-out one-step NLL and MSE after passive training on an
exploratory stream."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from baselines.compare.experiments.common import DEFAULT_CONTEXT, Job, JobContext, row
from baselines.compare.presets import Preset
from baselines.compare.streams import exploratory_stream
from baselines.methods import PlanningMethod, build_method


def predict(job: Job, preset: Preset, ctx: JobContext = DEFAULT_CONTEXT) -> list[dict]:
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

    env = gym.make(job.env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    if not isinstance(method, PlanningMethod):
        raise ValueError(f"{job.method} has no dynamics model to score")
    agent = method.agent
    train = exploratory_stream(job.env, preset.predict_train_steps, 1000 * job.seed + 1, preset)
    test = exploratory_stream(job.env, preset.predict_test_steps, 1000 * job.seed + 500, preset)
    agent.train_passive(train)
    agent.identifier.set_training(False)
    feat = agent.tracker.featurizer  # the one the identifier reads
    test_a, _ = annotate_situations(test, agent.layout, agent.identifier, feat)
    scores = _scores(agent, test, test_a)
    env.close()
    return [
        row(job, "nll", scores["nll"]),
        row(job, "mse", scores["mse"]),
        row(job, "situations", agent.identifier.n_situations),
        row(job, "test_nmi", _nmi(test_a)),
        *_per_target_rows(job, agent.layout, scores, test),
    ]


def _scores(agent, test, test_a) -> dict:
    """The model's ``nll`` / ``mse`` (and ``mse_per_dim``) on the test stream."""
    from sa_agents.pets.model import DynamicsModel

    model = agent.model
    if hasattr(agent, "kinematics"):  # Dubins: a point prediction, no density
        return {"nll": float("nan"), "mse": _point_mse(agent, test, model.spec.targets)}
    if isinstance(model, DynamicsModel):
        sym = test_a.symbols if model.spec.uses_symbol else None
        return model.evaluate(test.states, test.actions, test.next_states, sym)
    return model.evaluate(test)


def _per_target_rows(job: Job, layout, scores: dict, test) -> list[dict]:
    """``mse_normalized`` and ``mse_<target>`` rows, where the model reports per-dim MSE:
    each target's MSE over the variance of its change on the test stream (the same scale for
    every method, and dims in different units weigh alike)."""
    if "mse_per_dim" not in scores:
        return []
    var = _delta_variance(layout, tuple(scores["mse_per_dim"]), test)
    per_dim = np.array(list(scores["mse_per_dim"].values()))
    rows = [row(job, "mse_normalized", float(np.mean(per_dim / np.maximum(var, 1e-12))))]
    return rows + [row(job, f"mse_{k}", v) for k, v in scores["mse_per_dim"].items()]


def _nmi(test_a) -> float:
    """NMI of the identifier's situation ids against the true latent (labelled steps)."""
    from sa_agents.situation.metrics import normalized_mutual_information

    known = test_a.situation_ids >= 0
    if not known.any():
        return 0.0
    return normalized_mutual_information(test_a.latents[known], test_a.situation_ids[known])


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
