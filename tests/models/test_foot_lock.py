"""Foot locking pins planted toes by leg IK and leaves everything else alone."""


import pytest
import torch

from quadgen.metrics.inbetween import penetration_depth, per_sequence_metrics, split_windows
from quadgen.models import state as st
from quadgen.models.foot_lock import FootLockConfig, lock_feet
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.utils import rotations as rot

ROBOT = "aliengo"
FPS = 30.0


def _toes(states: torch.Tensor) -> torch.Tensor:
    p, q, j = st.unpack_state(states.double())
    return get_kinematics(ROBOT).forward(p, q, j).foot_pos


def _bobbing_slide(T: int = 16, speed: float = 0.6) -> tuple[torch.Tensor, torch.Tensor]:
    """Default pose carried along x at ``speed``: every toe skates. The trunk dips in frames 5-9 so
    that only there the toes are low enough to count as planted. Returns (start (1, 21), frames)."""
    spec = get_robot(ROBOT)
    n = T + 1
    pos = torch.zeros(n, 3, dtype=torch.float64)
    pos[:, 0] = speed * torch.arange(n, dtype=torch.float64) / FPS
    pos[:, 2] = spec.standing_height + 0.08
    pos[5:10, 2] = spec.standing_height + 0.01
    q = rot.yaw_quaternion(torch.zeros(n, dtype=torch.float64))
    s = st.pack_state(pos, q, spec.default_joint_pos.expand(n, 12))
    return s[:1], s[1:].unsqueeze(0)


def test_planted_run_is_pinned_and_released_smoothly():
    start, frames = _bobbing_slide()
    cfg = FootLockConfig(enabled=True, release_frames=3)
    out = lock_feet(frames, start, ROBOT, cfg)
    before, after = _toes(frames)[0], _toes(out)[0]  # (T, 4, 3), frame k = sequence frame k + 1
    radius = get_robot(ROBOT).foot_radius
    run = slice(4, 9)  # sequence frames 5..9
    # inside the run: every toe stays where the run began, on the ground
    assert (after[run, :, :2] - after[4:5, :, :2]).abs().max() < 2e-4
    assert (after[run, :, 2] - radius).abs().max() < 2e-4
    assert (before[run, :, :2] - before[4:5, :, :2]).abs().max() > 0.05  # it did skate before
    # the trunk is never moved; frames before the run and after the release are untouched
    assert torch.equal(out[..., :st.JOINTS.start], frames[..., :st.JOINTS.start])
    assert torch.equal(out[0, :4], frames[0, :4]) and torch.equal(out[0, 12:], frames[0, 12:])
    # release: the offset fades 3/4, 2/4, 1/4 over the three frames after the run
    off = (after - before)[..., 0]  # x offset (B-less: T, 4)
    last = off[8]
    for k, w in enumerate((0.75, 0.5, 0.25)):
        assert torch.allclose(off[9 + k], w * last, atol=2e-4), k


def test_last_frame_and_unplanted_motion_are_exact():
    spec = get_robot(ROBOT)
    start, frames = _bobbing_slide()
    frames[..., 2] = spec.standing_height + 0.08  # no toe is ever low: nothing to lock
    assert torch.equal(lock_feet(frames, start, ROBOT), frames)
    start, frames = _bobbing_slide(T=8)
    frames[..., 2] = spec.standing_height + 0.01  # planted all the way to the last frame
    out = lock_feet(frames, start, ROBOT)
    assert torch.equal(out[:, -1], frames[:, -1])


@pytest.mark.parametrize("gait", ["trotting", "pacing"])
def test_lock_removes_the_skating_of_mean_regressed_real_motion(a1_dataset, gait):
    """Real A1 windows whose joint angles are box-filtered over 5 frames (what a network regressing
    to the mean does to a stance): the toes skate and dip. Locked, the skating falls below the
    filtered motion's, nothing sinks, the trunk and the last frame are exactly as given."""
    ds = a1_dataset
    C, n = 10, 20
    w, sources = split_windows(ds, gait, C + n + 1, "test", 5, with_sources=True)
    assert w.shape[0] >= 2, gait
    ctx, gt = w[:, :C], w[:, C:C + n]
    joints = torch.nn.functional.avg_pool1d(w[..., st.JOINTS].transpose(1, 2), 5, 1, 2,
                                            count_include_pad=False).transpose(1, 2)
    smoothed = gt.clone()
    smoothed[..., st.JOINTS] = joints[:, C:C + n]
    smoothed[:, -1] = gt[:, -1]
    locked = lock_feet(smoothed, ctx[:, -1], ds.robot)

    def skating(x):
        m = per_sequence_metrics(x, gt, ctx, ds.robot, dt=1 / ds.fps, sources=sources)
        return float(m["_foot_sum"].sum() / m["_foot_n"].sum())

    assert skating(locked) < 0.8 * skating(smoothed)
    spec, kin = get_robot(ds.robot), get_kinematics(ds.robot)
    depth = penetration_depth(locked[:, :-1], kin, spec.foot_radius)  # the last frame is the data's own
    assert float(depth.max()) <= 1e-3
    assert torch.equal(locked[:, -1], smoothed[:, -1])
    assert torch.equal(locked[..., :st.JOINTS.start], smoothed[..., :st.JOINTS.start])
    lo, hi = spec.lower.to(locked.dtype), spec.upper.to(locked.dtype)
    changed = (locked != smoothed).any(-1)
    assert changed.any()
    assert bool(((locked[changed][:, st.JOINTS] >= lo - 1e-9) & (locked[changed][:, st.JOINTS] <= hi + 1e-9)).all())


def test_config_ranges():
    for bad in ({"height_threshold": 0.0}, {"release_frames": -1}, {"max_offset": 0.0}, {"ik_tolerance": 1.0}):
        with pytest.raises(ValueError, match="foot_lock"):
            FootLockConfig(**bad)
