"""In-between metrics on hand-made sequences, and the benchmark driver with simple callables."""

import csv
import math

import pytest
import torch

from quadgen.data.clip import MotionClip
from quadgen.data.dataset import DatasetConfig, GaitDataset, Segment
from quadgen.metrics.inbetween import (
    GROUND_TRUTH,
    METRICS,
    InbetweenBenchmarkConfig,
    evaluate_inbetween,
    foot_skating_stats,
    joint_limit_frames,
    link_distances,
    per_sequence_metrics,
    sequence_metrics,
    split_windows,
    write_tables,
)
from quadgen.models import state as st
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.utils import rotations as rot

ROBOT = "aliengo"
FPS = 30.0


def standing(T: int, speed: float = 0.0, yaw: float = 0.3, lift: float = 0.0, joints=None) -> torch.Tensor:
    """Default pose, toe centres at z = 0 (contact), sliding along x at ``speed``; (T, 21) float64."""
    spec = get_robot(ROBOT)
    pos = torch.zeros(T, 3, dtype=torch.float64)
    pos[:, 0] = speed * torch.arange(T, dtype=torch.float64) / FPS
    pos[:, 2] = spec.standing_height + lift
    q = rot.yaw_quaternion(torch.full((T,), yaw, dtype=torch.float64))
    q_joints = spec.default_joint_pos if joints is None else torch.tensor(joints, dtype=torch.float64)
    return st.pack_state(pos, q, q_joints.expand(T, 12))


def test_identical_sequences_score_zero():
    s = standing(12, speed=0.5).unsqueeze(0).repeat(3, 1, 1)
    m = sequence_metrics(s[:, 1:], s[:, 1:], s[:, 0], ROBOT, dt=1 / FPS)
    for k in ("l2_pos_last", "l2_pos_mean", "root_err_last", "root_err_mean"):
        assert m[k] == pytest.approx(0.0, abs=1e-12)
    assert m["joint_limit_violation_rate"] == 0.0


@pytest.mark.parametrize("d", [0.05, 0.3])
def test_offset_sequence_scores_the_offset(d):
    s = standing(10).unsqueeze(0)
    direction = torch.tensor([0.6, -0.8, 0.0], dtype=torch.float64)
    moved = s.clone()
    moved[..., :3] += d * direction
    m = sequence_metrics(moved[:, 1:], s[:, 1:], s[:, 0], ROBOT, dt=1 / FPS)
    for k in ("l2_pos_last", "l2_pos_mean", "root_err_last", "root_err_mean"):
        assert m[k] == pytest.approx(d, rel=1e-9)
    # rotated about the root instead: links move, the root does not
    turned = s.clone()
    turned[..., 3:9] = st.relative_state(s, s)[..., 3:9]  # yaw 0.3 -> 0
    m = sequence_metrics(turned[:, 1:], s[:, 1:], s[:, 0], ROBOT, dt=1 / FPS)
    assert m["root_err_mean"] == pytest.approx(0.0, abs=1e-12) and m["l2_pos_mean"] > 0.01


def test_foot_skating_is_the_sliding_speed_of_feet_in_contact():
    spec, kin = get_robot(ROBOT), get_kinematics(ROBOT)
    still = standing(8).unsqueeze(0)
    total, n = foot_skating_stats(still, kin, spec.foot_radius, 0.03, 1 / FPS)
    assert n == 7 * 4 and total == pytest.approx(0.0, abs=1e-9)
    slide = standing(8, speed=0.4).unsqueeze(0)
    total, n = foot_skating_stats(slide, kin, spec.foot_radius, 0.03, 1 / FPS)
    assert n == 28 and total / n == pytest.approx(0.4, rel=1e-6)
    flying = standing(8, speed=0.4, lift=0.2).unsqueeze(0)  # feet 20 cm up: no contact, no skating
    assert foot_skating_stats(flying, kin, spec.foot_radius, 0.03, 1 / FPS)[1] == 0


def test_joint_limit_frames():
    spec = get_robot(ROBOT)
    s = standing(5)
    s[2, 9 + 2] = float(spec.lower[2]) - 0.1
    s[4, 9 + 0] = float(spec.upper[0]) + 0.01
    assert joint_limit_frames(s, spec.lower, spec.upper).tolist() == [False, False, True, False, True]
    m = sequence_metrics(s[1:].unsqueeze(0), standing(5)[1:].unsqueeze(0), s[:1], ROBOT)
    assert m["joint_limit_violation_rate"] == pytest.approx(0.5)


def test_link_distances_count_every_link():
    kin = get_kinematics(ROBOT)
    s = standing(3)
    other = s.clone()
    other[:, 9 + 2] += 0.3  # bend one calf: only its lower link and toe move
    d = link_distances(other, s, kin)
    links, _ = st.state_positions(s, kin)
    moved, _ = st.state_positions(other, kin)
    torch.testing.assert_close(d, (moved - links).norm(dim=-1).sum(-1) / len(kin.link_names))


def _dataset():
    segs = []
    for i, (gait, split, T, speed) in enumerate([("trotting", "test", 40, 0.5), ("pacing", "test", 18, 0.3),
                                                  ("gallop", "train", 40, 2.0)]):
        s = standing(T, speed)
        p, q, j = st.unpack_state(s)
        clip = MotionClip(f"{gait}{i}", ROBOT, FPS, p, q, j)
        segs.append(Segment(clip, gait, split, clip.name, 0, T))
    return GaitDataset(segs, DatasetConfig(), ROBOT, FPS)


def test_evaluate_inbetween_with_simple_models(tmp_path):
    ds = _dataset()
    cfg = InbetweenBenchmarkConfig(lengths=(5, 20), context_frames=3, stride=2)

    def hold_target(context, target, n, gait):  # jumps to the target and stays: exact last frame
        return target.unsqueeze(1).expand(-1, n, -1)

    rows = evaluate_inbetween(hold_target, ds, cfg)
    assert [(r["gait"], r["length"]) for r in rows] == [(g, n) for g in ds.gaits for n in (5, 20)]
    by = {(r["gait"], r["length"]): r for r in rows}
    r = by[("trotting", 5)]
    assert r["sequences"] == len(split_windows(ds, "trotting", 8, "test", 2)) > 0
    assert r["l2_pos_last"] == pytest.approx(0.0, abs=1e-6) and r["root_err_last"] == pytest.approx(0.0, abs=1e-6)
    assert r["l2_pos_mean"] > 0 and r["start_target_distance"] == pytest.approx(0.5 * 5 / FPS, rel=1e-5)
    assert r["foot_skating_gt"] == pytest.approx(0.5, rel=1e-4)
    assert by[("pacing", 20)]["sequences"] == 0 and math.isnan(by[("pacing", 20)]["l2_pos_last"])
    assert by[("gallop", 5)]["sequences"] == 0  # gallop has train data only

    def hold_start(context, target, n, gait):  # never moves: last-frame error = start-target distance
        return context[:, -1:].expand(-1, n, -1)

    r = {(x["gait"], x["length"]): x for x in evaluate_inbetween(hold_start, ds, cfg)}[("trotting", 20)]
    assert r["root_err_last"] == pytest.approx(r["start_target_distance"], rel=1e-5)
    assert r["foot_skating"] == pytest.approx(0.0, abs=1e-6)

    csv_path, md_path = write_tables(rows, tmp_path, model_name="hold-target")
    back = list(csv.DictReader(csv_path.open()))
    assert len(back) == len(rows) and set(METRICS) <= set(back[0])
    assert back[2]["l2_pos_last"] == "nan" or float(back[2]["l2_pos_last"]) >= 0
    md = md_path.read_text()
    assert "last frame, hold-target" in md and "| trotting |" in md

    with pytest.raises(ValueError, match="expected"):
        evaluate_inbetween(lambda c, t, n, g: torch.zeros(1, n, 21), ds, cfg)


# ----------------------------------------------------------------------------- plausibility metrics
def test_penetration_is_the_depth_of_the_toe_sphere_below_ground():
    spec = get_robot(ROBOT)
    r = spec.foot_radius
    level = (0.0, 0.8, -1.5) * 4  # the same angles on every leg: all four toes at one height
    base = standing(1, joints=level)
    toe_z = float(get_kinematics(ROBOT).forward(*st.unpack_state(base)).foot_pos[0, :, 2].max())
    above = standing(6, lift=r + 0.01 - toe_z, joints=level).unsqueeze(0)  # sphere bottoms 1 cm clear
    sunk = standing(6, lift=r - 0.02 - toe_z, joints=level).unsqueeze(0)  # sphere bottoms 2 cm under z = 0
    m_above = per_sequence_metrics(above[:, 1:], above[:, 1:], above[:, :1], ROBOT)
    m_sunk = per_sequence_metrics(sunk[:, 1:], above[:, 1:], above[:, :1], ROBOT)
    assert float(m_above["ground_penetration"]) == pytest.approx(0.0, abs=1e-12)
    assert float(m_sunk["ground_penetration"]) == pytest.approx(0.02, abs=1e-9)
    assert float(m_sunk["ground_penetration_max"]) == pytest.approx(0.02, abs=1e-9)


def test_target_reach_and_speed_error_of_still_and_exact_motion():
    s = standing(21, speed=0.6).unsqueeze(0).repeat(2, 1, 1)
    ctx, gt = s[:, :1], s[:, 1:]
    still = ctx.expand(-1, 20, -1)
    per = per_sequence_metrics(still, gt, ctx, ROBOT, dt=1 / FPS)
    summary = sequence_metrics(still, gt, ctx[:, 0], ROBOT, dt=1 / FPS)
    assert summary["target_reach"] == pytest.approx(1.0, rel=1e-9)  # never moved: no closer than the start
    assert per["velocity_error"].tolist() == pytest.approx([0.6, 0.6], rel=1e-6)  # asked 0.6 m/s, went 0
    exact = sequence_metrics(gt, gt, ctx[:, 0], ROBOT, dt=1 / FPS)
    assert exact["target_reach"] == pytest.approx(0.0, abs=1e-12) and exact["velocity_error"] == pytest.approx(0.0, abs=1e-9)


def test_joint_limits_are_counted_on_the_raw_output():
    spec = get_robot(ROBOT)
    s = standing(5).unsqueeze(0)
    bad = s.clone()
    bad[0, 2, 9 + 2] = float(spec.upper[2]) + 0.5  # one frame's calf past its limit
    m = sequence_metrics(bad[:, 1:], s[:, 1:], s[:, 0], ROBOT)
    assert m["joint_limit_violation_rate"] == pytest.approx(0.25)


def test_bootstrap_interval_brackets_the_mean_and_is_zero_width_for_equal_windows():
    ds = _dataset()
    cfg = InbetweenBenchmarkConfig(lengths=(5,), context_frames=3, stride=2, bootstrap=200, style_accuracy=False)

    def shifted(context, target, n, gait):  # every window off by the same 10 cm
        out = context[:, -1:].expand(-1, n, -1).clone()
        out[..., 0] = target[:, None, 0]
        out[..., 1] += 0.1
        return out

    row = {(r["gait"], r["length"]): r for r in evaluate_inbetween(shifted, ds, cfg)}[("trotting", 5)]
    assert row["l2_pos_last_ci_lo"] == pytest.approx(row["l2_pos_last"], abs=1e-6)
    assert row["l2_pos_last_ci_hi"] == pytest.approx(row["l2_pos_last"], abs=1e-6)
    assert row["l2_pos_mean_ci_lo"] <= row["l2_pos_mean"] <= row["l2_pos_mean_ci_hi"]


def test_real_test_windows_score_their_own_gait_and_lerp_does_not_step(mocap_dir):
    """The labeller on the data's own trot windows says trot; linear interpolation (feet glide, no steps)
    is scored on the same windows. Bounds: the labeller gives these takes' trot frames 'trot' (data prep
    test); a lerp slides its toes at the trunk's speed, far above the data's stance slip."""
    from quadgen.baselines.interpolation import linear_interpolation
    from quadgen.data.dataset_build import build_dataset
    from quadgen.data.formats import read_clip

    clips = [read_clip(p) for p in sorted((mocap_dir / "amp_a1").glob("trot*.txt"))]
    ds = build_dataset(clips)
    cfg = InbetweenBenchmarkConfig(lengths=(20,), context_frames=10, gaits=("trotting",), bootstrap=100)
    gt = evaluate_inbetween(GROUND_TRUTH, ds, cfg)[0]
    lerp = evaluate_inbetween(linear_interpolation, ds, cfg)[0]
    assert gt["sequences"] == lerp["sequences"] > 0
    assert gt["style_accuracy"] >= 0.9
    assert gt["l2_pos_mean"] == 0.0 and lerp["l2_pos_last"] == pytest.approx(0.0, abs=1e-5)
    assert lerp["foot_skating"] > gt["foot_skating"]


def test_benchmark_reads_the_split_it_is_given():
    """Tuning reads the validation split and Table I the test split: the same model scores the
    windows of the split asked for, and only those (a val-only gait has no test windows)."""
    spec_rows = [("trotting", "test", 40, 0.5), ("trotting", "val", 30, 1.0), ("pacing", "val", 30, 0.3)]
    segs = []
    for i, (gait, split, T, speed) in enumerate(spec_rows):
        p, q, j = st.unpack_state(standing(T, speed))
        clip = MotionClip(f"{gait}{i}", ROBOT, FPS, p, q, j)
        segs.append(Segment(clip, gait, split, clip.name, 0, T))
    ds = GaitDataset(segs, DatasetConfig(), ROBOT, FPS)

    def hold_start(context, target, n, gait):
        return context[:, -1:].expand(-1, n, -1)

    by_split = {}
    for split in ("val", "test"):
        cfg = InbetweenBenchmarkConfig(lengths=(5,), context_frames=3, stride=2, split=split, bootstrap=0)
        by_split[split] = {r["gait"]: r for r in evaluate_inbetween(hold_start, ds, cfg)}
    assert by_split["val"]["trotting"]["sequences"] == len(split_windows(ds, "trotting", 8, "val", 2)) > 0
    assert by_split["test"]["pacing"]["sequences"] == 0 and by_split["val"]["pacing"]["sequences"] > 0
    # the val trot clip runs at 1.0 m/s, the test one at 0.5: a still model misses the target by speed x time
    assert by_split["val"]["trotting"]["root_err_last"] == pytest.approx(1.0 * 5 / FPS, rel=1e-4)
    assert by_split["test"]["trotting"]["root_err_last"] == pytest.approx(0.5 * 5 / FPS, rel=1e-4)
