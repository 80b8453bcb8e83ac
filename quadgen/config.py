"""Profiles: every number a user may change, validated before any work starts.

A profile is a YAML file in ``configs/`` (``smoke``, ``cpu``, ``paper``) that
overrides the embedded defaults below; the defaults alone are a complete,
valid configuration. Loading merges defaults <- profile file <- ``--set``
overrides, then validates the result with pydantic: an unknown key or a value
of the wrong type fails with :class:`ConfigError` naming the file and the
dotted key, before anything is read or written.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

REPO_ROOT = Path(__file__).resolve().parents[1]
PROFILES = ("smoke", "cpu", "paper")
GAITS = ("gallop", "tripod", "trotting", "pacing")


class ConfigError(ValueError):
    """A configuration problem; the message names the file and the key."""


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class PathsConfig(Section):
    #: Motion data directory. Empty: $QUADGEN_DATA_DIR, else ``../shared/mocap`` beside the repo.
    data_dir: str = ""
    #: Root under which every flow writes ``<run_root>/<profile>/<stage>/<key>/``.
    run_root: str = "runs"
    #: Where ``quadgen report`` writes tables and figures: ``<reports_dir>/<profile>/``.
    reports_dir: str = "reports"


class TrackingConfig(Section):
    #: MLflow tracking URI. Empty: an embedded SQLite store ``<run_root>/mlflow.db``.
    tracking_uri: str = ""
    experiment_prefix: str = "quadgen"
    log_artifacts: bool = True


class DownloadConfig(Section):
    #: Base URL of a mirror laid out like the data directory (``<base>/amp_a1/trot0.txt``).
    base_url: str = ""
    timeout_s: float = Field(default=60.0, gt=0)
    retries: int = Field(default=3, ge=0)


class DataConfig(Section):
    robot: Literal["aliengo", "a1"] = "aliengo"
    fps: float = Field(default=30.0, gt=0)
    #: Raw dog takes to retarget (names like ``run04``); empty list: every take found.
    takes: list[str] = Field(default_factory=list)
    #: Use the robot clips of the data directory that fit the robot (AlienGo clips; A1 clips for the A1).
    use_robot_clips: bool = True
    #: Also retarget the Laikago motion_imitation clips (different leg geometry: off by default).
    use_laikago_clips: bool = False
    retarget: dict[str, Any] = Field(default_factory=dict)
    gait: dict[str, Any] = Field(default_factory=dict)
    split: dict[str, Any] = Field(default_factory=dict)
    augment: dict[str, Any] = Field(default_factory=dict)
    dataset: dict[str, Any] = Field(default_factory=dict)
    download: DownloadConfig = DownloadConfig()


class QuadgenConfig(Section):
    profile: str = "smoke"
    seed: int = 0
    paths: PathsConfig = PathsConfig()
    tracking: TrackingConfig = TrackingConfig()
    data: DataConfig = DataConfig()

    # ------------------------------------------------------------- derived
    def data_dir(self) -> Path:
        if self.paths.data_dir:
            return Path(self.paths.data_dir).expanduser().resolve()
        env = os.environ.get("QUADGEN_DATA_DIR")
        if env:
            return Path(env).expanduser().resolve()
        return (REPO_ROOT.parent / "shared" / "mocap").resolve()

    def run_root(self) -> Path:
        root = Path(self.paths.run_root).expanduser()
        return (root if root.is_absolute() else Path.cwd() / root).resolve()

    def stage_dir(self, stage: str) -> Path:
        return self.run_root() / self.profile / stage

    def reports_dir(self) -> Path:
        root = Path(self.paths.reports_dir).expanduser()
        return (root if root.is_absolute() else Path.cwd() / root).resolve() / self.profile

    def tracking_uri(self) -> str:
        if self.tracking.tracking_uri:
            return self.tracking.tracking_uri
        return f"sqlite:///{self.run_root() / 'mlflow.db'}"

    def section_hash(self, *sections: str) -> str:
        """Stable hash of the named sections (all when none): the cache key of a stage."""
        payload = self.model_dump(mode="json")
        if sections:
            payload = {name: payload[name] for name in sections}
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- loading
def config_dir() -> Path:
    return Path(os.environ.get("QUADGEN_CONFIG_DIR", REPO_ROOT / "configs"))


def _deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_override(text: str) -> dict[str, Any]:
    """``data.fps=60`` -> ``{"data": {"fps": 60}}`` (the value parsed as YAML)."""
    if "=" not in text:
        raise ConfigError(f"override '{text}': expected KEY=VALUE, e.g. data.fps=60")
    key, raw = text.split("=", 1)
    value = yaml.safe_load(raw)
    out: dict[str, Any] = value
    for part in reversed(key.strip().split(".")):
        if not part:
            raise ConfigError(f"override '{text}': empty key part")
        out = {part: out}
    return out


def _format_errors(where: str, err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        key = ".".join(str(p) for p in e["loc"])
        if e["type"] in ("extra_forbidden", "unexpected_keyword_argument"):
            lines.append(f"{where}: unknown key '{key}'")
        else:
            lines.append(f"{where}: key '{key}': {e['msg']} (got {e.get('input')!r})")
    return "\n".join(lines)


def load_config(
    profile: str = "smoke",
    overrides: list[str] | None = None,
    path: str | Path | None = None,
) -> QuadgenConfig:
    """Load and validate a profile. ``path`` loads a YAML file instead of a named profile."""
    if path is None:
        if profile not in PROFILES:
            raise ConfigError(f"unknown profile '{profile}': choose one of {', '.join(PROFILES)}")
        path = config_dir() / f"{profile}.yaml"
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: profile file not found")
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(raw).__name__}")
    raw.setdefault("profile", profile if path.stem not in PROFILES else path.stem)
    merged = raw
    for text in overrides or []:
        merged = _deep_merge(merged, parse_override(text))
    try:
        cfg = QuadgenConfig.model_validate(merged)
    except ValidationError as exc:
        raise ConfigError(_format_errors(str(path), exc)) from None
    _validate_component_configs(cfg, str(path))
    return cfg


def build_component(cls: type, values: dict[str, Any], key: str, where: str = "config") -> Any:
    """Build the dataclass ``cls`` from a config mapping, rejecting unknown keys and wrong types.

    Nested dataclass fields are built recursively. The error names ``where`` and
    the dotted ``key`` of the offending value.
    """
    import dataclasses
    import types
    import typing

    if not isinstance(values, dict):
        raise ConfigError(f"{where}: key '{key}': expected a mapping, got {type(values).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        if name not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(f"{where}: unknown key '{key}.{name}' (known: {known})")
        hint = hints.get(name)
        if typing.get_origin(hint) in (typing.Union, types.UnionType):
            # ``SomeConfig | None``: build the dataclass member from a mapping
            members = [a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)]
            if members and isinstance(value, dict):
                hint = members[0]
        if dataclasses.is_dataclass(hint) and isinstance(value, dict):
            kwargs[name] = build_component(hint, value, f"{key}.{name}", where)
            continue
        kwargs[name] = _check_type(value, hint, f"{key}.{name}", where)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: key '{key}': {exc}") from None


def _check_type(value: Any, hint: Any, key: str, where: str) -> Any:
    import typing

    origin = typing.get_origin(hint)
    if hint in (float,) and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if hint in (int, str, bool):
        if type(value) is not hint:
            raise ConfigError(f"{where}: key '{key}': expected {hint.__name__}, got {value!r}")
        return value
    if origin in (tuple, list) and isinstance(value, (list, tuple)):
        args = typing.get_args(hint)
        if origin is tuple and args and args[-1] is not Ellipsis and len(args) != len(value):
            raise ConfigError(f"{where}: key '{key}': expected {len(args)} values, got {len(value)}")
        return tuple(value) if origin is tuple else list(value)
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise ConfigError(f"{where}: key '{key}': expected one of {typing.get_args(hint)}, got {value!r}")
    return value


def _validate_component_configs(cfg: QuadgenConfig, where: str) -> None:
    """Free-form sections are checked against the dataclass of the component they configure."""
    from quadgen.data.pipeline import component_configs

    for key, (cls, values) in component_configs(cfg).items():
        build_component(cls, values, key, where)
