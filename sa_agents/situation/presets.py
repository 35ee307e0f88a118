"""Identifier presets per platform: typed configs keyed by platform name and preset name.

Every platform has ``"paper"`` (the paper's identifier with its settings for that robot); the
project's platforms also have ``"filter"`` (dynamics models learned without labels and a
filter over them: the default, the one that recovers the hidden condition) and
``"dynamics"`` (the paper's identifier segmenting on the entries the condition acts on). A
platform nobody registered presets for gets the paper's identifier at its defaults. A user's
platform registers its own with :func:`register_identifier_presets`.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from sa_agents.situation.config import FilterConfig, IdentifierConfig, PaperConfig
from sa_agents.situation.registry import qualified_name
from sa_envs.asv.platform import ASV
from sa_envs.core.platform import Platform
from sa_envs.core.state import GROUND_STATE_LAYOUT
from sa_envs.quadx.platform import QUADX
from sa_envs.ugv.platform import UGV

_PRESETS: dict[str, Mapping[str, IdentifierConfig]] = {}


def register_identifier_presets(
    platform: Platform, presets: Mapping[str, IdentifierConfig], replace: bool = False
) -> None:
    """Give ``platform`` (by its name) these named identifier configs; they must include
    ``"paper"`` and name only state entries (and regressors) the platform has."""
    if not isinstance(platform, Platform):
        raise TypeError(f"platform must be a Platform, got {type(platform).__name__}")
    old = _PRESETS.get(platform.name, {})
    same = old.keys() == presets.keys() and all(_same(old[k], presets[k]) for k in old)
    if platform.name in _PRESETS and not (replace or same):  # same: a module imported again
        raise ValueError(f"platform {platform.name!r} has presets already (replace=True)")
    if "paper" not in presets:
        raise ValueError(f"{platform.name}: identifier presets need a 'paper' preset")
    for name, cfg in presets.items():
        if not isinstance(cfg, IdentifierConfig):
            raise TypeError(f"{platform.name}: preset {name!r} must be an IdentifierConfig")
        cfg.check_layout(platform.state_layout, platform.regressors, f"{platform.name}: {name}: ")
    _PRESETS[platform.name] = MappingProxyType(dict(presets))


def add_identifier_preset(platform: Platform, name: str, config: IdentifierConfig) -> None:
    """Add one named preset to a platform's presets (e.g. a new identifier kind on a built-in
    robot); ``ValueError`` if the name is taken."""
    presets = dict(identifier_presets(platform))
    if name in presets and not _same(presets[name], config):  # same: a module imported again
        raise ValueError(f"platform {platform.name!r} has an identifier preset {name!r} already")
    register_identifier_presets(platform, {**presets, name: config}, replace=True)


def remove_identifier_preset(platform: Platform, name: str) -> None:
    """Drop a preset :func:`add_identifier_preset` added (``"paper"`` stays)."""
    presets = dict(identifier_presets(platform))
    if name == "paper" or name not in presets:
        raise ValueError(f"platform {platform.name!r} has no removable preset {name!r}")
    del presets[name]
    register_identifier_presets(platform, presets, replace=True)


def _same(a: IdentifierConfig, b: IdentifierConfig) -> bool:
    """The same settings of the same class (by name: a module imported again redefines it)."""
    named = qualified_name(type(a)) == qualified_name(type(b))
    return named and a.to_dict() == b.to_dict()


def identifier_presets(platform: Platform) -> Mapping[str, IdentifierConfig]:
    """The platform's presets (the paper's defaults alone for an unregistered platform)."""
    return _PRESETS.get(platform.name, MappingProxyType({"paper": PaperConfig()}))


def default_preset(platform: Platform) -> str:
    """``"filter"`` where the platform has it, else ``"paper"``."""
    return "filter" if "filter" in identifier_presets(platform) else "paper"


def preset_config(platform: Platform, preset: str | None = None) -> IdentifierConfig:
    """The config of ``preset`` (None: :func:`default_preset`); ``ValueError`` if unknown."""
    presets = identifier_presets(platform)
    name = default_preset(platform) if preset is None else preset
    if name not in presets:
        raise ValueError(
            f"platform {platform.name!r} has no identifier preset {name!r}; have {sorted(presets)}"
        )
    return presets[name]


def dynamics_preset(targets: tuple[str, ...], **settings: Any) -> PaperConfig:
    """The "dynamics" preset: the paper's identifier on the conditional detector, a
    residual library with a floor and refinement, segmenting on ``targets``."""
    common = dict(detector="conditional", library_model="residual", refine=True,
                  library_floor=1.0, warmup=300, symbol="mean")  # fmt: skip
    return PaperConfig(targets=tuple(targets), **{**common, **settings})


#: The ground robot: the paper's settings on the paper's 12 pose and velocity entries; the
#: surface acts through slip and the motors' effort, so the dynamics preset segments on the
#: forward speed, the yaw rate and the two sides' torques, and the filter's models are
#: inverse dynamics (the two sides' efforts given the motion they produced, on the platform's
#: regressors). A surface changes the slopes of that model (its resistances), not only a
#: bias, so the regimes keep their own slopes; five of them, one per surface class.
register_identifier_presets(
    UGV,
    {
        "paper": PaperConfig(
            hazard_lambda=60.0, tau=80.0, min_support=60, state_entries=GROUND_STATE_LAYOUT.names
        ),
        "filter": FilterConfig(
            targets=("torque_left", "torque_right"), inputs="regressors", hazard_lambda=60.0,
            n_situations=5, tied_slopes=False,
        ),
        "dynamics": dynamics_preset(
            ("vx", "wz", "torque_left", "torque_right"), hazard_lambda=60.0, tau=2.0,
            min_support=30,
        ),
    },
)  # fmt: skip

#: The quadrotor: the paper's settings; a wind is a force, so it acts on the velocities.
register_identifier_presets(
    QUADX,
    {
        "paper": PaperConfig(hazard_lambda=60.0, tau=200.0, min_support=40),
        "dynamics": dynamics_preset(
            ("vx", "vy", "vz"), hazard_lambda=30.0, tau=2.0, min_support=15
        ),
        "filter": FilterConfig(
            targets=("vx", "vy", "vz"), hazard_lambda=30.0, n_situations=4, merge_below=2.0,
            confirm=5, confirm_prob=0.9,
        ),
    },
)  # fmt: skip

#: The boat (the paper has none: its identifier at the constructor defaults): the sea state
#: moves the hull in heave, roll and pitch (it changes their spread, not their mean), and
#: switches every 50-150 steps.
register_identifier_presets(
    ASV,
    {
        "paper": PaperConfig(hazard_lambda=60.0, tau=80.0, min_support=60),
        "dynamics": dynamics_preset(
            ("vz", "wx", "wy"), hazard_lambda=100.0, tau=2.0, min_support=30
        ),
        "filter": FilterConfig(hazard_lambda=100.0, n_situations=3, merge_below=2.0, confirm=10),
    },
)  # fmt: skip
