"""Ideal footfall patterns of each gait, and kinematic clips that walk them.

:data:`IDEAL_PATTERNS` gives each raw gait label of :mod:`quadgen.data.gait` its touchdown
phases and duty factor; :func:`ideal_contacts` turns one into a (T, 4) contact array (with
flipped bits on request) and :func:`ideal_clip` into a clip of a robot, with joint angles from
the leg IK. Tests and examples use them as data whose gait is known.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.footfall import FL
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.robots.ik import solve_leg_ik

# (touchdown phase of FR, FL, RR, RL in the stride, duty factor)
IDEAL_PATTERNS: dict[str, tuple[tuple[float, float, float, float], float]] = {
    "trot": ((0.0, 0.5, 0.5, 0.0), 0.55),
    "pace": ((0.0, 0.5, 0.0, 0.5), 0.55),
    "gallop": ((0.55, 0.45, 0.1, 0.0), 0.3),  # transverse gallop, two flight phases
    "bound": ((0.5, 0.5, 0.0, 0.0), 0.3),
    "walk": ((0.75, 0.25, 0.5, 0.0), 0.75),  # lateral sequence RL, FL, RR, FR
    "tripod": ((0.0, 0.0, 0.5, 0.0), 0.65),  # FL held up, the others step
    "stand": ((0.0, 0.0, 0.0, 0.0), 1.0),
}


def ideal_contacts(
    gait: str,
    num_frames: int,
    fps: float,
    stride_hz: float = 2.0,
    flip_prob: float = 0.0,
    generator: torch.Generator | None = None,
) -> Tensor:
    """(T, 4) bool contacts of an ideal gait pattern, with a fraction ``flip_prob`` of bits flipped."""
    offsets, duty = IDEAL_PATTERNS[gait]
    t = torch.arange(num_frames, dtype=torch.float64).unsqueeze(1) / fps
    phase = torch.remainder(t * stride_hz - torch.tensor(offsets, dtype=torch.float64), 1.0)
    c = phase < duty
    if gait == "tripod":
        c[:, FL] = False
    if flip_prob > 0:
        flip = torch.rand(c.shape, generator=generator, dtype=torch.float64) < flip_prob
        c = c ^ flip
    return c


def ideal_clip(
    robot: str,
    gait: str,
    num_frames: int,
    fps: float = 30.0,
    speed: float = 0.8,
    stride_hz: float = 2.0,
    step_height: float = 0.08,
    lift_height: float = 0.12,
    name: str | None = None,
    source: str = "synthetic/ideal",
) -> "MotionClip":
    """A kinematic clip of ``robot`` walking straight along +x with an ideal footfall pattern.

    Stance toes stay fixed on the ground (toe spheres resting on z = 0), swing
    toes follow a cycloid of ``step_height``; the trunk moves at ``speed`` at
    the standing height, level. For ``tripod`` the FL toe is held
    ``lift_height`` up under its shoulder. Joint angles come from the leg IK.
    Used by tests and examples; the frames are not marked synthetic.
    """
    spec = get_robot(robot)
    kin = get_kinematics(robot)
    offsets, duty = IDEAL_PATTERNS[gait]
    if gait == "stand":
        speed = 0.0
    nominal = kin.foot_positions_base(spec.default_joint_pos.to(torch.float64))  # (4, 3)
    t = torch.arange(num_frames, dtype=torch.float64).unsqueeze(1) / fps  # (T, 1)
    off = torch.tensor(offsets, dtype=torch.float64)
    cyc = t * stride_hz - off  # (T, 4) cycles since the first touchdown
    k = torch.floor(cyc)
    phase = cyc - k

    def stance_x(kk: Tensor) -> Tensor:  # world x of the stance of cycle kk
        t_mid = (kk + off + duty / 2.0) / stride_hz
        return speed * t_mid + nominal[:, 0]

    s = ((phase - duty) / (1.0 - duty)).clamp(0.0, 1.0) if duty < 1 else torch.zeros_like(phase)
    in_swing = phase >= duty
    x0, x1 = stance_x(k), stance_x(k + 1)
    ease = s - torch.sin(2 * math.pi * s) / (2 * math.pi)
    x = torch.where(in_swing, x0 + (x1 - x0) * ease, x0)
    z = torch.where(in_swing, step_height * torch.sin(math.pi * s), torch.zeros_like(s)) + spec.foot_radius
    y = nominal[:, 1].expand(num_frames, 4)
    root_x = speed * t[:, 0]
    if gait == "tripod":
        x[:, FL] = root_x + nominal[FL, 0] - 0.04
        z[:, FL] = spec.foot_radius + lift_height
    toes_w = torch.stack([x, y, z], dim=-1)  # (T, 4, 3)
    root_pos = torch.stack(
        [root_x, torch.zeros(num_frames, dtype=torch.float64),
         torch.full((num_frames,), spec.ground_standing_height, dtype=torch.float64)], dim=-1)
    toes_b = toes_w - root_pos.unsqueeze(1)  # level trunk, heading 0
    joint_pos, _ = solve_leg_ik(robot, toes_b, initial=spec.default_joint_pos.to(torch.float64).expand(num_frames, 12))
    quat = torch.zeros(num_frames, 4, dtype=torch.float64)
    quat[:, 0] = 1.0
    return MotionClip(
        name=name or f"ideal_{gait}",
        robot=robot,
        fps=fps,
        root_pos=root_pos,
        root_quat=quat,
        joint_pos=joint_pos,
        source=source,
        licence="synthetic (quadgen)",
        meta={"ideal_gait": gait, "speed": speed, "stride_hz": stride_hz},
    )
