"""A small, careful training loop shared by every network of the generator.

What it guarantees, so the individual trainers do not each re-implement it:

* determinism on the CPU: the batch of step ``k`` is drawn from a generator
  seeded with ``(seed, k)``, so a resumed run sees exactly the batches an
  uninterrupted run would have seen;
* checkpoints every ``checkpoint_every`` steps, written atomically to
  ``last.pt`` (model, optimiser, scheduler, step, metric history) — a killed
  run resumes from it;
* divergence detection: a non-finite loss or one that explodes past
  ``explode_factor`` times its running median stops training with
  :class:`TrainingDiverged`; ``last.pt`` is then still the last good state;
* progress with rate and ETA (a bar on a terminal, plain lines in a log file), and a metrics callback so the
  orchestration layer can forward losses to MLflow without this module
  importing it.
"""

from __future__ import annotations

import math
import statistics
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import torch
from torch import nn

from quadgen.errors import QuadgenError
from quadgen.utils.interrupt import check as check_stop
from quadgen.utils.io import atomic_path
from quadgen.utils.progress import Progress
from quadgen.training.config import (  # noqa: F401 (moved to quadgen.training.config; importable from here too)
    TrainerConfig,
)


class TrainingDiverged(QuadgenError):
    pass


class CheckpointError(QuadgenError):
    pass


def lr_factor(cfg: TrainerConfig, step: int) -> float:
    """Multiplier of the base learning rate at ``step`` (0-based)."""
    if cfg.warmup_steps and step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    floor = cfg.min_lr / cfg.lr
    span = max(cfg.steps - cfg.warmup_steps, 1)
    t = (step - cfg.warmup_steps) / span
    if cfg.schedule == "constant":
        return 1.0
    if cfg.schedule == "linear":
        return 1.0 - (1.0 - floor) * min(t, 1.0)
    if cfg.schedule == "cosine":
        return floor + (1.0 - floor) * 0.5 * (1.0 + math.cos(math.pi * min(t, 1.0)))
    # SGDR (Loshchilov & Hutter 2017): restart every period, the period doubling each time.
    k = step - cfg.warmup_steps
    period = cfg.restart_period
    while k >= period:
        k -= period
        period *= 2
    return floor + (1.0 - floor) * 0.5 * (1.0 + math.cos(math.pi * k / period))


StepFn = Callable[[dict[str, torch.Tensor]], tuple[torch.Tensor, dict[str, float]]]
BatchFn = Callable[[torch.Generator, int], dict[str, torch.Tensor]]


class Trainer:
    """Runs ``steps`` optimisation steps of ``loss_fn`` on batches from ``batch_fn``."""

    def __init__(
        self,
        name: str,
        model: nn.Module,
        cfg: TrainerConfig,
        checkpoint_dir: str | Path,
        batch_fn: BatchFn,
        loss_fn: StepFn,
        on_metrics: Callable[[int, dict[str, float]], None] | None = None,
        on_checkpoint: Callable[[int, Path], None] | None = None,
        progress: bool = True,
        parameters: list[nn.Parameter] | None = None,
    ) -> None:
        self.name = name
        self.model = model
        self.cfg = cfg
        self.checkpoint_dir = Path(checkpoint_dir)
        self.batch_fn = batch_fn
        self.loss_fn = loss_fn
        self.on_metrics = on_metrics
        self.on_checkpoint = on_checkpoint
        self.progress = progress
        params = parameters if parameters is not None else [p for p in model.parameters() if p.requires_grad]
        opt_cls = torch.optim.AdamW if cfg.optimizer == "adamw" else torch.optim.Adam
        self.optimizer = opt_cls(params, lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay,
                                 amsgrad=cfg.amsgrad)
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, lambda s: lr_factor(cfg, s))
        self.step = 0
        self.history: list[dict[str, float]] = []
        self._recent: deque[float] = deque(maxlen=50)

    @property
    def checkpoint_path(self) -> Path:
        return self.checkpoint_dir / "last.pt"

    # ------------------------------------------------------------ checkpoint
    def save(self) -> Path:
        self.checkpoint_dir.mkdir(parents=True, exist_ok=True)
        state = {
            "name": self.name,
            "step": self.step,
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(),
            "history": self.history,
            "config": asdict(self.cfg),
        }
        with atomic_path(self.checkpoint_path) as tmp:
            torch.save(state, tmp)
        if self.on_checkpoint:
            self.on_checkpoint(self.step, self.checkpoint_path)
        return self.checkpoint_path

    def resume(self) -> bool:
        """Load ``last.pt`` when present; returns whether training resumed."""
        if not self.checkpoint_path.exists():
            return False
        state = load_checkpoint(self.checkpoint_path)
        if state.get("name") != self.name:
            raise CheckpointError(f"{self.checkpoint_path}: checkpoint of '{state.get('name')}', expected '{self.name}'")
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.step = int(state["step"])
        self.history = list(state["history"])
        self._recent.extend(h["loss"] for h in self.history[-50:])
        return True

    # ----------------------------------------------------------------- train
    def fit(self) -> list[dict[str, float]]:
        self.resume()
        self.model.train()
        # A bar on a terminal; plain rate / ETA lines in a log file.
        bar = Progress(total=self.cfg.steps, initial=self.step, desc=self.name, enabled=self.progress)
        started, first_step = time.perf_counter(), self.step
        try:
            while self.step < self.cfg.steps:
                check_stop()
                gen = torch.Generator().manual_seed(self.cfg.seed * 1_000_003 + self.step)
                batch = self.batch_fn(gen, self.step)
                loss, terms = self.loss_fn(batch)
                self._check(loss)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(
                    [p for g in self.optimizer.param_groups for p in g["params"]],
                    self.cfg.grad_clip if self.cfg.grad_clip > 0 else float("inf"),
                )
                if not torch.isfinite(grad_norm):
                    raise TrainingDiverged(
                        f"{self.name}: non-finite gradient at step {self.step}; "
                        f"last good checkpoint kept at {self.checkpoint_path}"
                    )
                self.optimizer.step()
                self.scheduler.step()
                self.step += 1
                value = float(loss.detach())
                self._recent.append(value)
                record = {"step": self.step, "loss": value, "lr": self.optimizer.param_groups[0]["lr"],
                          "grad_norm": float(grad_norm)} | {k: float(v) for k, v in terms.items()}
                if self.step % self.cfg.log_every == 0 or self.step == self.cfg.steps:
                    elapsed = time.perf_counter() - started
                    record["steps_per_s"] = (self.step - first_step) / max(elapsed, 1e-9)
                    record["samples_per_s"] = record["steps_per_s"] * self.cfg.batch_size
                    self.history.append(record)
                    if self.on_metrics:
                        self.on_metrics(self.step, record)
                    bar.set_postfix(loss=f"{value:.4g}")
                bar.update(1)
                if self.step % self.cfg.checkpoint_every == 0 or self.step == self.cfg.steps:
                    self.save()
        finally:
            bar.close()
        self.model.eval()
        return self.history

    def _kept(self) -> str:
        if Path(self.checkpoint_path).exists():
            return f"last good checkpoint kept at {self.checkpoint_path}"
        return "no checkpoint was written before it (nothing to resume from)"

    def _check(self, loss: torch.Tensor) -> None:
        value = float(loss.detach())
        if not math.isfinite(value):
            raise TrainingDiverged(f"{self.name}: loss is {value} at step {self.step}; {self._kept()}")
        if len(self._recent) >= 20:
            median = statistics.median(self._recent)
            if median > 0 and value > self.cfg.explode_factor * median:
                raise TrainingDiverged(
                    f"{self.name}: loss exploded to {value:.4g} at step {self.step} "
                    f"(running median {median:.4g}); {self._kept()}"
                )


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """torch.load with a clear error for a missing, truncated or foreign file."""
    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise CheckpointError(f"{path}: checkpoint not found") from None
    except Exception as exc:  # truncated zip, pickle garbage, ...
        raise CheckpointError(f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(state, dict) or "model" not in state or "step" not in state:
        raise CheckpointError(f"{path}: not a quadgen checkpoint (missing 'model' or 'step')")
    return state
