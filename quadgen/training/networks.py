"""Train one network of a method's chain: the resumable run, its spec, and the PAE, CMoE and sampler recipes.

:func:`network_spec` / :func:`finished_model` (the ``spec.json`` that refuses a changed
configuration), :func:`train_network` (the resumable :class:`~quadgen.training.trainer.Trainer`
run that writes ``model.pt``), and the per-network recipes :func:`train_pae_network`,
:func:`train_cmoe_network`, :func:`train_sampler_network`, whose method specific parts (PAE
input, losses, extra spec entries) are arguments.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import torch
from torch import Tensor, nn

from quadgen.models import registry
from quadgen.models.cmoe import CMoEDecoder
from quadgen.models.pae import PeriodicAutoencoder
from quadgen.models.sampler import InBetweenSampler
from quadgen.training import losses as L
from quadgen.training.context import MetricsFn, PhasesFn, TrainingContext
from quadgen.training.documents import check_spec, config_dict, jsonable, n_parameters
from quadgen.training.phases import frames_with_phases
from quadgen.training.runtime import build_seeded, draw_seed, to_device, torch_threads
from quadgen.training.sequences import PAEWindows, SegmentFrames, SequenceConfig, transition_length
from quadgen.training.trainer import Trainer, TrainerConfig, load_checkpoint
from quadgen.utils.io import atomic_path, file_sha256
from quadgen.utils.machine import machine_fingerprint


def train_network(ctx: TrainingContext, name: str, model: nn.Module, tcfg: TrainerConfig, spec: dict[str, Any],
                   batch_fn, loss_fn, on_metrics: MetricsFn | None) -> Path:
    net_dir = ctx.out_dir / name
    final = net_dir / "model.pt"
    trainer = Trainer(name, model, tcfg, net_dir, batch_fn, loss_fn, on_metrics=on_metrics,
                      progress=ctx.cfg.progress)
    t0 = time.perf_counter()
    resumed_from = 0
    if trainer.checkpoint_path.exists():
        resumed_from = int(load_checkpoint(trainer.checkpoint_path)["step"])
    with torch_threads(ctx.cfg.threads):
        history = trainer.fit()
        machine = machine_fingerprint()  # inside: the thread count the training ran with
    wall = time.perf_counter() - t0
    model.eval()
    last = history[-1] if history else {}
    ckpt = registry.checkpoint(model)
    ckpt["state_dict"] = {k: v.detach().cpu() for k, v in ckpt["state_dict"].items()}
    ckpt["quadgen"] = {
        "network": name,
        "robot": ctx.robot,
        "fps": float(ctx.dataset.fps),
        "steps": int(trainer.step),
        "resumed_from_step": resumed_from,
        "wall_s_this_session": round(wall, 3),
        "final": {k: float(v) for k, v in last.items()},
        "first": {k: float(v) for k, v in history[0].items()} if history else {},
        "parameters": n_parameters(model),
        "loss_history": [[int(h["step"]), float(h["loss"])] for h in history],
        "spec_sha256": hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest(),
        # the processor, kernels and threads this session's floats came from (a rerun elsewhere differs)
        "machine": machine,
    }
    with atomic_path(final) as tmp:
        torch.save(ckpt, tmp)
    return final


def network_spec(ctx: TrainingContext, name: str, model_cfg, tcfg: TrainerConfig, extra: dict[str, Any],
          upstream: tuple[str, ...] = ()) -> dict[str, Any]:
    return {
        "network": name,
        "robot": ctx.robot,
        "dataset_hash": ctx.data_hash,
        "model": config_dict(model_cfg),
        "trainer": config_dict(tcfg),
        "extra": jsonable(extra),
        "upstream": {u: file_sha256(ctx.require(u)) for u in upstream},
    }


def finished_model(ctx: TrainingContext, name: str, spec: dict[str, Any]) -> Path | None:
    net_dir = ctx.out_dir / name
    check_spec(net_dir, spec)
    final = net_dir / "model.pt"
    return final if final.exists() else None


class PAELoss:
    """DeepPhase reconstruction MSE on a batch ``{"windows": (B, 12, N)}``."""

    def __init__(self, model: PeriodicAutoencoder, weights: Mapping[str, float] | None = None) -> None:
        self.model = model
        self.weights = dict(weights or {"pae": 1.0})

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        out = self.model(batch["windows"])
        return L.total_loss({"pae": L.pae_reconstruction(out.reconstruction, out.target)}, self.weights)


def pae_spec_extra(c) -> dict[str, Any]:
    return {"pad_edges": c.sequences.pae_pad_edges, "gait_balance": c.sequences.gait_balance,
            "include_synthetic": c.sequences.include_synthetic}


def train_pae_network(ctx: TrainingContext, extra_before: dict[str, Any], pae_input: Callable[[TrainingContext], tuple[Any, Tensor]],
               on_metrics: MetricsFn | None) -> Path:
    """The PAE training of :func:`quadgen.training.generator.train_pae` on the input ``pae_input(ctx) -> (windows source, input (N, channels))``;
    ``extra_before`` goes before the common ``spec.json`` extra entries."""
    c = ctx.cfg
    spec = network_spec(ctx, "pae", c.pae, c.pae_train, {**extra_before, **pae_spec_extra(c)})
    done = finished_model(ctx, "pae", spec)
    if done:
        return done
    source, inputs = pae_input(ctx)
    windows = PAEWindows(source, c.pae.window, c.sequences.pae_pad_edges)
    model = build_seeded(PeriodicAutoencoder, c.pae, c.pae_train.seed)
    model.input_norm.fit(inputs)
    model.to(ctx.device)
    bal, B, dev = c.sequences.gait_balance, c.pae_train.batch_size, ctx.device

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        return to_device(windows.batch(gen, B, bal), dev)

    return train_network(ctx, "pae", model, c.pae_train, spec, batch_fn, PAELoss(model), on_metrics)


def cmoe_spec_extra(c) -> dict[str, Any]:
    return {"weights": c.cmoe_loss_weights, "crop_frames": c.sequences.crop_frames,
            "foot_height_threshold": c.foot_height_threshold, "gait_balance": c.sequences.gait_balance,
            "include_synthetic": c.sequences.include_synthetic}


def train_cmoe_network(ctx: TrainingContext, extra: dict[str, Any], loss_factory: Callable[[CMoEDecoder, TrainingContext], Any],
                on_metrics: MetricsFn | None, phases_fn: PhasesFn) -> Path:
    """The CMoE training of :func:`quadgen.training.generator.train_cmoe` with ``spec.json`` extra ``extra`` and the loss
    ``loss_factory(model, ctx)``; phases from ``phases_fn`` (see :func:`frames_with_phases`)."""
    c = ctx.cfg
    spec = network_spec(ctx, "cmoe", c.cmoe, c.cmoe_train, extra, upstream=("pae",))
    done = finished_model(ctx, "cmoe", spec)
    if done:
        return done
    f = frames_with_phases(ctx, phases_fn)
    model = build_seeded(CMoEDecoder, c.cmoe, c.cmoe_train.seed)
    model.fit_normalizers(*f.transitions())
    model.to(ctx.device)
    Lc, B, bal, dev = c.sequences.crop_frames, c.cmoe_train.batch_size, c.sequences.gait_balance, ctx.device
    f.start_weights(Lc, bal)  # fail early when no segment is long enough

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        b = f.crop_batch(gen, B, Lc, bal)
        b["seed"] = torch.tensor(draw_seed(gen))
        return to_device(b, dev)

    return train_network(ctx, "cmoe", model, c.cmoe_train, spec, batch_fn, loss_factory(model, ctx), on_metrics)


def effective_transition_range(frames: SegmentFrames, seq: SequenceConfig) -> tuple[int, int]:
    """(min, max) transition lengths the data allows: the max is cut to the longest segment."""
    longest = max(frames.segment_lengths)
    hi = min(seq.transition_max, longest - seq.context_frames)
    if hi < seq.transition_min:
        raise ValueError(
            f"the longest train segment has {longest} frames: too short for {seq.context_frames} context + "
            f"{seq.transition_min} transition frames")
    return seq.transition_min, hi


def sampler_spec_extra(c) -> dict[str, Any]:
    return {"weights": c.sampler_loss_weights, "sequences": config_dict(c.sequences),
            "foot_height_threshold": c.foot_height_threshold}


def train_sampler_network(ctx: TrainingContext, extra: dict[str, Any],
                   loss_factory: Callable[[InBetweenSampler, nn.Module, TrainingContext], Any], on_metrics: MetricsFn | None,
                   phases_fn: PhasesFn,
                   check_model: Callable[[InBetweenSampler], None] | None = None) -> Path:
    """The sampler training of :func:`quadgen.training.generator.train_sampler` with ``spec.json`` extra ``extra`` and the loss
    ``loss_factory(model, frozen cmoe, ctx)``; ``check_model(model)`` runs right after the model is built."""
    c = ctx.cfg
    spec = network_spec(ctx, "sampler", c.sampler, c.sampler_train, extra, upstream=("pae", "cmoe"))
    done = finished_model(ctx, "sampler", spec)
    if done:
        return done
    f = frames_with_phases(ctx, phases_fn)
    cmoe = ctx.load("cmoe")
    cmoe.eval()
    cmoe.requires_grad_(False)
    seq = c.sequences
    lo, hi = effective_transition_range(f, seq)
    seq_eff = dataclasses.replace(seq, transition_min=lo, transition_max=hi)
    model = build_seeded(InBetweenSampler, c.sampler, c.sampler_train.seed)
    if check_model is not None:
        check_model(model)
    gen0 = torch.Generator().manual_seed(c.sampler_train.seed)
    model.fit_normalizers(*f.target_pairs(gen0, hi))
    model.to(ctx.device)
    B, bal, C, dev, steps = c.sampler_train.batch_size, seq.gait_balance, seq.context_frames, ctx.device, c.sampler_train.steps

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        n = transition_length(seq_eff, step, steps, gen)
        b = f.sampler_batch(gen, B, C, n, bal)
        b["seed"] = torch.tensor(draw_seed(gen))
        return to_device(b, dev)

    return train_network(ctx, "sampler", model, c.sampler_train, spec, batch_fn, loss_factory(model, cmoe, ctx),
                          on_metrics)
