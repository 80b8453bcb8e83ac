"""Deployable copies of a trained AMP policy: TorchScript and ONNX.

rsl-rl 5.5.1's ``MLPModel`` provides ``as_jit()`` and ``as_onnx()``: modules
that map the concatenated actor observation (48) to the deterministic action
(the Gaussian's mean, 12) *through the actor's observation normaliser*, so a
deployed policy takes raw observations. Here they are written atomically as
self-contained files (the ONNX weights inline, with a dynamic batch
dimension, by the ``torch.export``-based exporter), checked with
``onnx.checker`` and, by default, compared numerically with the torch actor
(ONNX through ``onnxruntime`` when installed, else ``onnx``'s reference
evaluator). :func:`load_policy` gives back ``policy(obs (N, 48)) -> actions
(N, 12)`` from either file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import torch
from torch import Tensor, nn

from quadgen.sim.observations import NUM_ACTIONS, POLICY_OBS_DIM
from quadgen.errors import QuadgenError
from quadgen.utils.io import atomic_path, atomic_write_bytes

EXPORT_FORMAT = "quadgen.amp_policy"
_META_FILE = "quadgen_policy.json"
ONNX_OPSET = 18


class ExportError(QuadgenError, RuntimeError):
    """An exported policy is invalid or disagrees with the torch actor."""


def _actor_of(source) -> nn.Module:
    """The rsl-rl actor (``MLPModel``) of a runner, an algorithm, or the actor itself."""
    if hasattr(source, "alg"):
        source = source.alg
    if hasattr(source, "get_policy"):
        source = source.get_policy()
    if not (hasattr(source, "as_jit") and hasattr(source, "as_onnx")):
        raise TypeError(f"cannot export {type(source).__name__}: expected an rsl-rl runner, algorithm or MLPModel")
    return source


def _meta(obs_dim: int, action_dim: int) -> dict:
    return {"format": EXPORT_FORMAT, "version": 1, "obs_dim": obs_dim, "action_dim": action_dim,
            "input": "obs", "output": "actions"}


def export_torchscript(actor: nn.Module, path: str | Path, obs_dim: int = POLICY_OBS_DIM,
                       action_dim: int = NUM_ACTIONS) -> Path:
    module = torch.jit.script(_actor_of(actor).as_jit().cpu().eval())
    path = Path(path)
    with atomic_path(path) as tmp:
        module.save(str(tmp), _extra_files={_META_FILE: json.dumps(_meta(obs_dim, action_dim))})
    return path


def export_onnx(actor: nn.Module, path: str | Path, obs_dim: int = POLICY_OBS_DIM,
                action_dim: int = NUM_ACTIONS) -> Path:
    import onnx

    module = _actor_of(actor).as_onnx(verbose=False).cpu().eval()
    # batch 2 for tracing: torch.export would specialise a batch of 1 to a constant
    example = (torch.zeros(2, obs_dim),)
    program = torch.onnx.export(module, example, None, input_names=["obs"], output_names=["actions"],
                                opset_version=ONNX_OPSET, dynamo=True, verbose=False,
                                dynamic_shapes={"x": {0: torch.export.Dim("batch")}})
    proto = program.model_proto
    for key, value in _meta(obs_dim, action_dim).items():
        proto.metadata_props.add(key=key, value=str(value))
    onnx.checker.check_model(proto, full_check=True)
    return atomic_write_bytes(Path(path), proto.SerializeToString())


def export_policy(source, out_dir: str | Path, name: str = "policy", verify: bool = True,
                  obs_dim: int = POLICY_OBS_DIM, action_dim: int = NUM_ACTIONS,
                  tolerance: float = 1e-4) -> dict[str, Path]:
    """Write ``<name>.pt`` (TorchScript) and ``<name>.onnx`` into ``out_dir``.

    ``source`` is an rsl-rl runner, algorithm or actor. With ``verify`` both
    files are reloaded and must give the torch actor's deterministic actions
    on random observations to ``tolerance``.
    """
    actor = _actor_of(source)
    out_dir = Path(out_dir)
    paths = {
        "torchscript": export_torchscript(actor, out_dir / f"{name}.pt", obs_dim, action_dim),
        "onnx": export_onnx(actor, out_dir / f"{name}.onnx", obs_dim, action_dim),
    }
    if verify:
        obs = torch.randn(16, obs_dim, generator=torch.Generator().manual_seed(0))
        expected = deterministic_actions(actor, obs)
        for kind, path in paths.items():
            got = load_policy(path)(obs)
            err = float((got - expected).abs().max())
            if not err <= tolerance:
                raise ExportError(f"{path}: {kind} export differs from the torch actor by {err:.3g} (> {tolerance})")
    return paths


@torch.no_grad()
def deterministic_actions(actor: nn.Module, obs: Tensor) -> Tensor:
    """The actor's mean action for concatenated actor observations ``obs`` (N, obs_dim)."""
    module = _actor_of(actor).as_jit().cpu().eval()  # a copy: the same computation the exports hold
    return module(obs.float().cpu())


def check_onnx(path: str | Path):
    """Load an exported ONNX policy, run ``onnx.checker``; returns the model proto."""
    import onnx

    path = Path(path)
    try:
        model = onnx.load(str(path))
        onnx.checker.check_model(model, full_check=True)
    except FileNotFoundError:
        raise
    except Exception as exc:
        raise ExportError(f"{path}: not a valid ONNX model ({exc})") from None
    return model


def _onnx_runner(path: Path, model) -> Callable:
    try:
        import onnxruntime as ort
    except ImportError:
        from onnx.reference import ReferenceEvaluator

        evaluator = ReferenceEvaluator(model)
        return lambda x: evaluator.run(None, {"obs": x})[0]
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return lambda x: session.run(None, {"obs": x})[0]


def load_policy(path: str | Path) -> Callable[[Tensor], Tensor]:
    """``policy(obs) -> actions`` from an exported ``.pt`` (TorchScript) or ``.onnx`` file.

    ``obs`` is (N, 48) (tensor or array, any float type); the result is a
    float32 CPU tensor (N, 12).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: exported policy not found")
    suffix = path.suffix.lower()
    if suffix == ".onnx":
        model = check_onnx(path)
        meta = {p.key: p.value for p in model.metadata_props}
        run = _onnx_runner(path, model)

        def call(x: Tensor) -> Tensor:
            return torch.from_numpy(run(x.numpy()).copy())
    elif suffix in (".pt", ".ts", ".jit"):
        extra = {_META_FILE: ""}
        module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
        module.eval()
        meta = json.loads(extra[_META_FILE]) if extra[_META_FILE] else {}

        def call(x: Tensor) -> Tensor:
            with torch.no_grad():
                return module(x)
    else:
        raise ValueError(f"{path}: unknown policy file type '{path.suffix}' (expected .pt or .onnx)")
    if meta.get("format") != EXPORT_FORMAT:
        raise ExportError(f"{path}: field 'format' is {meta.get('format')!r}, expected {EXPORT_FORMAT!r}")
    obs_dim = int(meta["obs_dim"])

    def policy(obs) -> Tensor:
        x = torch.as_tensor(obs).detach().to("cpu", torch.float32)
        if x.ndim != 2 or x.shape[1] != obs_dim:
            raise ValueError(f"{path}: policy expects observations (N, {obs_dim}), got {tuple(x.shape)}")
        return call(x.contiguous())

    policy.obs_dim = obs_dim  # type: ignore[attr-defined]
    policy.action_dim = int(meta["action_dim"])  # type: ignore[attr-defined]
    return policy
