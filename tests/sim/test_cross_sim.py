"""MuJoCo and PyBullet agree on the same robot holding the same joint targets.

Both backends are built from the same URDF with the same PD law
(``tau = clip(kp (q* - q) - kd qdot, +-tau_max)`` every 5 ms physics step).
Each case starts both from the same state (level trunk, toes resting on the
ground, joints at the targets) and holds the targets; the trunk height,
orientation, joint angles and toe positions are compared.

Tolerances come from the physics of the two models, computed in
:func:`physics_tolerances` for each pose and gain (measured differences, printed
by the test, in brackets):

* joints: with four feet down the weight's split between legs is statically
  indeterminate and each engine's contact solver settles it its own way, so a
  leg may carry anything from none to all of its quarter share differently in
  the two engines. The bound is the sag of the most loaded joint under a full
  quarter of the weight, tau / Kp with tau = J^T (m g / 4) from the FK
  Jacobian: 0.041-0.050 rad at Kp 200, 0.20-0.25 rad at the spec's Kp 40
  (measured 0.02 and 0.15 rad).
* height: MuJoCo's soft contact sinks by g tau_c^2 = 3.9 mm under load (solref
  time constant tau_c = 0.02 s; Bullet's contacts are near-rigid), plus the
  trunk drop that joint bound allows, sum_i |dz_toe / dq_i| x sag_i
  (measured 4 mm at Kp 200, 1.5 cm at Kp 40).
* orientation: that height difference over the narrower support baseline (the
  toes' lateral spacing) (measured < 0.2 deg / 3.5 deg).
* toes: the joint bound moved through the leg, sum_i |dp_toe / dq_i| x sag_i,
  plus the contact sink (measured 7 mm / 3 cm).

The old stance, all legs at (0, 0.8, -1.5), held at the spec's Kp 40 is only
marginally stable: the trunk sinks and pitches nose up in both engines; MuJoCo
settles (tilt ~15 deg), while in PyBullet the stance starts to roll after ~1.2 s
and the robot turns over by 4 s. That is asserted as such
(:func:`test_symmetric_pose_at_spec_gains_tips_over_in_pybullet_only`). The
default pose since issue 13 (rear thighs 1.0) stands level in both engines and
is compared after 3 s.
Sagging at Kp 40, a rear thigh comes within millimetres of the ground (MuJoCo
reports it touching now and then, PyBullet not), so body contact is compared
only at the stiff gains.
"""

import math

import mujoco
import pytest
import torch

from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.sim.state import ReferenceState

from quadgen.sim import mujoco_backend
from quadgen.sim.pybullet_backend import PybulletBackend

SPEC = get_robot("aliengo")
DEFAULT = tuple(SPEC.default_joint_pos.tolist())
CROUCHED = (0.0, 1.0, -1.9) * 4  # about the AlienGo clips' mean stance

# (name, pose, kp, kd, seconds compared)
#: All four legs at (0, 0.8, -1.5), the default before issue 13. The default (rear thighs 1.0) starts
#: with the rear toes 1 cm up; at Kp 200, Kd 4 that drop makes the trunk hop in MuJoCo (a stiff,
#: underdamped stance), which says nothing about the engines' agreement, so the stiff case stands level.
SYMMETRIC = (0.0, 0.8, -1.5) * 4
CASES = [
    ("symmetric_stiff", SYMMETRIC, 200.0, 4.0, 2.0),
    ("crouched_stiff", CROUCHED, 200.0, 4.0, 2.0),
    ("crouched_spec", CROUCHED, SPEC.kp, SPEC.kd, 2.0),
    ("default_spec", DEFAULT, SPEC.kp, SPEC.kd, 3.0),
]
GRAVITY = 9.81


def physics_tolerances(pose, kp: float) -> dict[str, float]:
    """Bounds on the MuJoCo - PyBullet differences from the models' physics (module docstring)."""
    model = mujoco_backend.MujocoBackend("aliengo", 1, 0.005, num_threads=1).model
    mass = float(model.body_mass.sum())
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    sink = GRAVITY * float(model.geom_solref[ground, 0]) ** 2                 # soft-contact static sink
    kin = get_kinematics("aliengo")
    q = torch.tensor(pose, dtype=torch.float64)
    jac = torch.autograd.functional.jacobian(lambda x: kin.foot_positions_base(x), q)    # (4, 3, 12)
    torque = (jac[:, 2, :] * (mass * GRAVITY / 4)).abs().max(dim=0).values             # (12,) quarter weight
    sag = torque / kp                                                                  # rad per joint
    drop = float((jac[:, 2, :].abs() * sag).sum(dim=1).max())                          # m, worst leg
    toe_move = float((jac.norm(dim=1) * sag).sum(dim=1).max())
    toes = kin.foot_positions_base(q)
    lateral = float(toes[:, 1].max() - toes[:, 1].min())
    height = sink + drop
    return {"height_m": height, "orientation_rad": math.asin(min(1.0, height / lateral)),
            "joints_rad": float(sag.max()), "toes_m": toe_move + sink}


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


@pytest.mark.parametrize("name,pose,kp,kd,seconds", CASES, ids=[c[0] for c in CASES])
def test_same_standing_pose_in_mujoco_and_pybullet(name, pose, kp, kd, seconds):
    tol = physics_tolerances(pose, kp)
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
    print("  physics bounds:", {k: round(v, 4) for k, v in tol.items()})
    for key, value in diff.items():
        assert value <= tol[key], f"{name}: {key} differs by {value:.4f} > {tol[key]:.4f}"


def _tilt_rad(quat_wxyz: torch.Tensor) -> float:
    """Angle between the trunk's z axis and the world's."""
    _, x, y, _ = quat_wxyz.tolist()
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


def test_symmetric_pose_at_spec_gains_tips_over_in_pybullet_only():
    """The old all-(0, 0.8, -1.5) stance held at Kp 40 for 4 s: MuJoCo settles crouched and tilted
    (measured 0.29 m, 14.5 deg, all feet down); PyBullet rolls onto its back
    (measured 179 deg, no foot in contact). A documented instability, asserted
    so that a change in either engine's behaviour is seen."""
    mj = mujoco_backend.MujocoBackend("aliengo", 1, 0.005, num_threads=1)
    pb = PybulletBackend("aliengo", 1, 0.005)
    try:
        a = hold(mj, SYMMETRIC, SPEC.kp, SPEC.kd, 4.0)
        b = hold(pb, SYMMETRIC, SPEC.kp, SPEC.kd, 4.0)
    finally:
        mj.close()
        pb.close()
    assert _tilt_rad(a.base_quat_w[0]) < math.radians(25) and bool(a.foot_contact.all())
    assert float(a.base_height[0]) > 0.2
    assert _tilt_rad(b.base_quat_w[0]) > math.radians(90)          # upside down
    assert not bool(b.foot_contact.any()) and float(b.base_height[0]) < 0.15
