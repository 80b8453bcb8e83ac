"""MuJoCo and PyBullet agree on the same robot holding the same joint targets.

Both backends are built from the same URDF with the same PD law
(``tau = clip(kp (q* - q) - kd qdot, +-tau_max)`` every 5 ms physics step).
Each case starts both from the same state (level trunk, toes resting on the
ground, joints at the targets) and holds the targets; the trunk height,
orientation, joint angles and toe positions are compared.

Tolerances, from the measured differences (printed by the test; see the
report of the evaluation helper):

* stiff PD (Kp 200, Kd 4): the robot barely sags, so what remains is contact
  modelling: MuJoCo's soft contacts (solref 0.02 s) let the loaded toes sink
  a few millimetres, Bullet's are nearly rigid. Measured: 4 mm height,
  <0.2 deg, 0.02 rad, 7 mm toes -> tolerances 1 cm, 1 deg, 0.05 rad, 1.5 cm.
* the spec's Kp 40, Kd 1.2: each leg sags by its share of the 20.6 kg, and
  with four feet that share is statically indeterminate: it is set by each
  engine's contact solver (MuJoCo's soft contacts spread it evenly, Bullet's
  rigid ones do not), and 10-20 N moved between legs is 0.1-0.2 rad of sag
  at 40 N m/rad. Measured for the crouched pose: 1.5 cm, 3.5 deg, 0.15 rad,
  3 cm -> tolerances 3 cm, 6 deg, 0.25 rad, 5 cm. The default pose held at
  Kp 40 is only marginally stable (the trunk sinks 10 cm and pitches nose up
  in both engines); MuJoCo settles, while in PyBullet the stance starts to
  roll after ~1.2 s and tips over after ~3 s. It is compared at 1 s.
  Sagging at Kp 40, a rear thigh box comes within millimetres of the ground
  (crouched pose: MuJoCo reports it touching, PyBullet not), so body
  contact is compared only at the stiff gains.
"""

import math

import numpy as np
import pytest
import torch

from quadgen.robots import get_kinematics, get_robot
from quadgen.sim.state import ReferenceState

from quadgen.sim import mujoco_backend
from quadgen.sim.pybullet_backend import PybulletBackend

SPEC = get_robot("aliengo")
DEFAULT = tuple(SPEC.default_joint_pos.tolist())
CROUCHED = (0.0, 1.0, -1.9) * 4  # about the AlienGo clips' mean stance

# (name, pose, kp, kd, seconds, tolerances: height m, orientation rad, joints rad, toes m)
CASES = [
    ("default_stiff", DEFAULT, 200.0, 4.0, 2.0, (0.01, math.radians(1.0), 0.05, 0.015)),
    ("crouched_stiff", CROUCHED, 200.0, 4.0, 2.0, (0.01, math.radians(1.0), 0.05, 0.015)),
    ("crouched_spec", CROUCHED, SPEC.kp, SPEC.kd, 2.0, (0.03, math.radians(6.0), 0.25, 0.05)),
    ("default_spec", DEFAULT, SPEC.kp, SPEC.kd, 1.0, (0.03, math.radians(6.0), 0.25, 0.05)),
]


def start_state(pose) -> ReferenceState:
    q = torch.tensor(pose, dtype=torch.float32)
    toes = get_kinematics("aliengo").foot_positions_base(q.double())
    height = float(-toes[:, 2].min()) + SPEC.foot_radius  # lowest toe sphere resting on z = 0
    return ReferenceState(torch.tensor([[0.0, 0.0, height]]), torch.tensor([[1.0, 0.0, 0.0, 0.0]]),
                          torch.zeros(1, 3), torch.zeros(1, 3), q[None], torch.zeros(1, 12))


def hold(backend, pose, kp, kd, seconds):
    backend.reset_to(torch.arange(1), start_state(pose))
    backend.set_pd_gains(torch.arange(1), torch.tensor([kp]), torch.tensor([kd]))
    target = torch.tensor(pose, dtype=torch.float32)[None]
    for _ in range(int(round(seconds / (4 * backend.physics_dt)))):
        state = backend.step(target, 4)
    return state


def quat_angle(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(2 * torch.acos((a * b).sum().abs().clamp(max=1.0)))


@pytest.mark.parametrize("name,pose,kp,kd,seconds,tol", CASES, ids=[c[0] for c in CASES])
def test_same_standing_pose_in_mujoco_and_pybullet(name, pose, kp, kd, seconds, tol):
    mj = mujoco_backend.MujocoBackend("aliengo", 1, 0.005, num_threads=1)
    pb = PybulletBackend("aliengo", 1, 0.005)
    try:
        a = hold(mj, pose, kp, kd, seconds)
        b = hold(pb, pose, kp, kd, seconds)
    finally:
        mj.close()
        pb.close()
    diff = {
        "height_m": abs(float(a.base_height[0] - b.base_height[0])),
        "orientation_rad": quat_angle(a.base_quat_w[0], b.base_quat_w[0]),
        "joints_rad": float((a.joint_pos - b.joint_pos).abs().max()),
        "toes_m": float((a.foot_pos_w - b.foot_pos_w).abs().max()),
    }
    print(f"\n{name}: MuJoCo height {float(a.base_height[0]):.4f} PyBullet {float(b.base_height[0]):.4f};",
          {k: round(v, 4) for k, v in diff.items()})
    print(f"  body contact: MuJoCo {bool(a.body_contact[0])} PyBullet {bool(b.body_contact[0])}")
    assert bool(a.foot_contact.all()) and bool(b.foot_contact.all())
    if kp > SPEC.kp:  # with the sagging spec gains a rear thigh may graze the ground in one engine
        assert not bool(a.body_contact.any()) and not bool(b.body_contact.any())
    for (key, value), limit in zip(diff.items(), tol):
        assert value <= limit, f"{name}: {key} differs by {value:.4f} > {limit:.4f}"
