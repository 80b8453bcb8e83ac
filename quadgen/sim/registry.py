"""Simulator backends by name: ``make_backend(name, env_cfg, device)`` -> a :class:`~quadgen.sim.backend.SimBackend`.

Every backend of the project is built here (training, evaluation, the environment's default).

* ``mujoco``   :class:`~quadgen.sim.mujoco_backend.MujocoBackend`, MuJoCo on the CPU cores (``mujoco.batch``);
* ``mjwarp``   :class:`~quadgen.sim.mjwarp_backend.MjwarpBackend`, MuJoCo Warp on a CUDA GPU or the Warp
  CPU device (the optional ``gpu`` extra: ``pip install -e '.[gpu]'``);
* ``pybullet`` :class:`~quadgen.sim.pybullet_backend.PybulletBackend`, for cross-simulator evaluation.

:func:`resolve_training_backend` turns the config's ``amp.backend`` / ``amp.device`` into the backend and
device a training runs on, and says in one line why when ``auto`` falls back to the CPU.
"""

from __future__ import annotations

import importlib.util
from typing import Any, Callable, Mapping

import torch

from quadgen.errors import QuadgenError
from quadgen.sim.backend import SimBackend
from quadgen.sim.config import EnvConfig, MjwarpConfig
from quadgen.sim.mujoco_backend import MujocoBackend
from quadgen.utils.schema import build_component

GPU_EXTRA_HINT = "pip install -c constraints.txt -e '.[gpu]'"


class BackendUnavailable(QuadgenError):
    """The configured simulator backend cannot run here (extra not installed, no CUDA GPU)."""


def _mujoco(cfg: EnvConfig, device: str, options: Mapping[str, Any]) -> SimBackend:
    return MujocoBackend(cfg.robot, cfg.num_envs, cfg.physics_dt, cfg.num_threads,
                         randomize_per_env=cfg.randomization.enabled,
                         body_contact_parts=tuple(cfg.terminations.body_contact_parts))


def _mjwarp(cfg: EnvConfig, device: str, options: Mapping[str, Any]) -> SimBackend:
    missing = mjwarp_missing_reason()
    if missing:
        raise BackendUnavailable(f"simulator backend mjwarp: {missing}")
    settings = build_component(MjwarpConfig, options, "amp.mjwarp")
    from quadgen.sim.mjwarp_backend import MjwarpBackend

    return MjwarpBackend(cfg.robot, cfg.num_envs, cfg.physics_dt, device=device,
                         randomize_per_env=cfg.randomization.enabled,
                         body_contact_parts=tuple(cfg.terminations.body_contact_parts),
                         nconmax=settings.nconmax, njmax=settings.njmax, cuda_graph=settings.cuda_graph)


def _pybullet(cfg: EnvConfig, device: str, options: Mapping[str, Any]) -> SimBackend:
    from quadgen.sim.pybullet_backend import PybulletBackend

    return PybulletBackend(cfg.robot, cfg.num_envs, cfg.physics_dt,
                           body_contact_parts=tuple(cfg.terminations.body_contact_parts))


#: name -> constructor(env config, device, backend options)
BACKENDS: dict[str, Callable[[EnvConfig, str, Mapping[str, Any]], SimBackend]] = {
    "mujoco": _mujoco, "mjwarp": _mjwarp, "pybullet": _pybullet,
}


def make_backend(name: str, cfg: EnvConfig, device: str = "cpu", options: Mapping[str, Any] | None = None) -> SimBackend:
    """The backend ``name`` for ``cfg`` (its robot count, physics step, contacts, randomisation).

    ``device`` matters for ``mjwarp`` only (the others step on the CPU and return CPU tensors);
    ``options`` are that backend's settings (``mjwarp``: :class:`~quadgen.sim.config.MjwarpConfig`)."""
    if name not in BACKENDS:
        raise BackendUnavailable(f"unknown simulator backend {name!r}; choose from {sorted(BACKENDS)}")
    # options: a MjwarpConfig (a profile's amp.mjwarp) or a mapping of its keys
    return BACKENDS[name](cfg, str(device), options if isinstance(options, MjwarpConfig) else dict(options or {}))


def mjwarp_missing_reason() -> str | None:
    """Why the mjwarp backend cannot be imported here, or None when it can."""
    for module, package in (("warp", "warp-lang"), ("mujoco_warp", "mujoco-warp")):
        if importlib.util.find_spec(module) is None:
            return f"{package} is not installed (the optional 'gpu' extra: {GPU_EXTRA_HINT})"
    return None


def warp_cuda_available() -> bool:
    """Whether Warp sees a CUDA GPU (False when the extra is missing)."""
    if mjwarp_missing_reason():
        return False
    from quadgen.sim.mjwarp_backend import cuda_available

    return cuda_available()


def resolve_training_backend(backend: str, device: str) -> tuple[str, str, str | None]:
    """(backend, device, note) a training runs on for config ``amp.backend`` / ``amp.device``.

    ``auto``: ``mjwarp`` on CUDA (``device`` when it names a CUDA device, else ``cuda``) when the extra is
    installed and Warp sees a GPU; otherwise ``mujoco`` with the note saying why (log it). ``mjwarp`` with a
    CUDA device and no GPU, or without the extra, raises :class:`BackendUnavailable` (one line)."""
    device = str(device or "cpu")
    if backend == "mujoco":
        return "mujoco", device, None
    if backend not in ("mjwarp", "auto"):
        raise BackendUnavailable(f"unknown amp.backend {backend!r}; choose mujoco, mjwarp or auto")
    missing = mjwarp_missing_reason()
    if backend == "auto":
        if missing is None and warp_cuda_available():
            return "mjwarp", device if device.startswith("cuda") else "cuda", None
        reason = missing or "Warp sees no CUDA GPU"
        fallback = device if device.startswith("cuda") and _torch_cuda() else "cpu"
        return "mujoco", fallback, (f"amp.backend auto: {reason}; the training rollouts run in MuJoCo on the CPU "
                                    f"cores (paper scale takes days per policy there, see docs/OPERATIONS.md)")
    if missing:
        raise BackendUnavailable(f"amp.backend mjwarp: {missing}")
    if device.startswith("cuda") and not warp_cuda_available():
        raise BackendUnavailable(f"amp.backend mjwarp with amp.device {device}: Warp sees no CUDA GPU here; "
                                 f"set amp.device: cpu (the Warp CPU device, for checks) or amp.backend: mujoco")
    return "mjwarp", device, None


def _torch_cuda() -> bool:
    return bool(torch.cuda.is_available())


__all__ = ["BACKENDS", "BackendUnavailable", "make_backend", "mjwarp_missing_reason", "resolve_training_backend",
           "warp_cuda_available"]
