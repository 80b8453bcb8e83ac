"""Small operations on nested mappings (configs, overrides)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on top: nested mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for key, value in over.items():
        out[key] = deep_merge(out[key], value) if isinstance(value, Mapping) and isinstance(out.get(key), dict) else value
    return out


def dataclass_from_mapping(cls, values: Mapping[str, Any] | None, section: str):
    """``cls(**values)`` for a config dataclass; a key that is not a field raises ``ValueError`` naming
    ``section`` and the known keys (``None`` means every default)."""
    d = dict(values or {})
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"{section}: unknown key(s) {unknown}; known keys: {sorted(known)}")
    return cls(**d)


def config_with_overrides(cls: type[T], cfg: T | None, overrides: Mapping[str, Any]) -> T:
    """A network's config: ``cfg`` (``None``: ``cls()``) with the keyword ``overrides`` laid on top.

    The networks of :mod:`quadgen.models` take ``(cfg=None, **overrides)`` so that a test or a script
    can change one size without spelling out the rest; the result is built again through ``cls``, so
    its ``__post_init__`` checks the combination.
    """
    cfg = cfg or cls()
    if overrides:
        cfg = cls(**{**cfg.__dict__, **overrides})
    return cfg
