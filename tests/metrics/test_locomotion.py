"""Locomotion metrics on hand-made rollouts whose answers are known exactly, and on real clips."""

import math

import numpy as np
import pytest

from quadgen.metrics.rollout import Rollout
from quadgen.metrics.locomotion import (
    LocomotionMetricsConfig,
    footfall_similarity,
    gait_pattern,
    locomotion_metrics,
    pair_lag,
    pattern_from_values,
    reference_gait_pattern,
    tracking_rmse,
)
from quadgen.robots.spec import get_robot

DT = 0.02
STRIDE = 40  # frames per stride (0.8 s): every phase below is a whole number of frames


def make_rollout(T=200, N=2, command=(0.5, 0.0, 0.0)) -> Rollout:
    spec = get_robot("aliengo")
    z = lambda *s: np.zeros((T, N) + s, dtype=np.float32)  # noqa: E731
    quat = z(4)
    quat[..., 0] = 1.0
    q = np.broadcast_to(spec.default_joint_pos.numpy().astype(np.float32), (T, N, 12)).copy()
    cmd = np.broadcast_to(np.asarray(command, dtype=np.float32), (T, N, 3)).copy()
    return Rollout(
        time=np.arange(1, T + 1) * DT, command=cmd, base_pos_w=z(3), base_quat_w=quat, base_lin_vel_b=z(3),
        base_ang_vel_b=z(3), joint_pos=q, joint_vel=z(12), joint_torque=z(12), joint_target=q.copy(),
        foot_contact=np.zeros((T, N, 4), dtype=bool), alive=np.ones((T, N), dtype=bool),
        meta={"policy_dt": DT, "robot": "aliengo"},
    )


def pattern_contacts(T, offsets, duty, shift=0):
    """(T, 4) contacts: foot k on the ground while ((t - shift) / STRIDE - offset_k) mod 1 < duty."""
    t = (np.arange(T)[:, None] - shift) / STRIDE
    return np.remainder(t - np.asarray(offsets)[None, :], 1.0) < duty


TROT = ((0.0, 0.5, 0.5, 0.0), 0.5)
PACE = ((0.0, 0.5, 0.0, 0.5), 0.5)


def test_perfect_trot_duty_and_lags():
    r = make_rollout(T=240, N=3)
    for n in range(3):  # three episodes, started at different points of the stride
        r.foot_contact[:, n] = pattern_contacts(240, *TROT, shift=7 * n)
    m = locomotion_metrics(r, cfg=LocomotionMetricsConfig(settle_s=0.0))
    print({k: v for k, v in m.items() if k.startswith("gait")})
    for foot in ("FR", "FL", "RR", "RL"):
        assert m[f"gait_duty_{foot}"] == pytest.approx(0.5, abs=0.01)
    assert m["gait_lag_diagonal"] == pytest.approx(0.0, abs=1e-9)
    assert m["gait_lag_lateral"] == pytest.approx(0.5, abs=1e-9)
    assert m["gait_phase_FL"] == pytest.approx(0.5, abs=1e-9)
    assert m["gait_phase_RL"] == pytest.approx(0.0, abs=1e-9) or m["gait_phase_RL"] == pytest.approx(1.0, abs=1e-9)
    assert m["gait_period_s"] == pytest.approx(STRIDE * DT)


def test_pace_and_walk_lags():
    c = pattern_contacts(240, *PACE)
    p = gait_pattern(c, None, DT)
    assert pair_lag(p.phase, "lateral") == pytest.approx(0.0, abs=1e-9)
    assert pair_lag(p.phase, "diagonal") == pytest.approx(0.5, abs=1e-9)
    walk = gait_pattern(pattern_contacts(240, (0.0, 0.5, 0.75, 0.25), 0.75), None, DT)
    assert walk.phase[1:] == pytest.approx([0.5, 0.75, 0.25], abs=1e-9)
    assert walk.duty == pytest.approx([0.75] * 4, abs=0.01)


def test_footfall_similarity():
    trot = gait_pattern(pattern_contacts(240, *TROT), None, DT)
    trot_fast = gait_pattern(pattern_contacts(240, (0.0, 0.5, 0.5, 0.0), 0.5, shift=13), None, DT)
    pace = gait_pattern(pattern_contacts(240, *PACE), None, DT)
    assert footfall_similarity(trot, trot) == pytest.approx(1.0)
    assert footfall_similarity(trot_fast, trot) == pytest.approx(1.0, abs=0.01)  # start time does not matter
    # two of four phases half a stride off, equal duty: 1 - (0 + 0.5) / 2
    assert footfall_similarity(pace, trot) == pytest.approx(0.75, abs=0.01)
    standing = pattern_from_values([1.0] * 4, [math.nan] * 4)
    assert 0.0 <= footfall_similarity(standing, trot) < 0.75


def test_tripod_lifted_foot_has_no_phase():
    c = pattern_contacts(240, (0.0, 0.0, 1 / 3, 2 / 3), 0.6)
    c[:, 1] = False  # FL held up
    p = gait_pattern(c, None, DT)
    assert p.duty[1] == 0.0
    assert math.isnan(p.phase[1])
    assert p.phase[[0, 2, 3]] == pytest.approx([0.0, 1 / 3, 2 / 3], abs=0.03)
    assert footfall_similarity(p, p) == pytest.approx(1.0)
    trot = gait_pattern(pattern_contacts(240, *TROT), None, DT)
    assert footfall_similarity(p, trot) < 0.8


def test_tracking_rmse_of_known_offsets_in_the_heading_frame():
    r = make_rollout(T=100, N=2, command=(0.5, 0.1, 0.2))
    # episode 1 heads along +y (yaw 90 deg): body-frame velocities are heading-frame ones
    r.base_quat_w[:, 1] = [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]
    r.base_lin_vel_b[..., 0] = 0.5 + 0.1
    r.base_lin_vel_b[..., 1] = 0.1 - 0.2
    r.base_ang_vel_b[..., 2] = 0.2 + 0.3
    # the first 0.5 s are ignored: make them wildly wrong
    r.base_lin_vel_b[:25, :, 0] = 10.0
    out = tracking_rmse(r, settle_s=0.5 + 1e-6 + DT)
    assert out["track_rmse_vx"] == pytest.approx(0.1, abs=1e-5)
    assert out["track_rmse_vy"] == pytest.approx(0.2, abs=1e-5)
    assert out["track_rmse_yaw_rate"] == pytest.approx(0.3, abs=1e-5)
    assert tracking_rmse(r, settle_s=0.0)["track_rmse_vx"] > 1.0


def test_fall_rate_and_survival_from_alive_masks():
    r = make_rollout(T=100, N=4)
    r.alive[10:, 1] = False
    r.alive[30:, 3] = False
    r.base_lin_vel_b[:, 1, 0] = 100.0  # a fallen episode's later steps must not count ...
    r.base_lin_vel_b[:10, 1, 0] = 0.5  # ... while it was alive it tracked perfectly
    m = locomotion_metrics(r, cfg=LocomotionMetricsConfig(settle_s=0.0))
    assert m["fall_rate"] == pytest.approx(0.5)
    assert m["survival_time_s"] == pytest.approx((100 + 10 + 100 + 30) / 4 * DT)
    # 230 counted steps stand still (error 0.5), episode 1's 10 alive steps track exactly
    assert m["track_rmse_vx"] == pytest.approx(0.5 * math.sqrt(230 / 240))


def test_energy_torque_and_limit_violations():
    spec = get_robot("aliengo")
    r = make_rollout(T=100, N=2)
    r.joint_torque[:] = 2.0
    r.joint_vel[:] = -3.0
    r.joint_torque[:20, 0, 4] = float(spec.torque_limit[4])  # saturated 20 of 200 steps
    r.joint_pos[:10, 1, 2] = float(spec.upper[2]) + 0.05  # outside the calf range 10 of 200 steps
    r.alive[90:, :] = False
    r.joint_pos[90:, :, 0] = 5.0  # dead steps are not counted
    m = locomotion_metrics(r, spec=spec, cfg=LocomotionMetricsConfig(settle_s=0.0))
    alive_steps = 180
    assert m["joint_limit_violation_rate"] == pytest.approx(10 / alive_steps)
    assert m["torque_limit_violation_rate"] == pytest.approx(20 / alive_steps)
    extra = float(spec.torque_limit[4]) - 2.0  # the saturated joint's extra |tau|
    assert m["torque_mean_abs"] == pytest.approx(2.0 + 20 * extra / 12 / alive_steps, rel=1e-5)
    assert m["power_mean_W"] == pytest.approx(12 * 2 * 3 + 20 * extra * 3 / alive_steps, rel=1e-5)
    assert all(isinstance(v, float) for v in m.values())


def test_reference_pattern_of_real_trot_and_pace_clips(mocap_dir):
    from quadgen.data.formats import read_clip

    trot = reference_gait_pattern([read_clip(mocap_dir / "amp_a1" / f"trot{i}.txt") for i in range(2)])
    pace = reference_gait_pattern(read_clip(mocap_dir / "amp_a1" / "pace0.txt"))
    print("trot", trot, "pace", pace)
    assert np.all((trot.duty > 0.2) & (trot.duty < 0.9))
    assert pair_lag(trot.phase, "diagonal") < 0.15 < 0.35 < pair_lag(trot.phase, "lateral")
    assert pair_lag(pace.phase, "lateral") < 0.15 < 0.35 < pair_lag(pace.phase, "diagonal")
    assert footfall_similarity(trot, trot) == pytest.approx(1.0)
    assert footfall_similarity(pace, trot) < 0.85


def test_swing_durations_and_the_gaits_swing_time():
    from quadgen.data.gait import ideal_clip
    from quadgen.metrics.locomotion import mean_swing_time, swing_durations

    c = np.zeros((12, 4), dtype=bool)
    c[:, 0] = [1, 1, 0, 0, 0, 1, 1, 0, 0, 1, 1, 1]  # two completed swings of 3 and 2 frames
    c[:, 1] = [0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]  # a swing cut off by the start: none
    c[:, 2] = [1] * 10 + [0, 0]  # cut off by the end: none
    c[:, 3] = True
    assert sorted(swing_durations(c).tolist()) == [2, 3]
    # an ideal trot at 2 Hz with duty 0.55 swings for 0.45 / 2 s = 0.225 s; the clip's height-threshold
    # contacts count the cycloid's first and last low frames as contact, so ~2 frames less
    trot = ideal_clip("aliengo", "trot", 150, fps=30.0, stride_hz=2.0)
    assert 0.225 - 2.5 / 30 < mean_swing_time([trot]) <= 0.225
    slow = ideal_clip("aliengo", "trot", 150, fps=30.0, stride_hz=1.0)  # swings twice as long
    assert mean_swing_time([slow]) > mean_swing_time([trot]) + 0.1
    assert math.isnan(mean_swing_time([ideal_clip("aliengo", "stand", 60)]))


def _tracking_rollout():
    """Four episodes of 100 steps: commands 0.5, 0.5, 1.0, 1.0 m/s; achieved 0.5, 0.3 (falls at step 50),
    1.0, 0.8 m/s."""
    r = make_rollout(T=100, N=4)
    r.command[..., 0] = np.array([0.5, 0.5, 1.0, 1.0], dtype=np.float32)
    r.base_lin_vel_b[..., 0] = np.array([0.5, 0.3, 1.0, 0.8], dtype=np.float32)
    r.alive[50:, 1] = False
    return r


def test_vx_tracking_is_one_rmse_over_living_steps_and_falls_are_their_own_number():
    from quadgen.metrics.locomotion import per_command_tracking, tracking_slope, tracking_summary
    from quadgen.metrics.thresholds import wilson_interval

    r = _tracking_rollout()
    # errors over living steps: 0 | -0.2 for 50 steps (then fallen: not counted) | 0 | -0.2
    pooled = tracking_rmse(r, 0.0)["track_rmse_vx"]
    assert pooled == pytest.approx(math.sqrt((50 * 0.04 + 100 * 0.04) / 350), rel=1e-6)
    slow, fast = per_command_tracking(r, 0.0)
    assert (slow["command_vx"], slow["episodes"], slow["falls"], slow["fall_rate"]) == (0.5, 2.0, 1.0, 0.5)
    assert (slow["fall_lo"], slow["fall_hi"]) == pytest.approx(wilson_interval(1, 2))
    assert slow["mean_vx"] == pytest.approx((100 * 0.5 + 50 * 0.3) / 150, rel=1e-6)
    # the same metric per command as pooled: RMSE over the command's living settled steps
    assert slow["rmse_vx"] == pytest.approx(math.sqrt(50 * 0.04 / 150), rel=1e-6)
    assert fast["rmse_vx"] == pytest.approx(math.sqrt(100 * 0.04 / 200), rel=1e-6)
    assert (fast["falls"], fast["mean_vx"]) == (0.0, pytest.approx(0.9))
    assert tracking_slope([slow, fast]) == pytest.approx((0.9 - slow["mean_vx"]) / 0.5, rel=1e-6)
    summary = tracking_summary(r, 0.0)
    assert summary["track_vx_worst_rmse"] == pytest.approx(fast["rmse_vx"])
    assert math.isnan(tracking_slope([slow]))


def test_back_in_gait_judges_falls_height_and_the_footfall_pattern_not_the_speed():
    from quadgen.metrics.locomotion import back_in_gait

    r = make_rollout(T=200, N=4, command=(1.0, 0.0, 0.0))
    r.base_pos_w[..., 2] = 0.4
    trot = pattern_contacts(200, *TROT)
    r.foot_contact[:] = trot[:, None]
    r.base_lin_vel_b[..., 0] = 0.2  # far off the command: irrelevant
    own = gait_pattern(trot, None, DT)
    r.alive[150:, 1] = False  # 1: falls
    r.base_pos_w[190:, 2, 2] = 0.1  # 2: sinks below the height
    r.foot_contact[:, 3] = pattern_contacts(200, *PACE)  # 3: paces instead
    ok = back_in_gait(r, own, window_s=2.0, min_height=0.25, min_similarity=0.8)
    assert ok.tolist() == [True, False, False, False]
    assert back_in_gait(r, None, 2.0, 0.25, 0.8).tolist() == [True, False, False, True]


def test_raised_foot_contact_fraction_and_smoothing_match_the_clips():
    from quadgen.metrics.locomotion import raised_foot_contact_fraction

    tripod_ref = pattern_from_values([0.65, 0.0, 0.65, 0.65], [0.0, math.nan, 0.5, 0.0])
    r = make_rollout(T=100, N=1)
    r.foot_contact[40:50, 0, 1] = True  # FL down for 10 steps
    r.foot_contact[70, 0, 1] = True  # and one flicker, which the 0.05 s majority filter removes
    assert raised_foot_contact_fraction(r, tripod_ref, settle_s=0.0) == pytest.approx(0.10)
    assert raised_foot_contact_fraction(r, tripod_ref, settle_s=0.0, smooth_s=0.0) == pytest.approx(0.11)
    assert math.isnan(raised_foot_contact_fraction(r, pattern_from_values([0.5] * 4, [0, 0.5, 0.5, 0])))
    # a trot whose stance contacts drop out for single steps: smoothed as the clips are, it is the trot again
    trot = make_rollout(T=240, N=1)
    trot.foot_contact[:, 0] = pattern_contacts(240, *TROT)
    trot.foot_contact[10::40, 0, 0] = False  # FR flickers off mid-stance once a stride
    ref = pattern_from_values([0.5] * 4, [0.0, 0.5, 0.5, 0.0])
    smoothed = locomotion_metrics(trot, ref, cfg=LocomotionMetricsConfig(settle_s=0.0))
    raw = locomotion_metrics(trot, ref, cfg=LocomotionMetricsConfig(settle_s=0.0, contact_smooth_s=0.0))
    assert smoothed["footfall_similarity"] > 0.99 > raw["footfall_similarity"]
