"""Saving and loading an SA-PETS agent: one versioned ``.npz`` (written atomically) with the
model, the situation library, the replay buffer, the planner's warm start, the RNG states
and the settings; a corrupt or mismatched file is refused with a ``ValueError``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sa_agents.pets.agent_config import AgentConfig
from sa_agents.pets.buffer import TransitionDataset
from sa_agents.pets.cost_config import CostConfig
from sa_agents.pets.model import DynamicsModel, ModelSpec
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.situation.base import Identifier
from sa_agents.situation.config import IdentifierConfig
from sa_agents.situation.registry import load_identifier, make_identifier
from sa_agents.util import load_npz_checked, save_npz_atomic
from sa_agents.wrappers import SituationObservationWrapper

FORMAT = "sa_agents.sapets_agent"
VERSION = 1


def save_agent(agent: Any, path: str | Path) -> Path:
    """Write ``agent`` (an :class:`~sa_agents.pets.agent.SAPETSAgent`) to ``path``."""
    cfg = agent.config
    sd = agent.model.state_dict()
    arrays: dict[str, np.ndarray] = {}
    for group in ("weights", "normalizers"):
        for k, v in sd[group].items():
            arrays[f"model/{group}/{k}"] = v.numpy()
    model_meta = {k: v for k, v in sd.items() if k not in ("weights", "normalizers")}
    for k, v in agent.buffer.arrays().items():
        arrays[f"buffer/{k}"] = v
    arrays["planner/mean"] = agent.planner.mean.cpu().numpy()
    arrays["planner/past_action"] = agent.planner.past_action.cpu().numpy()
    arrays["planner/generator"] = agent.planner.generator.get_state().numpy()
    arrays["situation/symbol"] = np.asarray(agent.symbol)
    ident = agent.identifier
    has_library = ident.can_save
    if has_library:
        with tempfile.TemporaryDirectory() as tmp:
            p = ident.save(Path(tmp) / "identifier.npz")
            arrays["identifier"] = np.frombuffer(p.read_bytes(), dtype=np.uint8)
    header = {
        "format": FORMAT,
        "version": VERSION,
        "config": {
            "model": cfg.model.to_dict(),
            "planner": cfg.planner.to_dict(),
            "identifier": _plain_identifier_settings(cfg.identifier),
            "cost": cfg.cost.to_dict(),
            "sample": cfg.sample,
            "val_fraction": cfg.val_fraction,
            "seed": cfg.seed,
            "relabel": cfg.relabel,
            "final_fit": cfg.final_fit,
        },
        "model": model_meta,
        "identifier": {
            "saved": has_library,
            "dim": ident.dim,
            "config": ident.config.to_dict(),
            "training": ident.training,
        },
        "situation_id": agent.tracker.current.id,
        "episode": agent.episode,
        "rng": agent.rng.bit_generator.state,
        "env_id": agent.env.spec.id if agent.env.spec is not None else None,
    }
    return save_npz_atomic(path, header, arrays)


def load_agent(
    cls: type,
    path: str | Path,
    env: gym.Env,
    device: str | torch.device = "cpu",
    metrics_csv: str | Path | None = None,
    progress: bool = False,
) -> Any:
    """An agent of class ``cls`` read from ``path``, rebuilt on ``env``."""
    header, arrays = load_npz_checked(path, FORMAT, VERSION)
    try:
        c = header["config"]
        config = AgentConfig(
            model=ModelSpec.from_dict(c["model"]),
            planner=MPPIConfig.from_dict(c["planner"]),
            identifier=c["identifier"],
            cost=CostConfig.from_dict(c["cost"]),  # older files: the given keys only
            sample=bool(c["sample"]),
            val_fraction=float(c["val_fraction"]),
            seed=int(c["seed"]),
            relabel=_saved_flag(c, "relabel", default=True),  # files before it: True
            final_fit=_saved_flag(c, "final_fit", default=True),
        )
        identifier = _load_identifier(header["identifier"], arrays)
        wrapper = find_wrapper(env)
        if wrapper is not None:  # the saved library replaces the wrapper's
            wrapper.identifier = identifier
        agent = cls(env, config, identifier, device, metrics_csv, progress)
        sd = dict(header["model"])
        for group in ("weights", "normalizers"):
            prefix = f"model/{group}/"
            sd[group] = {
                k[len(prefix) :]: torch.from_numpy(v.copy())
                for k, v in arrays.items()
                if k.startswith(prefix)
            }
        agent.model = DynamicsModel.from_state_dict(sd, agent.layout, device=agent.device)
        buf = {k[len("buffer/") :]: v for k, v in arrays.items() if k.startswith("buffer/")}
        agent.buffer = TransitionDataset.from_arrays(buf)
        if agent.buffer.symbol_dim != identifier.symbol_dim:
            raise ValueError("saved buffer and identifier disagree on the symbol size")
        p = agent.planner
        p.mean = torch.as_tensor(arrays["planner/mean"], device=p.device, dtype=p.dtype)
        p.past_action = torch.as_tensor(
            arrays["planner/past_action"], device=p.device, dtype=p.dtype
        )
        p.generator.set_state(torch.from_numpy(arrays["planner/generator"].copy()))
        agent.tracker.restore(int(header["situation_id"]), arrays["situation/symbol"])
        agent.episode = int(header["episode"])
        agent.rng.bit_generator.state = header["rng"]
        if agent.model.fitted:  # the saved model is the one fitted on the saved buffer
            agent._fitted_on = agent._fit_state()
    except (KeyError, TypeError, RuntimeError) as e:
        raise ValueError(f"{path} is not a valid SA-PETS agent file: {e!r}") from e
    return agent


def _saved_flag(config: dict, key: str, default: bool) -> bool:
    """A saved boolean setting (``default`` when the file predates it); a value that is not
    a boolean is a corrupt file."""
    v = config.get(key, default)
    if not isinstance(v, bool):
        raise TypeError(f"config[{key!r}] must be true or false, got {v!r}")
    return v


def find_wrapper(env: gym.Env) -> SituationObservationWrapper | None:
    """The situation wrapper inside ``env``'s wrapper stack, if any."""
    e = env
    while isinstance(e, gym.Wrapper):
        if isinstance(e, SituationObservationWrapper):
            return e
        e = e.env
    return None


def _plain_identifier_settings(settings: Any) -> dict | None:
    """``AgentConfig.identifier`` as plain settings for a file's header."""
    return settings.to_dict() if isinstance(settings, IdentifierConfig) else settings


def _load_identifier(meta: dict, arrays: dict[str, np.ndarray]) -> Identifier:
    """The saved library, or (saved during warm-up, before a prior existed) a fresh one."""
    if meta["saved"]:
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "identifier.npz"
            p.write_bytes(arrays["identifier"].tobytes())
            return load_identifier(p, training=bool(meta["training"]))
    settings = dict(meta["config"])
    if "kind" not in settings:  # files before typed configs: the kind and symbol beside it
        settings["kind"] = meta.get("kind", "paper")
        if meta.get("symbol"):
            sym = dict(meta["symbol"])
            settings["symbol"], settings["symbol_kwargs"] = sym.pop("encoding"), sym
    return make_identifier(int(meta["dim"]), settings, training=bool(meta["training"]))
