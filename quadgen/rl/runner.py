"""Training loop of the AMP policy: rsl-rl's ``OnPolicyRunner`` with checkpoints
that survive crashes and a resume that continues the iteration count.

What :class:`AMPOnPolicyRunner` changes in rsl-rl 5.5.1's runner, and why:

* it attaches the expert :class:`~quadgen.rl.motion_library.MotionLibrary`
  to the :class:`~quadgen.rl.amp_ppo.AMPPPO` algorithm (data, not config);
* ``save`` writes atomically (:func:`quadgen.utils.io.atomic_path`) and then
  prunes old ``model_<it>.pt`` files, keeping the newest ``keep_checkpoints``:
  the previous good checkpoint is only deleted once the new one is complete;
* iteration counting: rsl-rl stores the index of the last finished
  iteration as ``iter`` and a resumed ``learn`` starts *at* that index again.
  Checkpoints here also store ``iterations_done`` and, between ``learn``
  calls, ``current_learning_iteration`` is the number of finished
  iterations, so a resumed run's first iteration is the next number;
* the console shows one progress line per iteration (rate, ETA, rewards)
  instead of rsl-rl's block (``console="rsl_rl"`` keeps that);
* a :class:`~rsl_rl.utils.LogWriter` *instance* can be given (e.g. an
  :class:`~quadgen.rl.mlflow_writer.MlflowLogWriter` bound to a run), and it
  is flushed after every iteration.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import math
import re
import statistics
import time
from pathlib import Path
from typing import Any
from unittest import mock

import rsl_rl.utils.logger as rsl_rl_logger
import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import LogWriter
from rsl_rl.utils.logger import Logger

from quadgen.rl.config import RLTrainConfig, rsl_rl_train_cfg
from quadgen.training.trainer import CheckpointError
from quadgen.utils.interrupt import check
from quadgen.utils.io import atomic_path

_CHECKPOINT = re.compile(r"^model_(\d+)\.pt$")


class MemoryLogWriter(LogWriter):
    """Keeps every scalar in memory: ``history[tag] = [(step, value), ...]``.

    The default writer when no other is given (rsl-rl only saves checkpoints
    when a writer exists).
    """

    def __init__(self, log_dir: str | None = None) -> None:
        self.log_dir = log_dir
        self.history: dict[str, list[tuple[int, float]]] = {}

    def add_scalar(self, tag: str, scalar_value: Any, global_step: int) -> None:
        value = float(scalar_value.item() if hasattr(scalar_value, "item") else scalar_value)
        self.history.setdefault(tag, []).append((int(global_step), value))

    def last(self, tag: str) -> float:
        if tag not in self.history:
            raise KeyError(f"no scalar '{tag}' logged; logged: {sorted(self.history)}")
        return self.history[tag][-1][1]


@contextlib.contextmanager
def rsl_rl_console(console: str):
    """rsl-rl's 40-line console block per iteration, off unless ``console`` is ``rsl_rl``.

    The block's ``print`` is looked up in rsl-rl's logger module, so a no-op there silences it and nothing
    else. Redirecting stdout does not: a Prefect task's ``log_prints`` replaces ``print`` itself, and every
    block then went to the flow's Prefect server as 40 log records (its server took 7-13 % of a core beside
    each cpu training)."""
    if console == "rsl_rl":
        yield
        return
    with mock.patch.object(rsl_rl_logger, "print", lambda *args, **kwargs: None, create=True):
        yield


class ProgressLogger(Logger):
    """rsl-rl's Logger with a given writer instance and a one-line console progress."""

    def __init__(self, *args, writer: LogWriter | None = None, console: str = "progress", **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.given_writer = writer
        self.console = console
        self.iterations_done = 0
        self._session_time = 0.0
        self._session_iterations = 0

    def init_logging_writer(self) -> None:
        self._session_time, self._session_iterations = 0.0, 0
        if self.given_writer is None:
            super().init_logging_writer()
            return
        if self.log_dir is None or self.disable_logs:
            self.writer = None
            return
        self.writer = self.given_writer
        with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints where it stores the git diff
            files = self._store_code_state()
        self.writer.store_config(self.env_cfg, self.cfg)
        for path in files:
            self.writer.save_file(path)

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float,
            loss_dict: dict, learning_rate: float, action_std: torch.Tensor, rnd_weight: float | None,
            print_minimal: bool = False, width: int = 80, pad: int = 40) -> None:
        with rsl_rl_console(self.console):
            super().log(it, start_it, total_it, collect_time, learn_time, loss_dict, learning_rate, action_std,
                        rnd_weight, print_minimal, width, pad)

        check()  # a stop request ends training here; the last checkpoint stays for the resume
        self.iterations_done = it + 1
        self._session_time += collect_time + learn_time
        self._session_iterations += 1
        if self.writer is not None and hasattr(self.writer, "flush"):
            self.writer.flush()
        if self.console == "progress":
            print(self.progress_line(it, total_it, collect_time + learn_time, loss_dict), flush=True)

    def progress_line(self, it: int, total_it: int, iteration_time: float, loss_dict: dict) -> str:
        steps = self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size
        per_it = self._session_time / max(self._session_iterations, 1)
        eta = datetime.timedelta(seconds=int(per_it * max(total_it - it - 1, 0)))
        parts = [f"[rl] it {it + 1}/{total_it}", f"{steps / max(iteration_time, 1e-9):.0f} steps/s",
                 f"{iteration_time:.2f} s/it", f"ETA {eta}"]
        if self.rewbuffer:
            parts.append(f"episode reward {statistics.mean(self.rewbuffer):.3f}")
            parts.append(f"length {statistics.mean(self.lenbuffer):.1f}")
        for key, label in (("amp_style_reward", "style"), ("amp_disc", "disc"), ("surrogate", "surrogate")):
            if key in loss_dict and math.isfinite(loss_dict[key]):
                parts.append(f"{label} {loss_dict[key]:.4f}")
        return " | ".join(parts)


class AMPOnPolicyRunner(OnPolicyRunner):
    def __init__(self, env, train_cfg: dict, expert, log_dir: str | None = None, device: str = "cpu",
                 writer: LogWriter | None = None, keep_checkpoints: int = 2, console: str = "progress") -> None:
        if writer is not None and log_dir is None:
            raise ValueError("a log writer needs a log_dir (rsl-rl writes checkpoints and logs only with one)")
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        self.alg.attach_expert(expert)
        self.logger = ProgressLogger(
            log_dir=log_dir, cfg=self.cfg, env_cfg=self.env.cfg, num_envs=self.env.num_envs,
            is_distributed=self.is_distributed, gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank, device=self.device, writer=writer, console=console,
        )
        self.keep_checkpoints = max(1, int(keep_checkpoints))
        self._in_learn = False

    @property
    def log_dir(self) -> str | None:
        return self.logger.log_dir

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        self.logger.iterations_done = self.current_learning_iteration
        self._in_learn = True
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        finally:
            self._in_learn = False
            self.current_learning_iteration = self.logger.iterations_done

    def iterations_done(self) -> int:
        return self.logger.iterations_done if self._in_learn else self.current_learning_iteration

    def save(self, path: str, infos: dict | None = None) -> None:
        done = self.iterations_done()
        saved = self.alg.save()
        saved["iter"] = max(done - 1, 0)  # rsl-rl's meaning: index of the last finished iteration
        saved["iterations_done"] = done
        saved["infos"] = infos
        path = Path(path)
        with atomic_path(path) as tmp:
            torch.save(saved, tmp)
        self._prune(path.parent)
        self.logger.save_model(str(path), max(done - 1, 0))

    def _prune(self, directory: Path) -> None:
        for old in list_checkpoints(directory)[: -self.keep_checkpoints]:
            with contextlib.suppress(FileNotFoundError):
                old.unlink()

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict | None:
        try:
            loaded = torch.load(path, weights_only=True, map_location=map_location or self.device)
            if not isinstance(loaded, dict) or "iter" not in loaded:
                raise ValueError("not an rsl-rl checkpoint (no 'iter' entry)")
        except Exception as exc:  # a truncated or overwritten file: torch raises many kinds
            older = [p.name for p in list_checkpoints(Path(path).parent) if p != Path(path)]
            hint = (f"delete it to resume from the previous checkpoint ({older[-1]})" if older
                    else "delete it to start this policy afresh")
            raise CheckpointError(f"{path}: corrupt checkpoint ({type(exc).__name__}: {exc}); {hint}") from None
        if self.alg.load(loaded, load_cfg, strict):
            self.current_learning_iteration = int(loaded.get("iterations_done", loaded["iter"] + 1))
        return loaded.get("infos")


def list_checkpoints(directory: str | Path) -> list[Path]:
    """``model_<it>.pt`` files of a directory, oldest (smallest it) first."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in directory.iterdir() if (m := _CHECKPOINT.match(p.name))]
    return [p for _, p in sorted(found)]


def latest_checkpoint(directory: str | Path) -> Path | None:
    found = list_checkpoints(directory)
    return found[-1] if found else None


def make_runner(env, expert, cfg: RLTrainConfig, log_dir: str | Path | None,
                writer: LogWriter | None = None) -> AMPOnPolicyRunner:
    """An AMP runner for ``env`` (an rsl-rl VecEnv with the AMP contract) and expert data.

    Seeds torch with ``cfg.seed`` before the networks are made. Without a
    ``writer`` and with a ``log_dir`` a :class:`MemoryLogWriter` is used.
    The expert's ``policy_dt`` must equal the env's ``step_dt`` (or
    ``cfg.policy_dt`` when the env has none).
    """
    step_dt = float(getattr(env, "step_dt", None) or cfg.policy_dt)
    expert_dt = float(getattr(expert, "policy_dt", step_dt))
    if abs(expert_dt - step_dt) > 1e-9:
        raise ValueError(f"expert pairs are {expert_dt} s apart but the policy step is {step_dt} s; "
                         f"build the MotionLibrary with policy_dt={step_dt}")
    torch.manual_seed(cfg.seed)
    if log_dir is not None:
        log_dir = Path(log_dir)
        log_dir.mkdir(parents=True, exist_ok=True)
        if writer is None:
            writer = MemoryLogWriter(str(log_dir))
    device = cfg.device or str(env.device)
    return AMPOnPolicyRunner(env, rsl_rl_train_cfg(cfg), expert, log_dir=None if log_dir is None else str(log_dir),
                             device=device, writer=writer, keep_checkpoints=cfg.keep_checkpoints, console=cfg.console)


def train(runner: AMPOnPolicyRunner, iterations: int, resume_from: str | Path | None = None,
          init_at_random_ep_len: bool = False) -> dict[str, Any]:
    """Train until ``iterations`` iterations are done in total.

    ``resume_from``: a checkpoint file, or a directory whose newest
    ``model_<it>.pt`` is loaded (a directory without one starts afresh, so
    the log directory itself can be passed on every attempt). A resumed run
    continues the iteration count and does only the remaining iterations.
    Returns ``{"iterations_done", "resumed_from", "checkpoint", "seconds"}``.
    """
    resumed = None
    if resume_from is not None:
        source = Path(resume_from)
        if source.is_dir():
            resumed = latest_checkpoint(source)
        elif source.is_file():
            resumed = source
        else:
            raise FileNotFoundError(f"{source}: no checkpoint file or directory to resume from")
        if resumed is not None:
            runner.load(str(resumed))
            print(f"[rl] resumed from {resumed} after {runner.current_learning_iteration} iterations", flush=True)
    start = time.time()
    remaining = int(iterations) - runner.current_learning_iteration
    if remaining > 0:
        runner.learn(remaining, init_at_random_ep_len=init_at_random_ep_len)
    checkpoint = latest_checkpoint(runner.log_dir) if runner.log_dir else None
    return {"iterations_done": runner.current_learning_iteration,
            "resumed_from": None if resumed is None else str(resumed),
            "checkpoint": None if checkpoint is None else str(checkpoint),
            "seconds": time.time() - start}


__all__ = ["AMPOnPolicyRunner", "MemoryLogWriter", "ProgressLogger", "rsl_rl_console", "make_runner", "train", "latest_checkpoint",
           "list_checkpoints"]
