import math

import pytest
import torch

from quadgen.data.clip import MotionClip
from quadgen.data.dataset import DatasetConfig, GaitDataset, Segment
from quadgen.data.formats import read_clip
from quadgen.robots.spec import get_robot
from quadgen.rl.motion_library import MotionLibrary, MotionLibraryError
from quadgen.sim.backend import ReferenceSampler
from quadgen.sim.observations import AMP_SLICES, clip_amp_observation
from quadgen.utils import rotations as rot

FPS = 30.0


def synthetic_clip(frames: int, name: str = "synthetic", joint_offset: float = 0.0, joint_rate: float = 0.0,
                   fps: float = FPS) -> MotionClip:
    """A trunk moving forward while turning and bobbing; joints = default pose + offset + rate * frame."""
    spec = get_robot("aliengo")
    t = torch.arange(frames, dtype=torch.float64) / fps
    root_pos = torch.stack([0.3 + 0.8 * t, -0.2 + 0.1 * t, 0.45 + 0.02 * torch.sin(6 * t)], dim=-1)
    yaw = 0.4 + 0.5 * t
    root_quat = rot.from_euler_xyz(0.05 * torch.sin(4 * t), 0.03 * torch.cos(5 * t), yaw)
    frame = torch.arange(frames, dtype=torch.float64).unsqueeze(-1)
    joint_pos = spec.default_joint_pos.to(torch.float64) + joint_offset + joint_rate * frame
    return MotionClip(name=name, robot="aliengo", fps=fps, root_pos=root_pos, root_quat=root_quat,
                      joint_pos=joint_pos, source=f"test/{name}")


def test_library_is_a_reference_sampler():
    lib = MotionLibrary([synthetic_clip(20)], policy_dt=0.02)
    assert isinstance(lib, ReferenceSampler)
    assert lib.num_frames == 20 and lib.num_clips == 1 and lib.obs_dim == 43


def test_amp_obs_on_frames_reproduce_the_clip_and_interpolate_between():
    clip = synthetic_clip(12)
    expected = clip_amp_observation(clip)
    lib = MotionLibrary([clip], policy_dt=1 / FPS)
    ids = torch.zeros(12, dtype=torch.long)
    on_frames = lib.amp_obs_at(ids, torch.arange(12, dtype=torch.float64) / FPS)
    torch.testing.assert_close(on_frames, expected, rtol=0, atol=1e-6)
    half = lib.amp_obs_at(ids[:11], (torch.arange(11, dtype=torch.float64) + 0.25) / FPS)
    torch.testing.assert_close(half, 0.75 * expected[:-1] + 0.25 * expected[1:], rtol=0, atol=1e-6)


def test_sampled_pairs_are_one_policy_step_apart():
    # 3 frames, policy step = frame period: s = lerp(f0, f1, a), s' = lerp(f1, f2, a) with a uniform in [0, 1].
    rate = 0.01
    clip = synthetic_clip(3, joint_rate=rate)
    obs = clip_amp_observation(clip)
    lib = MotionLibrary([clip], policy_dt=1 / FPS)
    s, s_next = lib.sample_amp_pairs(500, generator=torch.Generator().manual_seed(3))
    joints = AMP_SLICES["joint_pos"]
    # the joint angles are linear in the frame index, so they give the blend of every sample back
    blend = ((s[:, joints] - obs[0, joints]) / rate).mean(dim=-1, keepdim=True)
    assert float(blend.min()) >= -1e-3 and float(blend.max()) <= 1 + 1e-3
    assert 0.4 < float(blend.mean()) < 0.6  # uniform times, not always a frame
    torch.testing.assert_close(s, (1 - blend) * obs[0] + blend * obs[1], rtol=0, atol=2e-4)
    torch.testing.assert_close(s_next, (1 - blend) * obs[1] + blend * obs[2], rtol=0, atol=2e-4)


def test_policy_step_shorter_than_a_frame():
    clip = synthetic_clip(10)
    obs = clip_amp_observation(clip)
    lib = MotionLibrary([clip], policy_dt=0.02)  # 0.6 of a frame at 30 fps
    ids = torch.zeros(1, dtype=torch.long)
    s_next = lib.amp_obs_at(ids, torch.tensor([2 / FPS + 0.02], dtype=torch.float64))
    torch.testing.assert_close(s_next[0], 0.4 * obs[2] + 0.6 * obs[3], rtol=0, atol=1e-6)


def test_clips_are_drawn_in_proportion_to_weight_times_duration():
    clips = [synthetic_clip(31, "a", joint_offset=0.1), synthetic_clip(61, "b", joint_offset=-0.1),
             synthetic_clip(31, "c", joint_offset=0.0)]
    lib = MotionLibrary(clips, policy_dt=0.02, weights=[3.0, 1.0, 0.0])
    # durations 1 s and 2 s, weights 3 and 1 -> probabilities 0.6 and 0.4, and never the weight-0 clip
    torch.testing.assert_close(lib.clip_probability, torch.tensor([0.6, 0.4, 0.0], dtype=torch.float64))
    s, _ = lib.sample_amp_pairs(20000, generator=torch.Generator().manual_seed(0))
    offset = (s[:, AMP_SLICES["joint_pos"]] - get_robot("aliengo").default_joint_pos).mean(dim=-1)
    from_a = (offset > 0.05).float().mean().item()
    from_b = (offset < -0.05).float().mean().item()
    assert abs(from_a - 0.6) < 0.02 and abs(from_b - 0.4) < 0.02
    assert from_a + from_b == pytest.approx(1.0)


def test_reference_states_match_the_clip(mocap_dir):
    clip = read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt")
    lib = MotionLibrary([clip], policy_dt=0.02)
    frames = torch.tensor([0, 7, 100, clip.num_frames - 1])
    state = lib.states_at(torch.zeros(4, dtype=torch.long), frames.double() / clip.fps)
    assert torch.equal(state.base_pos_w[:, :2], torch.zeros(4, 2))
    torch.testing.assert_close(state.base_pos_w[:, 2], clip.root_pos[frames, 2].float())
    torch.testing.assert_close(state.base_quat_w, clip.root_quat[frames].float(), atol=1e-6, rtol=0)
    torch.testing.assert_close(state.joint_pos, clip.joint_pos[frames].float())
    torch.testing.assert_close(state.joint_vel, clip.joint_vel[frames].float())
    torch.testing.assert_close(state.base_lin_vel_w, clip.root_lin_vel_world[frames].float())
    # world angular velocity: its trunk-frame version is the clip's
    ang_b = rot.rotate_inverse(state.base_quat_w, state.base_ang_vel_w)
    torch.testing.assert_close(ang_b, clip.base_ang_vel[frames].float(), atol=1e-5, rtol=1e-5)

    # between frames 7 and 8: slerp of the orientation, linear joints
    mid = lib.states_at(torch.zeros(1, dtype=torch.long), torch.tensor([7.5 / clip.fps], dtype=torch.float64))
    expected_q = rot.slerp(clip.root_quat[7:8], clip.root_quat[8:9], torch.tensor([0.5], dtype=torch.float64))
    torch.testing.assert_close(mid.base_quat_w, expected_q.float(), atol=1e-6, rtol=0)
    torch.testing.assert_close(mid.joint_pos, (0.5 * (clip.joint_pos[7] + clip.joint_pos[8])).float()[None])

    sampled = lib.sample_states(256, generator=torch.Generator().manual_seed(1))
    assert torch.equal(sampled.base_pos_w[:, :2], torch.zeros(256, 2))
    torch.testing.assert_close(sampled.base_quat_w.norm(dim=-1), torch.ones(256))
    z = clip.root_pos[:, 2].float()
    assert float(sampled.base_pos_w[:, 2].min()) >= float(z.min()) - 1e-6
    assert float(sampled.base_pos_w[:, 2].max()) <= float(z.max()) + 1e-6
    lo, hi = clip.joint_pos.min(0).values.float(), clip.joint_pos.max(0).values.float()
    assert bool(((sampled.joint_pos >= lo - 1e-6) & (sampled.joint_pos <= hi + 1e-6)).all())


def test_short_clip_is_rejected_by_name():
    with pytest.raises(MotionLibraryError, match="tiny_clip.*shorter than two policy steps"):
        MotionLibrary([synthetic_clip(20), synthetic_clip(2, "tiny_clip")], policy_dt=0.02)


def test_bad_weights_and_mixed_robots():
    with pytest.raises(MotionLibraryError, match="2 weights for 1 clips"):
        MotionLibrary([synthetic_clip(20)], policy_dt=0.02, weights=[1, 2])
    with pytest.raises(MotionLibraryError, match="weight must be finite"):
        MotionLibrary([synthetic_clip(20, "neg")], policy_dt=0.02, weights=[-1.0])
    with pytest.raises(MotionLibraryError, match="every clip has weight 0"):
        MotionLibrary([synthetic_clip(20)], policy_dt=0.02, weights=[0.0])


def test_from_dataset_adds_extra_clips():
    segments = [Segment(clip=synthetic_clip(40, "trot_a"), gait="trotting", split="train", origin="a", start=0, end=40),
                Segment(clip=synthetic_clip(40, "trot_test"), gait="trotting", split="test", origin="a", start=40, end=80),
                Segment(clip=synthetic_clip(40, "pace_a"), gait="pacing", split="train", origin="b", start=0, end=40)]
    dataset = GaitDataset(segments, DatasetConfig(), robot="aliengo", fps=FPS)
    generated = synthetic_clip(25, "generated_trot")
    lib = MotionLibrary.from_dataset(dataset, "trotting", extra_clips=[generated], policy_dt=0.02)
    assert lib.clip_names == ["trot_a", "generated_trot"]
    assert math.isclose(lib.total_duration, 39 / FPS + 24 / FPS)
    with pytest.raises(MotionLibraryError, match="gait 'gallop'"):
        MotionLibrary.from_dataset(dataset, "gallop", policy_dt=0.02)


def test_added_clips_get_their_configured_share_not_their_duration():
    from types import SimpleNamespace

    from quadgen.data.gait import ideal_clip
    from quadgen.rl.motion_library import MotionLibrary

    mocap = [ideal_clip("aliengo", "trot", 60, name="mocap")]  # ~2 s
    added = [ideal_clip("aliengo", "trot", 90, name=f"gen{i}") for i in range(20)]  # ~60 s
    dataset = SimpleNamespace(clips=lambda gait, split: list(mocap))
    by_duration = MotionLibrary.from_dataset(dataset, "trot", extra_clips=added)
    d_added, d_mocap = sum(c.duration for c in added), mocap[0].duration
    assert float(by_duration.clip_probability[1:].sum()) == pytest.approx(d_added / (d_added + d_mocap))
    for share in (0.5, 0.2):
        lib = MotionLibrary.from_dataset(dataset, "trot", extra_clips=added, extra_share=share)
        assert float(lib.clip_probability[1:].sum()) == pytest.approx(share)
        # within the added group still by duration (all equal here)
        assert torch.allclose(lib.clip_probability[1:], torch.full((20,), share / 20, dtype=torch.float64))
        drawn = lib.sample_clips(200_000, torch.Generator().manual_seed(0))
        assert float((drawn > 0).double().mean()) == pytest.approx(share, abs=0.005)
