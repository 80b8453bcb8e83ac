"""Locomotion metrics of a recorded :class:`~quadgen.metrics.rollout.Rollout`.

Every function takes the rollout's time-major numpy arrays ``(T, N, ...)``
and counts *alive* steps only (a fallen episode stops counting the step it
fell). Falls are reported as their own number (fall rate, with a Wilson
interval per command), never folded into tracking (issue 22: folding them in
made two tracking metrics rank the arms in opposite orders). Tracking and gait
metrics also skip the first ``settle_s`` seconds, while the robot gets from its
initial state into the commanded gait.

Gait fidelity follows Hildebrand's description of a footfall pattern
(Hildebrand 1965, "Symmetrical gaits of horses"; Alexander 1984, "The gaits of
bipedal and quadrupedal animals"): the *duty factor* of each foot (fraction of
the stride it is on the ground) and the *relative phase* of each foot's
touchdown in the stride of a reference foot (here FR). Touchdowns, stride
period and phases are estimated exactly as the motion-data gait labeller does
(:func:`quadgen.data.gait.window_features`; :func:`touchdown_phases` adds
per-foot validity), so a policy and its training clips are measured with
the same ruler.

Footfall similarity. :func:`footfall_similarity` compares two
:class:`GaitPattern` by duty factors and relative phases, not by correlating
the raw 4-foot contact sequences: a policy that trots at 2.2 Hz reproduces a
2.0 Hz trot clip perfectly as a gait, yet its contact sequence decorrelates
from the clip's within a few strides, and a best-circular-shift correlation
needs equal stride periods to mean anything. Duty factors and phases are
invariant to stride frequency and to the start time, and they are what
defines trot (diagonal pairs in phase), pace (lateral pairs in phase), gallop
and tripod. The score is ``1 - (mean |duty - duty_ref| + mean phase distance
/ 0.5) / 2`` in [0, 1]: each term is in [0, 1] (phase distance is circular,
at most half a stride); a foot that never lands (tripod's lifted leg) has no
phase, which matches only another foot that never lands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import torch

from quadgen.data.clip import MotionClip
from quadgen.data.gait import FOOT_NAMES, clip_contacts, smooth_contacts
from quadgen.metrics.rollout import Rollout
from quadgen.metrics.thresholds import wilson_interval
from quadgen.robots.spec import RobotSpec, get_robot

#: Leg pairs whose phase lag is reported: (name, ((a, b), (c, d))), lag = mean circular distance.
PAIRS = {
    "diagonal": ((0, 3), (1, 2)),  # FR-RL, FL-RR
    "lateral": ((0, 2), (1, 3)),  # FR-RR, FL-RL
    "girdle": ((0, 1), (2, 3)),  # FR-FL, RR-RL
}


@dataclass
class LocomotionMetricsConfig:
    """Settings of :func:`locomotion_metrics`."""

    #: Tracking and gait metrics ignore the first settle_s seconds of every episode.
    settle_s: float = 1.0
    #: A step violates the torque limit when some |tau| >= limit - torque_limit_eps (N m).
    torque_limit_eps: float = 0.05
    #: A step violates a joint limit when some angle is more than joint_limit_eps (rad) outside it.
    joint_limit_eps: float = 1e-3
    #: Rollout contacts get the running-majority filter of this length (s) before the footfall
    #: pattern, as the reference clips' contacts do (:func:`reference_gait_pattern`).
    contact_smooth_s: float = 0.05
    #: A foot of the reference pattern with a duty factor below this is the gait's raised foot
    #: (tripod's FL); the rollout's contact fraction of that foot is reported.
    raised_foot_duty: float = 0.05

    def __post_init__(self) -> None:
        if self.settle_s < 0 or self.torque_limit_eps < 0 or self.joint_limit_eps < 0 or self.contact_smooth_s < 0:
            raise ValueError("LocomotionMetricsConfig: settle_s, torque_limit_eps, joint_limit_eps and "
                             "contact_smooth_s must be >= 0")


@dataclass
class GaitPattern:
    """A footfall pattern: per foot (FR, FL, RR, RL) duty factor and touchdown
    phase in FR's stride (FR = 0; nan for a foot that never lands), and the
    stride period (s, nan if undefined)."""

    duty: np.ndarray  # (4,)
    phase: np.ndarray  # (4,)
    period_s: float

    def as_dict(self, prefix: str = "gait_") -> dict[str, float]:
        out = {f"{prefix}duty_{n}": float(d) for n, d in zip(FOOT_NAMES, self.duty)}
        out.update({f"{prefix}phase_{n}": float(p) for n, p in zip(FOOT_NAMES[1:], self.phase[1:])})
        out.update({f"{prefix}lag_{k}": pair_lag(self.phase, k) for k in PAIRS})
        out[f"{prefix}period_s"] = float(self.period_s)
        return out


# ----------------------------------------------------------------- masks
def valid_mask(rollout: Rollout, settle_s: float = 0.0) -> np.ndarray:
    """(T, N) bool: alive and at least ``settle_s`` into the episode."""
    alive = np.asarray(rollout.alive, dtype=bool)
    return alive & (np.asarray(rollout.time) >= settle_s - 1e-9)[:, None]


def _masked_mean(x: np.ndarray, mask: np.ndarray) -> float:
    n = int(mask.sum())
    return float(x[mask].sum() / n) if n else math.nan


# --------------------------------------------------------------- tracking
def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) by unit quaternions (..., 4) w, x, y, z (numpy)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def heading_frame_velocity(rollout: Rollout) -> tuple[np.ndarray, np.ndarray]:
    """(T, N, 2) base linear velocity in the heading frame (yaw-only, level) and
    (T, N) yaw rate (world z angular velocity): the quantities the command names."""
    q = np.asarray(rollout.base_quat_w, dtype=np.float64)
    v_w = _quat_rotate(q, np.asarray(rollout.base_lin_vel_b, dtype=np.float64))
    w_w = _quat_rotate(q, np.asarray(rollout.base_ang_vel_b, dtype=np.float64))
    fwd = _quat_rotate(q, np.broadcast_to(np.array([1.0, 0.0, 0.0]), q.shape[:-1] + (3,)))
    yaw = np.arctan2(fwd[..., 1], fwd[..., 0])
    c, s = np.cos(yaw), np.sin(yaw)
    vx = c * v_w[..., 0] + s * v_w[..., 1]
    vy = -s * v_w[..., 0] + c * v_w[..., 1]
    return np.stack([vx, vy], axis=-1), w_w[..., 2]


def tracking_rmse(rollout: Rollout, settle_s: float = 1.0) -> dict[str, float]:
    """RMSE of vx, vy (m/s, heading frame) and yaw rate (rad/s) against the command,
    pooled over the alive, settled steps of every episode (nan if there are none)."""
    mask = valid_mask(rollout, settle_s)
    v_xy, yaw_rate = heading_frame_velocity(rollout)
    cmd = np.asarray(rollout.command, dtype=np.float64)
    err = {"vx": v_xy[..., 0] - cmd[..., 0], "vy": v_xy[..., 1] - cmd[..., 1], "yaw_rate": yaw_rate - cmd[..., 2]}
    return {f"track_rmse_{k}": math.sqrt(_masked_mean(e ** 2, mask)) if mask.any() else math.nan
            for k, e in err.items()}


def per_command_tracking(rollout: Rollout, settle_s: float = 1.0, alpha: float = 0.05) -> list[dict[str, float]]:
    """One row per distinct commanded vx (episodes grouped by their first command), sorted by the command.

    The project's one tracking metric, ``rmse_vx``: the heading-frame vx RMSE against the command over
    the living, settled steps of the command's episodes (as :func:`tracking_rmse`, per command), with
    ``mean_vx`` over the same steps. Falls are their own number, not folded in: ``falls`` of
    ``episodes``, ``fall_rate`` and its Wilson interval ``fall_lo``..``fall_hi`` at ``1 - alpha``.
    """
    cmd = np.asarray(rollout.command, dtype=np.float64)[0, :, 0]  # (N,)
    alive = np.asarray(rollout.alive, dtype=bool)
    mask = valid_mask(rollout, settle_s)
    vx = heading_frame_velocity(rollout)[0][..., 0]
    err2 = (vx - np.asarray(rollout.command, dtype=np.float64)[..., 0]) ** 2
    values, group = np.unique(np.round(cmd, 6), return_inverse=True)
    fell = ~alive[-1]
    rows = []
    for c in range(values.size):
        members = group == c
        m = mask[:, members]
        n, episodes, falls = int(m.sum()), int(members.sum()), int(fell[members].sum())
        lo, hi = wilson_interval(falls, episodes, alpha)
        rows.append({"command_vx": float(values[c]), "episodes": float(episodes), "falls": float(falls),
                     "fall_rate": falls / episodes, "fall_lo": lo, "fall_hi": hi,
                     "mean_vx": float(vx[:, members][m].mean()) if n else math.nan,
                     "rmse_vx": float(np.sqrt(err2[:, members][m].mean())) if n else math.nan})
    return rows


def tracking_slope(rows: list[dict[str, float]]) -> float:
    """Least-squares slope of achieved (``mean_vx``, living steps) against commanded vx over the rows:
    1 follows the command, 0 ignores it; nan with fewer than two distinct commands."""
    x = np.array([r["command_vx"] for r in rows], dtype=np.float64)
    y = np.array([r["mean_vx"] for r in rows], dtype=np.float64)
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2 or np.ptp(x) == 0:
        return math.nan
    xc = x - x.mean()
    return float((xc * (y - y.mean())).sum() / (xc ** 2).sum())


def tracking_summary(rollout: Rollout, settle_s: float = 1.0) -> dict[str, float]:
    """Flat tracking metrics of a command sweep: the slope of mean vx over the commands and the worst
    per-command vx RMSE (:func:`per_command_tracking`; the pooled one is :func:`tracking_rmse`'s)."""
    rows = per_command_tracking(rollout, settle_s)
    worst = [r["rmse_vx"] for r in rows if math.isfinite(r["rmse_vx"])]
    return {"track_vx_slope": tracking_slope(rows), "track_vx_worst_rmse": max(worst) if worst else math.nan}


# --------------------------------------------------------------- survival
def survival(rollout: Rollout) -> dict[str, float]:
    """Mean survival time (s, alive steps x policy dt) and fall rate (fraction of
    episodes not alive at their last step)."""
    alive = np.asarray(rollout.alive, dtype=bool)
    return {
        "survival_time_s": float(alive.sum(axis=0).mean() * rollout.policy_dt),
        "fall_rate": float((~alive[-1]).mean()),
    }


def back_in_gait(rollout: Rollout, own_gait: GaitPattern | None, window_s: float, min_height: float,
                 min_similarity: float, smooth_s: float = 0.05) -> np.ndarray:
    """(N,) bool: each episode ends on its feet and in its gait, whatever its speed.

    Judged over the last ``window_s`` seconds: the episode never fell, its trunk stayed at least
    ``min_height`` (m) above the ground, and the footfall pattern of those steps is at least
    ``min_similarity`` like ``own_gait`` (:func:`footfall_similarity`; the policy's unperturbed
    pattern, so a policy is judged against the gait it walks, not against the data's). The speed
    offset is not part of it: a robot pushed sideways that walks on at another speed has recovered.
    """
    alive = np.asarray(rollout.alive, dtype=bool)
    T = alive.shape[0]
    w = min(T, max(1, int(round(window_s / rollout.policy_dt))))
    last = slice(T - w, T)
    ok = alive[-1] & (np.asarray(rollout.base_pos_w)[last, :, 2] >= min_height).all(axis=0)
    if own_gait is None:
        return ok
    contacts = smooth_rollout_contacts(rollout.foot_contact, rollout.policy_dt, smooth_s)[last]
    for i in np.flatnonzero(ok):
        pattern = gait_pattern(contacts[:, i], None, rollout.policy_dt)
        similarity = footfall_similarity(pattern, own_gait)
        ok[i] = math.isfinite(similarity) and similarity >= min_similarity
    return ok


# ------------------------------------------------------------------- gait
def smooth_rollout_contacts(contacts: np.ndarray, dt: float, smooth_s: float = 0.05) -> np.ndarray:
    """(T, N, 4) contacts with the running majority of ``smooth_s`` seconds that
    :func:`reference_gait_pattern` applies to the clips (same window in seconds, odd frames)."""
    c = torch.as_tensor(np.asarray(contacts), dtype=torch.bool)
    frames = int(round(smooth_s / dt))
    frames = frames + 1 - frames % 2 if frames > 1 else 1
    T, N, F = c.shape
    return smooth_contacts(c.reshape(T, N * F), frames).reshape(T, N, F).numpy()


def raised_foot_contact_fraction(rollout: Rollout, reference: GaitPattern, settle_s: float = 1.0,
                                 max_duty: float = 0.05, smooth_s: float = 0.05) -> float:
    """Contact fraction (alive settled steps, smoothed contacts) of the feet the reference holds up
    (duty factor < ``max_duty``: tripod's FL); nan when the reference has no raised foot."""
    raised = np.asarray(reference.duty) < max_duty
    if not raised.any():
        return math.nan
    mask = valid_mask(rollout, settle_s)
    c = smooth_rollout_contacts(rollout.foot_contact, rollout.policy_dt, smooth_s)[..., raised]
    return _masked_mean(c.mean(axis=-1), mask)


def gait_pattern(contacts: np.ndarray | torch.Tensor, mask: np.ndarray | torch.Tensor | None, dt: float) -> GaitPattern:
    """Footfall pattern of contacts (T, N, 4) (or (T, 4)) over the steps where ``mask`` (T, N) holds.

    Duty factors pool every valid step. Touchdowns, stride period and phases
    come from :func:`touchdown_phases` with each episode as one window and
    ``mask`` as its valid frames; per-episode phases are combined by a circular mean, periods
    by a mean, over the episodes where they are defined.
    """
    c = torch.as_tensor(np.asarray(contacts), dtype=torch.bool)
    if c.dim() == 2:
        c = c.unsqueeze(1)
    if c.dim() != 3 or c.shape[-1] != 4:
        raise ValueError(f"gait_pattern: contacts must be (T, N, 4) or (T, 4), got {tuple(c.shape)}")
    m = torch.ones(c.shape[:2], dtype=torch.bool) if mask is None else torch.as_tensor(np.asarray(mask), dtype=torch.bool)
    if m.shape != c.shape[:2]:
        raise ValueError(f"gait_pattern: mask shape {tuple(m.shape)} does not match contacts {tuple(c.shape[:2])}")
    n_valid = m.sum().item()
    if n_valid == 0:
        return GaitPattern(np.full(4, math.nan), np.full(4, math.nan), math.nan)
    duty = ((c & m.unsqueeze(-1)).sum(dim=(0, 1)).double() / n_valid).numpy()
    per_episode, period_frames = touchdown_phases(c.transpose(0, 1), m.transpose(0, 1))  # (N, 4), (N,)
    defined = torch.isfinite(per_episode)
    angle = 2 * math.pi * torch.nan_to_num(per_episode)
    cs = torch.where(defined, torch.cos(angle), torch.zeros((), dtype=angle.dtype)).sum(0)
    sn = torch.where(defined, torch.sin(angle), torch.zeros((), dtype=angle.dtype)).sum(0)
    phase = torch.remainder(torch.atan2(sn, cs) / (2 * math.pi), 1.0)
    phase = torch.where(defined.any(0), phase, torch.full_like(phase, math.nan)).numpy()
    ok = torch.isfinite(period_frames)
    period = float(period_frames[ok].mean() * dt) if ok.any() else math.nan
    return GaitPattern(duty=duty, phase=phase, period_s=period)


def touchdown_phases(windows: torch.Tensor, valid: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Touchdown phase of each foot in FR's stride for contact windows (W, L, 4) bool.

    ``valid`` (W, L): frames that count; a touchdown needs its frame and the
    one before to be valid (the first settled frame or a fall is no touchdown).

    The quantities of :func:`quadgen.data.gait.window_features` (touchdown =
    contact onset; stride period = mean interval between successive
    touchdowns of the same foot; phase of foot k = circular mean over FR's
    touchdowns of -(frames since k last landed) / period), but defined per
    foot: a foot that never lands (a tripod's lifted leg) gets nan without
    taking the other feet's phases with it. A window in which no foot lands
    twice (a one-stride looped clip) is taken as one stride. Returns (phase (W, 4), FR = 0,
    nan where undefined; period in frames (W,), nan where undefined).
    """
    W, L, _ = windows.shape
    onset = torch.zeros_like(windows)
    onset[:, 1:] = windows[:, 1:] & ~windows[:, :-1]
    if valid is not None:
        onset[:, 1:] &= (valid[:, 1:] & valid[:, :-1]).unsqueeze(-1)
    idx = torch.arange(L).view(1, L, 1).expand(W, L, 4)
    last_on = torch.cummax(torch.where(onset, idx, torch.full_like(idx, -1)), dim=1).values  # (W, L, 4)
    prev_on = torch.cat([torch.full_like(last_on[:, :1], -1), last_on[:, :-1]], dim=1)
    repeat = onset & (prev_on >= 0)
    zero = torch.zeros((), dtype=torch.float64)
    intervals = torch.where(repeat, (idx - prev_on).to(torch.float64), zero).sum(dim=(1, 2))
    count = repeat.sum(dim=(1, 2))
    # a window with no foot landing twice (a one-stride looped clip) is taken as one stride
    frames = torch.full((W,), float(L), dtype=torch.float64) if valid is None else valid.sum(1).to(torch.float64)
    one_stride = torch.where(onset.any(dim=(1, 2)), frames, torch.full_like(frames, math.nan))
    period = torch.where(count > 0, intervals / count.clamp_min(1), one_stride)
    ref = onset[..., 0].unsqueeze(-1) & (last_on >= 0)  # (W, L, 4): an FR touchdown after foot k landed
    angle = 2 * math.pi * (idx - last_on).to(torch.float64) / period.view(W, 1, 1)
    cs = torch.where(ref, torch.cos(angle), zero).sum(1)
    sn = torch.where(ref, torch.sin(angle), zero).sum(1)
    phase = torch.remainder(-torch.atan2(sn, cs) / (2 * math.pi), 1.0)
    has = (ref.sum(1) > 0) & torch.isfinite(period).unsqueeze(1)
    return torch.where(has, phase, torch.full_like(phase, math.nan)), period


def circular_distance(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Distance of phases (in strides) on the circle, in [0, 0.5]."""
    d = np.remainder(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), 1.0)
    return np.minimum(d, 1.0 - d)


def pair_lag(phase: np.ndarray, pair: str) -> float:
    """Mean circular phase lag (strides, 0..0.5) of the two leg pairs of ``pair``
    (diagonal, lateral or girdle); nan when a foot of them has no phase.
    Trot: diagonal 0, lateral 0.5; pace: lateral 0, diagonal 0.5."""
    (a, b), (c, d) = PAIRS[pair]
    return float(np.mean([circular_distance(phase[a], phase[b]), circular_distance(phase[c], phase[d])]))


def footfall_similarity(pattern: GaitPattern, reference: GaitPattern) -> float:
    """Similarity in [0, 1] of two footfall patterns (module docstring); nan if undefined."""
    if not (np.isfinite(pattern.duty).all() and np.isfinite(reference.duty).all()):
        return math.nan
    duty_term = float(np.abs(pattern.duty - reference.duty).mean())
    p, r = pattern.phase, reference.phase
    both = np.isfinite(p) & np.isfinite(r)
    neither = ~np.isfinite(p) & ~np.isfinite(r)
    dist = np.where(both, circular_distance(np.nan_to_num(p), np.nan_to_num(r)), np.where(neither, 0.0, 0.5))
    phase_term = float(dist.mean() / 0.5)
    return float(np.clip(1.0 - 0.5 * (duty_term + phase_term), 0.0, 1.0))


def reference_gait_pattern(clips: Iterable["MotionClip"] | "MotionClip", smooth_s: float = 0.05) -> GaitPattern:
    """Footfall pattern of motion clips (contacts from :func:`quadgen.data.gait.clip_contacts`,
    cleaned by the labeller's running majority filter of ``smooth_s``).

    Clips are weighted by their length: duty factors pool all frames, phases
    are the circular mean over clips weighted by frame count, the period the
    weighted mean.
    """
    clips = [clips] if isinstance(clips, MotionClip) else list(clips)
    if not clips:
        raise ValueError("reference_gait_pattern: no clips given")
    duty_sum, weight = np.zeros(4), 0.0
    cs, sn, defined = np.zeros(4), np.zeros(4), np.zeros(4, dtype=bool)
    periods: list[tuple[float, float]] = []
    for clip in clips:
        frames = int(round(smooth_s * clip.fps))
        frames = frames + 1 - frames % 2 if frames > 1 else 1
        contacts = smooth_contacts(clip_contacts(clip), frames).numpy()
        pat = gait_pattern(contacts, None, clip.dt)
        w = float(clip.num_frames)
        duty_sum += w * pat.duty
        weight += w
        ok = np.isfinite(pat.phase)
        cs[ok] += w * np.cos(2 * math.pi * pat.phase[ok])
        sn[ok] += w * np.sin(2 * math.pi * pat.phase[ok])
        defined |= ok
        if math.isfinite(pat.period_s):
            periods.append((w, pat.period_s))
    phase = np.where(defined, np.remainder(np.arctan2(sn, cs) / (2 * math.pi), 1.0), math.nan)
    period = sum(w * p for w, p in periods) / sum(w for w, _ in periods) if periods else math.nan
    return GaitPattern(duty=duty_sum / weight, phase=phase, period_s=float(period))


def swing_durations(contacts: np.ndarray | torch.Tensor) -> np.ndarray:
    """Durations (frames) of the completed swings in contacts (T, 4) bool: each touchdown
    minus the lift-off of the same foot before it (a swing cut off by either end is left out)."""
    c = torch.as_tensor(np.asarray(contacts), dtype=torch.bool)
    T = c.shape[0]
    lift = torch.zeros_like(c)
    lift[1:] = c[:-1] & ~c[1:]
    down = torch.zeros_like(c)
    down[1:] = ~c[:-1] & c[1:]
    idx = torch.arange(T).view(T, 1).expand_as(c)
    last_lift = torch.cummax(torch.where(lift, idx, torch.full_like(idx, -1)), dim=0).values
    done = down & (last_lift >= 0)
    return (idx - last_lift)[done].numpy()


def mean_swing_time(clips: Iterable["MotionClip"], smooth_s: float = 0.05) -> float:
    """Mean duration (s) of the completed swings of the clips' feet (contacts cleaned as
    :func:`reference_gait_pattern` cleans them); nan when no foot completes a swing.
    The gait's own ``feet_air_time`` target: a 0.5 s target (legged_gym's) asks a
    0.25 s trot swing to stay up twice as long."""
    total, count = 0.0, 0
    for clip in clips:
        frames = int(round(smooth_s * clip.fps))
        frames = frames + 1 - frames % 2 if frames > 1 else 1
        d = swing_durations(smooth_contacts(clip_contacts(clip), frames))
        total += float(d.sum()) / clip.fps
        count += int(d.size)
    return total / count if count else math.nan


# --------------------------------------------------------- effort, limits
def effort(rollout: Rollout) -> dict[str, float]:
    """Mean |tau| over joints (N m), mean total mechanical power sum_j |tau_j qdot_j|
    (W = J/s: the energy sum |tau qdot| dt per second of walking), alive steps."""
    alive = np.asarray(rollout.alive, dtype=bool)
    tau = np.asarray(rollout.joint_torque, dtype=np.float64)
    qd = np.asarray(rollout.joint_vel, dtype=np.float64)
    return {
        "torque_mean_abs": _masked_mean(np.abs(tau).mean(axis=-1), alive),
        "power_mean_W": _masked_mean(np.abs(tau * qd).sum(axis=-1), alive),
    }


def joint_limit_violation_rate(rollout: Rollout, spec: RobotSpec, eps: float = 1e-3) -> float:
    """Fraction of alive steps where some joint is more than ``eps`` outside the spec's limits."""
    q = np.asarray(rollout.joint_pos, dtype=np.float64)
    lo, hi = spec.lower.numpy(), spec.upper.numpy()
    out = ((q < lo - eps) | (q > hi + eps)).any(axis=-1)
    return _masked_mean(out.astype(np.float64), np.asarray(rollout.alive, dtype=bool))


def torque_limit_violation_rate(rollout: Rollout, spec: RobotSpec, eps: float = 0.05) -> float:
    """Fraction of alive steps where some |tau| >= torque limit - ``eps`` (saturated actuator)."""
    tau = np.abs(np.asarray(rollout.joint_torque, dtype=np.float64))
    sat = (tau >= spec.torque_limit.numpy() - eps).any(axis=-1)
    return _masked_mean(sat.astype(np.float64), np.asarray(rollout.alive, dtype=bool))


# ------------------------------------------------------------------- all
def locomotion_metrics(rollout: Rollout, reference_pattern: GaitPattern | None = None,
                       spec: RobotSpec | None = None,
                       cfg: LocomotionMetricsConfig | None = None) -> dict[str, float]:
    """Every metric of this module as a flat ``{name: float}`` (valid MLflow metric names).

    ``spec`` defaults to the robot named in ``rollout.meta['robot']`` (AlienGo).
    ``footfall_similarity`` is included when a ``reference_pattern`` is given.
    """
    cfg = cfg or LocomotionMetricsConfig()
    spec = spec or get_robot(rollout.meta.get("robot", "aliengo"))
    out: dict[str, float] = {}
    out.update(tracking_rmse(rollout, cfg.settle_s))
    out.update(tracking_summary(rollout, cfg.settle_s))
    out.update(survival(rollout))
    contacts = smooth_rollout_contacts(rollout.foot_contact, rollout.policy_dt, cfg.contact_smooth_s)
    pattern = gait_pattern(contacts, valid_mask(rollout, cfg.settle_s), rollout.policy_dt)
    out.update(pattern.as_dict())
    if reference_pattern is not None:
        out["footfall_similarity"] = footfall_similarity(pattern, reference_pattern)
        raised = raised_foot_contact_fraction(rollout, reference_pattern, cfg.settle_s, cfg.raised_foot_duty,
                                              cfg.contact_smooth_s)
        if math.isfinite(raised):
            out["raised_foot_contact_fraction"] = raised
    out.update(effort(rollout))
    out["joint_limit_violation_rate"] = joint_limit_violation_rate(rollout, spec, cfg.joint_limit_eps)
    out["torque_limit_violation_rate"] = torque_limit_violation_rate(rollout, spec, cfg.torque_limit_eps)
    return out


def pattern_from_values(duty: Sequence[float], phase: Sequence[float], period_s: float = math.nan) -> GaitPattern:
    """A :class:`GaitPattern` from plain numbers (phase of FR first, 0)."""
    return GaitPattern(np.asarray(duty, dtype=np.float64), np.asarray(phase, dtype=np.float64), float(period_s))
