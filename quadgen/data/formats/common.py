"""What every motion-file reader and writer of :mod:`quadgen.data.formats` shares: the error type,
the source folders (robot, licence), the JSON container parser, quaternion and limit checks.

The format modules (``amp_json``, ``motion_imitation``, ``binary``, ``dog_keypoints``) import from
here, and the package re-exports it, so the package imports its submodules without a cycle.
"""

from __future__ import annotations

import errno
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from quadgen.data.clip import ClipError, MotionClip
from quadgen.data.formats.errors import MotionFormatError  # noqa: F401 (re-exported)
from quadgen.data.formats.sources import (  # noqa: F401 (re-exported: the readers and the package import them here)
    BINARY_SUFFIX,
    SOURCES,
    SourceInfo,
    clip_name_of,
    iter_motion_files,
    licence_of,
    resolve_robot,
    source_info,
    source_of,
)
from quadgen.robots.spec import get_robot
from quadgen.utils.safe_files import UnsafePathError, read_regular_bytes

FORMATS = ("amp_json", "motion_imitation", "binary")
#: file name ending of quadgen's binary clips (:mod:`quadgen.data.formats.binary`).
READABLE_FORMATS = ("AMP JSON (61 values a frame), motion_imitation JSON (19 values a frame), quadgen's "
                    ".qclip.npz, and (quadgen data inspect / prep) raw AI4Animation dog keypoint takes "
                    "(81 comma-separated numbers a line)")

# Quaternions in the JSON files are rounded to 5 decimals, which alone moves
# the norm by up to ~1e-5; 1e-2 accepts any honest rounding and still catches
# a wrong column, a missing component or a hand-edited value.
QUAT_NORM_TOLERANCE = 1e-2

# Physical plausibility bounds every reader applies (not tunables: a value
# outside them is a broken or hostile file, never a motion). The largest
# shipped clip file is 3.2 MB, its frame durations lie in [1/60, 1/24] s,
# positions within 6 m of the origin, and retargeted joint angles at most
# 0.51 rad outside the URDF limits (motion_imitation_laikago/runningman).
#: motion files larger than this are refused before anything is read
MAX_MOTION_FILE_BYTES = 64 * 2**20
#: seconds a frame; 1e-4..1 s is 1..10000 fps (a 1e9 s frame would make resampling allocate terabytes)
FRAME_DURATION_RANGE_S = (1e-4, 1.0)
#: radians a joint angle may leave its robot's limits and still be read (the stricter check_limits is separate)
JOINT_LIMIT_MARGIN_RAD = 1.0
#: metres from the origin a root position may be
MAX_ABS_POSITION_M = 1.0e4


# ---------------------------------------------------------- JSON container
def load_motion_json(
    path: str | os.PathLike[str],
    expected_columns: int | Sequence[int] | None = None,
    column_names: Sequence[str] | None = None,
) -> tuple[dict[str, Any], np.ndarray]:
    """Parse and validate the shared JSON container; return (header, frames (T, C) float64).

    ``header`` is every top-level key except ``Frames``. Checks, each failing
    with a :class:`MotionFormatError` that says where: empty file, truncated
    or malformed JSON (line and column), missing or invalid ``Frames`` and
    ``FrameDuration``, ragged rows and wrong column counts (which frame, how
    many values), values that are not numbers, NaN/inf (which frame and column).
    """
    p = Path(path)
    raw = read_motion_bytes(p)
    if not raw.strip():
        raise MotionFormatError(p, "file is empty")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MotionFormatError(p, f"not UTF-8 text (byte {exc.start}); is it a binary file?") from None
    del raw  # the parsed document is the big one; hold no copy of the file beside it
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        if not text.lstrip().startswith(("{", "[")):
            raise MotionFormatError(p, f"not a motion file quadgen reads; it takes {READABLE_FORMATS}") from None
        raise MotionFormatError(
            p, f"truncated or malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise MotionFormatError(p, "malformed JSON: nested too deeply") from None
    del text
    if not isinstance(doc, dict):
        raise MotionFormatError(
            p, f"top level is a JSON {type(doc).__name__}, expected an object with 'FrameDuration' and 'Frames'"
        )
    if "Frames" not in doc:
        raise MotionFormatError(p, "field 'Frames' is missing")
    if "FrameDuration" not in doc:
        raise MotionFormatError(p, "field 'FrameDuration' is missing")
    fd = doc["FrameDuration"]
    if isinstance(fd, bool) or not isinstance(fd, (int, float)) or not math.isfinite(fd) or fd <= 0:
        raise MotionFormatError(p, f"field 'FrameDuration' must be a positive number of seconds, got {fd!r}")
    check_frame_duration(p, fd)
    frames = doc.pop("Frames")
    if not isinstance(frames, list):
        raise MotionFormatError(p, f"field 'Frames' is a JSON {type(frames).__name__}, expected a list of frames")
    if len(frames) == 0:
        raise MotionFormatError(p, "field 'Frames' is empty (no frames)")
    array = _frames_to_array(p, frames, expected_columns, column_names)
    return doc, array


def read_motion_bytes(p: Path, max_bytes: int = MAX_MOTION_FILE_BYTES) -> bytes:
    """The bytes of a motion file, refused with one line when missing, unreadable, a loop or too large."""
    try:
        size = p.stat().st_size  # follows symlinks: a loop fails here, before any read
        if p.is_dir():
            raise MotionFormatError(p, "is a directory, not a motion file")
        if size > max_bytes:
            raise MotionFormatError(p, f"file is {size / 2**20:.1f} MiB, larger than the {max_bytes / 2**20:.0f} MiB "
                                       "a motion file may be (the largest public clip is 3.2 MB)")
        return read_regular_bytes(p, max_bytes, "motion file")  # FIFOs and devices refused, the read bounded
    except UnsafePathError as exc:
        raise MotionFormatError(p, exc.problem) from None
    except FileNotFoundError:
        raise MotionFormatError(p, "file does not exist") from None
    except OSError as exc:
        raise MotionFormatError(p, os_problem(exc)) from None


def os_problem(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "symbolic link loop (the link points back at itself)"
    if exc.errno == errno.EACCES:
        return "permission denied"
    return f"cannot be read: {exc.strerror or exc}"


def check_frame_duration(path: str | os.PathLike[str], seconds: float) -> None:
    lo, hi = FRAME_DURATION_RANGE_S
    if not lo <= seconds <= hi:
        raise MotionFormatError(path, f"field 'FrameDuration' is {seconds!r} s, outside the plausible "
                                      f"[{lo:g}, {hi:g}] s ({1 / hi:g} to {1 / lo:g} frames a second)")


def check_physical_range(path: str | os.PathLike[str], clip: MotionClip) -> None:
    """Refuse a clip no robot could perform: joint angles far outside its limits, positions far away.

    Joint angles may leave the robot's limits by :data:`JOINT_LIMIT_MARGIN_RAD`
    (retargeting without limits does, slightly); root positions must lie within
    :data:`MAX_ABS_POSITION_M` of the origin; the frame rate within
    :data:`FRAME_DURATION_RANGE_S`."""
    check_frame_duration(path, 1.0 / clip.fps)
    far = clip.root_pos.abs() > MAX_ABS_POSITION_M
    if far.any():
        frame, axis = (int(i) for i in far.nonzero()[0])
        raise MotionFormatError(path, f"frame {frame}: root position {'xyz'[axis]} is "
                                      f"{float(clip.root_pos[frame, axis]):.4g} m, beyond the plausible "
                                      f"+-{MAX_ABS_POSITION_M:g} m ({int(far.any(dim=-1).sum())} frames in all)")
    try:
        spec = get_robot(clip.robot)
    except (ImportError, KeyError, ValueError):
        return  # a robot quadgen has no model of: no limits to compare with
    lower = torch.as_tensor(spec.lower, dtype=torch.float64) - JOINT_LIMIT_MARGIN_RAD
    upper = torch.as_tensor(spec.upper, dtype=torch.float64) + JOINT_LIMIT_MARGIN_RAD
    bad = (clip.joint_pos < lower) | (clip.joint_pos > upper)
    if bad.any():
        frame, joint = (int(i) for i in bad.nonzero()[0])
        raise MotionFormatError(
            path, f"frame {frame}: joint {joint} ({spec.joint_names[joint]}) "
                  f"is {float(clip.joint_pos[frame, joint]):.4g} rad, outside robot '{clip.robot}''s limits "
                  f"[{float(lower[joint]) + JOINT_LIMIT_MARGIN_RAD:.3f}, {float(upper[joint]) - JOINT_LIMIT_MARGIN_RAD:.3f}] "
                  f"by more than {JOINT_LIMIT_MARGIN_RAD:g} rad ({int(bad.sum())} values in all)")


# What each known column count means, for messages about wrong counts.
COLUMN_COUNTS = {61: "AMP JSON", 19: "motion_imitation JSON"}


def _expected_text(expected: Sequence[int]) -> str:
    return " or ".join(f"{e} ({COLUMN_COUNTS[e]})" if e in COLUMN_COUNTS else str(e) for e in expected)


def _frames_to_array(
    path: Path,
    frames: list,
    expected_columns: int | Sequence[int] | None,
    column_names: Sequence[str] | None,
) -> np.ndarray:
    expected = (expected_columns,) if isinstance(expected_columns, int) else tuple(expected_columns or ())
    # One object array, built in C: its shape tells rectangular from ragged
    # and its elements let us check types without converting twice.
    obj = np.empty(len(frames), dtype=object)
    obj[:] = frames
    not_list = np.frompyfunc(lambda r: type(r) is not list, 1, 1)(obj).astype(bool)
    if not_list.any():
        i = int(not_list.argmax())
        raise MotionFormatError(path, f"frame {i} is a {type(frames[i]).__name__}, expected a list of numbers")
    lengths = np.frompyfunc(len, 1, 1)(obj).astype(np.int64)
    reference = expected[0] if len(expected) == 1 else int(lengths[0])
    if len(expected) > 1 and reference not in expected:
        raise MotionFormatError(
            path, f"unknown motion format: frame 0 has {reference} values, expected {_expected_text(expected)}"
        )
    wrong = lengths != reference
    if wrong.any():
        i = int(wrong.argmax())
        if (lengths == lengths[0]).all():
            raise MotionFormatError(
                path, f"every frame has {int(lengths[0])} values, expected {_expected_text(expected)}"
            )
        raise MotionFormatError(
            path,
            f"frame {i} has {int(lengths[i])} values, expected {reference} (ragged rows: frame 0 has "
            f"{int(lengths[0])}; {int(wrong.sum())} frames differ)",
        )
    table = np.array(frames, dtype=object)
    if table.shape != (len(frames), reference):
        # Rows of equal-length sub-lists make numpy add a dimension: a frame
        # value is a list, not a number.
        nested = np.frompyfunc(lambda row: any(type(v) is list for v in row), 1, 1)(obj).astype(bool)
        frame = int(nested.argmax())
        col = next(j for j, v in enumerate(frames[frame]) if type(v) is list)
        raise MotionFormatError(
            path, f"frame {frame}, column {_column(col, column_names)} is a list, expected a number"
        )
    is_number = np.frompyfunc(lambda v: type(v) is float or type(v) is int, 1, 1)(table).astype(bool)
    if not is_number.all():
        frame, col = (int(i) for i in np.argwhere(~is_number)[0])
        value = table[frame, col]
        shown = "null" if value is None else repr(value)
        raise MotionFormatError(
            path,
            f"frame {frame}, column {_column(col, column_names)} is {shown} ({type(value).__name__}), expected a number",
        )
    try:
        array = table.astype(np.float64)
    except OverflowError:
        raise MotionFormatError(path, "a value is too large for a float64") from None
    bad = ~np.isfinite(array)
    if bad.any():
        frame, col = (int(i) for i in np.argwhere(bad)[0])
        raise MotionFormatError(
            path,
            f"frame {frame}, column {_column(col, column_names)} is {array[frame, col]} (non-finite value; "
            f"{int(bad.sum())} in all)",
        )
    return array


def _column(col: int, names: Sequence[str] | None) -> str:
    if names is not None and col < len(names):
        return f"{col} ({names[col]})"
    return str(col)


def normalise_quaternions(path: str | os.PathLike[str], q: Tensor, tolerance: float = QUAT_NORM_TOLERANCE) -> Tensor:
    """Check that every quaternion is unit to ``tolerance``, then normalise all of them."""
    norm = q.norm(dim=-1)
    err = (norm - 1.0).abs()
    bad = err > tolerance
    if bad.any():
        frame = int(bad.to(torch.int8).argmax())
        raise MotionFormatError(
            path,
            f"frame {frame}: root quaternion has norm {float(norm[frame]):.5f}, not 1 (tolerance "
            f"{tolerance:g}; {int(bad.sum())} frames in all)",
        )
    return q / norm.unsqueeze(-1)


# ----------------------------------------------------------- clip assembly
def to_jsonable(obj: Any) -> Any:
    """Meta dicts may hold tuples, tensors, arrays, paths: turn them into JSON."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Tensor):
        return obj.detach().cpu().tolist()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return repr(obj)


@dataclass(frozen=True)
class ReadOptions:
    """What a caller asks of every format reader: the keywords of :func:`quadgen.data.formats.read_clip`.

    ``robot`` overrides the source folder's (or, for formats that store one, must match the
    file's); ``source`` and ``name`` override what the file or its path says; ``check_limits``
    turns joint angles outside the robot's limits by more than ``limit_tolerance`` rad into an
    error (:func:`apply_limit_check`).
    """

    robot: str | None = None
    check_limits: bool = False
    limit_tolerance: float = 0.0
    source: str | None = None
    name: str | None = None


#: the options of a plain read: the folder's robot, the file's name and source, no limit check
DEFAULT_READ = ReadOptions()


def build_clip(path: str | os.PathLike[str], options: ReadOptions = DEFAULT_READ, **fields: Any) -> MotionClip:
    """Construct a MotionClip, turning its validation errors into file errors.

    Every reader ends here: the clip must pass :func:`check_physical_range`, and, when
    ``options.check_limits``, the robot's joint limits (:func:`apply_limit_check`).
    """
    try:
        clip = MotionClip(**fields)
    except ClipError as exc:
        raise MotionFormatError(path, str(exc)) from exc
    check_physical_range(path, clip)
    if options.check_limits:
        apply_limit_check(path, clip, options.limit_tolerance)
    return clip


def build_json_clip(
    path: str | os.PathLike[str],
    frames: Tensor,
    options: ReadOptions,
    stored: dict[str, Any],
    *,
    robot: str,
    fps: float,
    root_quat: Tensor,
    joint_pos: Tensor,
    meta: dict[str, Any],
    synthetic: Tensor | None = None,
) -> MotionClip:
    """The clip of a JSON container's (T, C) ``frames``, whose columns 0-2 are the root position.

    Both JSON formats name their clip the same way: what the caller asked (``options``), else
    the quadgen metadata the file stores (``stored``, empty for a file we did not write), else
    the path (:func:`clip_name_of`, :func:`source_of`, :func:`licence_of`).
    """
    return build_clip(
        path,
        options,
        name=options.name or stored.get("name") or clip_name_of(path),
        robot=robot,
        fps=fps,
        root_pos=frames[:, 0:3].clone(),
        root_quat=root_quat,
        joint_pos=joint_pos,
        source=options.source or stored.get("source") or source_of(path),
        licence=stored.get("licence") or licence_of(path),
        synthetic=synthetic,
        meta=meta,
    )


def apply_limit_check(path: str | os.PathLike[str], clip: MotionClip, tolerance: float) -> None:
    """Raise a MotionFormatError when a joint angle leaves the robot's limits.

    Off by default in the readers: retargeted real files do leave the URDF
    limits slightly (IK without limits, 5-decimal rounding), and a reader
    that rejected them would reject the data the project exists for.
    Stages that feed a simulator ask for it.
    """
    spec = get_robot(clip.robot)
    lower = torch.as_tensor(spec.lower, dtype=torch.float64)
    upper = torch.as_tensor(spec.upper, dtype=torch.float64)
    try:
        clip.check_joint_limits(lower, upper, tolerance=tolerance)
    except ClipError as exc:
        raise MotionFormatError(path, f"joint limits of robot '{clip.robot}': {exc}") from exc

