"""N robots on flat ground, stepped together by MuJoCo's batch thread pool.

Model: the robot's URDF through :func:`quadgen.robots.mujoco_model.build_mujoco_spec`
(free joint ``root`` on the trunk), plus

* one *position actuator* per joint with ``kp`` and ``kv = kd`` from the
  :class:`~quadgen.robots.spec.RobotSpec` and ``forcerange = +-torque_limit``:
  MuJoCo then applies exactly ``tau = clip(kp (q* - q) - kd qdot, +-tau_max)``
  every physics step (:mod:`quadgen.sim.backend`), the control being q*;
* ``framepos`` sensors on the four toe bodies (the FK's ``foot_pos``);
* ``contact`` sensors (``found`` only, a position-stage sensor) between the
  ground and each toe, and between the ground and the trunk, hip and thigh
  bodies (which of them count as body contact is ``body_contact_parts``).

Stepping. :class:`mujoco.batch.Batch` holds every robot's integration state in
one (N, nstate) array; a policy step is one ``Batch.rollout`` of
``decimation`` substeps on the batch's threads (recording ``actuator_force``
after each substep, i.e. the torque applied during it) followed by one
position-stage ``Batch.forward`` so that toe positions and contacts describe
the state reached, not the one a substep earlier. Measured on this 2-core
machine (AlienGo, dt 0.005, decimation 4, standing, 2 threads, policy steps/s
= robots x steps per second; the machine is shared, so +-15 %):

    =============================================  ======  ======  ======
    method                                           N=16    N=64   N=256
    =============================================  ======  ======  ======
    Python loop, ``mj_step(m, d, 4)`` per MjData    11 600  11 500  11 000
    ``mujoco.rollout.Rollout``, 1 thread            15 000  14 100  15 400
    ``mujoco.rollout.Rollout``, 2 threads           15 300  23 100  23 000
    ``Batch.rollout`` (non-persistent), 2 threads   21 500  23 700  25 100
    ``Batch`` persistent, 4 x ``step(1, VEL)``      11 000  14 000  13 400
    ``Batch.rollout`` + ``forward(POS)`` (chosen)   12 500  22 800  23 400
    =============================================  ======  ======  ======

``Batch.rollout`` is as fast as ``mujoco.rollout`` at 64+ robots and faster at
16, and needs no per-robot model copies for domain randomisation: ``expand``
gives a model field per-simulation values in place. The extra
``forward(POS)`` costs about 5-10 % and buys state-consistent toe positions
(equal to torch FK of the returned qpos) and contacts.

Frames: MuJoCo's free-joint ``qvel`` holds the linear velocity in the world
frame and the angular velocity in the *body* frame; :meth:`state` returns
both in the world frame as :class:`~quadgen.sim.state.RobotState` asks.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np
import torch
from torch import Tensor

from quadgen.robots.mujoco_model import MujocoJointMap, build_mujoco_spec
from quadgen.robots.spec import get_robot
from quadgen.sim.backend import BODY_PARTS  # noqa: F401  (re-exported: parts that may count as body contact)
from quadgen.sim.state import ReferenceState, RobotState
from quadgen.utils import rotations as rot

_CONTACT_FOUND = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)


def build_locomotion_model(robot: str, physics_dt: float) -> mujoco.MjModel:
    """Compiled model with PD position actuators, toe position and contact sensors.

    Sensor layout (``sensordata``): 12 toe positions (4 x xyz, FR FL RR RL),
    4 toe contacts, then one contact per body of :func:`_part_bodies` in the
    order trunk, hips, thighs, calves.
    """
    spec_r = get_robot(robot)
    if not torch.equal(spec_r.urdf_base_rotation, torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)):
        raise ValueError(f"MujocoBackend: robot {robot!r} has a rotated URDF trunk frame; only aliengo and a1 are simulated")
    if not physics_dt > 0:
        raise ValueError(f"MujocoBackend: physics_dt must be positive, got {physics_dt}")
    spec = build_mujoco_spec(spec_r.name, ground=True)
    spec.option.timestep = float(physics_dt)
    for i, joint in enumerate(spec_r.joint_names):
        act = spec.add_actuator(name=f"pd_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=float(spec_r.kp), kv=float(spec_r.kd))
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        limit = float(spec_r.torque_limit[i])
        act.forcerange = [-limit, limit]
    for foot in spec_r.foot_links:
        spec.add_sensor(name=f"pos_{foot}", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                        objtype=mujoco.mjtObj.mjOBJ_BODY, objname=foot)
    for body in list(spec_r.foot_links) + [b for part in BODY_PARTS for b in part_bodies(spec, spec_r, part)]:
        spec.add_sensor(name=f"contact_{body}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                        objtype=mujoco.mjtObj.mjOBJ_BODY, objname=body,
                        reftype=mujoco.mjtObj.mjOBJ_GEOM, refname="ground",
                        intprm=[_CONTACT_FOUND, 0, 1])
    return spec.compile()


def part_bodies(spec: mujoco.MjSpec, robot, part: str) -> list[str]:
    """Body names of one part: the trunk, or the child body of every leg's hip/thigh/calf joint."""
    if part == "trunk":
        return [robot.trunk_link]
    k = {"hip": 0, "thigh": 1, "calf": 2}[part]
    names = []
    for leg in range(4):
        joint = spec.joint(robot.joint_names[3 * leg + k])
        names.append(joint.parent.name)
    return names


@dataclass(frozen=True)
class SensorLayout:
    """Where a backend on :func:`build_locomotion_model` finds the toes and contacts.

    ``foot_pos_adr``: first ``sensordata`` index of the 12 toe positions;
    ``foot_contact_adr`` (4,) and ``body_contact_adr`` (long tensors): the
    contact sensors of the toes and of the bodies of ``body_contact_parts``;
    ``friction_geoms``: the ground and the toe collision geoms (whose sliding
    friction domain randomisation sets). Shared by every MuJoCo-model backend
    (CPU MuJoCo and MuJoCo Warp) so that both read the same sensors.
    """

    foot_pos_adr: int
    foot_contact_adr: Tensor
    body_contact_adr: Tensor
    friction_geoms: np.ndarray

    @classmethod
    def from_model(cls, m: mujoco.MjModel, robot: str, body_contact_parts: tuple[str, ...]) -> "SensorLayout":
        spec_r = get_robot(robot)
        jm = MujocoJointMap.from_model(m, spec_r.name)
        sensor_adr = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i): int(m.sensor_adr[i]) for i in range(m.nsensor)}
        spec = build_mujoco_spec(spec_r.name, ground=False)  # names only
        body_names = [b for p in body_contact_parts for b in part_bodies(spec, spec_r, p)]
        ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        toe_geoms = [g for g in range(m.ngeom)
                     if m.geom_bodyid[g] in set(jm.foot_body_ids.tolist()) and m.geom_contype[g]]
        return cls(
            foot_pos_adr=sensor_adr[f"pos_{spec_r.foot_links[0]}"],
            foot_contact_adr=torch.tensor([sensor_adr[f"contact_{f}"] for f in spec_r.foot_links]),
            body_contact_adr=torch.tensor([sensor_adr[f"contact_{b}"] for b in body_names]),
            friction_geoms=np.array([ground] + toe_geoms),
        )


def qpos_qvel_of(state: ReferenceState, model: mujoco.MjModel, joint_map: MujocoJointMap) -> tuple[Tensor, Tensor]:
    """(M, nq), (M, nv) float64 MuJoCo coordinates of ``state``: the free joint's angular velocity in the
    trunk frame (MuJoCo's convention), the others as given."""
    m = state.base_pos_w.shape[0]
    qpos = torch.zeros(m, model.nq, dtype=torch.float64)
    qvel = torch.zeros(m, model.nv, dtype=torch.float64)
    quat = rot.normalize(state.base_quat_w.detach().cpu().double())
    a, v = joint_map.root_qpos_adr, joint_map.root_qvel_adr
    qpos[:, a:a + 3] = state.base_pos_w.detach().cpu().double()
    qpos[:, a + 3:a + 7] = quat
    qpos[:, torch.as_tensor(joint_map.qpos_adr)] = state.joint_pos.detach().cpu().double()
    qvel[:, v:v + 3] = state.base_lin_vel_w.detach().cpu().double()
    qvel[:, v + 3:v + 6] = rot.rotate_inverse(quat, state.base_ang_vel_w.detach().cpu().double())  # body frame
    qvel[:, torch.as_tensor(joint_map.qvel_adr)] = state.joint_vel.detach().cpu().double()
    return qpos, qvel


def robot_state_of(qpos: Tensor, qvel: Tensor, sensordata: Tensor, torque: Tensor, joint_map: MujocoJointMap,
                   layout: SensorLayout, failed: Tensor | None = None) -> RobotState:
    """The :class:`RobotState` of (N, nq) / (N, nv) / (N, nsensordata) float32 MuJoCo arrays (any device;
    the arrays are not copied, so pass copies). ``failed`` (N,) bool robots count as body contact."""
    a, v = joint_map.root_qpos_adr, joint_map.root_qvel_adr
    dev = qpos.device
    quat = qpos[:, a + 3:a + 7]
    body_contact = (sensordata[:, layout.body_contact_adr.to(dev)] > 0).any(dim=1)
    if failed is not None:
        body_contact |= failed.to(dev)
    return RobotState(
        base_pos_w=qpos[:, a:a + 3],
        base_quat_w=quat,
        base_lin_vel_w=qvel[:, v:v + 3],
        base_ang_vel_w=rot.rotate(quat, qvel[:, v + 3:v + 6]),
        joint_pos=qpos[:, torch.as_tensor(joint_map.qpos_adr, device=dev)],
        joint_vel=qvel[:, torch.as_tensor(joint_map.qvel_adr, device=dev)],
        joint_torque=torque,
        foot_pos_w=sensordata[:, layout.foot_pos_adr:layout.foot_pos_adr + 12].reshape(-1, 4, 3),
        foot_contact=sensordata[:, layout.foot_contact_adr.to(dev)] > 0,
        body_contact=body_contact,
    )


def standing_state(robot: str, n: int) -> ReferenceState:
    """``n`` robots at rest in the default pose at the resting standing height (a backend's first state)."""
    spec = get_robot(robot)
    return ReferenceState(
        base_pos_w=torch.tensor([0.0, 0.0, spec.ground_standing_height]).expand(n, 3),
        base_quat_w=torch.tensor([1.0, 0.0, 0.0, 0.0]).expand(n, 4),
        base_lin_vel_w=torch.zeros(n, 3), base_ang_vel_w=torch.zeros(n, 3),
        joint_pos=spec.default_joint_pos.float().expand(n, 12), joint_vel=torch.zeros(n, 12),
    )


class MujocoBackend:
    """:class:`~quadgen.sim.backend.SimBackend` on :class:`mujoco.batch.Batch`.

    ``num_threads`` None: every CPU. ``randomize_per_env``: give the friction,
    mass and gain fields per-robot values from the start (the hooks also
    expand them on first use; expanding early keeps the step cost constant).
    ``body_contact_parts``: which of trunk, hip, thigh, calf touching the
    ground set ``RobotState.body_contact``.
    """

    def __init__(self, robot: str = "aliengo", num_envs: int = 1, physics_dt: float = 0.005,
                 num_threads: int | None = None, randomize_per_env: bool = False,
                 body_contact_parts: tuple[str, ...] = ("trunk", "hip", "thigh")) -> None:
        if num_envs < 1:
            raise ValueError(f"MujocoBackend: num_envs must be >= 1, got {num_envs}")
        unknown = [p for p in body_contact_parts if p not in BODY_PARTS]
        if unknown:
            raise ValueError(f"MujocoBackend: body_contact_parts {unknown} not in {BODY_PARTS}")
        self.spec = get_robot(robot)
        self.robot = self.spec.name
        self.num_envs = int(num_envs)
        self.physics_dt = float(physics_dt)
        self.model = build_locomotion_model(self.robot, self.physics_dt)
        self.joint_map = MujocoJointMap.from_model(self.model, self.robot)
        self.batch = mujoco.batch.Batch(self.model, self.num_envs, nthread=0 if num_threads is None else int(num_threads))

        m, jm = self.model, self.joint_map
        self._root_v = jm.root_qvel_adr
        self._trunk = jm.trunk_body_id
        self._layout = layout = SensorLayout.from_model(m, self.robot, body_contact_parts)
        self._friction_geoms = layout.friction_geoms

        # live views of the batch's state rows (writes are the next call's state)
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._sensordata = self.batch.bind("sensordata")
        self._record: dict[int, dict] = {}
        self._torque = torch.zeros(self.num_envs, 12)
        self._failed = np.zeros(self.num_envs, dtype=bool)
        #: count of robots whose simulation raised (they are reported as body contact)
        self.num_failures = 0
        if randomize_per_env:
            for name in ("geom_friction", "body_mass", "actuator_gainprm", "actuator_biasprm"):
                self.batch.expand(name)

        self.batch.reset()
        self.reset_to(torch.arange(self.num_envs), standing_state(self.robot, self.num_envs))

    # ---------------------------------------------------------------- physics
    def reset_to(self, env_ids: Tensor, state: ReferenceState) -> None:
        ids = _ids(env_ids)
        if ids.size == 0:
            return
        qpos, qvel = qpos_qvel_of(state, self.model, self.joint_map)
        qpos, qvel = qpos.numpy(), qvel.numpy()
        # a reset discards every state component (warm start, time, forces)
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[ids] = qpos
        self._qvel[ids] = qvel
        self._ctrl[ids] = _np(state.joint_pos)  # hold the pose until the next step's targets
        self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_POS)
        self._torque[torch.as_tensor(ids)] = 0.0
        self._failed[ids] = False

    def step(self, joint_targets: Tensor, decimation: int) -> RobotState:
        if tuple(joint_targets.shape) != (self.num_envs, 12):
            raise ValueError(f"MujocoBackend.step: joint_targets shape {tuple(joint_targets.shape)}, expected ({self.num_envs}, 12)")
        self._ctrl[:] = joint_targets.detach().to("cpu", torch.float64).numpy()
        out = self._record.get(decimation)
        try:
            out = self.batch.rollout(nstep=int(decimation), record=("actuator_force",), out=out)
            self._record[decimation] = out
        except mujoco.batch.SimulationError as exc:
            # Those robots kept their pre-step state; the others ran. Report
            # them as fallen so that the environment resets them.
            self._failed[exc.ids] = True
            self.num_failures += len(exc.ids)
            out = self._record.get(decimation)
        self.batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)
        if out is not None:
            self._torque = torch.from_numpy(out["actuator_force"].mean(axis=1)).float()
        return self.state()

    def state(self) -> RobotState:
        return robot_state_of(torch.from_numpy(np.array(self._qpos, dtype=np.float32)),
                              torch.from_numpy(np.array(self._qvel, dtype=np.float32)),
                              torch.from_numpy(np.array(self._sensordata, dtype=np.float32)),
                              self._torque.clone(), self.joint_map, self._layout,
                              torch.from_numpy(self._failed) if self._failed.any() else None)

    # ---------------------------------------------------- domain randomisation
    def set_pd_gains(self, env_ids: Tensor, kp: Tensor, kd: Tensor) -> None:
        ids = _ids(env_ids)
        kp = np.broadcast_to(_np(kp).reshape(ids.size, -1), (ids.size, 12))
        kd = np.broadcast_to(_np(kd).reshape(ids.size, -1), (ids.size, 12))
        gain = self.batch.expand("actuator_gainprm")
        bias = self.batch.expand("actuator_biasprm")
        gain[ids, :, 0] = kp
        bias[ids, :, 1] = -kp
        bias[ids, :, 2] = -kd

    def set_friction(self, env_ids: Tensor, friction: Tensor) -> None:
        # MuJoCo takes the larger friction of two touching geoms, so both the
        # ground and the toes get the value.
        ids = _ids(env_ids)
        geom_friction = self.batch.expand("geom_friction")
        geom_friction[np.ix_(ids, self._friction_geoms, [0])] = _np(friction).reshape(-1, 1, 1)

    def set_added_base_mass(self, env_ids: Tensor, added_mass: Tensor) -> None:
        ids = _ids(env_ids)
        mass = self.batch.expand("body_mass")
        mass[ids, self._trunk] = self.model.body_mass[self._trunk] + _np(added_mass)
        self.batch.set_const(ids)  # subtree masses and the other mass-derived constants

    def push(self, env_ids: Tensor, delta_lin_vel_w: Tensor) -> None:
        ids = _ids(env_ids)
        v = self._root_v
        self._qvel[ids, v:v + 3] += _np(delta_lin_vel_w).reshape(-1, 3)

    def close(self) -> None:
        self._record.clear()


def _ids(env_ids) -> np.ndarray:
    return np.asarray(torch.as_tensor(env_ids).detach().cpu().reshape(-1), dtype=np.int64)


def _np(x) -> np.ndarray:
    if isinstance(x, Tensor):
        return x.detach().to("cpu", torch.float64).numpy()
    return np.asarray(x, dtype=np.float64)
