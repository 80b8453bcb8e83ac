"""What a training run writes and reads besides the weights: JSON-able configs, model files, run documents.

A network's ``model.pt`` (:func:`load_model`, :func:`model_info`), its ``spec.json`` that refuses
a changed configuration (:func:`check_spec`), and a method's run document (``generator.json``,
``rsmt.json``: :func:`read_model_doc`, :func:`network_entries`, :func:`data_licences`).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any, Mapping

import torch
from torch import nn

from quadgen.models import registry
from quadgen.training.trainer import CheckpointError
from quadgen.utils.io import atomic_write_json, file_sha256, read_json_document
from quadgen.training.config import (  # noqa: F401 (config_from_dict moved there; importable from here too)
    config_from_dict,
    config_json,
)


def jsonable(x: Any) -> Any:
    """``x`` (a record: dicts, lists, tensors, paths) as JSON values; tensors become nested lists."""
    return config_json(x, _tensor_as_list)


def _tensor_as_list(x: Any) -> Any:
    return x.tolist() if isinstance(x, torch.Tensor) else x


def config_dict(cfg) -> dict[str, Any]:
    return jsonable(asdict(cfg))


def n_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def load_model(path: str | Path) -> nn.Module:
    """Rebuild a network from a ``model.pt`` written by this module (eval mode, CPU)."""
    path = Path(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: model file not found") from None
    except Exception as exc:
        raise CheckpointError(f"{path}: corrupt or unreadable model file ({type(exc).__name__}: {exc})") from None
    if not isinstance(ckpt, dict) or "model" not in ckpt or "state_dict" not in ckpt:
        raise CheckpointError(f"{path}: not a quadgen model file (missing 'model' or 'state_dict')")
    model = registry.from_checkpoint(ckpt)
    model.eval()
    return model


def model_info(path: str | Path) -> dict[str, Any]:
    ckpt = torch.load(Path(path), map_location="cpu", weights_only=True)
    return dict(ckpt.get("quadgen", {}))


def check_spec(net_dir: Path, spec: dict[str, Any]) -> None:
    """Write ``spec.json`` on the first run; refuse to continue a run made with a different spec."""
    path = net_dir / "spec.json"
    spec = json.loads(json.dumps(spec))
    if path.exists():
        old = json.loads(path.read_text())
        if old != spec:
            diff = sorted(k for k in set(old) | set(spec) if old.get(k) != spec.get(k))
            raise CheckpointError(
                f"{path}: this directory holds a {spec['network']} run with a different "
                f"configuration (differs in {diff}); use a fresh out_dir or delete {net_dir}")
        return
    atomic_write_json(path, spec)


def read_model_doc(path_or_dir: str | Path, filename: str, fmt: str, networks: tuple[str, ...],
                   train_hint: str) -> tuple[dict[str, Any], Path, dict[str, nn.Module]]:
    """Read and check a run document (``generator.json``, ``rsmt.json``) and load the networks it lists.

    ``path_or_dir`` is a directory holding ``filename`` or the file itself;
    its ``format`` must be ``fmt`` and it must list every name of
    ``networks``. Returns ``(doc, directory of the doc, {name: network})``;
    ``train_hint`` names the function that writes the document.
    """
    p = Path(path_or_dir)
    doc_path = p / filename if p.is_dir() else p
    doc = read_json_document(doc_path, fmt, missing_hint=f"no {filename} here: train it with {train_hint}")
    root = doc_path.parent
    nets = {}
    for name in networks:
        entry = doc.get("networks", {}).get(name)
        if entry is None:
            raise ValueError(f"{doc_path}: field 'networks.{name}' is missing")
        nets[name] = load_model(root / entry["path"])
    return doc, root, nets


def network_entries(paths: Mapping[str, Path], out_dir: Path) -> dict[str, dict[str, Any]]:
    """The ``networks`` section of a run document: path, hash and training summary of each ``model.pt``."""
    networks = {}
    for name, p in paths.items():
        info = model_info(p)
        networks[name] = {
            "path": str(p.relative_to(out_dir)),
            "sha256": file_sha256(p),
            "steps": info.get("steps"),
            "parameters": info.get("parameters"),
            "final": info.get("final", {}),
            "first": info.get("first", {}),
            "wall_s_last_session": info.get("wall_s_this_session"),
            # the processor, kernels and threads of the session that last trained it (quadgen.utils.machine)
            "machine": info.get("machine", {}),
        }
    return networks


def data_licences(dataset) -> list[str]:
    return sorted({s.clip.licence for s in dataset.segments if s.clip.licence})
