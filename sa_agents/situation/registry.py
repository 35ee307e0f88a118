"""The identifier kinds, keyed by name: which config builds which identifier, which file
format each saves. Everything that builds or loads an identifier (the wrappers, SA-PETS,
``sa-compare``, the platform presets) goes through here, so a new kind is one file plus one
:func:`register_identifier` line.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sa_agents.situation.base import Identifier
from sa_agents.situation.config import FilterConfig, IdentifierConfig, PaperConfig
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.identifier import SituationIdentifier
from sa_agents.util import npz_format

_KINDS: dict[str, tuple[type[IdentifierConfig], type[Identifier]]] = {}


def register_identifier(
    config_cls: type[IdentifierConfig], identifier_cls: type[Identifier]
) -> None:
    """Make ``config_cls.kind`` a kind: its configs build ``identifier_cls``, and files of
    ``identifier_cls.FORMAT`` load as it. ``ValueError`` if the kind or format is taken by
    other classes."""
    if not (isinstance(config_cls, type) and issubclass(config_cls, IdentifierConfig)):
        raise TypeError(f"config_cls must subclass IdentifierConfig, got {config_cls!r}")
    if not (isinstance(identifier_cls, type) and issubclass(identifier_cls, Identifier)):
        raise TypeError(f"identifier_cls must subclass Identifier, got {identifier_cls!r}")
    kind, fmt = config_cls.kind, identifier_cls.FORMAT
    if not kind or not fmt:
        raise ValueError("a kind needs config_cls.kind and identifier_cls.FORMAT")
    for k, (c, i) in _KINDS.items():
        reimport = qualified_name(c) == qualified_name(config_cls) and qualified_name(
            i
        ) == qualified_name(identifier_cls)
        if (k == kind or i.FORMAT == fmt) and not reimport:
            raise ValueError(f"kind {kind!r} / format {fmt!r} is already registered as {k!r}")
    _KINDS[kind] = (config_cls, identifier_cls)
    config_cls._identifier_cls = identifier_cls  # what IdentifierConfig.build() makes


def unregister_identifier(kind: str) -> None:
    """Remove a kind :func:`register_identifier` added (the built-in ones stay)."""
    if kind in ("paper", "filter"):
        raise ValueError(f"the built-in kind {kind!r} cannot be removed")
    config_cls, _ = _KINDS.pop(kind) if kind in _KINDS else (None, None)
    if config_cls is None:
        raise ValueError(f"unknown identifier kind {kind!r}; registered: {list(_KINDS)}")
    del config_cls._identifier_cls


def qualified_name(cls: type) -> str:
    """Where a class is defined: the same after its module is imported again."""
    return f"{cls.__module__}.{cls.__qualname__}"


def identifier_kinds() -> tuple[str, ...]:
    """The registered kinds, in registration order."""
    return tuple(_KINDS)


def config_class(kind: str) -> type[IdentifierConfig]:
    if kind not in _KINDS:
        raise ValueError(f"unknown identifier kind {kind!r}; registered: {list(_KINDS)}")
    return _KINDS[kind][0]


def identifier_class(kind: str) -> type[Identifier]:
    config_class(kind)  # the error for an unknown kind
    return _KINDS[kind][1]


def config_from_dict(settings: Mapping[str, Any]) -> IdentifierConfig:
    """A typed config from plain settings; ``"kind"`` picks the class (default ``"paper"``)."""
    if isinstance(settings, IdentifierConfig):
        return settings
    if not isinstance(settings, Mapping):
        raise TypeError(f"identifier settings must be a config or a mapping, got {settings!r}")
    d = dict(settings)
    return config_class(d.pop("kind", "paper")).from_dict(d)


def as_config(
    config: IdentifierConfig | Mapping[str, Any] | None = None, **settings: Any
) -> IdentifierConfig:
    """``config`` (a config, plain settings or None: the paper's defaults) with
    ``settings`` changed; a ``kind=`` other than its kind starts from that kind's defaults."""
    cfg = config_from_dict(config or {})
    kind = settings.pop("kind", cfg.kind)
    if kind != cfg.kind:
        cfg = config_class(kind)()
    return cfg.replace(**settings) if settings else cfg


def make_identifier(
    dim: int,
    config: IdentifierConfig | Mapping[str, Any] | None = None,
    *,
    training: bool = True,
    metadata: dict | None = None,
    **settings: Any,
) -> Identifier:
    """A new identifier of the config's kind for ``dim``-D vectors (``settings`` change the
    config; without one, plain settings with an optional ``kind=``)."""
    return as_config(config, **settings).build(dim, training=training, metadata=metadata)


def load_identifier(path: str | Path, training: bool = False, **expected: Any) -> Identifier:
    """Load a saved identifier of any registered kind (frozen by default; ``expected``
    metadata such as ``platform=`` is checked)."""
    fmt = npz_format(path, "situation identifier")
    for _, cls in _KINDS.values():
        if cls.FORMAT == fmt:
            return cls.load(path, training=training, **expected)
    formats = [cls.FORMAT for _, cls in _KINDS.values()]
    raise ValueError(f"{path} holds {fmt!r}, expected a situation identifier (one of {formats})")


def kind_of(identifier: Identifier) -> str:
    """The registered kind of an identifier object."""
    for kind, (_, cls) in _KINDS.items():
        if type(identifier) is cls:
            return kind
    raise ValueError(f"{type(identifier).__name__} is not a registered identifier kind")


register_identifier(PaperConfig, SituationIdentifier)
register_identifier(FilterConfig, DynamicsIdentifier)
