"""AMP JSON: the 61-column motion format of AMP_for_hardware and its forks.

Layout of one frame (as written by the AMP_for_hardware retargeting script):

====== ============================================================
cols   content
====== ============================================================
0-2    root position, world (m)
3-6    root quaternion **(x, y, z, w)**
7-18   joint angles, legs **FL, FR, RL, RR**, each (hip, thigh, calf)
19-30  toe positions in the base frame (relative to the trunk origin)
31-33  base linear velocity in the base frame
34-36  base angular velocity in the base frame
37-48  joint velocities
49-60  toe velocities (of the base-frame toe positions)
====== ============================================================

All velocities in the files are *forward* differences (frame t holds
(x[t+1] - x[t]) / dt; the script drops the last frame so every row has a
successor). The reader keeps only the primary state (root pose and joint
angles) and permutes the legs to the canonical FR, FL, RR, RL: the stored
derived columns would otherwise be a second, possibly inconsistent, truth.
:func:`compare_amp_derived` measures how well they agree with ours, which
is the check that the leg permutation and the FK are right.

The writer produces all 61 columns so that any AMP code can train on our
clips; quadgen's own metadata (robot, source, licence, meta, synthetic mask)
rides along under an extra top-level key, ``"Quadgen"``, that AMP loaders
ignore (they read ``Frames``, ``FrameDuration`` and ``MotionWeight`` by name).
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from quadgen.data.clip import NUM_FEET, MotionClip
from quadgen.data.formats.common import (
    DEFAULT_READ,
    MotionFormatError,
    ReadOptions,
    build_json_clip,
    load_motion_json,
    normalise_quaternions,
    resolve_robot,
    to_jsonable,
)
from quadgen.utils import rotations as rot
from quadgen.utils.io import atomic_write_text

__all__ = [
    "AMP_NUM_COLUMNS",
    "AMP_LEG_ORDER",
    "AMP_LEG_PERM",
    "AMP_JOINT_PERM",
    "AMP_BLOCKS",
    "AMP_COLUMN_NAMES",
    "QUADGEN_KEY",
    "read_amp_json",
    "amp_clip_from_table",
    "amp_frames",
    "write_amp_json",
    "compare_amp_derived",
]

AMP_NUM_COLUMNS = 61
AMP_LEG_ORDER = ("FL", "FR", "RL", "RR")
# canonical leg i (FR, FL, RR, RL) is AMP leg AMP_LEG_PERM[i]; swapping the
# two legs of each pair is its own inverse, so the same index list converts
# both ways.
AMP_LEG_PERM = (1, 0, 3, 2)
AMP_JOINT_PERM = tuple(3 * leg + part for leg in AMP_LEG_PERM for part in range(3))

AMP_BLOCKS: dict[str, slice] = {
    "root_pos": slice(0, 3),
    "root_quat_xyzw": slice(3, 7),
    "joint_pos": slice(7, 19),
    "toe_pos_base": slice(19, 31),
    "base_lin_vel": slice(31, 34),
    "base_ang_vel": slice(34, 37),
    "joint_vel": slice(37, 49),
    "toe_vel_base": slice(49, 61),
}


def _column_names() -> list[str]:
    joints = [f"{leg}_{part}" for leg in AMP_LEG_ORDER for part in ("hip", "thigh", "calf")]
    toes = [f"{leg}_toe_{ax}" for leg in AMP_LEG_ORDER for ax in "xyz"]
    return (
        [f"root_pos_{a}" for a in "xyz"]
        + [f"root_quat_{a}" for a in "xyzw"]
        + [f"{j}_pos" for j in joints]
        + [f"{t}_base" for t in toes]
        + [f"base_lin_vel_{a}" for a in "xyz"]
        + [f"base_ang_vel_{a}" for a in "xyz"]
        + [f"{j}_vel" for j in joints]
        + [f"{t}_vel" for t in toes]
    )


AMP_COLUMN_NAMES = _column_names()
QUADGEN_KEY = "Quadgen"
QUADGEN_META_VERSION = 1
DEFAULT_HEADER = {
    "LoopMode": "Wrap",
    "EnableCycleOffsetPosition": True,
    "EnableCycleOffsetRotation": True,
    "MotionWeight": 1,
}

_JOINT_PERM = torch.tensor(AMP_JOINT_PERM)
_LEG_PERM = torch.tensor(AMP_LEG_PERM)


# ------------------------------------------------------------------ reading
def read_amp_json(path: str | os.PathLike[str], options: ReadOptions = DEFAULT_READ) -> MotionClip:
    """Read an AMP JSON file (61 values a frame) into a canonical MotionClip."""
    header, table = load_motion_json(path, expected_columns=AMP_NUM_COLUMNS, column_names=AMP_COLUMN_NAMES)
    return amp_clip_from_table(path, header, table, options)


def _stored_meta(path: str | os.PathLike[str], header: dict[str, Any]) -> dict[str, Any]:
    stored = header.get(QUADGEN_KEY, {})
    if not isinstance(stored, dict):
        raise MotionFormatError(path, f"field '{QUADGEN_KEY}' must be an object, got {type(stored).__name__}")
    version = stored.get("version", QUADGEN_META_VERSION)
    if not isinstance(version, int) or version > QUADGEN_META_VERSION:
        raise MotionFormatError(
            path, f"field '{QUADGEN_KEY}.version' is {version!r}; this quadgen reads up to {QUADGEN_META_VERSION}"
        )
    return stored


def _synthetic_mask(path: str | os.PathLike[str], stored: dict[str, Any], num_frames: int) -> Tensor:
    mask = torch.zeros(num_frames, dtype=torch.bool)
    frames = stored.get("synthetic_frames", [])
    try:
        idx = torch.as_tensor(frames, dtype=torch.long).reshape(-1)
    except (TypeError, ValueError, RuntimeError):
        raise MotionFormatError(path, f"field '{QUADGEN_KEY}.synthetic_frames' must be a list of frame indices") from None
    if idx.numel() and (int(idx.min()) < 0 or int(idx.max()) >= num_frames):
        raise MotionFormatError(path, f"field '{QUADGEN_KEY}.synthetic_frames' has an index outside 0..{num_frames - 1}")
    mask[idx] = True
    return mask


def amp_clip_from_table(
    path: str | os.PathLike[str], header: dict[str, Any], table: np.ndarray, options: ReadOptions = DEFAULT_READ
) -> MotionClip:
    """Build the clip from an already parsed and validated (T, 61) table."""
    stored = _stored_meta(path, header)
    robot = resolve_robot(path, options.robot, stored.get("robot"))
    frames = torch.from_numpy(table)
    quat = normalise_quaternions(path, rot.xyzw_to_wxyz(frames[:, AMP_BLOCKS["root_quat_xyzw"]]))
    fps = 1.0 / float(header["FrameDuration"])
    stored_fps = stored.get("fps")
    # FrameDuration is the standard field; our writer also stores the exact
    # fps, used only if it agrees (a hand-edited FrameDuration wins).
    if isinstance(stored_fps, (int, float)) and stored_fps > 0 and abs(stored_fps - fps) <= 1e-9 * fps:
        fps = float(stored_fps)
    meta = dict(stored.get("meta", {})) if isinstance(stored.get("meta", {}), dict) else {}
    meta["format"] = "amp_json"
    meta["amp_header"] = {k: v for k, v in header.items() if k != QUADGEN_KEY}
    return build_json_clip(
        path,
        frames,
        options,
        stored,
        robot=robot,
        fps=fps,
        root_quat=quat,
        joint_pos=frames[:, AMP_BLOCKS["joint_pos"]][:, _JOINT_PERM].clone(),
        synthetic=_synthetic_mask(path, stored, frames.shape[0]),
        meta=meta,
    )


# ------------------------------------------------------------------ writing
def _forward_difference(x: Tensor, dt: float) -> Tensor:
    """(x[t+1] - x[t]) / dt along dim 0, the AMP convention; the last frame repeats the one before."""
    d = torch.zeros_like(x)
    if x.shape[0] >= 2:
        d[:-1] = (x[1:] - x[:-1]) / dt
        d[-1] = d[-2]
    return d


def _forward_body_angular_velocity(q: Tensor, dt: float) -> Tensor:
    """Body-frame angular velocity from frame t to t+1 (rotvec of q_t^-1 q_{t+1} over dt)."""
    w = torch.zeros(q.shape[:-1] + (3,), dtype=q.dtype)
    if q.shape[0] >= 2:
        w[:-1] = rot.to_rotvec(rot.multiply(rot.conjugate(q[:-1]), q[1:])) / dt
        w[-1] = w[-2]
    return w


def amp_frames(clip: MotionClip) -> Tensor:
    """The clip as a (T, 61) AMP table: legs FL, FR, RL, RR, quaternion xyzw.

    Toe positions come from the robot's forward kinematics (so this needs
    :mod:`quadgen.robots`); all velocities are forward differences like the
    original files, with the last frame repeating the one before it.
    """
    T, dt = clip.num_frames, clip.dt
    q = clip.root_quat
    toe_base = clip.foot_pos_base[:, _LEG_PERM].reshape(T, 3 * NUM_FEET)
    lin_vel = rot.rotate_inverse(q, _forward_difference(clip.root_pos, dt))
    # rotate_inverse(q_t, p_{t+1} - p_t): the base frame of the *current* frame,
    # as the original script does (it multiplies by R(q_t)).
    return torch.cat(
        [
            clip.root_pos,
            rot.wxyz_to_xyzw(q),
            clip.joint_pos[:, _JOINT_PERM],
            toe_base,
            lin_vel,
            _forward_body_angular_velocity(q, dt),
            _forward_difference(clip.joint_pos, dt)[:, _JOINT_PERM],
            _forward_difference(toe_base, dt),
        ],
        dim=-1,
    )


def _format_rows(table: np.ndarray, decimals: int) -> str:
    buf = io.StringIO()
    np.savetxt(buf, table, fmt=f"%.{decimals}f", delimiter=", ", newline="],\n  [")
    # savetxt writes the row separator after every row, the last one included.
    return "  [" + buf.getvalue().removesuffix(",\n  [")


def write_amp_json(
    clip: MotionClip,
    path: str | os.PathLike[str],
    *,
    decimals: int = 8,
    header: dict[str, Any] | None = None,
) -> Path:
    """Write all 61 AMP columns (and quadgen's metadata) to ``path`` atomically.

    ``decimals`` (8 by default, 5 in the original files) bounds the round-trip
    error at 5e-9 per value. ``header`` overrides ``LoopMode``,
    ``MotionWeight`` ...; otherwise those of the file the clip was read from
    (``meta['amp_header']``) are kept, else AMP's defaults.
    """
    table = amp_frames(clip).numpy()
    hdr: dict[str, Any] = dict(DEFAULT_HEADER)
    previous = clip.meta.get("amp_header")
    if isinstance(previous, dict):
        hdr.update({k: v for k, v in previous.items() if k not in ("Frames", QUADGEN_KEY)})
    if header:
        hdr.update(header)
    hdr["FrameDuration"] = 1.0 / clip.fps
    meta = {k: v for k, v in clip.meta.items() if k not in ("amp_header", "format")}
    quadgen_meta = {
        "version": QUADGEN_META_VERSION,
        "name": clip.name,
        "robot": clip.robot,
        "fps": float(clip.fps),
        "source": clip.source,
        "licence": clip.licence,
        "synthetic_frames": clip.synthetic.nonzero().reshape(-1).tolist(),
        "meta": to_jsonable(meta),
        "leg_order": list(AMP_LEG_ORDER),
        "quaternion_order": "xyzw",
    }
    lines = ["{"]
    for key, value in hdr.items():
        lines.append(f"{json.dumps(key)}: {json.dumps(to_jsonable(value), allow_nan=False)},")
    lines.append(f"{json.dumps(QUADGEN_KEY)}: {json.dumps(quadgen_meta, allow_nan=False)},")
    lines.append("")
    lines.append('"Frames":')
    lines.append("[")
    lines.append(_format_rows(table, decimals))
    lines.append("]")
    lines.append("}")
    return atomic_write_text(path, "\n".join(lines) + "\n")


# --------------------------------------------------------------- comparing
def compare_amp_derived(
    path: str | os.PathLike[str], robot: str | None = None, clip: MotionClip | None = None
) -> dict[str, dict[str, float]]:
    """Compare a file's stored derived columns with ours, block by block.

    Returns ``{block: {'max_abs', 'p95_abs', 'mean_abs', 'rms'}}`` for every
    block of :data:`AMP_BLOCKS` (quaternions compared up to sign). Velocity
    blocks skip the last frame, whose forward difference in the file refers
    to a frame the original script dropped. Disagreement in ``toe_pos_base``
    means a wrong leg order or a different robot model; in velocities,
    different difference schemes. Known file artefact: where consecutive
    stored quaternions switch hemisphere (e.g. ``amp_a1/right_turn1.txt``
    frame 81) the original script stored an angular velocity of a ~2 pi turn
    (hundreds of rad/s), so look at ``p95_abs`` rather than ``max_abs`` there.
    """
    header, table = load_motion_json(path, expected_columns=AMP_NUM_COLUMNS, column_names=AMP_COLUMN_NAMES)
    if clip is None:
        clip = amp_clip_from_table(path, header, table, ReadOptions(robot=robot))
    ours = amp_frames(clip)
    theirs = torch.from_numpy(table)
    q_ours, q_theirs = ours[:, AMP_BLOCKS["root_quat_xyzw"]], theirs[:, AMP_BLOCKS["root_quat_xyzw"]]
    sign = torch.where((q_ours * q_theirs).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(ours.dtype)
    ours[:, AMP_BLOCKS["root_quat_xyzw"]] = q_ours * sign
    result: dict[str, dict[str, float]] = {}
    for block, cols in AMP_BLOCKS.items():
        rows = slice(0, -1) if "vel" in block and clip.num_frames > 1 else slice(None)
        diff = (ours[rows, cols] - theirs[rows, cols]).abs()
        result[block] = {
            "max_abs": float(diff.max()),
            "p95_abs": float(torch.quantile(diff.reshape(-1), 0.95)),
            "mean_abs": float(diff.mean()),
            "rms": float(diff.pow(2).mean().sqrt()),
        }
    return result
