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


def dataclass_from_mapping(cls: type[T], values: Mapping[str, Any] | None, section: str, *,
                           nested: Mapping[str, type] | None = None, tuples: bool = False,
                           error: type[Exception] = ValueError) -> T:
    """``cls(**values)`` for a config dataclass (``None`` means every default): the project's one
    dict-to-dataclass builder for values read back from files (profiles go through the validating
    :func:`quadgen.utils.schema.build_component`).

    A key that is not a field raises ``error`` naming ``section`` and the known keys. ``nested``: key ->
    dataclass of the fields that are dataclasses themselves; a mapping given there is built the same way
    (its section ``<section>.<key>``). ``tuples``: a list becomes a tuple where the field's default is a
    tuple (JSON and YAML have no tuples, and ``(1, 2) != [1, 2]``).
    """
    d = dict(values or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - set(fields))
    if unknown:
        raise error(f"{section}: unknown key(s) {unknown}; known keys: {sorted(fields)}")
    for key, klass in (nested or {}).items():
        if isinstance(d.get(key), Mapping):
            d[key] = dataclass_from_mapping(klass, d[key], f"{section}.{key}", tuples=tuples, error=error)
    if tuples:
        d = {k: tuple(v) if isinstance(v, list) and isinstance(fields[k].default, tuple) else v for k, v in d.items()}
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
