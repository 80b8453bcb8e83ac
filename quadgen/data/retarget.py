"""Retarget the AI4Animation dog keypoint takes to a quadruped robot.

Method (every step batched over all frames, loops only over the 4 legs):

1. **Heading.** The whole take is turned about world z so that the dog's
   travel maps to +x (``heading='travel'``: the speed-weighted circular mean
   of the trunk heading goes to 0). In this data the straight takes travel
   towards -0.45 pi .. -0.49 pi in the z-up world, so the turn is about
   +0.47 pi, which is the constant the public A1 retargeting used for every
   take; ``heading`` also accepts 'initial', 'none' or a fixed angle.
   The take is then moved so the first root position is at x = y = 0.
2. **Scale.** All keypoints are scaled about the origin by ``s``:
   ``scale='body_length'`` (default) s = robot body length (distance between
   the front and rear thigh joints) / dog body length (hip centre to shoulder
   centre, 0.435 m median while upright), which puts the robot's hips where
   the dog's limbs start: 0.841 for the A1 (the public A1 clips used 0.825),
   1.103 for the AlienGo; ``'leg_length'`` uses thigh + calf over the dog's
   hind-leg bone chain (0.448 m); a number is used as is.
3. **Root.** Position: the trunk centre, midway between the hip centre
   (keypoints 16, 20) and the shoulder centre (6, 11) (``root_position=
   'limbs'``), or midway between pelvis 0 and neck 3 (``'spine'``, as the
   public retargeting). Orientation: forward = shoulder centre - hip centre
   (``forward='limbs'``) or neck - pelvis (``'spine'``); left = (left - right
   shoulder) + (left - right hip); up = forward x left; Gram-Schmidt. The
   forward and left vectors and the position are low-pass filtered before the
   orthonormalisation.
4. **Toe targets.** Each dog toe relative to the root of its limb (scapula
   6/11, hip 16/20), scaled, is placed at the robot's *leg root* (the thigh
   joint, directly above the toe of the zero pose) in the world, plus an
   optional sideways offset: the dog's leg vector becomes the robot's. With
   ``toe_height='dog'`` (default) the target keeps the scaled dog toe's own
   height, so feet touch the ground where the dog's did whatever the root
   choice; ``'leg'`` takes the height from the leg root too. Toe tracks are
   low-pass filtered.
5. **Ground.** The ground height is estimated from the per-frame lowest toe
   target: the ``ground_quantile`` quantile (0.25) of that series, robust to
   flight phases (gallop) and to single low outliers; everything is shifted so
   that this height becomes ``foot_radius`` (the toe sphere centre one radius
   above z = 0). Remaining targets below ``foot_radius`` are lifted to it.
6. **Contacts and pinning** (``pin_contacts``). A toe is in contact where its
   target is low (< ``contact_height`` above the ground) and slow
   (< ``contact_speed`` horizontally), in runs of at least
   ``min_contact_frames``. Over each contact run the horizontal target is
   replaced by its mean over the run (and, with ``pin_height``, the height by
   the ground height), with a raised-cosine blend over up to
   ``blend_frames`` swing frames on either side so the swing stays smooth.
7. **IK** per leg with :func:`quadgen.robots.ik.solve_leg_ik`: the closed
   form for every frame, the iterative refinement only for frames with a
   target out of reach. Where a toe still ends below the ground (a leg folded
   to its limit under a low trunk, a hip at its abduction limit) the root is
   raised by that depth (smoothed over +-0.1 s) and the IK solved again
   (``lift_root_to_clear_ground``, two passes).
8. **Smoothing** of the joint angles (zero-phase, ``joint_cutoff_hz``); with
   ``smooth_keeps_contacts`` a leg keeps its exact IK angles while its foot is
   in contact (blended over ``blend_frames``), so smoothing cannot make pinned
   feet slide. Then the angles are clamped to the limits again; the quality
   numbers are measured on the final clip by FK.

The output clip keeps the take's 60 fps; ``meta`` holds the take name, the
config, the scale, the heading turn and the ground shift.

Comparison with the public A1 clips (``amp_a1/``): :func:`compare_with_reference`
and :data:`PUBLIC_A1_SEGMENTS` (the take frames each public clip was cut
from, verified against the data: the public clips' foot heights correlate at
1.0000 with the dog's toe heights only at those frames). Measured over all 13
clips (``benchmarks/retarget.py --compare``): mean absolute joint-angle
difference 0.045 rad (0.031-0.069 per clip) with
:meth:`RetargetConfig.public_a1_like`, 0.119 rad (0.099-0.134) with the
default geometry, whose limb-based trunk is pitched ~0.1 rad nose-up against
the public clips' spine-based one and whose front legs are straighter (the
public IK did not reach the scaled dog toes: its toe heights are 0.76x, not
0.825x, the dog's).

Leg sides: keypoints 6-10 and 16-19 are the dog's *left* legs in the z-up,
right-handed world (see :mod:`quadgen.data.formats.dog_keypoints`); the public
A1 clips' FL/RL feet follow them.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any, Sequence

import torch
from torch import Tensor

from quadgen.data import filters
from quadgen.data.clip import MotionClip
from quadgen.data.formats.dog_keypoints import (
    LEG_KEYPOINTS,
    NECK,
    PELVIS,
    KeypointTake,
    iter_dog_takes,
    read_dog_keypoints,
)
from quadgen.robots import get_kinematics, get_robot, solve_leg_ik
from quadgen.utils import rotations as rot
from quadgen.vocabulary import LEG_NAMES, PART_NAMES

__all__ = [
    "RetargetConfig",
    "retarget_take",
    "retarget_all",
    "compare_with_reference",
    "find_alignment",
    "robot_dimensions",
    "PUBLIC_A1_SEGMENTS",
    "DOG_BODY_LENGTH",
    "DOG_LEG_LENGTH",
    "JOINT_LABELS",
]

# Dog dimensions measured on the takes (the skeleton has constant bone lengths).
DOG_BODY_LENGTH = 0.435  # m, median hip-centre -> shoulder-centre distance while upright (walk/trot/run takes)
DOG_LEG_LENGTH = 0.448   # m, hind leg bone chain hip -> knee -> hock -> toe (0.160 + 0.180 + 0.108)
DOG_HIP_HEIGHT = 0.378   # m, median height of the hip keypoints (16, 20) while walking

JOINT_LABELS = tuple(f"{leg}_{part}" for leg in LEG_NAMES for part in PART_NAMES)

# Public A1 clip -> (take, start, stop) of the 60 fps take frames it was cut
# from (stop exclusive; the clip has stop - start frames). Found by matching
# the clips' foot heights to the dog's toe heights over every offset of every
# take (correlation 1.0000 at these offsets, < 0.99 anywhere else). The
# README's list agrees for trot0, pace0, right_turn0 and left_turn0; its
# "trot2 run04 630-663" is only the last 33 of trot2's 183 frames, and the
# canter clips come from run00, not from run02 59-88.
PUBLIC_A1_SEGMENTS: dict[str, tuple[str, int, int]] = {
    "trot0": ("walk03", 448, 481),
    "trot1": ("walk03", 400, 547),
    "trot2": ("run04", 480, 663),
    "pace0": ("walk00", 162, 201),
    "pace1": ("walk00", 201, 400),
    "pace2": ("walk00", 400, 592),
    "canter0": ("run00", 430, 480),
    "canter1": ("run00", 380, 430),
    "canter2": ("run00", 480, 566),
    "right_turn0": ("walk09", 1085, 1124),
    "right_turn1": ("walk09", 560, 670),
    "left_turn0": ("walk09", 2404, 2450),
    "left_turn1": ("walk09", 120, 220),
}


@dataclass(frozen=True)
class RetargetConfig:
    """Every choice of :func:`retarget_take` (see the module docstring)."""

    # scale: 'body_length' | 'leg_length' | a number
    scale: float | str = "body_length"
    dog_body_length: float = DOG_BODY_LENGTH
    dog_leg_length: float = DOG_LEG_LENGTH
    # heading: 'travel' | 'initial' | 'none' | a fixed turn about z in rad
    heading: float | str = "travel"
    root_position: str = "limbs"   # 'limbs' | 'spine'
    forward: str = "limbs"         # 'limbs' | 'spine'
    root_height_offset: float = 0.0  # m added to the root only (toes stay), after the ground shift
    toe_lateral_offset: float = 0.0  # m, outward (+) shift of every toe target in the trunk frame
    # toe_height: 'dog' = the scaled dog toe's own height (contacts stay on the
    # ground whatever the root choice); 'leg' = leg root height + the dog's leg vector
    toe_height: str = "dog"
    # ground
    ground_quantile: float = 0.25
    clamp_ground: bool = True
    # contacts and pinning
    pin_contacts: bool = True
    pin_height: bool = True
    contact_height: float = 0.03   # m above the ground
    contact_speed: float = 0.5     # m/s horizontal toe speed
    min_contact_frames: int = 3
    blend_frames: int = 4
    # smoothing
    filter: str = "butterworth"    # 'butterworth' | 'savgol' | 'none'
    filter_order: int = 2
    root_cutoff_hz: float = 8.0
    toe_cutoff_hz: float = 10.0
    joint_cutoff_hz: float | None = 12.0  # None: no joint smoothing
    # keep the unsmoothed IK angles of a leg while its foot is in contact (blended
    # over ``blend_frames``), so joint smoothing cannot make pinned feet slide
    smooth_keeps_contacts: bool = True
    savgol_window: int = 9
    savgol_polyorder: int = 3
    ik_refine_iters: int = 6
    # raise the root where a leg cannot fold enough to keep its toe above the
    # ground (a lying or sitting dog), then solve the IK again
    lift_root_to_clear_ground: bool = True
    # a frame is "upright" where the dog's hip keypoints are above this
    # fraction of their walking height (lying and sitting frames are not)
    upright_hip_fraction: float = 0.5

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def public_a1_like(cls, **changes: Any) -> "RetargetConfig":
        """The geometry of the public A1 retargeting, measured on its clips.

        Fitting the public A1 clips to the takes shows root = 0.825 x
        Rz(0.47 pi) x (pelvis + neck) / 2 with the height 0.04 m lower, the
        trunk pitch of the neck - pelvis line, and toes about 2.5 cm inside
        the thigh joints. Here: scale 0.825, spine root and forward axis, the
        same heading turn, root 0.055 m below this module's ground-shifted
        height (= 0.04 m below the scaled spine midpoint, the ground shift
        being ~+0.018 m), toe targets 0.025 m inwards. IK, ground, pinning
        and filters stay this module's.
        """
        base: dict[str, Any] = dict(
            scale=0.825, root_position="spine", forward="spine", heading=0.47 * math.pi,
            root_height_offset=-0.055, toe_lateral_offset=-0.025,
        )
        base.update(changes)
        return cls(**base)


# --------------------------------------------------------------- robot data
def _robot_api():
    return get_robot, get_kinematics, solve_leg_ik


def robot_dimensions(robot: str) -> dict[str, Any]:
    """Leg roots (thigh joints, (4, 3) body frame), body and leg length of a robot."""
    get_robot, get_kinematics, _ = _robot_api()
    spec = get_robot(robot)
    kin = get_kinematics(robot)
    pts, _ = kin.joint_axes_zero()
    thigh = pts.reshape(4, 3, 3)[:, 1].clone()
    toe0 = kin.foot_positions_base(torch.zeros(12, dtype=torch.float64))
    leg_root = toe0.clone()
    leg_root[:, 2] = thigh[:, 2]  # above the zero-pose toe, at thigh-joint height
    body_length = float(0.5 * ((leg_root[0, 0] + leg_root[1, 0]) - (leg_root[2, 0] + leg_root[3, 0])))
    leg_length = float((leg_root[:, 2] - toe0[:, 2]).mean())
    return {"spec": spec, "leg_root": leg_root, "body_length": body_length, "leg_length": leg_length}


def _scale_of(config: RetargetConfig, dims: dict[str, Any]) -> float:
    if isinstance(config.scale, (int, float)) and not isinstance(config.scale, bool):
        s = float(config.scale)
    elif config.scale == "body_length":
        s = dims["body_length"] / config.dog_body_length
    elif config.scale == "leg_length":
        s = dims["leg_length"] / config.dog_leg_length
    else:
        raise ValueError(f"RetargetConfig.scale must be 'body_length', 'leg_length' or a number, got {config.scale!r}")
    if not (s > 0 and math.isfinite(s)):
        raise ValueError(f"retarget scale must be positive and finite, got {s}")
    return s


# ----------------------------------------------------------------- helpers
def _rot_z(angle: float) -> Tensor:
    c, s = math.cos(angle), math.sin(angle)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)


def _trunk_axes(p: Tensor, config: RetargetConfig) -> tuple[Tensor, Tensor, Tensor]:
    """Raw (unnormalised) centre, forward and left vectors of the trunk, (T, 3) each."""
    hip_c = 0.5 * (p[:, 16] + p[:, 20])
    sh_c = 0.5 * (p[:, 6] + p[:, 11])
    if config.root_position == "limbs":
        centre = 0.5 * (hip_c + sh_c)
    elif config.root_position == "spine":
        centre = 0.5 * (p[:, PELVIS] + p[:, NECK])
    else:
        raise ValueError(f"RetargetConfig.root_position must be 'limbs' or 'spine', got {config.root_position!r}")
    if config.forward == "limbs":
        fwd = sh_c - hip_c
    elif config.forward == "spine":
        fwd = p[:, NECK] - p[:, PELVIS]
    else:
        raise ValueError(f"RetargetConfig.forward must be 'limbs' or 'spine', got {config.forward!r}")
    left = (p[:, 6] - p[:, 11]) + (p[:, 16] - p[:, 20])
    return centre, fwd, left


def _heading_turn(p: Tensor, fps: float, config: RetargetConfig) -> float:
    """Turn about z (rad) that brings the take's heading to +x."""
    if isinstance(config.heading, (int, float)) and not isinstance(config.heading, bool):
        return float(config.heading)
    if config.heading == "none":
        return 0.0
    centre, fwd, _ = _trunk_axes(p, config)
    yaw = torch.atan2(fwd[:, 1], fwd[:, 0])
    if config.heading == "initial":
        n = min(p.shape[0], max(1, int(round(0.25 * fps))))
        c, s = torch.cos(yaw[:n]).sum(), torch.sin(yaw[:n]).sum()
    elif config.heading == "travel":
        speed = torch.zeros(p.shape[0], dtype=torch.float64)
        if p.shape[0] > 1:
            v = torch.diff(centre[:, :2], dim=0).norm(dim=-1) * fps
            speed[1:] = v
            speed[0] = v[0]
        w = speed + 1e-3  # a motionless take still gets its mean heading
        c, s = (w * torch.cos(yaw)).sum(), (w * torch.sin(yaw)).sum()
    else:
        raise ValueError(f"RetargetConfig.heading must be 'travel', 'initial', 'none' or an angle, got {config.heading!r}")
    return -float(torch.atan2(s, c))


def _filt(x: Tensor, fps: float, cutoff: float, config: RetargetConfig) -> Tensor:
    return filters.smooth(
        x, fps, method=config.filter, cutoff_hz=min(cutoff, 0.45 * fps), order=config.filter_order,
        window=config.savgol_window, polyorder=config.savgol_polyorder, dim=0,
    )


def _orthonormal_frame(fwd: Tensor, left: Tensor) -> Tensor:
    """Rotation matrices (T, 3, 3) with columns x = forward, y = left, z = up."""
    x = fwd / fwd.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    z = torch.linalg.cross(x, left)
    z = z / z.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    y = torch.linalg.cross(z, x)
    return torch.stack([x, y, z], dim=-1)


def _contact_runs(mask: Tensor, min_frames: int) -> Tensor:
    """Drop contact runs shorter than ``min_frames``; mask (T, L) bool."""
    T, L = mask.shape
    if T == 0:
        return mask
    start = mask & torch.cat([torch.ones(1, L, dtype=torch.bool), ~mask[:-1]], dim=0)
    run = torch.cumsum(start.long(), dim=0)                     # run number per leg (1-based)
    ids = (run + torch.arange(L).unsqueeze(0) * (T + 1)) * mask.long()  # 0 = not in contact
    counts = torch.zeros(L * (T + 1) + 1, dtype=torch.long).scatter_add_(0, ids.reshape(-1), torch.ones(T * L, dtype=torch.long))
    keep = counts[ids] >= min_frames
    return mask & keep


def _segment_mean(values: Tensor, mask: Tensor) -> Tensor:
    """Per contact run mean of ``values`` (T, L, D) over the run; (T, L, D), zero outside runs."""
    T, L, D = values.shape
    start = mask & torch.cat([torch.ones(1, L, dtype=torch.bool), ~mask[:-1]], dim=0)
    run = torch.cumsum(start.long(), dim=0)
    ids = ((run + torch.arange(L).unsqueeze(0) * (T + 1)) * mask.long()).reshape(-1)
    n = L * (T + 1) + 1
    sums = torch.zeros(n, D, dtype=values.dtype).index_add_(0, ids, values.reshape(-1, D))
    counts = torch.zeros(n, dtype=values.dtype).index_add_(0, ids, torch.ones(T * L, dtype=values.dtype))
    mean = sums / counts.clamp_min(1.0).unsqueeze(-1)
    return mean[ids].reshape(T, L, D) * mask.unsqueeze(-1)


def _blend_offsets(delta: Tensor, mask: Tensor, blend: int) -> Tensor:
    """Spread the contact offsets ``delta`` (T, L, D) (valid where mask) into the
    neighbouring swing frames with a raised-cosine ramp of up to ``blend``
    frames, never more than half of the swing gap, so ramps never overlap."""
    T, L, _ = delta.shape
    if blend <= 0 or T == 0:
        return delta * mask.unsqueeze(-1)
    t = torch.arange(T).unsqueeze(1).expand(T, L)
    prev = torch.cummax(torch.where(mask, t, torch.full_like(t, -1)), dim=0).values
    nxt = torch.flip(torch.cummin(torch.flip(torch.where(mask, t, torch.full_like(t, T)), [0]), dim=0).values, [0])
    gap = (nxt - prev - 1).clamp_min(0)
    width = torch.minimum(torch.full_like(gap, blend), gap // 2).to(delta.dtype)
    # Ends of the take: no partner contact on one side, the whole blend is allowed.
    width = torch.where((prev < 0) | (nxt >= T), torch.full_like(width, float(blend)), width)
    d_prev = (t - prev).to(delta.dtype)
    d_next = (nxt - t).to(delta.dtype)

    def ramp(d: Tensor) -> Tensor:
        w = 0.5 * (1.0 + torch.cos(math.pi * d / (width + 1.0)))
        return torch.where(d <= width, w, torch.zeros_like(w))

    w_prev = torch.where(prev >= 0, ramp(d_prev), torch.zeros_like(d_prev))
    w_next = torch.where(nxt < T, ramp(d_next), torch.zeros_like(d_next))
    idx_prev = prev.clamp(0, T - 1)
    idx_next = nxt.clamp(0, T - 1)
    lidx = torch.arange(L).unsqueeze(0).expand(T, L)
    out = w_prev.unsqueeze(-1) * delta[idx_prev, lidx] + w_next.unsqueeze(-1) * delta[idx_next, lidx]
    return torch.where(mask.unsqueeze(-1), delta, out)


def _horizontal_speed(x: Tensor, fps: float) -> Tensor:
    """Central-difference horizontal speed of (T, L, 3) tracks, (T, L)."""
    if x.shape[0] < 2:
        return torch.zeros(x.shape[:2], dtype=x.dtype)
    v = torch.empty_like(x[..., :2])
    v[1:-1] = (x[2:, :, :2] - x[:-2, :, :2]) * (0.5 * fps)
    v[0] = (x[1, :, :2] - x[0, :, :2]) * fps
    v[-1] = (x[-1, :, :2] - x[-2, :, :2]) * fps
    return v.norm(dim=-1)


def _solve_ik(solve_leg_ik, robot: str, R: Tensor, root_pos: Tensor, targets: Tensor, refine_iters: int):
    """Closed-form IK for every frame; the iterative refinement only where a
    target is out of reach (most are reachable and exact already)."""
    foot_b = torch.einsum("tji,tlj->tli", R, targets - root_pos.unsqueeze(1))
    q, res = solve_leg_ik(robot, foot_b, refine_iters=0)
    if refine_iters > 0:
        bad = (res > 1e-6).any(dim=1)
        if bool(bad.any()):
            q2, res2 = solve_leg_ik(robot, foot_b[bad], initial=q[bad], refine_iters=refine_iters)
            better = (res2 < res[bad]).repeat_interleave(3, dim=1)
            q[bad] = torch.where(better, q2, q[bad])
            res[bad] = torch.minimum(res2, res[bad])
    return q, res


def _joint_acc_rms(q: Tensor, fps: float) -> float:
    if q.shape[0] < 3:
        return 0.0
    acc = (q[2:] - 2 * q[1:-1] + q[:-2]) * (fps * fps)
    return float(acc.pow(2).mean().sqrt())


def _slip(toes: Tensor, contact: Tensor, fps: float) -> tuple[float, float]:
    """Horizontal toe travel while in contact: (mean speed m/s, total distance m).

    Only steps between two consecutive contact frames of the same foot count,
    so the lift-off and touch-down motion of a swing is never included."""
    if toes.shape[0] < 2:
        return 0.0, 0.0
    both = contact[1:] & contact[:-1]
    step = (toes[1:, :, :2] - toes[:-1, :, :2]).norm(dim=-1)
    n = int(both.sum())
    dist = float((step * both).sum())
    return (dist * fps / n if n else 0.0), dist


# ------------------------------------------------------------ main entry
def retarget_take(
    take: KeypointTake,
    robot: str = "aliengo",
    config: RetargetConfig = RetargetConfig(),
) -> tuple[MotionClip, dict[str, Any]]:
    """Retarget one dog take to ``robot``; returns the clip and its quality numbers.

    Quality (all measured on the returned clip by FK):
    ``toe_error_mean_m``/``toe_error_max_m``/``toe_error_p95_m`` (toe vs its
    final target, after pinning), ``toe_error_over_1cm_fraction`` (of all
    toe-frames), ``toe_error_vs_dog_mean_m`` (toe vs the
    scaled dog toe before pinning/ground clamp), ``joint_limit_violations``
    (joint-frames beyond the limits before the final clamp) with
    ``joint_limit_excess_max_rad`` (the largest excess), and after it
    ``joint_limit_violations_after_clamp`` (0 unless the clamp is broken) and
    ``joint_at_limit_fraction`` (joint-frames resting on a limit),
    ``slip_speed_mps`` (mean horizontal toe speed over the contact frames
    detected on the dog's toes) and ``slip_distance_m`` (horizontal travel of
    all feet during those contacts), ``slip_speed_clip_contacts_mps`` (the
    same over :meth:`MotionClip.foot_contact` of the output clip),
    ``penetration_max_m`` (deepest toe sphere bottom below z = 0) and
    ``penetration_frames_fraction`` (frames with any toe > 1 mm below),
    ``contact_fraction``, ``upright_fraction``, ``frames``, ``seconds``,
    ``mean_speed_mps``, plus ``scale``, ``heading_turn_rad``, ``ground_shift_m``.
    """
    get_robot, get_kinematics, solve_leg_ik = _robot_api()
    dims = robot_dimensions(robot)
    spec = dims["spec"]
    kin = get_kinematics(robot)
    fps = float(take.fps)
    p = torch.as_tensor(take.positions, dtype=torch.float64)
    if p.dim() != 3 or p.shape[1:] != (27, 3):
        raise ValueError(f"{take.source or take.name}: positions must be (T, 27, 3), got {tuple(p.shape)}")
    T = p.shape[0]
    if T < 2:
        raise ValueError(f"{take.source or take.name}: a take needs at least 2 frames, got {T}")

    # 1-2. heading, origin, scale
    turn = _heading_turn(p, fps, config)
    s = _scale_of(config, dims)
    p = (p @ _rot_z(turn).T) * s

    # 3. root
    centre, fwd, left = _trunk_axes(p, config)
    centre = _filt(centre, fps, config.root_cutoff_hz, config)
    fwd = _filt(fwd, fps, config.root_cutoff_hz, config)
    left = _filt(left, fps, config.root_cutoff_hz, config)
    R = _orthonormal_frame(fwd, left)                        # (T, 3, 3) body -> world
    origin = torch.tensor([float(centre[0, 0]), float(centre[0, 1]), 0.0], dtype=torch.float64)
    centre = centre - origin
    p = p - origin

    # 4. toe targets: dog leg vectors placed at the robot's leg roots
    leg_root_b = dims["leg_root"].clone()                     # (4, 3)
    side = torch.sign(leg_root_b[:, 1])
    leg_root_b[:, 1] += side * config.toe_lateral_offset
    leg_root_w = centre.unsqueeze(1) + torch.einsum("tij,lj->tli", R, leg_root_b)   # (T, 4, 3)
    limb_idx = [a for a, _ in LEG_KEYPOINTS]
    toe_idx = [b for _, b in LEG_KEYPOINTS]
    targets = leg_root_w + (p[:, toe_idx] - p[:, limb_idx])
    if config.toe_height == "dog":
        targets[..., 2] = p[:, toe_idx, 2]
    elif config.toe_height != "leg":
        raise ValueError(f"RetargetConfig.toe_height must be 'dog' or 'leg', got {config.toe_height!r}")
    targets = _filt(targets, fps, config.toe_cutoff_hz, config)

    # 5. ground
    radius = float(spec.foot_radius)
    lowest = targets[..., 2].min(dim=1).values
    ground = float(torch.quantile(lowest, config.ground_quantile))
    shift = radius - ground
    targets = targets.clone()
    targets[..., 2] += shift
    centre = centre.clone()
    centre[:, 2] += shift
    dog_targets = targets.clone()

    # 6. contacts and pinning
    height = targets[..., 2] - radius
    speed = _horizontal_speed(targets, fps)
    contact = (height < config.contact_height) & (speed < config.contact_speed)
    contact = _contact_runs(contact, config.min_contact_frames)
    if config.pin_contacts and bool(contact.any()):
        pinned = _segment_mean(targets, contact)
        if config.pin_height:
            pinned[..., 2] = torch.where(contact, torch.full_like(pinned[..., 2], radius), pinned[..., 2])
        delta = torch.where(contact.unsqueeze(-1), pinned - targets, torch.zeros_like(targets))
        targets = targets + _blend_offsets(delta, contact, config.blend_frames)
    if config.clamp_ground:
        targets[..., 2] = targets[..., 2].clamp_min(radius)

    # root height offset moves the trunk only; toes stay where they are
    root_pos = centre.clone()
    root_pos[:, 2] += config.root_height_offset

    # 7. IK in the body frame
    q, ik_residual = _solve_ik(solve_leg_ik, robot, R, root_pos, targets, config.ik_refine_iters)
    lifted_frames = 0
    if config.lift_root_to_clear_ground:
        # Where a toe ends below the ground (a leg folded to its limit under a
        # low trunk, or a hip at its abduction limit), raise the trunk by the
        # depth, widened and averaged over +-0.1 s so the root stays smooth,
        # and solve again; two passes.
        quat = rot.from_matrix(R)
        k = max(1, int(round(0.1 * fps)))
        lifted = torch.zeros(T, dtype=torch.bool)
        for _ in range(2):
            toes0 = kin.forward(root_pos, quat, q).foot_pos
            depth = (radius - toes0[..., 2]).clamp_min(0.0).max(dim=1).values   # (T,)
            if not bool((depth > 1e-4).any()):
                break
            lift = torch.nn.functional.max_pool1d(depth.view(1, 1, -1), 2 * k + 1, stride=1, padding=k).view(-1)
            lift = torch.nn.functional.avg_pool1d(
                torch.nn.functional.pad(lift.view(1, 1, -1), (k, k), mode="replicate"), 2 * k + 1, stride=1
            ).view(-1)
            lifted |= lift > 1e-4
            root_pos = root_pos.clone()
            root_pos[:, 2] += lift
            q, ik_residual = _solve_ik(solve_leg_ik, robot, R, root_pos, targets, config.ik_refine_iters)
        lifted_frames = int(lifted.sum())

    # 8. smooth joints, clamp
    if config.joint_cutoff_hz is not None:
        q_smooth = _filt(q, fps, config.joint_cutoff_hz, config)
        if config.smooth_keeps_contacts and bool(contact.any()):
            ones = torch.ones(T, 4, 1, dtype=torch.float64)
            w = _blend_offsets(ones, contact, config.blend_frames)          # (T, 4, 1), 1 in contact
            w = w.expand(T, 4, 3).reshape(T, 12)
            q = w * q + (1.0 - w) * q_smooth
        else:
            q = q_smooth
    lower, upper = spec.lower.to(torch.float64), spec.upper.to(torch.float64)
    # Counted before the clamp: the joint-frames the retarget asked beyond the
    # limits (IK clamps its own solutions; smoothing can overshoot again). After
    # the clamp the clip is within the limits by construction.
    excess = torch.maximum(q - upper, lower - q).clamp_min(0.0)            # (T, 12)
    viol_before = int((excess > 1e-9).sum())
    q = torch.maximum(torch.minimum(q, upper), lower)
    root_quat = rot.make_continuous(rot.from_matrix(R), dim=0)

    clip = MotionClip(
        name=take.name,
        robot=robot,
        fps=fps,
        root_pos=root_pos,
        root_quat=root_quat,
        joint_pos=q,
        source=take.source,
        licence=take.licence,
        meta={
            "take": take.name,
            "retarget": "quadgen.data.retarget",
            "retarget_config": config.to_dict(),
            "scale": s,
            "heading_turn_rad": turn,
            "origin_shift_m": [float(origin[0]), float(origin[1])],
            "ground_shift_m": shift,
            **({"frame_range": list(take.meta["frame_range"])} if "frame_range" in take.meta else {}),
        },
    )

    # quality on the final clip
    toes = kin.forward(clip.root_pos, clip.root_quat, clip.joint_pos).foot_pos
    err = (toes - targets).norm(dim=-1)
    err_dog = (toes - dog_targets).norm(dim=-1)
    viol_after = int(((clip.joint_pos < lower - 1e-9) | (clip.joint_pos > upper + 1e-9)).sum())
    at_limit = ((clip.joint_pos - lower).abs() < 1e-9) | ((clip.joint_pos - upper).abs() < 1e-9)
    slip_speed, slip_dist = _slip(toes, contact, fps)
    depth = (radius - toes[..., 2]).clamp_min(0.0)
    hip_height = 0.5 * (p[:, 16, 2] + p[:, 20, 2]) + shift
    upright = hip_height > config.upright_hip_fraction * s * DOG_HIP_HEIGHT
    v = clip.root_lin_vel_world[:, :2].norm(dim=-1)
    quality: dict[str, Any] = {
        "take": take.name,
        "robot": robot,
        "frames": T,
        "seconds": round((T - 1) / fps, 4),
        "mean_speed_mps": float(v.mean()),
        "toe_error_mean_m": float(err.mean()),
        "toe_error_p95_m": float(torch.quantile(err.reshape(-1), 0.95)),
        "toe_error_max_m": float(err.max()),
        "toe_error_over_1cm_fraction": float((err > 0.01).double().mean()),
        "toe_error_mean_upright_m": float(err[upright].mean()) if bool(upright.any()) else float("nan"),
        "toe_error_vs_dog_mean_m": float(err_dog.mean()),
        "ik_residual_mean_m": float(ik_residual.mean()),
        "joint_acc_rms_rad_s2": float(_joint_acc_rms(clip.joint_pos, fps)),
        "joint_limit_violations": viol_before,
        "joint_limit_excess_max_rad": float(excess.max()),
        "joint_limit_violations_after_clamp": viol_after,
        "joint_at_limit_fraction": float(at_limit.double().mean()),
        "slip_speed_mps": slip_speed,
        "slip_distance_m": slip_dist,
        "slip_speed_clip_contacts_mps": _slip(toes, clip.foot_contact(), fps)[0],
        "penetration_max_m": float(depth.max()),
        "penetration_frames_fraction": float((depth > 1e-3).any(dim=1).double().mean()),
        "contact_fraction": float(contact.double().mean()),
        "upright_fraction": float(upright.double().mean()),
        "root_lifted_frames": lifted_frames,
        "scale": s,
        "heading_turn_rad": turn,
        "ground_shift_m": shift,
        "pin_contacts": config.pin_contacts,
    }
    clip.meta["contact_fraction_per_foot"] = [float(c) for c in contact.double().mean(dim=0)]
    return clip, quality


def retarget_all(
    data_dir: str | os.PathLike[str],
    robot: str = "aliengo",
    config: RetargetConfig = RetargetConfig(),
) -> list[tuple[MotionClip, dict[str, Any]]]:
    """Retarget every take under ``data_dir`` (or its ``ai4animation_dog_keypoints``
    folder); returns (clip, quality) per take, sorted by file name."""
    paths = iter_dog_takes(data_dir)
    if not paths:
        raise FileNotFoundError(f"{data_dir}: no dog_*_joint_pos.txt takes found")
    return [retarget_take(read_dog_keypoints(p), robot, config) for p in paths]


# ----------------------------------------------------------- comparison
def _euler_zyx(q: Tensor) -> Tensor:
    """(yaw, pitch, roll) of R = Rz(yaw) Ry(pitch) Rx(roll), (..., 3)."""
    m = rot.to_matrix(q)
    yaw = torch.atan2(m[..., 1, 0], m[..., 0, 0])
    pitch = torch.asin((-m[..., 2, 0]).clamp(-1.0, 1.0))
    roll = torch.atan2(m[..., 2, 1], m[..., 2, 2])
    return torch.stack([yaw, pitch, roll], dim=-1)


def find_alignment(our_clip: MotionClip, reference: MotionClip) -> tuple[int, float]:
    """Offset into ``our_clip`` where ``reference`` fits best (lowest mean
    absolute joint-angle difference), and that difference; all offsets at once."""
    L = reference.num_frames
    if our_clip.num_frames < L:
        raise ValueError(f"{our_clip.name}: {our_clip.num_frames} frames, shorter than reference {reference.name} ({L})")
    windows = our_clip.joint_pos.unfold(0, L, 1)              # (N, 12, L)
    diff = (windows - reference.joint_pos.T.unsqueeze(0)).abs().mean(dim=(1, 2))
    k = int(diff.argmin())
    return k, float(diff[k])


def compare_with_reference(
    our_clip_a1: MotionClip,
    reference_clip: MotionClip,
    take_frame_range: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Compare a retarget of a take with a public clip cut from the same frames.

    ``our_clip_a1`` is either the retarget of the whole take (then
    ``take_frame_range`` = (start, stop) cuts it) or already cut. Frames are
    paired one to one: the public clips' FrameDuration 0.01677 s is the
    take's 1/60 s rounded up (0.6 %), they were not resampled. Reports the
    mean absolute joint-angle difference per joint and overall (rad), the same
    after removing each joint's mean offset (shape only), root height
    difference, and orientation differences after removing the constant yaw
    offset between the two (the public clips keep their own heading).
    """
    ours = our_clip_a1
    if take_frame_range is not None:
        start, stop = int(take_frame_range[0]), int(take_frame_range[1])
        if ours.num_frames >= stop:
            ours = ours.slice(start, stop)
        elif ours.num_frames != stop - start:
            raise ValueError(
                f"{ours.name}: {ours.num_frames} frames, neither the whole take (>= {stop}) nor the cut {start}-{stop}"
            )
    n = min(ours.num_frames, reference_clip.num_frames)
    qa, qb = ours.joint_pos[:n], reference_clip.joint_pos[:n]
    d = qa - qb
    per_joint = d.abs().mean(dim=0)
    centred = (d - d.mean(dim=0, keepdim=True)).abs().mean(dim=0)
    # orientation: remove the constant yaw offset
    ea, eb = _euler_zyx(ours.root_quat[:n]), _euler_zyx(reference_clip.root_quat[:n])
    dyaw = rot.wrap_angle(eb[:, 0] - ea[:, 0])
    yaw_off = float(torch.atan2(torch.sin(dyaw).mean(), torch.cos(dyaw).mean()))
    turn = rot.yaw_quaternion(torch.full((n,), yaw_off, dtype=torch.float64))
    qa_rot = rot.multiply(turn, ours.root_quat[:n])
    rel = rot.multiply(rot.conjugate(reference_clip.root_quat[:n]), qa_rot)
    angle = rot.to_rotvec(rel).norm(dim=-1)
    e2 = _euler_zyx(qa_rot)
    dh = ours.root_pos[:n, 2] - reference_clip.root_pos[:n, 2]
    va = ours.root_lin_vel_world[:n, :2].norm(dim=-1)
    vb = reference_clip.root_lin_vel_world[:n, :2].norm(dim=-1)
    ca, cb = qa - qa.mean(dim=0), qb - qb.mean(dim=0)
    den = ca.norm(dim=0) * cb.norm(dim=0)
    corr = torch.where(den > 0, (ca * cb).sum(dim=0) / den.clamp_min(1e-300), torch.nan).tolist()
    return {
        "reference": reference_clip.name,
        "take_frame_range": list(take_frame_range) if take_frame_range is not None else None,
        "frames_ours": ours.num_frames,
        "frames_reference": reference_clip.num_frames,
        "frames_compared": n,
        "fps_ours": ours.fps,
        "fps_reference": reference_clip.fps,
        "joint_mae_rad": float(per_joint.mean()),
        "joint_mae_per_joint_rad": {JOINT_LABELS[j]: float(per_joint[j]) for j in range(12)},
        "joint_mean_offset_rad": {JOINT_LABELS[j]: float(d[:, j].mean()) for j in range(12)},
        "joint_mae_offset_removed_rad": float(centred.mean()),
        "joint_correlation": {JOINT_LABELS[j]: corr[j] for j in range(12)},
        "joint_correlation_mean": float(torch.tensor(corr).nanmean()),
        "root_height_mae_m": float(dh.abs().mean()),
        "root_height_bias_m": float(dh.mean()),
        "yaw_offset_rad": yaw_off,
        "orientation_error_mean_rad": float(angle.mean()),
        "orientation_error_max_rad": float(angle.max()),
        "pitch_mae_rad": float((e2[:, 1] - eb[:, 1]).abs().mean()),
        "roll_mae_rad": float(rot.wrap_angle(e2[:, 2] - eb[:, 2]).abs().mean()),
        "yaw_mae_rad": float(rot.wrap_angle(e2[:, 0] - eb[:, 0]).abs().mean()),
        "speed_ratio": float(va.mean() / vb.mean().clamp_min(1e-9)),
    }
