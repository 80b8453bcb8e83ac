"""quadgen's binary clip format (``*.qclip.npz``): fast to load, exact, self-describing.

An uncompressed ``np.savez`` archive holding the primary state tensors
(``root_pos``, ``root_quat`` wxyz, ``joint_pos`` canonical order, ``synthetic``)
as float64/bool arrays and one ``metadata`` entry: UTF-8 JSON bytes with the
format name and version, name, robot, fps, source, licence and meta. No
pickles anywhere (loaded with ``allow_pickle=False``), so opening a file
cannot run code. Uncompressed because the point is speed: reading 10k
frames is a memory copy, while JSON parsing of the same frames takes ~0.1 s.
Values are stored bit for bit, so a round trip is exact.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from quadgen.data.clip import MotionClip
from quadgen.data.formats.common import (
    BINARY_SUFFIX,
    DEFAULT_READ,
    MAX_MOTION_FILE_BYTES,
    MotionFormatError,
    ReadOptions,
    build_clip,
    resolve_robot,
    to_jsonable,
)
from quadgen.utils.io import atomic_path
from quadgen.utils.safe_files import UnsafePathError, read_npz

__all__ = ["BINARY_SUFFIX", "BINARY_FORMAT", "BINARY_VERSION", "write_binary", "read_binary"]

BINARY_FORMAT = "quadgen.qclip"
BINARY_VERSION = 1
_ARRAYS = {"root_pos": np.float64, "root_quat": np.float64, "joint_pos": np.float64, "synthetic": np.bool_}


def write_binary(clip: MotionClip, path: str | os.PathLike[str]) -> Path:
    """Write ``clip`` to ``path`` (by convention ending in ``.qclip.npz``) atomically."""
    metadata = {
        "format": BINARY_FORMAT,
        "version": BINARY_VERSION,
        "name": clip.name,
        "robot": clip.robot,
        "fps": float(clip.fps),
        "num_frames": clip.num_frames,
        "source": clip.source,
        "licence": clip.licence,
        "meta": to_jsonable(clip.meta),
        "quaternion_order": "wxyz",
        "joint_order": "legs FR, FL, RR, RL x (hip, thigh, calf)",
    }
    meta_bytes = np.frombuffer(json.dumps(metadata, allow_nan=False).encode("utf-8"), dtype=np.uint8)
    final = Path(path)
    with atomic_path(final) as tmp:
        # A file object, not a name: np.savez would append '.npz' to a name
        # that lacks it, and the temporary must be exactly the path we rename.
        with open(tmp, "xb") as fh:
            np.savez(
                fh,
                root_pos=clip.root_pos.detach().cpu().numpy().astype(np.float64, copy=False),
                root_quat=clip.root_quat.detach().cpu().numpy().astype(np.float64, copy=False),
                joint_pos=clip.joint_pos.detach().cpu().numpy().astype(np.float64, copy=False),
                synthetic=clip.synthetic.detach().cpu().numpy().astype(np.bool_, copy=False),
                metadata=meta_bytes,
            )
    return final


def _read_metadata(path: Path, raw: np.ndarray) -> dict[str, Any]:
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise MotionFormatError(path, "entry 'metadata' is not a byte string")
    try:
        metadata = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MotionFormatError(path, f"entry 'metadata' is not valid JSON ({exc})") from None
    if not isinstance(metadata, dict) or metadata.get("format") != BINARY_FORMAT:
        raise MotionFormatError(path, f"not a {BINARY_FORMAT} archive (metadata format is {metadata.get('format')!r})"
                                if isinstance(metadata, dict) else "entry 'metadata' is not a JSON object")
    version = metadata.get("version")
    if not isinstance(version, int) or version < 1 or version > BINARY_VERSION:
        raise MotionFormatError(path, f"format version {version!r} is not supported (this quadgen reads 1..{BINARY_VERSION})")
    for key, kind in (("name", str), ("robot", str), ("fps", (int, float))):
        if not isinstance(metadata.get(key), kind) or isinstance(metadata.get(key), bool):
            raise MotionFormatError(path, f"metadata field '{key}' is missing or invalid ({metadata.get(key)!r})")
    return metadata


def read_binary(path: str | os.PathLike[str], options: ReadOptions = DEFAULT_READ) -> MotionClip:
    """Read a ``.qclip.npz`` file written by :func:`write_binary`.

    The robot is stored in the file; an ``options.robot`` that names another
    one is an error (joint angles of one robot are not a motion of another).
    """
    p = Path(path)
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise MotionFormatError(p, "file does not exist") from None
    except OSError as exc:
        raise MotionFormatError(p, f"cannot be read ({exc.strerror or exc})") from None
    if size > MAX_MOTION_FILE_BYTES:
        raise MotionFormatError(p, f"file is {size / 2**20:.1f} MiB, larger than the "
                                   f"{MAX_MOTION_FILE_BYTES / 2**20:.0f} MiB a motion file may be")
    try:
        # capped by the uncompressed size (zip central directory, bounded reads) before decompressing
        archive = read_npz(p, MAX_MOTION_FILE_BYTES)
        missing = [k for k in (*_ARRAYS, "metadata") if k not in archive]
        if missing:
            raise MotionFormatError(p, f"archive lacks the entries {missing}")
        metadata = _read_metadata(p, archive["metadata"])
        arrays = {k: archive[k] for k in _ARRAYS}
    except MotionFormatError:
        raise
    except UnsafePathError as exc:
        raise MotionFormatError(p, exc.problem) from None
    except FileNotFoundError:
        raise MotionFormatError(p, "file does not exist") from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise MotionFormatError(p, f"not a readable {BINARY_FORMAT} archive (truncated or corrupt): {exc}") from None
    for key, dtype in _ARRAYS.items():
        if arrays[key].dtype != dtype:
            raise MotionFormatError(p, f"entry '{key}' has dtype {arrays[key].dtype}, expected {np.dtype(dtype)}")
    stored_robot = metadata["robot"]
    if options.robot is not None and options.robot != stored_robot:
        raise MotionFormatError(
            p, f"file holds a motion of robot '{stored_robot}', but robot='{options.robot}' was asked for"
        )
    return build_clip(
        p,
        options,
        name=options.name or metadata["name"],
        robot=resolve_robot(p, None, stored_robot),
        fps=float(metadata["fps"]),
        root_pos=torch.from_numpy(arrays["root_pos"]),
        root_quat=torch.from_numpy(arrays["root_quat"]),
        joint_pos=torch.from_numpy(arrays["joint_pos"]),
        source=options.source or metadata.get("source", ""),
        licence=metadata.get("licence", ""),
        synthetic=torch.from_numpy(arrays["synthetic"]),
        meta={**(metadata.get("meta") or {}), "format": "binary"},
    )
