"""The passive data the experiments train and score on: exploratory streams and the
quadrotor's training datasets (shared through the run's dataset cache), and the oracle
identifier fitted on a stream's true labels.

Every function takes its settings as arguments (the preset, the cache folder): nothing here
is module state, so a job's data depends on its arguments alone.
"""

from __future__ import annotations

from pathlib import Path

import sa_envs
from baselines.compare.data_cache import cached_dataset
from baselines.compare.presets import PRESETS, Preset
from sa_agents.pets.buffer import TransitionDataset

#: Oracle streams are at least this long (the detect oracle's labels of a short run).
ORACLE_MIN_STEPS = 500


def exploratory_stream(env_id: str, steps: int, seed: int, preset: Preset) -> TransitionDataset:
    """Exploratory transitions under the platform's explorer (``preset.explore``), episodes
    of at most ``platform.episode_cap`` steps, env seeds from ``seed``."""
    from sa_agents.pets.buffer import collect
    from sa_envs.exploration import explorer_for

    platform = sa_envs.platform_for(env_id)
    policy = explorer_for(platform, **preset.explore_for(platform.name))
    return collect(env_id, steps, policy, seed=seed, max_episode_steps=platform.episode_cap)


def quad_data(
    env_id: str, steps: int, seed: int, preset: Preset, cache_dir: str | Path | None = None
) -> TransitionDataset:
    """The quadrotor's passive training data, by ``preset.quad_data``: ``"explore"`` (the
    platform's exploratory stream, :func:`exploratory_stream`) or ``"gates"`` (the noisy PID
    flying the course with exploratory segments,
    :func:`baselines.gate_flight.collect_gate_flight`). Read from ``cache_dir`` when another
    job of the seed made it already (``None``: simulated here)."""
    spec = {"source": preset.quad_data, "env_id": env_id, "steps": int(steps), "seed": int(seed)}
    if preset.quad_data == "explore":
        platform = sa_envs.platform_for(env_id)
        spec.update(explore=preset.explore_for(platform.name), cap=platform.episode_cap)
        return cached_dataset(
            cache_dir, spec, lambda: exploratory_stream(env_id, steps, seed, preset)
        )
    if preset.quad_data == "gates":
        from baselines.gate_flight import GENERATOR, GateFlightConfig, collect_gate_flight

        spec.update(generator=GENERATOR, config=GateFlightConfig().to_dict())
        return cached_dataset(
            cache_dir, spec, lambda: collect_gate_flight(env_id, steps, seed=seed)
        )
    raise ValueError(f"quad_data must be 'explore' or 'gates', got {preset.quad_data!r}")


def stream_oracle(env_id: str, steps: int, stream_seed: int, preset: Preset | None = None):
    """The "filter" preset's identifier for ``env_id`` with one entry per true condition,
    fitted on ``info["latent"]`` of ``steps`` exploratory transitions (env seeds from
    ``stream_seed``; ``preset`` None: the smoke preset's explorer settings), frozen
    (:func:`sa_agents.situation.oracle.oracle_identifier_for`)."""
    from sa_agents.situation.oracle import oracle_identifier_for

    if isinstance(steps, bool) or int(steps) < 2:
        raise ValueError(f"the oracle needs at least 2 labelled transitions, got steps={steps!r}")
    data = exploratory_stream(env_id, int(steps), stream_seed, preset or PRESETS["smoke"])
    return oracle_identifier_for(env_id, data)
