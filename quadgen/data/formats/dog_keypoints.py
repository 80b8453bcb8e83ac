"""Reader for the raw AI4Animation dog motion-capture takes (keypoint CSV).

File layout (``ai4animation_dog_keypoints/dog_<take>_joint_pos.txt``): one
frame a line, 81 comma-separated values = 27 keypoints x (x, y, z) in metres,
**y up**, 60 fps. Every one of the 13 shipped takes has exactly one frame a
line; the two short files are not a different layout but short excerpts:

* ``dog_trot`` (33 lines) is frames 416-448 of ``dog_walk03`` and
  ``dog_pace`` (39 lines) is frames 226-264 of ``dog_walk00``, each moved so
  the pelvis starts at the origin and turned about the vertical axis (by about
  90 and 99 degrees); a rigid fit reproduces them to 1e-5 m.

The reader converts to quadgen's world (z up) by rotating +90 degrees about x:
(x, y, z) -> (x, -z, y). This keeps the frame right-handed, so the sides of
the skeleton are what the geometry says they are: with z up, keypoints 6-10
(shoulder -> toe) and 16-19 (hip -> toe) lie on the dog's **left**, 11-15 and
20-23 on its right (the same legs the public A1 clips' FL/RL feet follow; see
:data:`LEG_KEYPOINTS`).

Skeleton (bone lengths are constant over a take, it is a rigid-bone rig):
0 pelvis (hips), 1 spine, 2 spine1, 3 neck, 4 head, 5 head tip,
6-10 left foreleg (scapula, shoulder, elbow, wrist, toe),
11-15 right foreleg, 16-19 left hind leg (hip, knee, hock, toe),
20-23 right hind leg, 24-26 tail.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from quadgen.data.formats.common import MotionFormatError, read_motion_bytes  # shared by quadgen's readers

__all__ = [
    "KeypointTake",
    "read_dog_keypoints",
    "iter_dog_takes",
    "MotionFormatError",
    "DOG_FPS",
    "NUM_KEYPOINTS",
    "KEYPOINT_NAMES",
    "LEG_KEYPOINTS",
    "DOG_FOLDER",
    "DOG_LICENCE",
]

DOG_FPS = 60.0
NUM_KEYPOINTS = 27
NUM_COLUMNS = NUM_KEYPOINTS * 3
DOG_FOLDER = "ai4animation_dog_keypoints"
DOG_LICENCE = (
    "CC BY-NC 4.0, AI4Animation dog mocap (Zhang et al. 2018, "
    "Mode-Adaptive Neural Networks for Quadruped Motion Control)"
)

KEYPOINT_NAMES: tuple[str, ...] = (
    "pelvis", "spine", "spine1", "neck", "head", "head_tip",
    "l_scapula", "l_shoulder", "l_elbow", "l_wrist", "l_front_toe",
    "r_scapula", "r_shoulder", "r_elbow", "r_wrist", "r_front_toe",
    "l_hip", "l_knee", "l_hock", "l_hind_toe",
    "r_hip", "r_knee", "r_hock", "r_hind_toe",
    "tail0", "tail1", "tail_tip",
)

# Per robot leg in quadgen's canonical order (FR, FL, RR, RL): (root keypoint
# of the limb, toe keypoint). Right/left are the geometric sides in the z-up,
# right-handed world; they agree with the foot heights of the public A1 clips
# (correlation 1.000 for all four feet, and -0.5..-0.8 with the sides swapped).
LEG_KEYPOINTS: tuple[tuple[int, int], ...] = (
    (11, 15),  # FR
    (6, 10),   # FL
    (20, 23),  # RR
    (16, 19),  # RL
)
PELVIS, NECK = 0, 3

_Y_UP_TO_Z_UP = torch.tensor(
    [[1.0, 0.0, 0.0],
     [0.0, 0.0, -1.0],
     [0.0, 1.0, 0.0]],
    dtype=torch.float64,
)  # +90 deg about x: (x, y, z) -> (x, -z, y)


@dataclass(eq=False)
class KeypointTake:
    """One raw dog take: ``positions`` (T, 27, 3) float64, metres, world z up."""

    name: str
    fps: float
    positions: Tensor
    source: str = ""
    licence: str = DOG_LICENCE
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps

    def slice(self, start: int, stop: int) -> "KeypointTake":
        meta = dict(self.meta)
        base = meta.get("frame_range", (0, self.num_frames))[0]
        meta["frame_range"] = (base + start, base + min(stop, self.num_frames))
        return KeypointTake(
            name=f"{self.name}[{start}:{stop}]",
            fps=self.fps,
            positions=self.positions[start:stop],
            source=self.source,
            licence=self.licence,
            meta=meta,
        )


def _take_name(path: Path) -> str:
    m = re.fullmatch(r"dog_(.+?)_joint_pos", path.stem)
    return m.group(1) if m else path.stem


def _source_of(path: Path) -> str:
    """``ai4animation_dog_keypoints/<file>`` for a take of the data folder; the absolute path otherwise,
    so a take elsewhere never borrows a source group (and its contact rules) from its parent folder's name."""
    return f"{DOG_FOLDER}/{path.name}" if path.parent.name == DOG_FOLDER else os.path.abspath(path)


def read_dog_keypoints(path: str | os.PathLike[str], fps: float = DOG_FPS) -> KeypointTake:
    """Read one take and convert it to z up.

    Raises :class:`MotionFormatError` naming the file (and the line, 1-based)
    for an empty file, a line without 81 values, a value that is not a
    number, or a NaN/inf.
    """
    p = Path(path)
    data = read_motion_bytes(p)
    if not data.strip():
        raise MotionFormatError(p, "file is empty (no frames)")
    if b"\x00" in data:
        raise MotionFormatError(p, "contains NUL bytes; is it a binary file?")
    data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    # Drop trailing blank lines only; a blank line inside the file is an error.
    data = data.rstrip(b" \t\n") + b"\n"

    # Vectorised per-line checks: commas and non-blank characters on each line.
    buf = np.frombuffer(data, dtype=np.uint8)
    nl = np.flatnonzero(buf == ord("\n"))
    T = int(nl.shape[0])
    comma_line = np.searchsorted(nl, np.flatnonzero(buf == ord(",")))
    per_line_commas = np.bincount(comma_line, minlength=T)
    text_line = np.searchsorted(nl, np.flatnonzero((buf > ord(" ")) & (buf != ord(","))))
    per_line_chars = np.bincount(text_line, minlength=T)
    blank = per_line_chars == 0
    if blank.any():
        line = int(np.flatnonzero(blank)[0]) + 1
        raise MotionFormatError(p, f"line {line} is blank (expected {NUM_COLUMNS} comma-separated values a line)")
    wrong = per_line_commas != NUM_COLUMNS - 1
    if wrong.any():
        i = int(np.flatnonzero(wrong)[0])
        raise MotionFormatError(
            p,
            f"line {i + 1} has {int(per_line_commas[i]) + 1} comma-separated values, expected {NUM_COLUMNS} "
            f"(27 keypoints x 3); {int(wrong.sum())} line(s) are wrong",
        )

    tokens = data.replace(b",", b" ").split()
    if len(tokens) != T * NUM_COLUMNS:  # an empty field such as ',,' or a value with spaces inside
        _locate_bad_line(p, data)
    try:
        values = np.array(tokens).astype(np.float64)
    except ValueError:
        _locate_bad_line(p, data)
        raise  # unreachable, _locate_bad_line raises
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        line, col = k // NUM_COLUMNS + 1, k % NUM_COLUMNS
        raise MotionFormatError(
            p,
            f"line {line}, column {col} (keypoint {col // 3}, axis {'xyz'[col % 3]}) is {float(values[k])}; "
            f"{int(bad.sum())} non-finite value(s) in the file",
        )
    raw = torch.from_numpy(values.reshape(T, NUM_KEYPOINTS, 3).copy())
    positions = raw @ _Y_UP_TO_Z_UP.T
    return KeypointTake(
        name=_take_name(p),
        fps=float(fps),
        positions=positions,
        source=_source_of(p),
        licence=DOG_LICENCE,
        meta={"file": p.name, "up_axis_in_file": "y", "converted": "+90 deg about x: (x, y, z) -> (x, -z, y)"},
    )


def _locate_bad_line(p: Path, data: bytes) -> None:
    """Error path only: find the first line whose fields do not all parse."""
    for i, line in enumerate(data.decode("utf-8", errors="replace").split("\n")):
        fields = line.split(",")
        for c, f in enumerate(fields):
            try:
                float(f)
            except ValueError:
                raise MotionFormatError(p, f"line {i + 1}, column {c}: {f.strip()!r} is not a number") from None
    raise MotionFormatError(p, "could not parse the values")  # pragma: no cover


def iter_dog_takes(data_dir: str | os.PathLike[str]) -> list[Path]:
    """Sorted paths of the keypoint takes under ``data_dir`` (or the folder itself)."""
    root = Path(data_dir)
    folder = root / DOG_FOLDER if (root / DOG_FOLDER).is_dir() else root
    return sorted(folder.glob("dog_*_joint_pos.txt"))
