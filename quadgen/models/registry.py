"""Build models from plain dict configs (rsl_rl's ``class_name`` convention).

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion" -- the PAE, CMoE decoder, sampler and first-frame phase
predictor of its motion generator are all built here from configs.

A checkpoint made by :func:`checkpoint` holds the config and the state_dict,
normalisation statistics included, so :func:`from_checkpoint` rebuilds a
ready-to-run model with nothing else.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from torch import nn

from quadgen.models.cmoe import CMoEDecoder
from quadgen.models.pae import PeriodicAutoencoder
from quadgen.models.phase_predictor import PhasePredictor
from quadgen.models.sampler import InBetweenSampler

MODELS: dict[str, type[nn.Module]] = {
    "PAE": PeriodicAutoencoder,
    "PeriodicAutoencoder": PeriodicAutoencoder,
    "CMoE": CMoEDecoder,
    "CMoEDecoder": CMoEDecoder,
    "Sampler": InBetweenSampler,
    "InBetweenSampler": InBetweenSampler,
    "PhasePredictor": PhasePredictor,
}


def register_model(name: str, cls: type[nn.Module]) -> None:
    """Add a model class (it must have ``config_class`` and take ``cfg``)."""
    MODELS[name] = cls


def build_model(config: Mapping[str, Any]) -> nn.Module:
    """``{"class_name": "PAE", "phase_channels": 5, ...}`` -> model."""
    cfg = dict(config)
    name = cfg.pop("class_name", None)
    if name is None:
        raise KeyError("model config has no 'class_name'")
    if name not in MODELS:
        raise KeyError(f"unknown model class_name {name!r}; known: {sorted(MODELS)}")
    cls = MODELS[name]
    cfg_cls = cls.config_class
    known = {f.name for f in dataclasses.fields(cfg_cls)}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise KeyError(f"{name}: unknown config keys {unknown}; known: {sorted(known)}")
    for f in dataclasses.fields(cfg_cls):  # YAML gives lists; keep tuples like the defaults
        if isinstance(cfg.get(f.name), list) and isinstance(f.default, tuple):
            cfg[f.name] = tuple(cfg[f.name])
    return cls(cfg_cls(**cfg))


def model_config(model: nn.Module) -> dict[str, Any]:
    """The dict :func:`build_model` needs to rebuild ``model``."""
    name = next(k for k, v in MODELS.items() if v is type(model))
    cfg = dataclasses.asdict(model.cfg)
    cfg = {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()}
    return {"class_name": name, **cfg}


def checkpoint(model: nn.Module) -> dict[str, Any]:
    return {"model": model_config(model), "state_dict": model.state_dict()}


def from_checkpoint(ckpt: Mapping[str, Any]) -> nn.Module:
    model = build_model(ckpt["model"])
    model.load_state_dict(ckpt["state_dict"])
    return model
