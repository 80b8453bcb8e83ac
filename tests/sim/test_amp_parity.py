"""AMP observation parity: a simulator state set to a clip frame gives the
clip's AMP observation of that frame, in MuJoCo and in PyBullet.

The discriminator compares policy transitions (from the simulator) with expert
transitions (from the clips); both go through :func:`amp_features`, but the
simulator's toe positions, trunk-frame velocities and height come from the
engine. Any convention slip between the two paths (wxyz / xyzw, world vs trunk
frame velocities, toe link vs toe sphere centre, height of the trunk link vs
the root) shows up here as an error of 1e-3 or more.

Tolerance: both sides are float32 (the simulator state and the observation
tables), so each entry can differ by a few float32 roundings of its own size
(2^-24 = 6e-8 relative per rounding; the engines' FK adds a handful): atol
1e-5 + rtol 1e-5 covers that for entries up to ~20 (joint velocities) and is
100x below the smallest convention error. Measured max differences: walk_turn 3e-8
(MuJoCo) / 6e-8 (PyBullet), limp_tripod 5e-7 / 1.7e-6 with entries up to 7.5.
"""

import pytest
import torch

from quadgen.data.formats import read_clip
from quadgen.rl.motion_library import MotionLibrary
from quadgen.sim.mujoco_backend import MujocoBackend
from quadgen.sim.observations import AMP_SLICES, amp_observation, clip_amp_observation
from quadgen.sim.pybullet_backend import PybulletBackend

FRAMES = 8


@pytest.mark.parametrize("clip_name", ["walk_turn", "limp_tripod"])
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_sim_state_at_a_clip_frame_has_the_clips_amp_observation(mocap_dir, engine, clip_name):
    clip = read_clip(mocap_dir / "arclab_aliengo" / f"{clip_name}.txt")
    assert clip.robot == "aliengo"
    lib = MotionLibrary([clip], policy_dt=0.02)
    frames = torch.linspace(1, clip.num_frames - 2, FRAMES).round().long()
    ids = torch.zeros(FRAMES, dtype=torch.long)
    times = frames.double() / clip.fps
    backend = (MujocoBackend("aliengo", FRAMES, physics_dt=0.005, num_threads=1) if engine == "mujoco"
               else PybulletBackend("aliengo", FRAMES, physics_dt=0.005))
    try:
        backend.reset_to(torch.arange(FRAMES), lib.states_at(ids, times))  # robots at their origins
        sim = amp_observation(backend.state()).float()
    finally:
        backend.close()
    expected = clip_amp_observation(clip)[frames]
    torch.testing.assert_close(lib.amp_obs_at(ids, times), expected, rtol=1e-6, atol=1e-6)
    for part, sl in AMP_SLICES.items():
        torch.testing.assert_close(sim[:, sl], expected[:, sl], rtol=1e-5, atol=1e-5, msg=lambda m, part=part: f"{part}: {m}")
    # the frames differ from one another, so a constant (e.g. a default pose) could not pass
    assert float((expected[0] - expected[-1]).abs().max()) > 0.05
