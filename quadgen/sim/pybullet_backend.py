"""PyBullet physics backend: the second simulator of the cross-simulator evaluation.

The same robot (the ``pybullet_data`` URDF that the torch FK and the MuJoCo
model are built from), the same flat ground and the same joint control law as
:mod:`quadgen.sim.mujoco_backend` (see :mod:`quadgen.sim.backend`)::

    tau = clip(kp (q* - q) - kd qdot, -tau_max, tau_max)

evaluated by this module every physics step and applied with PyBullet's
``TORQUE_CONTROL``. PyBullet's default joint velocity motors (which would
otherwise act as a strong brake on every joint) are switched off first
(``VELOCITY_CONTROL`` with force 0), as the PyBullet quickstart guide asks
for torque control.

One PyBullet ``DIRECT`` client per robot. PyBullet has no batched stepping
(each client is an independent world and ``stepSimulation`` advances one of
them), so stepping, reading joint states and writing torques loop over the
clients in Python; that loop is the price of a second simulator and the
reason this backend is used for evaluation (a handful of robots), not for
training. Everything after the read-back is batched tensor code.

Joint limits. PyBullet creates a joint-limit constraint for every URDF joint
whose lower limit is below its upper one; the AlienGo thigh is
``continuous`` in the URDF and gets none. Every one of the 12 joints is given
the spec's range (``quadgen.robots.spec``, which adds the documented thigh
range) with ``changeDynamics(jointLowerLimit, jointUpperLimit)``, so both
simulators limit the same ranges. Bullet's limit constraints act on the
joint *velocity* only: they stop motion outwards at the limit but do not
push a joint that overshot back (measured: a leg swung into a stop by a
constant 20 N m ends 0.06-0.3 rad past it and stays there). Under the PD
law with targets inside the range the controller pulls such a joint back;
MuJoCo's soft limits instead allow a small, corrected penetration. Limit
violations are measured, not hidden, by
:func:`quadgen.metrics.locomotion.joint_limit_violation_rate`.

Conventions converted here (see :mod:`quadgen.robots.pybullet_body`):
PyBullet's base pose and linear velocity are those of the trunk's
*inertial* frame (centre of mass); quadgen's are those of the trunk *link*
frame, so the linear velocity read back is moved to the link origin with
``v_link = v_com + w x (p_link - p_com)``. Quaternions come out w, x, y, z.

Friction: Bullet multiplies the friction coefficients of the two touching
bodies. The plane keeps its URDF coefficient 1 and every robot link is set
to 1 at load (Bullet's default is 0.5), so the effective coefficient is 1,
MuJoCo's default; :meth:`PybulletBackend.set_friction` sets the toe links'
coefficient, which is then the foot-ground coefficient itself.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pybullet_data
import torch
from torch import Tensor

from quadgen.robots.pybullet_body import PybulletRobot, load_robot
from quadgen.robots.spec import get_robot
from quadgen.vocabulary import PART_NAMES
from quadgen.sim.backend import BODY_PARTS
from quadgen.sim.state import ReferenceState, RobotState
from quadgen.utils import rotations as rot

GRAVITY = 9.81


def _numpy(x: Tensor | np.ndarray | float, shape: tuple[int, ...], what: str) -> np.ndarray:
    """float64 numpy broadcast to ``shape``; ValueError naming ``what`` otherwise."""
    if isinstance(x, Tensor):
        x = x.detach().cpu().numpy()
    a = np.asarray(x, dtype=np.float64)
    try:
        return np.broadcast_to(a, shape).copy()
    except ValueError:
        raise ValueError(f"PybulletBackend: {what} has shape {a.shape}, expected {shape} (or broadcastable)") from None


class PybulletBackend:
    """N AlienGo (or A1) robots on flat ground, one PyBullet DIRECT client each.

    Implements :class:`quadgen.sim.backend.SimBackend`. Robots start in the
    spec's default pose, level, toe spheres resting on z = 0.
    """

    def __init__(self, robot: str = "aliengo", num_envs: int = 1, physics_dt: float = 0.005,
                 device: str | torch.device = "cpu", num_solver_iterations: int = 50,
                 body_contact_parts: tuple[str, ...] = ("trunk", "hip", "thigh")):
        unknown = [p for p in body_contact_parts if p not in BODY_PARTS]
        if unknown:
            raise ValueError(f"PybulletBackend: body_contact_parts {unknown} not in {BODY_PARTS}")
        self.body_contact_parts = tuple(body_contact_parts)
        if num_envs < 1:
            raise ValueError(f"PybulletBackend: num_envs must be >= 1, got {num_envs}")
        if not physics_dt > 0:
            raise ValueError(f"PybulletBackend: physics_dt must be > 0, got {physics_dt}")
        self.spec = get_robot(robot)
        self.robot = self.spec.name
        self.num_envs = int(num_envs)
        self.physics_dt = float(physics_dt)
        self.device = torch.device(device)
        self.torque_limit = self.spec.torque_limit.numpy().copy()
        self.kp = np.full((num_envs, 12), self.spec.kp)
        self.kd = np.full((num_envs, 12), self.spec.kd)
        self._base_rotation_conj = rot.conjugate(self.spec.urdf_base_rotation.to(torch.float32))
        self._clients: list[int] = []
        self._robots: list[PybulletRobot] = []
        self._planes: list[int] = []
        try:
            for _ in range(num_envs):
                self._add_world(num_solver_iterations)
        except BaseException:
            self.close()
            raise
        first = self._robots[0]
        self._base_mass = pb.getDynamicsInfo(first.body_id, -1, physicsClientId=first.client_id)[0]
        self._body_links = self._links_of_parts(first, self.body_contact_parts)
        self._last_torque = np.zeros((num_envs, 12))
        default = self.spec.default_joint_pos.to(torch.float32)
        start = ReferenceState(
            base_pos_w=torch.tensor([[0.0, 0.0, self.spec.ground_standing_height]]).expand(num_envs, 3),
            base_quat_w=torch.tensor([[1.0, 0.0, 0.0, 0.0]]).expand(num_envs, 4),
            base_lin_vel_w=torch.zeros(num_envs, 3), base_ang_vel_w=torch.zeros(num_envs, 3),
            joint_pos=default.expand(num_envs, 12), joint_vel=torch.zeros(num_envs, 12),
        )
        self.reset_to(torch.arange(num_envs), start)

    # ------------------------------------------------------------ building
    def _add_world(self, num_solver_iterations: int) -> None:
        cid = pb.connect(pb.DIRECT)
        if cid < 0:
            raise RuntimeError("PybulletBackend: could not connect a PyBullet DIRECT client")
        self._clients.append(cid)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        pb.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=cid)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.physics_dt, numSubSteps=0,
                                     numSolverIterations=num_solver_iterations, physicsClientId=cid)
        plane = pb.loadURDF("plane.urdf", physicsClientId=cid)
        robot = load_robot(cid, self.robot)
        joints = list(robot.joint_indices)
        # torque control needs the default velocity motors off (they brake every joint)
        pb.setJointMotorControlArray(robot.body_id, joints, pb.VELOCITY_CONTROL, forces=[0.0] * 12,
                                     physicsClientId=cid)
        for k, j in enumerate(joints):
            pb.changeDynamics(robot.body_id, j, jointLowerLimit=float(self.spec.lower[k]),
                              jointUpperLimit=float(self.spec.upper[k]), physicsClientId=cid)
        for link in range(-1, pb.getNumJoints(robot.body_id, physicsClientId=cid)):
            pb.changeDynamics(robot.body_id, link, lateralFriction=1.0, physicsClientId=cid)
        self._robots.append(robot)
        self._planes.append(plane)

    @staticmethod
    def _links_of_parts(robot: PybulletRobot, parts: tuple[str, ...]) -> frozenset[int]:
        """Links whose ground contact is ``body_contact`` (a fall): those of the named parts.

        A link belongs to the part of the nearest leg joint above it (hip, thigh or calf
        joint; links fixed below one, like the toes, inherit it), or to the trunk when
        there is none. Toe links are feet, never body."""
        cid, body = robot.client_id, robot.body_id
        part_of_joint = {j: PART_NAMES[i % 3] for i, j in enumerate(robot.joint_indices)}
        parent = {j: pb.getJointInfo(body, j, physicsClientId=cid)[16]
                  for j in range(pb.getNumJoints(body, physicsClientId=cid))}

        def part(link: int) -> str:
            while link >= 0:
                if link in part_of_joint:  # a link's index is its parent joint's index
                    return part_of_joint[link]
                link = parent[link]
            return "trunk"

        feet = set(robot.foot_link_indices)
        links = [-1] + [j for j in parent if j not in feet]
        return frozenset(link for link in links if part(link) in parts)

    # ------------------------------------------------------------- helpers
    def _ids(self, env_ids: Tensor) -> list[int]:
        ids = torch.as_tensor(env_ids).reshape(-1).tolist()
        bad = [i for i in ids if not 0 <= int(i) < self.num_envs]
        if bad:
            raise IndexError(f"PybulletBackend: env ids {bad} outside 0..{self.num_envs - 1}")
        return [int(i) for i in ids]

    def _joint_state(self, robot: PybulletRobot) -> tuple[np.ndarray, np.ndarray]:
        states = pb.getJointStates(robot.body_id, robot.joint_indices, physicsClientId=robot.client_id)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    # ------------------------------------------------------------- SimBackend
    def reset_to(self, env_ids: Tensor, state: ReferenceState) -> None:
        ids = self._ids(env_ids)
        pos = _numpy(state.base_pos_w, (len(ids), 3), "base_pos_w")
        quat = _numpy(state.base_quat_w, (len(ids), 4), "base_quat_w")
        lin = _numpy(state.base_lin_vel_w, (len(ids), 3), "base_lin_vel_w")
        ang = _numpy(state.base_ang_vel_w, (len(ids), 3), "base_ang_vel_w")
        q = _numpy(state.joint_pos, (len(ids), 12), "joint_pos")
        qd = _numpy(state.joint_vel, (len(ids), 12), "joint_vel")
        for k, i in enumerate(ids):
            robot = self._robots[i]
            robot.set_state(pos[k], quat[k], q[k], qd[k])
            com, _ = pb.getBasePositionAndOrientation(robot.body_id, physicsClientId=robot.client_id)
            # the link origin moves at lin; the centre of mass at lin + w x (p_com - p_link)
            v_com = lin[k] + np.cross(ang[k], np.asarray(com) - pos[k])
            pb.resetBaseVelocity(robot.body_id, v_com.tolist(), ang[k].tolist(), physicsClientId=robot.client_id)
            self._last_torque[i] = 0.0

    def step(self, joint_targets: Tensor, decimation: int) -> RobotState:
        targets = _numpy(joint_targets, (self.num_envs, 12), "joint_targets")
        if not np.isfinite(targets).all():
            raise ValueError("PybulletBackend.step: joint_targets contain non-finite values")
        if decimation < 1:
            raise ValueError(f"PybulletBackend.step: decimation must be >= 1, got {decimation}")
        lim = self.torque_limit
        for i, robot in enumerate(self._robots):  # one client per robot, see the module docstring
            cid, body, joints = robot.client_id, robot.body_id, robot.joint_indices
            kp, kd, target = self.kp[i], self.kd[i], targets[i]
            tau_sum = np.zeros(12)
            for _ in range(decimation):
                q, qd = self._joint_state(robot)
                tau = np.clip(kp * (target - q) - kd * qd, -lim, lim)
                pb.setJointMotorControlArray(body, joints, pb.TORQUE_CONTROL, forces=tau.tolist(),
                                             physicsClientId=cid)
                pb.stepSimulation(physicsClientId=cid)
                tau_sum += tau
            self._last_torque[i] = tau_sum / decimation
        return self.state()

    def state(self) -> RobotState:
        n = self.num_envs
        base_pos = np.empty((n, 3))
        base_quat = np.empty((n, 4))
        lin = np.empty((n, 3))
        ang = np.empty((n, 3))
        q = np.empty((n, 12))
        qd = np.empty((n, 12))
        feet = np.empty((n, 4, 3))
        foot_contact = np.zeros((n, 4), dtype=bool)
        body_contact = np.zeros(n, dtype=bool)
        for i, robot in enumerate(self._robots):
            cid, body = robot.client_id, robot.body_id
            base_pos[i], base_quat[i] = robot.trunk_pose()
            com, _ = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
            v_com, w = pb.getBaseVelocity(body, physicsClientId=cid)
            ang[i] = w
            lin[i] = np.asarray(v_com) + np.cross(ang[i], base_pos[i] - np.asarray(com))
            q[i], qd[i] = self._joint_state(robot)
            feet[i] = robot.foot_positions()
            touching = {c[3] for c in pb.getContactPoints(bodyA=body, bodyB=self._planes[i], physicsClientId=cid)
                        if c[9] > 0.0}
            foot_contact[i] = [f in touching for f in robot.foot_link_indices]
            body_contact[i] = not touching.isdisjoint(self._body_links)
        t = lambda a: torch.as_tensor(a, dtype=torch.float32).to(self.device)  # noqa: E731
        quat = t(base_quat)
        if self.spec.name == "laikago":  # trunk (chassis) orientation -> body orientation
            quat = rot.multiply(quat, self._base_rotation_conj.to(quat).expand_as(quat))
        return RobotState(
            base_pos_w=t(base_pos), base_quat_w=quat, base_lin_vel_w=t(lin), base_ang_vel_w=t(ang),
            joint_pos=t(q), joint_vel=t(qd), joint_torque=t(self._last_torque), foot_pos_w=t(feet),
            foot_contact=torch.as_tensor(foot_contact, device=self.device),
            body_contact=torch.as_tensor(body_contact, device=self.device),
        )

    # ---------------------------------------------------- randomisation hooks
    def set_pd_gains(self, env_ids: Tensor, kp: Tensor, kd: Tensor) -> None:
        ids = self._ids(env_ids)
        for name, value, table in (("kp", kp, self.kp), ("kd", kd, self.kd)):
            a = _numpy(value, np.shape(np.asarray(value)), name)
            if a.ndim <= 1:  # one gain per robot (or one for all): the same on every joint
                a = np.broadcast_to(a.reshape(-1, 1), (len(ids), 1))
            table[ids] = _numpy(a, (len(ids), 12), name)

    def set_friction(self, env_ids: Tensor, friction: Tensor) -> None:
        ids = self._ids(env_ids)
        mu = _numpy(friction, (len(ids),), "friction")
        if (mu < 0).any():
            raise ValueError(f"PybulletBackend.set_friction: negative friction {mu.tolist()}")
        for k, i in enumerate(ids):
            robot = self._robots[i]
            for link in robot.foot_link_indices:  # the plane's coefficient is 1: product = mu
                pb.changeDynamics(robot.body_id, link, lateralFriction=float(mu[k]), physicsClientId=robot.client_id)

    def set_added_base_mass(self, env_ids: Tensor, added_mass: Tensor) -> None:
        ids = self._ids(env_ids)
        dm = _numpy(added_mass, (len(ids),), "added_mass")
        if (self._base_mass + dm <= 0).any():
            raise ValueError(f"PybulletBackend.set_added_base_mass: trunk mass {self._base_mass} + {dm.tolist()} <= 0")
        for k, i in enumerate(ids):
            robot = self._robots[i]
            pb.changeDynamics(robot.body_id, -1, mass=float(self._base_mass + dm[k]), physicsClientId=robot.client_id)

    def push(self, env_ids: Tensor, delta_lin_vel_w: Tensor) -> None:
        ids = self._ids(env_ids)
        dv = _numpy(delta_lin_vel_w, (len(ids), 3), "delta_lin_vel_w")
        for k, i in enumerate(ids):
            robot = self._robots[i]
            v, w = pb.getBaseVelocity(robot.body_id, physicsClientId=robot.client_id)
            # a uniform velocity change is the same at the link origin and the centre of mass
            pb.resetBaseVelocity(robot.body_id, (np.asarray(v) + dv[k]).tolist(), w, physicsClientId=robot.client_id)

    def close(self) -> None:
        for cid in self._clients:
            try:
                pb.disconnect(physicsClientId=cid)
            except pb.error:
                pass
        self._clients.clear()
        self._robots.clear()
        self._planes.clear()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass
