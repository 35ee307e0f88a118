"""What a dynamics model reads, predicts and how it is trained: :class:`ModelSpec` as data.

One spec class covers SA-PETS, PETS and every input ablation, so a method is a choice of
preset (:data:`PRESETS`, named by the platform descriptors) rather than a model class. The
training settings the trainer reads are grouped as :class:`TrainSettings`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

ORIENTATION = ("roll", "pitch", "yaw")
LIN_VEL = ("vx", "vy", "vz")
ANG_VEL = ("wx", "wy", "wz")
POSITION = ("x", "y", "z")
ALL_STATE = (*POSITION, *ORIENTATION, *LIN_VEL, *ANG_VEL)
POSE = (*POSITION, *ORIENTATION)


@dataclass(frozen=True)
class TrainSettings:
    """How :class:`~sa_agents.pets.trainer.EnsembleTrainer` optimizes (see :class:`ModelSpec`)."""

    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 256
    max_epochs: int = 256
    patience: int = 16
    min_epochs: int = 1
    lr_plateau: bool = False
    bound_coef: float = 0.01


@dataclass(frozen=True)
class ModelSpec:
    """What the model reads and predicts, and how it is trained.

    ``inputs``: state names, ``"symbol"``, ``"action"`` in the order they are concatenated.
    ``targets``: state names whose change ``s' - s`` is predicted (angles wrapped). Training
    defaults are the paper's (Adam 1e-3, batch 256, early-stopping patience 16, at most 256
    epochs); ``lr_plateau`` adds ReduceLROnPlateau (factor 0.1, patience 10) on the
    validation loss, as the paper does for its quadrotor model. ``weight_by_situation``:
    the loss weighting of :func:`~sa_agents.pets.trainer.situation_weights` (when situation
    labels are given). ``bound_coef``: weight of the log-variance bound penalty (PETS: 0.01).
    ``hidden``: width (the paper's quadrotor "resmlp" uses 1024, the preset's default).
    """

    inputs: tuple[str, ...]
    targets: tuple[str, ...]
    arch: str = "mlp"
    members: int = 5
    hidden: int = 200
    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 256
    max_epochs: int = 256
    patience: int = 16
    lr_plateau: bool = False
    weight_by_situation: bool = True
    bound_coef: float = 0.01
    min_epochs: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "targets", tuple(self.targets))
        if not self.inputs or not self.targets:
            raise ValueError("a model needs at least one input and one target")
        for group in (self.inputs, self.targets):
            if len(set(group)) != len(group):
                raise ValueError(f"duplicate names in {group}")
        if "symbol" in self.targets or "action" in self.targets:
            raise ValueError("targets must be state entries")

    @property
    def uses_symbol(self) -> bool:
        return "symbol" in self.inputs

    @property
    def training(self) -> TrainSettings:
        """The optimizer, minibatch and early-stopping settings of this spec."""
        return TrainSettings(
            lr=self.lr,
            weight_decay=self.weight_decay,
            batch_size=self.batch_size,
            max_epochs=self.max_epochs,
            patience=self.patience,
            min_epochs=self.min_epochs,
            lr_plateau=self.lr_plateau,
            bound_coef=self.bound_coef,
        )

    def without_symbol(self) -> ModelSpec:
        return replace(self, inputs=tuple(n for n in self.inputs if n != "symbol"))

    def with_symbol(self) -> ModelSpec:
        return self if self.uses_symbol else replace(self, inputs=("symbol", *self.inputs))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["inputs"], d["targets"] = list(self.inputs), list(self.targets)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ModelSpec:
        d = dict(d)
        return cls(**{**d, "inputs": tuple(d["inputs"]), "targets": tuple(d["targets"])})

    # ---- presets: the paper's models and the baselines' input sets --------------------
    @classmethod
    def ground_sa(cls, **kw) -> ModelSpec:
        """Paper's ground robot SA-PETS: symbol + roll, pitch, yaw + (v, omega) -> pose change."""
        return cls(("symbol", *ORIENTATION, "action"), POSE, **kw)

    @classmethod
    def ground_pets(cls, **kw) -> ModelSpec:
        """PETS / PE-RPY: the ground SA model without the symbol."""
        return cls((*ORIENTATION, "action"), POSE, **kw)

    @classmethod
    def pe_y(cls, **kw) -> ModelSpec:
        """PE-Y: heading + action -> pose change."""
        return cls(("yaw", "action"), POSE, **kw)

    @classmethod
    def pe_rpy_vw(cls, **kw) -> ModelSpec:
        """PE-RPY-VW: orientation + linear velocities + action -> pose change."""
        return cls((*ORIENTATION, *LIN_VEL, "action"), POSE, **kw)

    @classmethod
    def full(cls, **kw) -> ModelSpec:
        """Full: position too (can it learn the map?) -> pose change."""
        return cls((*POSE, *LIN_VEL, "action"), POSE, **kw)

    @classmethod
    def quadx_sa(cls, **kw) -> ModelSpec:
        """Paper's quadrotor SA model: full state + action + symbol -> full state change."""
        kw = {"arch": "resmlp", "hidden": 1024, "lr_plateau": True, **kw}
        return cls(("symbol", *ALL_STATE, "action"), ALL_STATE, **kw)

    @classmethod
    def quadx_pets(cls, **kw) -> ModelSpec:
        """Quadrotor PETS: the quadrotor SA model without the symbol."""
        return cls.quadx_sa(**kw).without_symbol()

    @classmethod
    def preset(cls, name: str, **kw) -> ModelSpec:
        """The preset ``name`` (a key of :data:`PRESETS`, as platform descriptors name them)."""
        if name not in PRESETS:
            raise ValueError(f"unknown model preset {name!r}; have {sorted(PRESETS)}")
        return PRESETS[name](**kw)


PRESETS = {
    "ground_sa": ModelSpec.ground_sa,
    "ground_pets": ModelSpec.ground_pets,
    "pe_rpy": ModelSpec.ground_pets,
    "pe_y": ModelSpec.pe_y,
    "pe_rpy_vw": ModelSpec.pe_rpy_vw,
    "full": ModelSpec.full,
    "quadx_sa": ModelSpec.quadx_sa,
    "quadx_pets": ModelSpec.quadx_pets,
}
