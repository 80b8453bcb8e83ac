"""Synthetic tripod clips: a three-legged wave gait with a swaying trunk, built kinematically.

The paper's tripod keeps the left forefoot (``data.dataset.tripod_lifted_foot``, FL) up and
walks on the other three legs. Real tripod data is one short clip, so the dataset builder adds
clips made here (switch: ``data.augment.enabled``). Each clip walks at one forward speed and one
yaw rate of :class:`~quadgen.data.config.TripodAugmentConfig`; everything is batched over frames.

Method
======
* **Footfall: a wave gait on the three support legs.** A wave gait swings one leg at a time in a
  fixed sequence, each leg on the ground for a duty factor ``beta`` of the cycle; with
  ``beta >= 2/3`` no two of the three legs swing together, and all three are down for
  ``1 - 3 (1 - beta)`` of the cycle (McGhee & Frank, "On the stability properties of quadruped
  creeping gaits", Math. Biosci. 3, 1968, for the wave gaits of quadrupeds and their static
  stability; here the sequence RL -> RR -> FR, the quadruped lateral sequence with FL removed).
  The stride frequency is ``speed / stride_length_m`` (at most ``max_stride_hz``).
* **Feet.** A stance toe stays where it touched down, the toe sphere resting on z = 0: at the
  trunk's nominal pose at mid-stance carrying the leg's nominal trunk-frame point (the standing
  pose's toe; FR moved ``front_foot_inset_m`` toward the midline, so that the support triangle
  FR-RR-RL holds the trunk's centre). A swing toe goes from one stance place to the next on a
  cycloid (horizontal ease ``s - sin(2 pi s) / 2 pi``, height ``step_height_m sin(pi s)``).
  FL is held ``lift_height_m`` above the ground, ``tuck_back_m`` behind its standing place.
* **Trunk: support-polygon body sway.** Static crawl gaits shift the body before a leg lifts so
  that the projected centre of mass stays inside the polygon of the feet that remain
  (McGhee & Frank 1968; the body-sway crawl of Kalakrishnan et al., "Fast, robust quadruped
  locomotion over challenging terrain", ICRA 2010). Per swing of leg ``j`` the sway target is the
  point of the two remaining feet's segment nearest the support triangle's centroid, moved
  ``support_margin_fraction`` of the way back to the centroid; between swings (all three down)
  the target moves to the next one by a smoothstep. The feet's places in the target are their
  trunk-frame positions at that phase of the cycle (stance feet drift rearward at the trunk's
  speed). The target is for the whole-body centre of mass (URDF inertials, held FL included): the
  trunk goes where that puts the centre of mass, the offset measured on a first pass of the clip.
  The sway is capped at ``max_shift_m`` (a swing of FR leaves only the rear feet, whose line is
  out of reach: that short phase is dynamic, as in the paper's "rapid leg alternation").
* The trunk is level at ``ground_standing_height + height_offset_m`` and turns at the yaw rate;
  the joint angles come from the leg IK (:func:`quadgen.robots.ik.solve_leg_ik`), which keeps them
  inside the joint limits; a toe the IK cannot reach within ``max_residual_m`` is an error (the
  config asks for steps the legs cannot make), not a silently shortened step.

Every frame is marked synthetic; ``meta['augmentation']`` records what was made.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.config import TripodAugmentConfig
from quadgen.data.feasibility.com import center_of_mass
from quadgen.robots.ik import solve_leg_ik
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.utils import rotations as rot
from quadgen.vocabulary import FOOT_NAMES

SOURCE = "synthetic/tripod_wave"
#: the support legs' swing order of the wave: the lateral sequence RL, FL, RR, FR without FL
#: (mirrored when the lifted foot is another one)
SWING_ORDER = {"FL": ("RL", "RR", "FR"), "FR": ("RR", "RL", "FL"), "RL": ("FL", "FR", "RR"), "RR": ("FR", "FL", "RL")}


def _smoothstep(x: Tensor) -> Tensor:
    x = x.clamp(0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def trunk_path(t: Tensor, speed: float, yaw_rate: float) -> tuple[Tensor, Tensor]:
    """The trunk's nominal ground path at times ``t`` (...): position (..., 2) and heading (...) rad.

    Constant forward speed and yaw rate from the origin, heading 0: a straight line or a circle arc."""
    heading = yaw_rate * t
    if abs(yaw_rate) < 1e-12:
        xy = torch.stack([speed * t, torch.zeros_like(t)], dim=-1)
    else:
        r = speed / yaw_rate
        xy = torch.stack([r * torch.sin(heading), r * (1.0 - torch.cos(heading))], dim=-1)
    return xy, heading


def _rotate2(heading: Tensor, v: Tensor) -> Tensor:
    c, s = torch.cos(heading), torch.sin(heading)
    return torch.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], dim=-1)


def stride_hz(speed: float, cfg: TripodAugmentConfig) -> float:
    return min(abs(speed) / cfg.stride_length_m, cfg.max_stride_hz)


def nominal_feet(robot: str, cfg: TripodAugmentConfig) -> Tensor:
    """(4, 3) trunk-frame toe points of the tripod stance: the standing pose, the front support foot inset."""
    spec, kin = get_robot(robot), get_kinematics(robot)
    feet = kin.foot_positions_base(spec.default_joint_pos.to(torch.float64)).clone()
    front_support = FOOT_NAMES.index({"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}[cfg.lifted_foot])
    if front_support < 2:  # a front foot held up: the other front foot moves toward the midline
        feet[front_support, 1] -= math.copysign(cfg.front_foot_inset_m, feet[front_support, 1])
    return feet


def touchdown_phases(cfg: TripodAugmentConfig) -> Tensor:
    """(4,) phase of the cycle at which each leg's stance starts (NaN for the lifted leg).

    Leg ``j`` of :data:`SWING_ORDER` swings from phase ``j / 3`` for ``1 - duty_factor``."""
    out = torch.full((4,), math.nan, dtype=torch.float64)
    for j, name in enumerate(SWING_ORDER[cfg.lifted_foot]):
        out[FOOT_NAMES.index(name)] = j / 3.0 + (1.0 - cfg.duty_factor)
    return out


def stance_drift(phase: Tensor, touchdown: float, duty: float, stride_length: float) -> Tensor:
    """Trunk-frame forward offset (...) of a stance toe at cycle ``phase``: +beta L / 2 at touchdown, -beta L / 2 at lift-off.

    Only meaningful where the leg is in stance (progress < 1)."""
    progress = torch.remainder(phase - touchdown, 1.0) / duty
    return stride_length * duty * (0.5 - progress)


def sway_targets(feet: Tensor, cfg: TripodAugmentConfig, stride_length: float, com_offset: Tensor) -> Tensor:
    """(3, 2) heading-frame trunk offsets, one per swing of :data:`SWING_ORDER` (module docstring).

    ``com_offset`` (2,): the centre of mass minus the trunk origin in the heading frame; the trunk
    target is the centre-of-mass target minus it."""
    order = [FOOT_NAMES.index(n) for n in SWING_ORDER[cfg.lifted_foot]]
    touchdown = touchdown_phases(cfg)
    swing = 1.0 - cfg.duty_factor
    targets = []
    for j, leg in enumerate(order):
        mid = torch.tensor(j / 3.0 + swing / 2.0, dtype=torch.float64)
        xy = feet[:, :2].clone()
        for i in order:
            if i != leg:
                xy[i, 0] = xy[i, 0] + stance_drift(mid, float(touchdown[i]), cfg.duty_factor, stride_length)
        centroid = xy[order].mean(0)
        a, b = [xy[i] for i in order if i != leg]
        ab = b - a
        t = ((centroid - a) @ ab / (ab @ ab)).clamp(0.0, 1.0)
        nearest = a + t * ab
        com_target = nearest + cfg.support_margin_fraction * (centroid - nearest)
        shift = com_target - com_offset
        norm = float(shift.norm())
        if norm > cfg.max_shift_m:
            shift = shift * (cfg.max_shift_m / norm)
        targets.append(shift)
    return torch.stack(targets)


def sway_schedule(phase: Tensor, targets: Tensor, duty: float) -> Tensor:
    """(T, 2) trunk offset at cycle ``phase`` (T,): held at a swing's target during the swing, smoothstep to the next between swings."""
    third = torch.remainder(phase, 1.0) * 3.0
    j = torch.floor(third).long().clamp(0, 2)
    u = third - j
    held = 3.0 * (1.0 - duty)  # the swing's share of one third of the cycle
    w = _smoothstep((u - held) / max(1.0 - held, 1e-9)).unsqueeze(-1)
    return (1.0 - w) * targets[j] + w * targets[(j + 1) % 3]


def stance_place(cycle: Tensor, touchdown: float | Tensor, duty: float, hz: float, speed: float, yaw_rate: float,
                 foot_xy: Tensor) -> Tensor:
    """World (x, y) (..., 2) of a leg's stance number ``cycle`` (...): its trunk-frame point ``foot_xy`` (2,)
    carried by the trunk's nominal pose at mid-stance."""
    t_mid = (cycle + touchdown + duty / 2.0) / hz if hz > 0 else torch.zeros_like(cycle)
    xy, heading = trunk_path(t_mid, speed, yaw_rate)
    return xy + _rotate2(heading, foot_xy.expand(cycle.shape + (2,)))


def _toe_world(t: Tensor, cfg: TripodAugmentConfig, speed: float, yaw_rate: float, feet: Tensor,
               radius: float) -> tuple[Tensor, Tensor]:
    """World toe centres (T, 4, 3) of the three support legs (the lifted one: NaN) and their stance mask (T, 4)."""
    hz = stride_hz(speed, cfg)
    duty = cfg.duty_factor
    touchdown = touchdown_phases(cfg)
    lifted = torch.isnan(touchdown)  # (4,): the leg held up has no touchdown
    down = torch.where(lifted, torch.zeros_like(touchdown), touchdown).to(torch.float64)
    cycles = t.unsqueeze(-1) * hz - down  # (T, 4) cycles since each leg's first touchdown
    k = torch.floor(cycles)
    u = cycles - k
    in_stance = u < duty
    s = ((u - duty) / (1.0 - duty)).clamp(0.0, 1.0)
    ease = (s - torch.sin(2 * math.pi * s) / (2 * math.pi)).unsqueeze(-1)
    p0 = stance_place(k, down, duty, hz, speed, yaw_rate, feet[:, :2])
    p1 = stance_place(k + 1, down, duty, hz, speed, yaw_rate, feet[:, :2])
    xy = torch.where(in_stance.unsqueeze(-1), p0, p0 + (p1 - p0) * ease)
    z = torch.where(in_stance, torch.zeros_like(s), cfg.step_height_m * torch.sin(math.pi * s)) + radius
    toes = torch.cat([xy, z.unsqueeze(-1)], dim=-1).masked_fill(lifted.view(1, 4, 1), math.nan)
    stance = in_stance & ~lifted
    return toes, stance


def _build(robot: str, cfg: TripodAugmentConfig, speed: float, yaw_rate: float, fps: float,
           com_offset: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """One pass: root position (T, 3), root quaternion (T, 4), trunk-frame toe targets (T, 4, 3), heading (T,), t (T,)."""
    spec = get_robot(robot)
    T = max(2, int(round(cfg.duration_s * fps)))
    t = torch.arange(T, dtype=torch.float64) / fps
    feet = nominal_feet(robot, cfg)
    hz = stride_hz(speed, cfg)
    stride_length = abs(speed) / hz if hz > 0 else 0.0
    lifted = FOOT_NAMES.index(cfg.lifted_foot)
    toes_w, _ = _toe_world(t, cfg, speed, yaw_rate, feet, spec.foot_radius)
    xy, heading = trunk_path(t, speed, yaw_rate)
    offset = sway_schedule(t * hz, sway_targets(feet, cfg, stride_length, com_offset), cfg.duty_factor)
    height = spec.ground_standing_height + cfg.height_offset_m
    root = torch.cat([xy + _rotate2(heading, offset), torch.full((T, 1), height, dtype=torch.float64)], dim=-1)
    quat = rot.yaw_quaternion(heading)
    toes_b = rot.rotate_inverse(quat.unsqueeze(1).expand(T, 4, 4), toes_w - root.unsqueeze(1))
    held = torch.tensor([feet[lifted, 0] - cfg.tuck_back_m, feet[lifted, 1],
                         spec.foot_radius + cfg.lift_height_m - height], dtype=torch.float64)
    toes_b[:, lifted] = held
    return root, quat, toes_b, heading, t


def synthesize_tripod(robot: str, speed: float, yaw_rate: float, cfg: TripodAugmentConfig | None = None,
                      fps: float = 30.0, name: str | None = None) -> tuple[MotionClip, dict[str, Any]]:
    """A synthetic tripod clip of ``robot`` at ``speed`` m/s and ``yaw_rate`` rad/s; returns (clip, report)."""
    cfg = cfg or TripodAugmentConfig()
    spec, kin = get_robot(robot), get_kinematics(robot)
    lifted = FOOT_NAMES.index(cfg.lifted_foot)
    com_offset = torch.zeros(2, dtype=torch.float64)
    initial = None
    for _ in range(2):  # pass 1 measures the centre of mass's offset from the trunk, pass 2 sways it
        root, quat, toes_b, heading, _t = _build(robot, cfg, speed, yaw_rate, fps, com_offset)
        T = root.shape[0]
        initial = spec.default_joint_pos.to(torch.float64).expand(T, 12) if initial is None else initial
        joint_pos, residual = solve_leg_ik(robot, toes_b, initial=initial)
        com = center_of_mass(kin, root, quat, joint_pos)[:, :2]
        offset_h = _rotate2(-heading, com - root[:, :2])
        com_offset = com_offset + offset_h.mean(0)
        initial = joint_pos
    worst = float(residual.max())
    label = name or f"tripod_wave_v{speed:.2f}_w{yaw_rate:+.2f}"
    if worst > cfg.max_residual_m:
        foot = FOOT_NAMES[int(residual.max(0).values.argmax())]
        raise ValueError(f"data.augment: {label}: the leg IK misses the {foot} toe by {worst:.4f} m "
                         f"(> max_residual_m {cfg.max_residual_m}); shorten stride_length_m or lower the speed")
    clip = MotionClip(name=label, robot=robot, fps=fps, root_pos=root, root_quat=quat, joint_pos=joint_pos,
                      source=SOURCE, licence="synthetic (quadgen)", synthetic=torch.ones(T, dtype=torch.bool))
    hz = stride_hz(speed, cfg)
    report = {
        "type": "synthetic_tripod_wave",
        "clip": label,
        "speed_mps": speed,
        "yaw_rate_radps": yaw_rate,
        "stride_hz": round(hz, 4),
        "duty_factor": cfg.duty_factor,
        "lifted_foot": cfg.lifted_foot,
        "swing_order": list(SWING_ORDER[cfg.lifted_foot]),
        "com_offset_heading_m": [round(float(v), 5) for v in com_offset],
        "ik_residual_max_m": worst,
        "lifted_height_min_m": float(clip.foot_height[:, lifted].min()),
        "config": cfg.to_dict(),
    }
    clip.meta["augmentation"] = report
    return clip, report


def synthetic_tripod_plan(cfg: TripodAugmentConfig) -> list[tuple[str, float, float]]:
    """(split, speed, yaw rate) of every clip to make: the train speeds, then the test speeds, the yaw rates cycled."""
    plan, k = [], 0
    for split, speeds in (("train", cfg.train_speeds), ("test", cfg.test_speeds)):
        for v in speeds:
            plan.append((split, float(v), float(cfg.yaw_rates[k % len(cfg.yaw_rates)])))
            k += 1
    return plan
