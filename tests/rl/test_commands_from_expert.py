"""A policy's commands come from the expert clips it is given (issue 21): the forward speeds and yaw
rates of the motion library as it samples them, outside a floor that makes standing a poor answer."""

import pytest
import torch

from quadgen.data.formats import read_clip
from quadgen.data.ideal_gaits import ideal_clip
from quadgen.data.statistics import forward_speed
from quadgen.evaluation.claims import tracking_commands
from quadgen.evaluation.config import ClaimsConfig
from quadgen.evaluation.sweep import CommandRanges, SweepConfig, sweep_commands
from quadgen.rl.motion_library import MotionLibrary, weighted_quantiles
from quadgen.sim.config import CommandConfig
from quadgen.stages.config import load_config
from quadgen.stages.policy import env_config, expert_commands
from quadgen.utils import rotations as rot


def test_weighted_quantiles_follow_the_weights():
    v = torch.tensor([0.0, 1.0, 2.0, 3.0])
    # equal weights: between the midpoints 0.125, 0.375, 0.625, 0.875 of each value's weight
    assert weighted_quantiles(v, torch.ones(4), [0.25, 0.5, 0.75]) == pytest.approx([0.5, 1.5, 2.5])
    # half the weight on 3.0: its midpoint moves to 0.75, the others' to 1/12, 3/12, 5/12
    assert weighted_quantiles(v, torch.tensor([1.0, 1.0, 1.0, 3.0]), [0.25, 0.75, 0.95]) == pytest.approx([1.0, 3.0, 3.0])


def test_library_speeds_and_yaw_rates_agree_with_the_clip_measures(mocap_dir):
    """The library's heading-frame vx and world yaw rate, measured from its velocities, against
    finite differences of the same clip's root: forward_speed, and the heading change over two frames
    (this clip repeats frames, so one-frame differences alternate between a turn and 0)."""
    clip = read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt")
    lib = MotionLibrary([clip], policy_dt=0.02)
    q = lib.velocity_quantiles((0.1, 0.5, 0.9))
    probs = torch.tensor([0.1, 0.5, 0.9], dtype=torch.float64)
    vx_ref = torch.quantile(forward_speed(clip).double(), probs)
    yaw = rot.yaw_of(clip.root_quat)
    yaw_ref = torch.quantile((rot.wrap_angle(yaw[2:] - yaw[:-2]) * clip.fps / 2).double(), probs)
    assert max(abs(a - float(b)) for a, b in zip(q["vx"], vx_ref)) < 0.05, (q["vx"], vx_ref)
    assert max(abs(a - float(b)) for a, b in zip(q["yaw_rate"], yaw_ref)) < 0.05, (q["yaw_rate"], yaw_ref)
    assert float(yaw_ref[0]) < -0.1 or float(yaw_ref[2]) > 0.1  # the clip does turn: the check can fail


def _library(speeds, weights=None):
    clips = [ideal_clip("aliengo", "trot", 90, speed=v, name=f"trot{i}") for i, v in enumerate(speeds)]
    return MotionLibrary(clips, policy_dt=0.02, weights=weights)


def test_ranges_come_from_the_clips_the_policy_is_given():
    commands = CommandConfig(yaw_rate=(-1.0, 1.0), min_forward_speed=0.35, stand_share=0.1, zero_below=0.0)
    fast = expert_commands(_library([1.0, 1.5, 2.0]), 0.1, commands)
    lo, hi = fast["lin_vel_x"]
    # three clips of equal length: the 10 and 90 % frames are the slowest and fastest clip's, +- 0.1
    assert (lo, hi) == pytest.approx((0.9, 2.1), abs=0.01), fast
    s_lo, s_hi = fast["curriculum_start"]
    assert lo < s_lo < s_hi < hi
    # the same clips drawn mostly at 1.0 m/s (as an arm's share weights do): the range follows the draws
    skewed = expert_commands(_library([1.0, 1.5, 2.0], weights=[50.0, 1.0, 1.0]), 0.1, commands)
    assert skewed["curriculum_start"][1] < s_hi
    # straight clips do not turn: the yaw range is (about) 0, inside the bound
    y_lo, y_hi = fast["yaw_rate"]
    assert -1.0 <= y_lo <= 0.0 <= y_hi <= 1.0 and y_hi - y_lo < 0.05


def test_a_slow_gait_is_commanded_at_the_floor_not_zeroed():
    """Tripod-like data (0.05-0.25 m/s): the old rule (the range reaching below 0 and zero_below 0.2)
    asked most robots to stand; now every command of the range walks at >= the floor."""
    commands = CommandConfig(yaw_rate=(-0.5, 0.5), min_forward_speed=0.35, stand_share=0.1, zero_below=0.0)
    slow = expert_commands(_library([0.05, 0.15, 0.25]), 0.1, commands)
    lo, hi = slow["lin_vel_x"]
    assert lo == 0.35 and 0.35 <= hi < 0.4, slow
    off = expert_commands(_library([0.05, 0.15, 0.25]), 0.1, CommandConfig(min_forward_speed=0.0))
    assert off["lin_vel_x"][0] < 0.0  # with no floor, the widened quantile range as it is


def test_evaluation_commands_lie_inside_the_trained_range():
    """The claims' tracking speeds and the sweep, from the ranges policy.json records, are commands the
    policy trained on: inside lin_vel_x and none under the floor (zero, the stand command, aside)."""
    cfg = load_config("cpu")
    base = env_config(cfg.amp)
    for speeds in ([0.05, 0.15, 0.25], [0.5, 1.0], [1.5, 3.0, 4.0]):
        c = expert_commands(_library(speeds), cfg.amp.command_margin, base.commands)
        ecfg = env_config(cfg.amp, c["lin_vel_x"], curriculum_start=c["curriculum_start"], yaw_rate=c["yaw_rate"])
        lo, hi = ecfg.commands.lin_vel_x
        floor = ecfg.commands.min_forward_speed
        for v in tracking_commands(ClaimsConfig(), (lo, hi)):
            assert lo <= v <= hi and abs(v) >= floor, (speeds, v, (lo, hi))
        sweep = sweep_commands(SweepConfig(), CommandRanges.from_command_config(ecfg.commands))
        vx = sweep[:, 0]
        assert bool(((vx >= lo - 1e-6) & (vx <= hi + 1e-6)).all()), (speeds, vx)
        assert bool(((vx.abs() >= floor - 1e-6) | (vx == 0)).all()), (speeds, vx)
        y_lo, y_hi = ecfg.commands.yaw_rate
        assert base.commands.yaw_rate[0] <= y_lo <= 0.0 <= y_hi <= base.commands.yaw_rate[1]
