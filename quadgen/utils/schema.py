"""Config dataclasses built from mappings, validated by one schema checker (pydantic).

Components (data, sim, rl, metrics, evaluation, training, baselines) define their
settings as plain dataclasses; value ranges are part of the field type
(``Annotated[int, Field(ge=1)]``) and cross-field rules live in ``__post_init__``.
:func:`build_component` validates a mapping against such a dataclass: unknown
keys, wrong types, values out of range and ``__post_init__`` errors all become a
:class:`~quadgen.errors.ConfigError` naming where the value came from and its key.
The profile schema (:mod:`quadgen.stages.config`) embeds the same dataclasses, so a
profile is checked by the same rules.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import types
import typing
from collections.abc import Mapping
from typing import Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, create_model, model_serializer

from quadgen.errors import ConfigError

# Value ranges of config fields, used in the components' dataclasses (checked when a config is
# built through the schema; a dataclass constructed directly in code is not checked).
#: A count or a size: 1 or more.
PositiveInt = typing.Annotated[int, Field(ge=1)]
NonNegativeInt = typing.Annotated[int, Field(ge=0)]
PositiveFloat = typing.Annotated[float, Field(gt=0)]
NonNegativeFloat = typing.Annotated[float, Field(ge=0)]
#: A probability: [0, 1].
Probability = typing.Annotated[float, Field(ge=0, le=1)]
#: A dropout rate: [0, 1).
DropoutRate = typing.Annotated[float, Field(ge=0, lt=1)]
#: A proper fraction of a whole: (0, 1).
OpenFraction = typing.Annotated[float, Field(gt=0, lt=1)]
#: The largest seed a user may give: trainers derive their seeds from it (``10 * seed + offset``,
#: ``seed * 1_000_003 + step``) and torch takes seeds below 2**64.
MAX_SEED = 2**31 - 1
#: A random seed: [0, MAX_SEED].
Seed = typing.Annotated[int, Field(ge=0, le=MAX_SEED)]


def _device(value: str) -> str:
    if not re.fullmatch(r"cpu|auto|cuda(:\d+)?", value):
        raise ValueError("expected cpu, cuda, cuda:N or auto")
    return value


#: A torch device name: cpu, cuda, cuda:N or auto (CUDA when available).
Device = typing.Annotated[str, AfterValidator(_device)]

#: What every config schema forbids or requires: unknown keys, NaN / infinite floats.
SCHEMA_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False, validate_default=True)


@functools.lru_cache(maxsize=None)
def _wrapper(cls: type):
    # A stdlib dataclass validated inside a model inherits the model's config (unknown keys forbidden).
    return create_model(f"_{cls.__name__}Schema", __config__=SCHEMA_CONFIG, value=(cls, ...))


def format_errors(where: str, err: ValidationError, prefix: tuple[str, ...] = (),
                  origins: Mapping[tuple[str, ...], str] | None = None) -> str:
    """One line per invalid value: ``where: key 'a.b': problem (got value)``.

    ``origins`` maps a dotted key path to where that value came from (``--set a.b``), used
    instead of ``where`` for the errors at or below that path."""
    lines = []
    for e in err.errors():
        loc = prefix + tuple(str(p) for p in e["loc"])
        source = where
        for path, origin in (origins or {}).items():
            if loc[: len(path)] == path or path[: len(loc)] == loc:
                source = origin
        key = ".".join(loc)
        if e["type"] in ("extra_forbidden", "unexpected_keyword_argument"):
            lines.append(f"{source}: unknown key '{key}'")
        else:
            msg = e["msg"].removeprefix("Value error, ")
            lines.append(f"{source}: key '{key}': {msg} (got {e.get('input')!r})")
    return "\n".join(lines)


def build_component(cls: type, values: Any, key: str, where: str = "config") -> Any:
    """The dataclass ``cls`` built from the mapping ``values`` (nested mappings become nested
    dataclasses); an instance of ``cls`` is returned as it is. Raises :class:`ConfigError`
    naming ``where`` and the dotted ``key`` of every bad value."""
    if isinstance(values, cls):
        return values
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where}: key '{key}': expected a mapping, got {type(values).__name__}")
    try:
        return _wrapper(cls).model_validate({"value": dict(values)}).value
    except ValidationError as exc:
        # drop the wrapper's "value" from the error locations
        errors = [dict(e, loc=tuple(e["loc"][1:])) for e in exc.errors()]
        raise ConfigError(format_errors(where, _Errors(errors), tuple(key.split(".")) if key else ())) from None


class _Errors:
    """The part of ``ValidationError`` that :func:`format_errors` reads."""

    def __init__(self, errors: list[dict[str, Any]]):
        self._errors = errors

    def errors(self) -> list[dict[str, Any]]:
        return self._errors


class Overlay(BaseModel):
    """Keys given on top of a component config computed elsewhere; dumps only the keys given."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_serializer(mode="wrap")
    def _given(self, handler):
        data = handler(self)
        return {k: v for k, v in data.items() if k in self.model_fields_set}


def _dataclass_member(hint: Any) -> type | None:
    if dataclasses.is_dataclass(hint):
        return hint
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)]
        return members[0] if members else None
    return None


@functools.lru_cache(maxsize=None)
def overlay_model(cls: type) -> type[Overlay]:
    """The schema of partial values of the dataclass ``cls``: the same keys, types and ranges,
    every key optional, nested dataclasses as nested overlays. ``model_dump()`` gives the keys
    that were set, to be merged onto a full config before :func:`build_component` builds it."""
    hints = typing.get_type_hints(cls, include_extras=True)
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        member = _dataclass_member(typing.get_args(hint)[0] if typing.get_origin(hint) is typing.Annotated else hint)
        if member is not None:
            hint = overlay_model(member) | None
        fields[f.name] = (hint, None)
    return create_model(f"{cls.__name__}Overlay", __base__=Overlay, **fields)
