"""N robots on flat ground, stepped together by MuJoCo Warp on a Warp device (a CUDA GPU, or the CPU).

MuJoCo Warp (``mujoco_warp``, the physics under mjlab) is MuJoCo's solver
rewritten as NVIDIA Warp kernels that step every world of a batch at once.
It reads a compiled :class:`mujoco.MjModel`, so this backend simulates the
very model of :class:`~quadgen.sim.mujoco_backend.MujocoBackend`
(:func:`~quadgen.sim.mujoco_backend.build_locomotion_model`: the URDF-derived
MJCF, PD position actuators with torque limits, toe position and contact
sensors, the same solver options) and reads its state through the same
:class:`~quadgen.sim.mujoco_backend.SensorLayout` and
:func:`~quadgen.sim.mujoco_backend.robot_state_of`; only the stepping differs.

Stepping. ``mujoco_warp.put_model`` / ``put_data(nworld=N)`` put the model and
N copies of its data on the device. A policy step is ``decimation`` x
``mujoco_warp.step`` with a small kernel summing ``actuator_force`` after each
(the mean is ``RobotState.joint_torque``, as the MuJoCo backend's recorded
rollout), then ``fwd_position`` + ``sensor_pos`` so that toe positions and
contacts describe the state reached. On CUDA the whole policy step is one
captured CUDA graph (as mjlab does), replayed every step.

Torch. State arrays are Warp arrays on the device; ``wp.to_torch`` views them
as torch tensors sharing the memory (no host round trip). Warp work is
launched on torch's current CUDA stream (``wp.stream_from_torch``), so torch
writes (targets, resets) and reads (the returned state) are ordered with it
without host synchronisation. :meth:`state` returns device-side clones, since
the env keeps states across steps while the views change under it.

Precision. Warp's ``float`` is float32 (MuJoCo: float64); the equivalence test
(``tests/sim/test_mjwarp_backend.py``) bounds what that and the solver's
different reduction order change over a few hundred steps.

Robots whose state became non-finite are put back at their pre-step state and
reported as body contact (so the env resets them), as ``mujoco.batch`` does
for a robot whose simulation raised.
"""

from __future__ import annotations

import mujoco
import mujoco_warp as mjw
import torch
import warp as wp
from torch import Tensor

from quadgen.robots.mujoco_model import MujocoJointMap
from quadgen.robots.spec import get_robot
from quadgen.sim.backend import BODY_PARTS
from quadgen.sim.mujoco_backend import (SensorLayout, build_locomotion_model, qpos_qvel_of, robot_state_of,
                                        standing_state)
from quadgen.sim.state import ReferenceState, RobotState

# Warp logs every kernel module it loads at INFO level (hundreds of lines per run); keep warnings
wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)

#: Model fields domain randomisation changes per robot, plus the constants MuJoCo derives from the trunk mass
#: (``set_const`` writes them per world only where they have a world dimension).
RANDOMIZED_FIELDS = ("geom_friction", "body_mass", "actuator_gainprm", "actuator_biasprm")
_MASS_DERIVED_FIELDS = ("body_subtreemass", "body_invweight0", "dof_invweight0", "actuator_acc0")


@wp.kernel
def _accumulate_mean(force: wp.array2d(dtype=float), weight: float, total: wp.array2d(dtype=float)):
    world, actuator = wp.tid()
    total[world, actuator] += weight * force[world, actuator]


def cuda_available() -> bool:
    """Whether Warp sees a CUDA device (a driver and a GPU)."""
    return bool(wp.is_cuda_available())


class MjwarpBackend:
    """:class:`~quadgen.sim.backend.SimBackend` on MuJoCo Warp.

    ``device``: a Warp/torch device string (``"cuda"``, ``"cuda:1"``, ``"cpu"``); the returned state lives
    there and the env using this backend must run on the same device. ``randomize_per_env``: give the
    friction, mass and gain fields a per-robot dimension from the start (the hooks otherwise add it on
    first use, which on CUDA re-captures the step graph once). ``nconmax`` / ``njmax``: contacts and
    constraint rows allocated per robot (mujoco_warp's arguments; overflowing them prints a warning and
    drops contacts). ``cuda_graph``: replay one captured graph per policy step on CUDA.
    """

    def __init__(self, robot: str = "aliengo", num_envs: int = 1, physics_dt: float = 0.005, device: str = "cpu",
                 randomize_per_env: bool = False, body_contact_parts: tuple[str, ...] = ("trunk", "hip", "thigh"),
                 nconmax: int = 64, njmax: int = 256, cuda_graph: bool = True) -> None:
        if num_envs < 1:
            raise ValueError(f"MjwarpBackend: num_envs must be >= 1, got {num_envs}")
        unknown = [p for p in body_contact_parts if p not in BODY_PARTS]
        if unknown:
            raise ValueError(f"MjwarpBackend: body_contact_parts {unknown} not in {BODY_PARTS}")
        if nconmax < 1 or njmax < 1:
            raise ValueError(f"MjwarpBackend: nconmax and njmax must be >= 1, got {nconmax}, {njmax}")
        self.spec = get_robot(robot)
        self.robot = self.spec.name
        self.num_envs = n = int(num_envs)
        self.physics_dt = float(physics_dt)
        self.model = build_locomotion_model(self.robot, self.physics_dt)
        self.joint_map = MujocoJointMap.from_model(self.model, self.robot)
        self._layout = SensorLayout.from_model(self.model, self.robot, body_contact_parts)
        self.wp_device = wp.get_device(str(device))
        self.device = torch.device(wp.device_to_torch(self.wp_device))
        self._use_graph = bool(cuda_graph) and self.wp_device.is_cuda and wp.is_mempool_enabled(self.wp_device)

        data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, data)
        batched = (RANDOMIZED_FIELDS + _MASS_DERIVED_FIELDS) if randomize_per_env and n > 1 else ()
        with wp.ScopedDevice(self.wp_device):
            self.wp_model = mjw.put_model(self.model, batch_sizes={f: n for f in batched})
            self.wp_data = mjw.put_data(self.model, data, nworld=n, nconmax=int(nconmax), njmax=int(njmax))
            self._torque_sum = wp.zeros((n, self.model.nu), dtype=float)
            self._reset_mask = wp.zeros(n, dtype=bool)
        d = self.wp_data
        # torch views of the device arrays (shared memory: writes are the next step's state)
        self._qpos = wp.to_torch(d.qpos)
        self._qvel = wp.to_torch(d.qvel)
        self._ctrl = wp.to_torch(d.ctrl)
        self._sensordata = wp.to_torch(d.sensordata)
        self._torque = wp.to_torch(self._torque_sum)
        self._mask = wp.to_torch(self._reset_mask)
        self._graphs: dict[int, object] = {}
        self._capture_stream = None
        self._failed = torch.zeros(n, dtype=torch.bool, device=self.device)
        #: count of robots whose state became non-finite (they are reported as body contact)
        self.num_failures = 0
        self._trunk = self.joint_map.trunk_body_id
        self._trunk_mass = float(self.model.body_mass[self._trunk])
        self._friction_geoms = torch.as_tensor(self._layout.friction_geoms, device=self.device)
        self.reset_to(torch.arange(n), standing_state(self.robot, n))

    # ---------------------------------------------------------------- physics
    def reset_to(self, env_ids: Tensor, state: ReferenceState) -> None:
        ids = self._ids(env_ids)
        if ids.numel() == 0:
            return
        qpos, qvel = qpos_qvel_of(state, self.model, self.joint_map)
        with self._on_torch_stream():
            self._mask.zero_()
            self._mask[ids] = True
            # a reset discards every state component (warm start, time, forces), as mujoco.batch's
            mjw.reset_data(self.wp_model, self.wp_data, reset=self._reset_mask)
            self._qpos[ids] = qpos.to(self.device, torch.float32)
            self._qvel[ids] = qvel.to(self.device, torch.float32)
            self._ctrl[ids] = state.joint_pos.to(self.device, torch.float32)  # hold the pose until the next targets
            self._refresh_positions()
            self._torque[ids] = 0.0
            self._failed[ids] = False

    def step(self, joint_targets: Tensor, decimation: int) -> RobotState:
        if tuple(joint_targets.shape) != (self.num_envs, 12):
            raise ValueError(f"MjwarpBackend.step: joint_targets shape {tuple(joint_targets.shape)}, "
                             f"expected ({self.num_envs}, 12)")
        decimation = int(decimation)
        graph = self._graph(decimation)  # captured outside torch's stream (see _graph)
        with self._on_torch_stream():
            before_q, before_v = self._qpos.clone(), self._qvel.clone()
            self._ctrl.copy_(joint_targets.detach().to(self.device, torch.float32))
            if graph is not None:
                wp.capture_launch(graph)  # on torch's current stream, ordered with the copy above
            else:
                self._policy_step(decimation)
            bad = ~(torch.isfinite(self._qpos).all(dim=1) & torch.isfinite(self._qvel).all(dim=1))
            if bool(bad.any()):
                self._recover(bad, before_q, before_v)
        return self.state()

    def state(self) -> RobotState:
        with self._on_torch_stream():
            return robot_state_of(self._qpos.clone(), self._qvel.clone(), self._sensordata.clone(),
                                  self._torque.clone(), self.joint_map, self._layout,
                                  self._failed.clone() if bool(self._failed.any()) else None)

    # ---------------------------------------------------- domain randomisation
    def set_pd_gains(self, env_ids: Tensor, kp: Tensor, kd: Tensor) -> None:
        ids = self._ids(env_ids)
        kp = torch.as_tensor(kp, dtype=torch.float32).to(self.device).reshape(ids.numel(), -1).expand(-1, 12)
        kd = torch.as_tensor(kd, dtype=torch.float32).to(self.device).reshape(ids.numel(), -1).expand(-1, 12)
        gain, bias = self._per_robot("actuator_gainprm"), self._per_robot("actuator_biasprm")
        with self._on_torch_stream():
            gain[ids, :, 0] = kp
            bias[ids, :, 1] = -kp
            bias[ids, :, 2] = -kd

    def set_friction(self, env_ids: Tensor, friction: Tensor) -> None:
        # MuJoCo takes the larger friction of two touching geoms, so both the ground and the toes get the value.
        ids = self._ids(env_ids)
        geom_friction = self._per_robot("geom_friction")
        value = torch.as_tensor(friction, dtype=torch.float32).to(self.device).reshape(-1, 1)
        with self._on_torch_stream():
            geom_friction[ids.unsqueeze(1), self._friction_geoms.unsqueeze(0), 0] = value

    def set_added_base_mass(self, env_ids: Tensor, added_mass: Tensor) -> None:
        ids = self._ids(env_ids)
        mass = self._per_robot("body_mass")
        for name in _MASS_DERIVED_FIELDS:
            self._per_robot(name)
        added = torch.as_tensor(added_mass, dtype=torch.float32).to(self.device).reshape(-1)
        with self._on_torch_stream():
            mass[ids, self._trunk] = self._trunk_mass + added
            # subtree masses and inverse weights (mj_setConst); it keeps every robot's state
            mjw.set_const(self.wp_model, self.wp_data)

    def push(self, env_ids: Tensor, delta_lin_vel_w: Tensor) -> None:
        ids = self._ids(env_ids)
        v = self.joint_map.root_qvel_adr
        delta = torch.as_tensor(delta_lin_vel_w, dtype=torch.float32).to(self.device).reshape(-1, 3)
        with self._on_torch_stream():
            self._qvel[ids, v:v + 3] += delta

    def close(self) -> None:
        self._graphs.clear()

    # -------------------------------------------------------------- internals
    def _ids(self, env_ids) -> Tensor:
        return torch.as_tensor(env_ids).detach().reshape(-1).to(self.device, torch.long)

    def _on_torch_stream(self):
        """Launch Warp work on torch's current CUDA stream (ordered with torch ops); a no-op on the CPU."""
        if self.wp_device.is_cuda:
            return wp.ScopedStream(wp.stream_from_torch(torch.cuda.current_stream(self.device)))
        return wp.ScopedDevice(self.wp_device)

    def _refresh_positions(self) -> None:
        """Position stage of the current state: kinematics, contacts, toe-position and contact sensors."""
        mjw.fwd_position(self.wp_model, self.wp_data)
        self.wp_data.sensordata.zero_()
        mjw.sensor_pos(self.wp_model, self.wp_data)

    def _policy_step(self, decimation: int) -> None:
        self._torque_sum.zero_()
        for _ in range(decimation):
            mjw.step(self.wp_model, self.wp_data)
            wp.launch(_accumulate_mean, dim=(self.num_envs, self.model.nu),
                      inputs=[self.wp_data.actuator_force, 1.0 / decimation], outputs=[self._torque_sum])
        self._refresh_positions()

    def _graph(self, decimation: int):
        if not self._use_graph:
            return None
        if decimation not in self._graphs:
            torch.cuda.synchronize(self.device)
            # captured on a Warp stream of its own (torch's default stream is the legacy one, where CUDA
            # cannot capture) and replayed on torch's; the capture also loads (compiles) the kernels
            if self._capture_stream is None:
                self._capture_stream = wp.Stream(self.wp_device)
            with wp.ScopedCapture(device=self.wp_device, stream=self._capture_stream) as capture:
                self._policy_step(decimation)
            wp.synchronize_stream(self._capture_stream)
            self._graphs[decimation] = capture.graph
        return self._graphs[decimation]

    def _per_robot(self, name: str) -> Tensor:
        """Torch view of model field ``name`` with one row per robot (tiled on first use)."""
        array = getattr(self.wp_model, name)
        if array.shape[0] != self.num_envs:
            with self._on_torch_stream():
                view = wp.to_torch(array)
                tiled = view.expand(self.num_envs, *view.shape[1:]).contiguous()
                array = wp.from_torch(tiled, dtype=array.dtype)
            setattr(self.wp_model, name, array)
            self._graphs.clear()  # captured graphs point at the old array
        return wp.to_torch(array)

    def _recover(self, bad: Tensor, before_q: Tensor, before_v: Tensor) -> None:
        ids = bad.nonzero().squeeze(1)
        self.num_failures += int(ids.numel())
        self._mask.copy_(bad)
        mjw.reset_data(self.wp_model, self.wp_data, reset=self._reset_mask)
        self._qpos[ids] = before_q[ids]
        self._qvel[ids] = before_v[ids]
        self._refresh_positions()
        self._failed |= bad


__all__ = ["MjwarpBackend", "RANDOMIZED_FIELDS", "cuda_available"]
