"""Control clips of the AMP experiment: time-scaled mocap and linear in-betweens."""

import pytest
import torch

from quadgen.data.controls import linear_inbetween, time_scaled, time_scaled_clips
from quadgen.data.formats import read_clip


@pytest.fixture(scope="module")
def clip(mocap_dir):
    return read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt")


@pytest.mark.parametrize("factor", [0.5, 1.2])
def test_time_scaling_scales_speed_and_joint_velocities_by_the_factor(clip, factor):
    scaled = time_scaled(clip, factor)
    assert scaled.duration == pytest.approx(clip.duration / factor, rel=1e-12)
    assert bool(scaled.synthetic.all()) and scaled.meta["time_scale"] == factor
    # the same poses, reached factor times as fast: every velocity scales by the factor
    assert torch.equal(scaled.root_pos, clip.root_pos) and torch.equal(scaled.joint_pos, clip.joint_pos)
    assert torch.allclose(scaled.joint_vel, factor * clip.joint_vel, atol=1e-9)
    assert torch.allclose(scaled.root_lin_vel_world, factor * clip.root_lin_vel_world, atol=1e-9)
    assert torch.allclose(scaled.base_ang_vel, factor * clip.base_ang_vel, atol=1e-6)


def test_time_scaled_clips_cover_every_factor(clip):
    out = time_scaled_clips([clip], [0.5, 0.8, 1.2])
    assert [c.meta["time_scale"] for c in out] == [0.5, 0.8, 1.2]
    assert [c.duration for c in out] == pytest.approx([clip.duration / k for k in (0.5, 0.8, 1.2)])


def test_linear_inbetween_joins_the_same_ends_in_straight_lines(clip):
    part = clip.slice(10, 41)
    lerp = linear_inbetween(part)
    assert lerp.num_frames == part.num_frames and bool(lerp.synthetic.all())
    assert torch.allclose(lerp.root_pos[[0, -1]], part.root_pos[[0, -1]]) and torch.allclose(
        lerp.joint_pos[[0, -1]], part.joint_pos[[0, -1]])
    # constant velocity: the joint angle at the middle frame is the mean of the ends
    assert torch.allclose(lerp.joint_pos[15], 0.5 * (part.joint_pos[0] + part.joint_pos[-1]), atol=1e-9)
    assert torch.allclose(lerp.joint_vel[1:-1], lerp.joint_vel[1:2].expand(29, 12), atol=1e-9)
