"""Resampling: exact on the motions it must be exact on, batched, end frames kept."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from quadgen.data.clip import MotionClip
from quadgen.data.formats import read_clip
from quadgen.data.resample import resample, resample_times
from quadgen.utils import rotations as rot

P0 = torch.tensor([0.1, -0.2, 0.35], dtype=torch.float64)
V = torch.tensor([1.3, -0.4, 0.05], dtype=torch.float64)
J0 = torch.linspace(-1.0, 1.0, 12, dtype=torch.float64)
JV = torch.linspace(0.5, -0.7, 12, dtype=torch.float64)
AXIS = torch.tensor([0.3, -0.5, 0.8], dtype=torch.float64) / math.sqrt(0.98)
OMEGA = 2.1  # rad/s


def _state(t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    q0 = rot.from_axis_angle(torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), torch.tensor(0.4, dtype=torch.float64))
    spin = rot.from_axis_angle(AXIS.expand(t.shape + (3,)), OMEGA * t)
    return P0 + V * t.unsqueeze(-1), rot.multiply(spin, q0.expand(t.shape + (4,))), J0 + JV * t.unsqueeze(-1)


def _analytic_clip(num_frames: int = 31, fps: float = 30.0) -> MotionClip:
    t = torch.arange(num_frames, dtype=torch.float64) / fps
    pos, quat, joints = _state(t)
    return MotionClip(name="analytic", robot="aliengo", fps=fps, root_pos=pos, root_quat=quat, joint_pos=joints,
                      source="test/analytic", licence="test", synthetic=torch.arange(num_frames) % 5 == 0)


def _same_rotation(a: torch.Tensor, b: torch.Tensor, atol: float) -> None:
    """Equal as rotations (q ~ -q); component error, which is well conditioned unlike 1 - |dot|."""
    err = torch.minimum((a - b).norm(dim=-1), (a + b).norm(dim=-1))
    assert float(err.max()) < atol, float(err.max())


@pytest.mark.parametrize("new_fps", [60.0, 50.0, 47.3, 12.0, 30.0])
def test_constant_velocity_and_angular_velocity_are_exact(new_fps: float) -> None:
    clip = _analytic_clip()
    out = resample(clip, new_fps)
    t = torch.arange(out.num_frames, dtype=torch.float64) / new_fps
    pos, quat, joints = _state(t)
    torch.testing.assert_close(out.root_pos, pos, atol=1e-12, rtol=0)
    torch.testing.assert_close(out.joint_pos, joints, atol=1e-12, rtol=0)
    # A constant angular velocity about a fixed axis is a great circle: slerp is exact.
    _same_rotation(out.root_quat, quat, atol=1e-12)
    assert out.fps == new_fps
    assert (out.name, out.robot, out.source, out.licence) == (clip.name, clip.robot, clip.source, clip.licence)


def test_lerp_would_not_be_exact() -> None:
    """Guard that the rotation test above is sensitive: a normalised lerp is off between frames."""
    clip = _analytic_clip(num_frames=7, fps=5.0)  # 0.42 rad between frames
    q0, q1 = clip.root_quat[2], clip.root_quat[3]
    nlerp = rot.normalize(0.5 * (q0 + q1))
    exact = _state(torch.tensor(2.3 / 5.0, dtype=torch.float64))[1]
    assert float(1 - (nlerp * exact).sum().abs()) > 1e-4


def test_start_and_end_kept() -> None:
    clip = _analytic_clip(num_frames=31, fps=30.0)  # 1 s
    out = resample(clip, 60.0)
    assert out.num_frames == 61
    torch.testing.assert_close(out.root_pos[0], clip.root_pos[0], atol=0, rtol=0)
    torch.testing.assert_close(out.root_pos[-1], clip.root_pos[-1], atol=1e-14, rtol=0)
    torch.testing.assert_close(out.joint_pos[-1], clip.joint_pos[-1], atol=1e-14, rtol=0)
    _same_rotation(out.root_quat[-1], clip.root_quat[-1], atol=1e-14)
    assert out.duration == pytest.approx(clip.duration)
    # A period that does not divide the duration: never extrapolates past the end ...
    out = resample(clip, 47.3)
    assert out.duration <= clip.duration and clip.duration - out.duration < 1 / 47.3
    # ... unless asked to land on it exactly, with the rate adjusted slightly.
    out = resample(clip, 47.3, keep_end=True)
    assert out.duration == pytest.approx(clip.duration, abs=1e-12)
    assert abs(out.fps - 47.3) / 47.3 < 0.02
    assert out.meta["resample_fps_requested"] == 47.3
    torch.testing.assert_close(out.root_pos[-1], clip.root_pos[-1], atol=1e-12, rtol=0)


def test_same_fps_is_identity() -> None:
    clip = _analytic_clip()
    out = resample(clip, clip.fps)
    torch.testing.assert_close(out.root_pos, clip.root_pos, atol=1e-15, rtol=0)
    torch.testing.assert_close(out.root_quat, clip.root_quat, atol=1e-15, rtol=0)
    assert torch.equal(out.synthetic, clip.synthetic)


def test_synthetic_mask_nearest_and_meta() -> None:
    clip = _analytic_clip(num_frames=11, fps=10.0)
    out = resample(clip, 40.0)
    t = torch.arange(out.num_frames, dtype=torch.float64) / 40.0
    nearest = torch.floor(t * 10.0 + 0.5).long()
    assert torch.equal(out.synthetic, clip.synthetic[nearest])
    assert out.meta["source_fps"] == 10.0
    assert resample(out, 25.0).meta["source_fps"] == 10.0  # the original rate survives repeated resampling


def test_resample_times_arbitrary_shapes_and_range() -> None:
    clip = _analytic_clip()
    times = torch.rand(4, 9, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * clip.duration
    s = resample_times(clip, times)
    pos, quat, joints = _state(times)
    assert s.root_pos.shape == (4, 9, 3) and s.root_quat.shape == (4, 9, 4) and s.joint_pos.shape == (4, 9, 12)
    assert s.synthetic.shape == (4, 9) and s.synthetic.dtype == torch.bool
    torch.testing.assert_close(s.root_pos, pos, atol=1e-12, rtol=0)
    torch.testing.assert_close(s.joint_pos, joints, atol=1e-12, rtol=0)
    _same_rotation(s.root_quat, quat, atol=1e-12)
    with pytest.raises(ValueError, match="outside the clip"):
        resample_times(clip, torch.tensor([0.5, clip.duration + 0.1]))
    with pytest.raises(ValueError, match="outside the clip"):
        resample_times(clip, torch.tensor([-0.01]))
    held = resample_times(clip, torch.tensor([-1.0, clip.duration + 1.0]), clamp=True)
    torch.testing.assert_close(held.root_pos, clip.root_pos[[0, -1]], atol=0, rtol=0)


def test_single_frame_clip() -> None:
    clip = _analytic_clip(num_frames=1)
    out = resample(clip, 100.0)
    assert out.num_frames == 1
    s = resample_times(clip, torch.zeros(3, dtype=torch.float64))
    assert torch.equal(s.root_pos, clip.root_pos.expand(3, 3))


def test_quaternion_sign_flip_in_source_takes_short_path() -> None:
    t = torch.arange(5, dtype=torch.float64) / 10.0
    q = rot.from_axis_angle(AXIS.expand(5, 3), 0.5 * t)
    q[2] = -q[2]  # same rotations, one stored in the other hemisphere
    clip = MotionClip(name="f", robot="aliengo", fps=10.0, root_pos=torch.zeros(5, 3),
                      root_quat=q, joint_pos=torch.zeros(5, 12))
    out = resample(clip, 40.0)
    exact = rot.from_axis_angle(AXIS.expand(out.num_frames, 3), 0.5 * torch.arange(out.num_frames, dtype=torch.float64) / 40.0)
    _same_rotation(out.root_quat, exact, atol=1e-12)


def test_real_clip_round_trip(mocap_dir: Path) -> None:
    clip = read_clip(mocap_dir / "amp_a1/trot1.txt")
    up = resample(clip, 4 * clip.fps)
    back = resample(up, clip.fps)
    n = min(back.num_frames, clip.num_frames)
    torch.testing.assert_close(back.root_pos[:n], clip.root_pos[:n], atol=1e-9, rtol=0)
    torch.testing.assert_close(back.joint_pos[:n], clip.joint_pos[:n], atol=1e-9, rtol=0)
    down = resample(clip, 50.0)
    assert down.num_frames == math.floor(clip.duration * 50.0 + 1e-6) + 1
    assert down.meta["source_fps"] == pytest.approx(1 / 0.01677)


def test_batched_query_equals_one_at_a_time() -> None:
    # the speed (target < 1 s for 200k times) is a figure of benchmarks/unit_timings.py
    clip = _analytic_clip(num_frames=2000, fps=50.0)
    times = torch.rand(200_000, dtype=torch.float64, generator=torch.Generator().manual_seed(0)) * clip.duration
    s = resample_times(clip, times)
    assert s.root_pos.shape == (200_000, 3)
    for i in (0, 7, 99_999, 199_999):
        one = resample_times(clip, times[i:i + 1])
        torch.testing.assert_close(one.root_pos[0], s.root_pos[i], rtol=0, atol=1e-12)
        torch.testing.assert_close(one.joint_pos[0], s.joint_pos[i], rtol=0, atol=1e-12)
