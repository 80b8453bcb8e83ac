"""The AMP locomotion task as an ``rsl_rl`` vectorised environment.

:class:`LocomotionEnv` holds the task (commands, observations, rewards,
terminations, resets, domain randomisation) on top of a physics
:class:`~quadgen.sim.backend.SimBackend` (default :class:`MujocoBackend`).

One :meth:`LocomotionEnv.step`:

1. clip the actions, joint targets = default pose + ``action_scale`` * action;
2. the backend holds them for ``decimation`` physics steps (PD inside);
3. contact timers, terminations (failure terms and the time-out), rewards and
   the AMP observation of the state reached (``extras["amp_obs_next"]``, the
   terminal s' for episodes that end here, as AMP requires) are computed on
   the state *before* any reset;
4. finished environments are reset (reference state initialisation with the
   given :class:`~quadgen.sim.backend.ReferenceSampler`, else the standing
   pose) and their observations recomputed from the new state.

Reward returned = ``task_coefficient`` * sum(task terms) + ``regularization_coefficient``
* sum(regularisation terms); the AMP algorithm adds ``style_weight`` (the
config's ``style_coefficient``) * its unit discriminator reward. The balance
(AMP for hardware's lerp by default, the paper's weights as a preset) is
:class:`~quadgen.sim.config.RewardConfig`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import fields

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict
from torch import Tensor

from quadgen.robots.spec import get_kinematics
from quadgen.robots.spec import get_robot
from quadgen.sim.backend import ReferenceSampler, SimBackend
from quadgen.sim.commands import VelocityCommand
from quadgen.sim.config import EnvConfig
from quadgen.sim.observations import NUM_ACTIONS, amp_observation, critic_observation, policy_observation
from quadgen.sim.randomization import Randomizer
from quadgen.sim.registry import make_backend
from quadgen.sim.rewards import RewardManager, track_lin_vel_xy_exp
from quadgen.sim.state import ReferenceState, RobotState
from quadgen.sim import terminations as term
from quadgen.utils import rotations as rot


class _CachedRobotState(RobotState):
    """A :class:`RobotState` whose derived frames are computed once per step:
    observations, rewards, terminations and the AMP observation all read them."""

    base_lin_vel_b = functools.cached_property(RobotState.base_lin_vel_b.fget)
    base_ang_vel_b = functools.cached_property(RobotState.base_ang_vel_b.fget)
    projected_gravity = functools.cached_property(RobotState.projected_gravity.fget)
    foot_pos_b = functools.cached_property(RobotState.foot_pos_b.fget)


class LocomotionEnv(VecEnv):
    def __init__(self, cfg: EnvConfig, backend: SimBackend | None = None, reference: ReferenceSampler | None = None,
                 device: str | torch.device = "cpu", seed: int = 0) -> None:
        if backend is None:
            backend = make_backend("mujoco", cfg)
        if backend.num_envs != cfg.num_envs:
            raise ValueError(f"LocomotionEnv: backend has {backend.num_envs} robots, env.num_envs is {cfg.num_envs}")
        if abs(backend.physics_dt - cfg.physics_dt) > 1e-12:
            raise ValueError(f"LocomotionEnv: backend physics_dt {backend.physics_dt} != env.physics_dt {cfg.physics_dt}")
        self.cfg = cfg
        self.backend = backend
        self.reference = reference
        self.device = torch.device(device)
        self.num_envs = cfg.num_envs
        self.num_actions = NUM_ACTIONS
        self.step_dt = cfg.step_dt
        self.max_episode_length = int(math.ceil(cfg.episode_length_s / self.step_dt))
        self.generator = torch.Generator().manual_seed(seed)
        self.robot = get_robot(cfg.robot)
        self._kin = get_kinematics(self.robot.name)

        n, dev = self.num_envs, self.device
        self.default_joint_pos = self.robot.default_joint_pos.float().to(dev)
        self.torque_limit = self.robot.torque_limit.float().to(dev)
        self._lower = self.robot.lower.float()
        self._upper = self.robot.upper.float()
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.actions = torch.zeros(n, NUM_ACTIONS, device=dev)
        self.last_actions = torch.zeros(n, NUM_ACTIONS, device=dev)
        self.last_joint_targets = self.default_joint_pos.expand(n, -1).clone()
        self.joint_acc = torch.zeros(n, 12, device=dev)
        self.feet_air_time = torch.zeros(n, 4, device=dev)
        self.feet_touchdown_air_time = torch.zeros(n, 4, device=dev)
        self.feet_first_contact = torch.zeros(n, 4, dtype=torch.bool, device=dev)
        self._last_contact = torch.zeros(n, 4, dtype=torch.bool, device=dev)
        #: Sum over the episode so far of the vx/vy tracking term exp(-err / sigma) (the curriculum's measure).
        self._episode_vx_tracking = torch.zeros(n, device=dev)
        self.style_weight = cfg.rewards.style_coefficient
        #: Evaluation sets this False: finished robots then stay where they fell instead of being reset.
        self.auto_reset = True

        self.commands = VelocityCommand(cfg.commands, n, self.step_dt, self.generator, dev,
                                        episode_steps=self.max_episode_length)
        self.rewards = RewardManager(cfg.rewards, self.step_dt)
        self.terminations = term.active_terms(cfg.terminations)
        self.randomizer = Randomizer(cfg.randomization, backend, self.robot.kp, self.robot.kd, self.step_dt,
                                     self.generator)

        self._reset_envs(torch.arange(n, device=dev))
        self.last_state = self._read_state()
        self._last_joint_vel = self.last_state.joint_vel.clone()
        self._amp_obs = amp_observation(self.last_state)
        self._compute_observations()

    # ------------------------------------------------------------- VecEnv API
    @property
    def command(self) -> Tensor:
        """(N, 3) the current commands: vx, vy (trunk frame), yaw rate."""
        return self.commands.command

    def get_observations(self) -> TensorDict:
        return self._obs

    def get_amp_observations(self) -> Tensor:
        """(N, 43) AMP observation of the current state (after this step's resets); computed in
        :meth:`step` from the step's s' and, for the robots just reset, their new state."""
        return self._amp_obs

    def step(self, actions: Tensor) -> tuple[TensorDict, Tensor, Tensor, dict]:
        cfg = self.cfg
        actions = actions.to(self.device).clamp(-cfg.clip_actions, cfg.clip_actions)
        self.last_actions, self.actions = self.actions, actions.clone()
        targets = self.default_joint_pos + cfg.action_scale * self.actions
        self.last_joint_targets = targets
        # pushes act on the state this step starts from, so that every state the
        # env reports (observations, s and s' of AMP) is one the physics produced
        pushes = self.randomizer.on_step(self.episode_length_buf + 1)
        state = self._to_device(self.backend.step(targets, cfg.decimation))
        self.last_state = state
        self.episode_length_buf += 1
        self.joint_acc = (state.joint_vel - self._last_joint_vel) / self.step_dt
        self._last_joint_vel = state.joint_vel
        self._update_feet(state.foot_contact)

        log: dict[str, Tensor | float] = {}
        terminated = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        for name, fn in self.terminations.items():
            hit = fn(state, cfg.terminations)
            log[f"termination/{name}"] = hit.float().sum()
            terminated |= hit
        time_outs = term.time_out(self.episode_length_buf, self.max_episode_length) & ~terminated
        log["termination/time_out"] = time_outs.float().sum()
        dones = terminated | time_outs
        reward, reward_log = self.rewards.compute(self)
        log.update(reward_log)
        amp_obs_next = amp_observation(state)
        self._episode_vx_tracking += track_lin_vel_xy_exp(self, **self.cfg.rewards.term_params("track_lin_vel_xy_exp"))

        self.commands.step()
        log["randomization/pushes"] = float(pushes)
        reset_ids = dones.nonzero().squeeze(1)
        curriculum_changed = False
        if reset_ids.numel() and self.auto_reset:
            lived = self.episode_length_buf[reset_ids]
            log["episode/length_s"] = lived.float().mean() * self.step_dt
            # legged_gym's measure: the episode's sum over the full episode length, so falls count as poor
            # tracking; the curriculum decides at most once per episode length (VelocityCommand.end_episodes)
            curriculum_changed = self.commands.end_episodes(self._episode_vx_tracking[reset_ids] / self.max_episode_length)
            self._reset_envs(reset_ids)
            self.last_state = self._read_state()
            self._last_joint_vel[reset_ids] = self.last_state.joint_vel[reset_ids]
            self._amp_obs = amp_obs_next.clone()
            self._amp_obs[reset_ids] = amp_observation(self.last_state.index(reset_ids))
        else:
            self._amp_obs = amp_obs_next
        self._compute_observations()
        log["curriculum/vx_low"], log["curriculum/vx_high"] = self.commands.vx_range
        log["curriculum/changed"] = float(curriculum_changed)
        extras = {"time_outs": time_outs, "log": log, "amp_obs_next": amp_obs_next}
        return self._obs, reward, dones, extras

    # ------------------------------------------------------------- evaluation
    def set_fixed_command(self, command: Tensor) -> None:
        """Pin the command, (3,) or (N, 3) = (vx, vy, yaw rate); stops resampling."""
        self.commands.set_fixed(command)
        self._compute_observations()

    def reset(self) -> TensorDict:
        """Reset every environment; returns the observations."""
        self._reset_envs(torch.arange(self.num_envs, device=self.device))
        self.last_state = self._read_state()
        self._last_joint_vel = self.last_state.joint_vel.clone()
        self._amp_obs = amp_observation(self.last_state)
        self._compute_observations()
        return self._obs

    def close(self) -> None:
        self.backend.close()

    # -------------------------------------------------------------- internals
    def _compute_observations(self) -> None:
        policy = policy_observation(self.last_state, self.commands.policy_command, self.actions,
                                    self.default_joint_pos)
        critic = critic_observation(policy, self.last_state)
        self._obs = TensorDict({"policy": policy, "critic": critic}, batch_size=[self.num_envs], device=self.device)

    def _update_feet(self, contact: Tensor) -> None:
        """legged_gym's air-time bookkeeping: a contact in this or the last step
        counts (MuJoCo contacts flicker at touchdown), a touchdown is the first
        such contact after air time."""
        filtered = contact | self._last_contact
        self._last_contact = contact
        self.feet_air_time += self.step_dt
        self.feet_first_contact = (self.feet_air_time > self.step_dt) & filtered
        self.feet_touchdown_air_time = self.feet_air_time.clone()
        self.feet_air_time *= ~filtered

    def _reset_envs(self, env_ids: Tensor) -> None:
        ids_cpu = env_ids.cpu()
        self.randomizer.on_reset(ids_cpu)
        state, own_command, command = self._initial_states(ids_cpu.numel())
        self.backend.reset_to(ids_cpu, state)
        self.episode_length_buf[env_ids] = 0
        self._episode_vx_tracking[env_ids] = 0.0
        self.actions[env_ids] = 0.0
        self.last_actions[env_ids] = 0.0
        self.last_joint_targets[env_ids] = self.default_joint_pos
        self.feet_air_time[env_ids] = 0.0
        self._last_contact[env_ids] = False
        self.commands.resample(env_ids)
        if bool(own_command.any()):
            self.commands.assign(env_ids[own_command.to(env_ids.device)], command[own_command])

    def _initial_states(self, n: int) -> tuple[ReferenceState, Tensor, Tensor]:
        """Initial states of ``n`` robots, which of them should start with the reference frame's
        own velocity as their command ((n,) bool), and those commands ((n, 3))."""
        init = self.cfg.init
        g = self.generator
        q = self.robot.default_joint_pos.float() + init.joint_pos_noise * (2 * torch.rand(n, 12, generator=g) - 1)
        q = torch.maximum(torch.minimum(q, self._upper), self._lower)
        yaw = (2 * torch.rand(n, generator=g) - 1) * math.pi if init.random_yaw else torch.zeros(n)
        pos = torch.zeros(n, 3)
        pos[:, 2] = self.robot.ground_standing_height + init.base_height_offset
        state = ReferenceState(base_pos_w=pos, base_quat_w=rot.yaw_quaternion(yaw), base_lin_vel_w=torch.zeros(n, 3),
                               base_ang_vel_w=torch.zeros(n, 3), joint_pos=q, joint_vel=torch.zeros(n, 12))
        own_command, command = torch.zeros(n, dtype=torch.bool), torch.zeros(n, 3)
        if self.reference is None or init.reference_fraction <= 0.0:
            return state, own_command, command
        use_ref = torch.rand(n, generator=g) < init.reference_fraction
        k = int(use_ref.sum())
        if k == 0:
            return state, own_command, command
        ref = self.reference.sample_states(k, generator=g)
        ref = ReferenceState(**{f.name: getattr(ref, f.name).detach().cpu().float() for f in fields(ReferenceState)})
        ref.base_pos_w = ref.base_pos_w.clone()
        ref.base_pos_w[:, :2] = 0.0  # every robot lives in its own world
        if init.lift_reference_above_ground:
            toes = self._kin.forward(ref.base_pos_w, ref.base_quat_w, ref.joint_pos).foot_pos
            lift = (self.robot.foot_radius - toes[..., 2].amin(dim=1)).clamp(min=0.0)
            ref.base_pos_w[:, 2] += lift
        for f in fields(ReferenceState):
            getattr(state, f.name)[use_ref] = getattr(ref, f.name)
        own_command[use_ref] = torch.rand(k, generator=g) < init.reference_command_fraction
        command[use_ref, :2] = rot.rotate_inverse(ref.base_quat_w, ref.base_lin_vel_w)[:, :2]
        command[use_ref, 2] = rot.rotate_inverse(ref.base_quat_w, ref.base_ang_vel_w)[:, 2]
        return state, own_command, command

    def _read_state(self) -> RobotState:
        return self._to_device(self.backend.state())

    def _to_device(self, state: RobotState) -> RobotState:
        return _CachedRobotState(**{f.name: getattr(state, f.name).to(self.device) for f in fields(RobotState)})
