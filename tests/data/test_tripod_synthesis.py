"""The synthetic tripods (quadgen.data.tripod_synthesis): a three-legged wave gait, measured on the clips it makes."""

from __future__ import annotations

import math

import pytest
import torch

from quadgen.data.config import TripodAugmentConfig
from quadgen.data.feasibility.config import FeasibilityConfig
from quadgen.data.feasibility.gate import gate_clip
from quadgen.data.feasibility.measures import measure_clip
from quadgen.data.gait import clip_gait
from quadgen.data.tripod_synthesis import stride_hz, synthesize_tripod, synthetic_tripod_plan
from quadgen.errors import ConfigError
from quadgen.robots.spec import get_robot
from quadgen.stages.config import load_config
from quadgen.utils import rotations as rot

ROBOT = "aliengo"
FR, FL, RR, RL = range(4)
SUPPORT = [FR, RR, RL]


@pytest.fixture(scope="module")
def plan_clips():
    cfg = TripodAugmentConfig()
    return cfg, [(split, v, w, synthesize_tripod(ROBOT, v, w, cfg)[0]) for split, v, w in synthetic_tripod_plan(cfg)]


def test_every_planned_clip_passes_the_gate(plan_clips):
    """Synthetic control: each clip of the default plan passes every check of the default gate."""
    cfg, clips = plan_clips
    assert [s for s, *_ in clips].count("train") == len(cfg.train_speeds) >= 4
    gate = FeasibilityConfig()
    for split, v, w, clip in clips:
        result = gate_clip(clip, "tripod", gate, split)
        assert result.passed, (clip.name, result.failed, result.figures)
        assert {"support3", "lifted_foot", "com_support", "speed", "yaw_range", "skating", "penetration",
                "joint_limits"} <= set(result.checked)
        assert clip_gait(clip) == "tripod", clip.name
        assert bool(clip.synthetic.all())


def test_the_clips_move_at_their_commanded_speed_and_yaw_rate(plan_clips):
    _, clips = plan_clips
    speeds = [v for _, v, _, _ in clips]
    assert min(speeds) <= 0.25 and max(speeds) >= 0.55  # the command range the tripod is trained on
    for _, v, w, clip in clips:
        m = measure_clip(clip)
        assert float(m.forward_speed.median()) == pytest.approx(v, abs=0.02), clip.name
        assert float(m.yaw_rate.mean()) == pytest.approx(w, abs=1e-6), clip.name


def test_stance_toes_rest_on_the_ground_and_one_leg_swings_at_a_time(plan_clips):
    cfg, clips = plan_clips
    radius = get_robot(ROBOT).foot_radius
    for _, v, w, clip in clips:
        height = clip.foot_pos_world[..., 2]  # toe centres (T, 4)
        down = (height[:, SUPPORT] - radius).abs() < 1e-6  # the toe sphere rests on z = 0
        assert float((height - radius).min()) > -1e-6, clip.name  # nothing under the ground
        assert int((~down).sum(-1).max()) <= 1, clip.name  # two support legs never swing together
        # all three down for 1 - 3 (1 - duty) of the cycle, to one frame per swing of sampling
        frames_per_cycle = clip.fps / stride_hz(v, cfg)
        assert float(down.all(-1).double().mean()) == pytest.approx(1 - 3 * (1 - cfg.duty_factor),
                                                                   abs=3 / frames_per_cycle + 0.02), clip.name
        # a resting toe does not slide: its world position is constant while it stays down
        steady = down[1:] & down[:-1]
        slip = (clip.foot_pos_world[1:, SUPPORT, :2] - clip.foot_pos_world[:-1, SUPPORT, :2]).norm(dim=-1)
        assert float(slip[steady].max()) < 1e-4, clip.name
        # FL is held up the whole clip, at the configured height
        assert float(height[:, FL].min() - radius) == pytest.approx(cfg.lift_height_m, abs=1e-3)
        spec = get_robot(ROBOT)
        clip.check_joint_limits(spec.lower, spec.upper)


def test_trunk_sways_toward_the_support_triangle(plan_clips):
    """Between swings the centre of mass is strictly inside FR-RR-RL; the trunk sways right and rearward of the
    nominal path (toward the triangle), and more so than a trunk kept on the path would be."""
    cfg, clips = plan_clips
    for _, v, w, clip in clips:
        m = measure_clip(clip)
        three = m.feet_down == 3
        assert bool(three.any())
        assert float((m.com_margin[three] > 0).double().mean()) == 1.0, clip.name
    # the sway itself, on the straight clip: trunk offset from the nominal straight path, heading frame
    straight = next(c for _, v, w, c in clips if w == 0.0 and v == cfg.train_speeds[0])
    t = torch.arange(straight.num_frames, dtype=torch.float64) / straight.fps
    lateral = straight.root_pos[:, 1]
    along = straight.root_pos[:, 0] - cfg.train_speeds[0] * t
    assert float(lateral.mean()) < -0.01 and float(along.mean()) < -0.01
    assert float(torch.stack([lateral, along], -1).norm(dim=-1).max()) <= cfg.max_shift_m + 1e-9
    assert rot.yaw_of(straight.root_quat).abs().max() < 1e-12


def test_a_config_the_legs_cannot_walk_is_an_error():
    with pytest.raises(ValueError, match=r"data\.augment: .*leg IK misses"):
        # 1.5 m/s at 0.2 strides a second: 7.5 m a stride, far beyond a leg's reach
        synthesize_tripod(ROBOT, 1.5, 0.0, TripodAugmentConfig(max_stride_hz=0.2))


@pytest.mark.parametrize("key, value", [("duty_factor", 0.5), ("train_speeds", [0.0]), ("yaw_rates", [2.0]),
                                        ("max_shift_m", -0.1)])
def test_profile_values_are_range_checked(key, value):
    with pytest.raises(ConfigError, match=rf"data\.augment\.{key}"):
        load_config("smoke", [f"data.augment.{key}={value}"])


def test_a_lifted_foot_outside_the_feet_is_refused():
    with pytest.raises(ValueError, match="lifted_foot"):
        TripodAugmentConfig(lifted_foot="XX")
    assert math.isclose(TripodAugmentConfig().duty_factor, 0.8)


def test_the_a1_walks_the_same_plan():
    """The method is robot-agnostic: the A1 (shorter legs, another standing pose) walks the default plan too."""
    cfg = TripodAugmentConfig()
    for split, v, w in synthetic_tripod_plan(cfg):
        clip, rep = synthesize_tripod("a1", v, w, cfg)
        result = gate_clip(clip, "tripod", FeasibilityConfig())
        assert result.passed, (v, w, result.failed)
        assert rep["ik_residual_max_m"] < cfg.max_residual_m
