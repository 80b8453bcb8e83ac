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
    for body in list(spec_r.foot_links) + [b for part in BODY_PARTS for b in _part_bodies(spec, spec_r, part)]:
        spec.add_sensor(name=f"contact_{body}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                        objtype=mujoco.mjtObj.mjOBJ_BODY, objname=body,
                        reftype=mujoco.mjtObj.mjOBJ_GEOM, refname="ground",
                        intprm=[_CONTACT_FOUND, 0, 1])
    return spec.compile()


def _part_bodies(spec: mujoco.MjSpec, robot, part: str) -> list[str]:
    """Body names of one part: the trunk, or the child body of every leg's hip/thigh/calf joint."""
    if part == "trunk":
        return [robot.trunk_link]
    k = {"hip": 0, "thigh": 1, "calf": 2}[part]
    names = []
    for leg in range(4):
        joint = spec.joint(robot.joint_names[3 * leg + k])
        names.append(joint.parent.name)
    return names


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
        self._qpos_adr = torch.as_tensor(jm.qpos_adr, dtype=torch.long)
        self._qvel_adr = torch.as_tensor(jm.qvel_adr, dtype=torch.long)
        self._root_q = jm.root_qpos_adr
        self._root_v = jm.root_qvel_adr
        self._trunk = jm.trunk_body_id
        sensor_adr = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i): int(m.sensor_adr[i]) for i in range(m.nsensor)}
        self._foot_pos_adr = sensor_adr[f"pos_{self.spec.foot_links[0]}"]
        self._foot_contact_adr = torch.tensor([sensor_adr[f"contact_{f}"] for f in self.spec.foot_links])
        spec = build_mujoco_spec(self.robot, ground=False)  # names only
        body_names = [b for p in body_contact_parts for b in _part_bodies(spec, self.spec, p)]
        self._body_contact_adr = torch.tensor([sensor_adr[f"contact_{b}"] for b in body_names])
        ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        toe_geoms = [g for g in range(m.ngeom)
                     if m.geom_bodyid[g] in set(jm.foot_body_ids.tolist()) and m.geom_contype[g]]
        self._friction_geoms = np.array([ground] + toe_geoms)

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

        q0 = self.spec.default_joint_pos
        n = self.num_envs
        standing = ReferenceState(
            base_pos_w=torch.tensor([0.0, 0.0, self.spec.ground_standing_height]).expand(n, 3),
            base_quat_w=torch.tensor([1.0, 0.0, 0.0, 0.0]).expand(n, 4),
            base_lin_vel_w=torch.zeros(n, 3), base_ang_vel_w=torch.zeros(n, 3),
            joint_pos=q0.float().expand(n, 12), joint_vel=torch.zeros(n, 12),
        )
        self.batch.reset()
        self.reset_to(torch.arange(n), standing)

    # ---------------------------------------------------------------- physics
    def reset_to(self, env_ids: Tensor, state: ReferenceState) -> None:
        ids = _ids(env_ids)
        if ids.size == 0:
            return
        qpos = np.zeros((ids.size, self.model.nq))
        qvel = np.zeros((ids.size, self.model.nv))
        quat = rot.normalize(state.base_quat_w.double())
        a, v = self._root_q, self._root_v
        qpos[:, a:a + 3] = _np(state.base_pos_w)
        qpos[:, a + 3:a + 7] = _np(quat)
        qpos[:, self.joint_map.qpos_adr] = _np(state.joint_pos)
        qvel[:, v:v + 3] = _np(state.base_lin_vel_w)
        qvel[:, v + 3:v + 6] = _np(rot.rotate_inverse(quat, state.base_ang_vel_w.double()))  # body frame
        qvel[:, self.joint_map.qvel_adr] = _np(state.joint_vel)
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
        qpos = torch.from_numpy(np.array(self._qpos, dtype=np.float32))
        qvel = torch.from_numpy(np.array(self._qvel, dtype=np.float32))
        sens = torch.from_numpy(np.array(self._sensordata, dtype=np.float32))
        a, v = self._root_q, self._root_v
        quat = qpos[:, a + 3:a + 7]
        body_contact = (sens[:, self._body_contact_adr] > 0).any(dim=1)
        if self._failed.any():
            body_contact |= torch.from_numpy(self._failed)
        return RobotState(
            base_pos_w=qpos[:, a:a + 3],
            base_quat_w=quat,
            base_lin_vel_w=qvel[:, v:v + 3],
            base_ang_vel_w=rot.rotate(quat, qvel[:, v + 3:v + 6]),
            joint_pos=qpos[:, self._qpos_adr],
            joint_vel=qvel[:, self._qvel_adr],
            joint_torque=self._torque.clone(),
            foot_pos_w=sens[:, self._foot_pos_adr:self._foot_pos_adr + 12].reshape(-1, 4, 3),
            foot_contact=sens[:, self._foot_contact_adr] > 0,
            body_contact=body_contact,
        )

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
