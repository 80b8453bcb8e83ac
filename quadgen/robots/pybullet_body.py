"""The robot in PyBullet, addressed in quadgen's conventions.

Two PyBullet conventions are converted here and nowhere else:

* PyBullet's base position/orientation (``resetBasePositionAndOrientation``,
  ``getBasePositionAndOrientation``) is the pose of the base link's *inertial*
  frame (centre of mass, principal axes of the URDF ``<inertial><origin>``),
  not of the URDF link frame (REFERENCE.md section 4). For the AlienGo the two
  differ by 9 mm. quadgen's root pose is the trunk *link* frame (as in the FK
  and MuJoCo's free joint), so ``set_state`` composes the link pose with the
  local inertial frame from ``getDynamicsInfo`` before handing it over, and
  reading it back does the inverse. Links are read with ``getLinkState``'s
  ``worldLinkFramePosition`` (index 4/5), the URDF link frame, not the COM.
* quaternions are x, y, z, w in PyBullet; callers pass w, x, y, z. For the
  Laikago the base orientation given to PyBullet is ``q_root *
  urdf_base_rotation`` (its chassis frame, see ``spec.py``).

Inertias are taken from the URDF (``URDF_USE_INERTIA_FROM_FILE``) rather
than recomputed from the collision shapes, except for the Laikago whose file
has zero inertia tensors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from quadgen.robots.spec import get_kinematics
from quadgen.robots.spec import get_robot
from quadgen.utils.arrays import float_vector



def _wxyz_to_xyzw(q: np.ndarray) -> list[float]:
    return [float(q[1]), float(q[2]), float(q[3]), float(q[0])]


def _xyzw_to_wxyz(q) -> np.ndarray:
    return np.array([q[3], q[0], q[1], q[2]], dtype=np.float64)


@dataclass
class PybulletRobot:
    """A loaded robot: ``body_id`` in ``client_id``; ``joint_indices`` the
    PyBullet joint index of each canonical joint; ``foot_link_indices`` the
    toe links FR, FL, RR, RL; ``link_indices`` one PyBullet link index per FK
    link (``-1`` = base) in ``RobotKinematics.link_names`` order."""

    client_id: int
    body_id: int
    name: str
    joint_indices: tuple[int, ...]
    foot_link_indices: tuple[int, ...]
    link_indices: tuple[int, ...]
    link_names: tuple[str, ...]
    base_rotation: np.ndarray = field(repr=False)
    _inertial_pos: tuple = field(repr=False, default=(0.0, 0.0, 0.0))
    _inertial_orn: tuple = field(repr=False, default=(0.0, 0.0, 0.0, 1.0))

    # -- pose conversions ---------------------------------------------------
    def _link_to_inertial(self, pos, orn_xyzw):
        return pb.multiplyTransforms(pos, orn_xyzw, self._inertial_pos, self._inertial_orn,
                                     physicsClientId=self.client_id)

    def _inertial_to_link(self, pos, orn_xyzw):
        ip, io = pb.invertTransform(self._inertial_pos, self._inertial_orn, physicsClientId=self.client_id)
        return pb.multiplyTransforms(pos, orn_xyzw, ip, io, physicsClientId=self.client_id)

    def set_state(self, root_pos, root_quat_wxyz, joint_pos, joint_vel=None) -> None:
        """Trunk link-frame pose (body orientation, w-x-y-z) and 12 canonical
        joint angles; base and joint velocities are set to zero (or ``joint_vel``)."""
        pos = float_vector(root_pos, 3)
        q = float_vector(root_quat_wxyz, 4)
        q = q / np.linalg.norm(q)
        trunk = np.empty(4)
        # q_trunk = q_root * q_base (Hamilton product, w-x-y-z)
        w1, x1, y1, z1 = q
        w2, x2, y2, z2 = self.base_rotation
        trunk[:] = [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
        ipos, iorn = self._link_to_inertial(pos.tolist(), _wxyz_to_xyzw(trunk))
        cid = self.client_id
        pb.resetBasePositionAndOrientation(self.body_id, ipos, iorn, physicsClientId=cid)
        pb.resetBaseVelocity(self.body_id, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        angles = float_vector(joint_pos, 12)
        vel = np.zeros(12) if joint_vel is None else float_vector(joint_vel, 12)
        for j, a, v in zip(self.joint_indices, angles, vel):
            pb.resetJointState(self.body_id, j, float(a), float(v), physicsClientId=cid)

    def trunk_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, w-x-y-z quaternion) of the trunk *link* frame (URDF axes)."""
        ipos, iorn = pb.getBasePositionAndOrientation(self.body_id, physicsClientId=self.client_id)
        pos, orn = self._inertial_to_link(ipos, iorn)
        return np.array(pos), _xyzw_to_wxyz(orn)

    def link_positions(self) -> np.ndarray:
        """(L, 3) world positions of the URDF link frames, FK link order."""
        base_pos, _ = self.trunk_pose()
        child = [i for i in self.link_indices if i >= 0]
        states = pb.getLinkStates(self.body_id, child, computeForwardKinematics=True,
                                  physicsClientId=self.client_id)
        by_index = {i: np.array(s[4]) for i, s in zip(child, states)}
        return np.stack([base_pos if i < 0 else by_index[i] for i in self.link_indices])

    def foot_positions(self) -> np.ndarray:
        """(4, 3) world toe-link origins, FR, FL, RR, RL."""
        states = pb.getLinkStates(self.body_id, list(self.foot_link_indices), computeForwardKinematics=True,
                                  physicsClientId=self.client_id)
        return np.array([s[4] for s in states])

    def joint_positions(self) -> np.ndarray:
        states = pb.getJointStates(self.body_id, list(self.joint_indices), physicsClientId=self.client_id)
        return np.array([s[0] for s in states])


def load_robot(client_id: int, name: str = "aliengo", fixed_base: bool = False,
               flags: int | None = None) -> PybulletRobot:
    """Load ``name``'s URDF into a connected PyBullet client and map its
    joints/links to quadgen's canonical order (by name)."""
    spec, kin = get_robot(name), get_kinematics(name)
    if flags is None:
        flags = 0 if spec.name == "laikago" else pb.URDF_USE_INERTIA_FROM_FILE
    body = pb.loadURDF(str(spec.urdf_path), useFixedBase=fixed_base, flags=flags, physicsClientId=client_id)
    joint_by_name: dict[str, int] = {}
    link_by_name: dict[str, int] = {}
    for j in range(pb.getNumJoints(body, physicsClientId=client_id)):
        info = pb.getJointInfo(body, j, physicsClientId=client_id)
        joint_by_name[info[1].decode()] = j
        link_by_name[info[12].decode()] = j
    base_name = pb.getBodyInfo(body, physicsClientId=client_id)[0].decode()
    link_by_name[base_name] = -1
    if base_name != spec.trunk_link:
        raise ValueError(f"{spec.urdf_path}: PyBullet base link is {base_name!r}, expected {spec.trunk_link!r}")

    def look(table, n, what):
        if n not in table:
            raise ValueError(f"{spec.urdf_path}: PyBullet has no {what} named {n!r}")
        return table[n]

    dyn = pb.getDynamicsInfo(body, -1, physicsClientId=client_id)
    return PybulletRobot(
        client_id=client_id, body_id=body, name=spec.name,
        joint_indices=tuple(look(joint_by_name, n, "joint") for n in spec.joint_names),
        foot_link_indices=tuple(look(link_by_name, n, "link") for n in spec.foot_links),
        link_indices=tuple(look(link_by_name, n, "link") for n in kin.link_names),
        link_names=kin.link_names,
        base_rotation=spec.urdf_base_rotation.numpy().copy(),
        _inertial_pos=tuple(dyn[3]), _inertial_orn=tuple(dyn[4]),
    )
