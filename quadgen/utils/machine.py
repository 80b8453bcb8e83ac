"""What a training's floats depend on besides its code, config and seed: the machine.

The same code and seed give another policy on another processor. MKL and oneDNN pick their kernels
by instruction set (AVX2, AVX-512, AMX), ATen dispatches its vectorised loops the same way, and
another thread count sums in another order; a few RL iterations amplify the last-bit differences
into another run. So every training run's provenance records the processor, its instruction-set
extensions, the kernels torch actually dispatches to, the BLAS / oneDNN build and the thread counts
(torch's, and MuJoCo's where the caller simulates), and the reports print them beside the commit:
a rerun that disagrees can be read against them.
"""

from __future__ import annotations

import functools
import os
import platform
import re

import mujoco
import torch

#: instruction-set extensions that change which float kernels MKL, oneDNN or ATen choose
ISA_FLAGS = ("sse4_2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512dq", "avx512bw", "avx512vl",
             "avx512_vnni", "avx512_bf16", "avx512_fp16", "amx_bf16", "amx_int8", "amx_tile")

#: environment variables that override those choices or the thread counts
KERNEL_ENV = ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "DNNL_MAX_CPU_ISA", "MKL_ENABLE_INSTRUCTIONS",
              "MKL_CBWR", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def _cpuinfo(path: str = "/proc/cpuinfo") -> tuple[str, set[str]]:
    """(model name, flags) of the first processor in ``path``; ("", set()) where there is none."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            text = fh.read(1 << 20)  # the first processors' blocks are enough
    except OSError:
        return "", set()
    model = re.search(r"^model name\s*:\s*(.+)$", text, re.MULTILINE)
    flags = re.search(r"^(?:flags|Features)\s*:\s*(.+)$", text, re.MULTILINE)
    return (model.group(1).strip() if model else ""), set(flags.group(1).split() if flags else ())


def _build_line(prefix: str) -> str:
    """The line of ``torch.__config__.show()`` that starts with ``prefix`` (the BLAS and oneDNN builds)."""
    for line in torch.__config__.show().splitlines():
        line = line.strip().lstrip("- ").strip()
        if line.startswith(prefix):
            return line
    return "none"


@functools.lru_cache(maxsize=1)
def _static_fingerprint() -> dict[str, str]:
    model, flags = _cpuinfo()
    return {
        "cpu_model": model or platform.processor() or platform.machine(),
        "cpu_isa": " ".join(f for f in ISA_FLAGS if f in flags) or "unknown",
        "cpu_count": str(os.cpu_count() or 0),
        "torch_version": str(torch.__version__),  # a TorchVersion: weights-only torch.load refuses it
        "torch_cpu_capability": str(torch.backends.cpu.get_cpu_capability()),
        "blas": _build_line("Intel(R) oneAPI Math Kernel Library") if torch.backends.mkl.is_available()
        else _build_line("BLAS_INFO"),
        "onednn": _build_line("Intel(R) MKL-DNN") if torch.backends.mkldnn.is_available() else "none",
        "python": platform.python_version(),
    }


def machine_fingerprint(mujoco_threads: int | None = None) -> dict[str, str]:
    """The processor, kernels, builds and thread counts a computation in this process runs with.

    Keys: ``cpu_model``, ``cpu_isa`` (the extensions of :data:`ISA_FLAGS` this processor has),
    ``cpu_count``, ``torch_version``, ``torch_cpu_capability`` (the ATen kernels in use, e.g.
    ``AVX512``), ``blas``, ``onednn``, ``python``, ``torch_threads``, ``torch_interop_threads``,
    ``mujoco_version``, ``mujoco_threads`` (when given), and ``env.<NAME>`` for each variable of
    :data:`KERNEL_ENV` that is set. Values are strings (MLflow tags).
    """
    out = dict(_static_fingerprint())
    out["torch_threads"] = str(torch.get_num_threads())
    out["torch_interop_threads"] = str(torch.get_num_interop_threads())
    out["mujoco_version"] = str(mujoco.__version__)
    if mujoco_threads is not None:
        out["mujoco_threads"] = str(int(mujoco_threads))
    for name in KERNEL_ENV:
        if os.environ.get(name):
            out[f"env.{name}"] = os.environ[name]
    return {str(k): str(v) for k, v in out.items()}  # exact str: checkpoints load with weights_only=True


def machine_summary(fingerprint: dict[str, str]) -> str:
    """One line for a report: processor, ISA, torch kernels, threads."""
    parts = [fingerprint.get("cpu_model", "?"), f"ISA {fingerprint.get('cpu_isa', '?')}",
             f"torch {fingerprint.get('torch_version', '?')} {fingerprint.get('torch_cpu_capability', '?')} kernels",
             f"{fingerprint.get('torch_threads', '?')} torch threads"]
    if "mujoco_threads" in fingerprint:
        parts.append(f"{fingerprint['mujoco_threads']} MuJoCo threads")
    overrides = [f"{k[4:]}={v}" for k, v in sorted(fingerprint.items()) if k.startswith("env.")]
    if overrides:
        parts.append(" ".join(overrides))
    return "; ".join(parts)
