"""Saving and loading a dynamics identifier: prior, entries, settings and metadata in one
versioned ``.npz`` (written atomically), checked on the way in (a corrupt or mismatched
file is refused with a ``ValueError`` naming it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sa_agents.situation.config import FilterConfig
from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.validation import saved_dim_and_metadata
from sa_agents.util import load_npz_checked, save_npz_atomic

FORMAT = "sa_agents.dynamics_identifier"
VERSION = 1


def save_dynamics_identifier(ident: Any, path: str | Path) -> Path:
    """Write ``ident`` (a :class:`~.dynamics_identifier.DynamicsIdentifier`) to ``path``."""
    if ident.prior is None:
        raise RuntimeError("nothing to save yet: the prior is still warming up")
    meta, prior_arrays = ident.prior.state()
    header = {
        "format": FORMAT, "version": VERSION, "dim": ident.dim,
        "config": ident.config.own_settings(), "prior": meta, "metadata": ident.metadata,
    }  # fmt: skip
    arrays = {f"prior_{k}": v for k, v in prior_arrays.items()}
    arrays.update(ident.library.to_arrays())
    return save_npz_atomic(path, header, arrays)


def load_dynamics_identifier(cls: type, path: str | Path, training: bool, **expected: Any):
    """An instance of ``cls`` read from ``path`` (frozen unless ``training``)."""
    header, arrays = load_npz_checked(path, FORMAT, VERSION)
    try:
        config = FilterConfig.from_dict(dict(header["config"]))
        dim, metadata = saved_dim_and_metadata(header)
        ident = cls(dim, config=config, metadata=metadata)
        prior_arrays = {k[6:]: v for k, v in arrays.items() if k.startswith("prior_")}
        prior = MatrixNormalInverseWishart.from_state(header["prior"], prior_arrays)
        if prior.dim != len(ident._sel) or prior.n_inputs != ident.n_inputs:
            raise ValueError("the prior does not match the configuration")
        q = prior.n_outputs
        if not prior.nu > q + 1:  # its E[Sigma] measures gross outliers
            raise ValueError(f"the prior needs nu > q + 1 = {q + 1}, got {prior.nu}")
        lib = DynamicsLibrary.from_arrays(prior, arrays)
        if len(lib) > ident.max_situations:
            raise ValueError(
                f"the file holds {len(lib)} entries, more than max_situations="
                f"{ident.max_situations}"
            )
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path} is not a valid dynamics identifier file: {e}") from e
    ident.prior, ident.library = prior, lib
    ident.detector = ident._make_detector(prior)
    ident.set_training(training)
    ident.check_compatible(**expected)
    return ident
