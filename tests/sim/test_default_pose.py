"""The default pose stands: zero action at the spec's Kp 40 holds the AlienGo level in both simulators.

With thigh 0.8 on all four legs (before issue 13) the trunk sank 10.3 cm with
14 deg nose-up pitch until the rear thighs touched the ground, and PyBullet
tipped over after 3-4 s. legged_gym's rear thigh 1.0 measured 3.0 deg (MuJoCo)
and 2.6 deg (PyBullet) of peak pitch and 5.8 / 4.2 cm of sag over 3 s. The
bounds: 6 deg, less than half the old failure and twice the measured peak
(allowing for solver differences); a 8 cm drop keeps the trunk 0.31 m up,
far above the 0.15 m termination height and below the old 10.3 cm; and no
thigh or calf may touch the ground, as those contacts now end an episode.
"""

import math

import pytest
import torch

from quadgen.robots.spec import get_robot
from quadgen.sim.mujoco_backend import MujocoBackend
from quadgen.sim.pybullet_backend import PybulletBackend

SPEC = get_robot("aliengo")
MAX_PITCH_DEG = 6.0
MAX_DROP_M = 0.08


def test_rear_thigh_is_legged_gyms():
    q = SPEC.default_joint_pos.reshape(4, 3)  # FR, FL, RR, RL
    assert q[:2, 1].tolist() == [0.8, 0.8] and q[2:, 1].tolist() == [1.0, 1.0]
    assert q[:, 2].tolist() == [-1.5] * 4


@pytest.mark.parametrize("backend_cls", [MujocoBackend, PybulletBackend])
def test_zero_action_stands_level_for_3_s(backend_cls):
    backend = backend_cls("aliengo", 1, 0.005, body_contact_parts=("thigh", "calf"))
    try:
        start = float(backend.state().base_height[0])
        targets = SPEC.default_joint_pos.float()[None]
        pitch, lowest, touched = 0.0, start, False
        for _ in range(150):  # 3 s of 0.02 s policy steps
            s = backend.step(targets, 4)
            g = s.projected_gravity[0]
            pitch = max(pitch, abs(math.degrees(math.atan2(float(g[0]), -float(g[2])))))
            lowest = min(lowest, float(s.base_height[0]))
            touched |= bool(s.body_contact[0])
    finally:
        backend.close()
    assert pitch < MAX_PITCH_DEG, f"peak pitch {pitch:.1f} deg"
    assert start - lowest < MAX_DROP_M, f"trunk sank {100 * (start - lowest):.1f} cm"
    assert not touched, "a thigh or calf touched the ground"


def _kneel_body_contacts(parts=None) -> int:
    """Steps (of 50) in which a robot folding its legs to kneel (thigh 1.2, calf -2.7) has body contact."""
    from quadgen.stages.config import build_component
    from quadgen.sim.config import EnvConfig
    from quadgen.sim.env import LocomotionEnv

    values = {"num_envs": 1, "randomization": {"enabled": False}, "init": {"joint_pos_noise": 0.0}}
    if parts is not None:
        values["terminations"] = {"body_contact_parts": list(parts)}
    env = LocomotionEnv(build_component(EnvConfig, values, "env"))
    env.auto_reset = False
    kneel = torch.tensor([0.0, 1.2, -2.7] * 4)
    action = ((kneel - env.default_joint_pos) / env.cfg.action_scale)[None]
    try:
        return sum(int(env.step(action)[3]["log"]["termination/body_contact"]) for _ in range(50))
    finally:
        env.close()


def test_thigh_contact_ends_an_episode_by_default_as_in_amp_for_hardware():
    # configurable: the old, thigh-blind setting sees only the hips' brief touches
    assert _kneel_body_contacts() >= _kneel_body_contacts(("trunk", "hip")) + 20
