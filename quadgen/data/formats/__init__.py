"""Readers and writers of motion files, and the one entry point :func:`read_clip`.

Three formats:

* **AMP JSON** (``amp_json``): 61 values a frame, legs FL, FR, RL, RR and
  quaternions (x, y, z, w); used by AMP_for_hardware and its forks.
* **motion_imitation JSON** (``motion_imitation``): 19 values a frame, legs
  already FR, FL, RR, RL, the Laikago URDF base rotation baked into the
  quaternion.
* **binary** (``binary``, ``*.qclip.npz``): quadgen's own fast format.

Both JSON formats share one container (``LoopMode``, ``FrameDuration``,
``Frames`` ...), parsed and validated once here by :func:`load_motion_json`;
the format is then told apart by the number of values a frame, never guessed
from the file name. Every conversion of leg or quaternion order happens in
the readers and writers, nowhere else.

Provenance: the folder a file sits in (``amp_a1/``, ``arclab_aliengo/``,
``motion_imitation_laikago/``) says which robot it is for and under which
licence its motion may be used; see :data:`SOURCES`. An explicit ``robot``
argument overrides the folder; a file from elsewhere needs one (or quadgen
metadata written by our own writers), otherwise reading fails rather than
guessing a robot, because joint angles mean nothing without their robot.

Every error about a file is a :class:`MotionFormatError` whose message starts
with the file name and says what is wrong, and where (field, frame, column).
"""

from __future__ import annotations

import os
from pathlib import Path

from quadgen.data.clip import MotionClip
from quadgen.data.formats.amp_json import (
    AMP_NUM_COLUMNS,
    amp_clip_from_table,
    amp_frames,
    compare_amp_derived,
    read_amp_json,
    write_amp_json,
)
from quadgen.data.formats.binary import read_binary, write_binary
from quadgen.data.formats.common import (
    BINARY_SUFFIX,
    COLUMN_COUNTS,
    DEFAULT_READ,
    FORMATS,
    QUAT_NORM_TOLERANCE,
    SOURCES,
    MotionFormatError,
    ReadOptions,
    SourceInfo,
    apply_limit_check,
    build_clip,
    clip_name_of,
    iter_motion_files,
    licence_of,
    load_motion_json,
    normalise_quaternions,
    os_problem,
    resolve_robot,
    source_info,
    source_of,
    to_jsonable,
)
from quadgen.data.formats.motion_imitation import (
    MI_NUM_COLUMNS,
    mi_clip_from_table,
    read_motion_imitation,
)
from quadgen.utils.safe_files import regular_file_problem

__all__ = [
    "MotionFormatError",
    "ReadOptions",
    "DEFAULT_READ",
    "SourceInfo",
    "SOURCES",
    "FORMATS",
    "read_clip",
    "detect_format",
    "iter_motion_files",
    "load_motion_json",
    "read_amp_json",
    "write_amp_json",
    "amp_frames",
    "compare_amp_derived",
    "read_motion_imitation",
    "read_binary",
    "write_binary",
    "BINARY_SUFFIX",
    "COLUMN_COUNTS",
    "QUAT_NORM_TOLERANCE",
    "apply_limit_check",
    "build_clip",
    "clip_name_of",
    "licence_of",
    "normalise_quaternions",
    "resolve_robot",
    "source_info",
    "source_of",
    "to_jsonable",
]


# ---------------------------------------------------------------- dispatch
def detect_format(path: str | os.PathLike[str]) -> str:
    """Tell the format from the content: zip magic -> binary, else JSON columns.

    Reads the JSON once more than strictly needed; :func:`read_clip` avoids
    that by parsing once and dispatching on the parsed table.
    """
    p = Path(path)
    if _is_zip(p):
        return "binary"
    _header, frames = load_motion_json(p, expected_columns=(AMP_NUM_COLUMNS, MI_NUM_COLUMNS))
    return "amp_json" if frames.shape[1] == AMP_NUM_COLUMNS else "motion_imitation"


def _is_zip(path: Path) -> bool:
    problem = regular_file_problem(path)  # stat only: a FIFO would block the open below
    if problem is not None and problem != "is a directory" and problem != "file does not exist":
        raise MotionFormatError(path, problem)
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == b"PK\x03\x04"
    except FileNotFoundError:
        raise MotionFormatError(path, "file does not exist") from None
    except IsADirectoryError:
        raise MotionFormatError(path, "is a directory, not a motion file") from None
    except OSError as exc:
        raise MotionFormatError(path, os_problem(exc)) from None


def read_clip(
    path: str | os.PathLike[str],
    robot: str | None = None,
    *,
    format: str | None = None,
    check_limits: bool = False,
    limit_tolerance: float = 0.0,
    source: str | None = None,
    name: str | None = None,
) -> MotionClip:
    """Read any supported motion file into a :class:`MotionClip`.

    The format is told from the content (``format`` forces one): a zip
    archive is the binary format, JSON with 61 values a frame is AMP, with 19
    it is motion_imitation; anything else is a :class:`MotionFormatError`.
    ``robot`` overrides the source folder's robot; ``check_limits`` turns
    joint angles outside the robot's limits (by more than
    ``limit_tolerance`` rad) into an error.
    """
    p = Path(path)
    options = ReadOptions(
        robot=robot, check_limits=check_limits, limit_tolerance=limit_tolerance, source=source, name=name
    )
    if format is not None and format not in FORMATS:
        raise MotionFormatError(p, f"unknown format {format!r}; expected one of {FORMATS}")
    if format == "binary" or (format is None and _is_zip(p)):
        return read_binary(p, options)
    if format == "amp_json":
        return read_amp_json(p, options)
    if format == "motion_imitation":
        return read_motion_imitation(p, options)
    header, frames = load_motion_json(p, expected_columns=(AMP_NUM_COLUMNS, MI_NUM_COLUMNS))
    if frames.shape[1] == AMP_NUM_COLUMNS:
        return amp_clip_from_table(p, header, frames, options)
    return mi_clip_from_table(p, header, frames, options)
