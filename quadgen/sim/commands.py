"""Heading-free velocity commands: (vx, vy) in the trunk frame and a yaw rate.

Each environment draws its command uniformly from the configured ranges at
reset and again every ``resample_time_s``. vx is drawn from the curriculum's
current range (:meth:`VelocityCommand.update_curriculum` widens it toward
``lin_vel_x`` while tracking is good; legged_gym's command curriculum, Rudin
et al. 2022); :meth:`VelocityCommand.assign` sets given commands (a reference
state's own velocity at reset); :meth:`VelocityCommand.set_fixed`
pins one command (evaluation) and stops the resampling. The policy sees the
6-vector of the paper, "the base velocity command and angular velocity
command": (vx, vy, 0, 0, 0, yaw_rate).

Standing is the easy answer to a slow command: exp(-v^2 / sigma) of a robot
that stands still under a command v is 0.91 at 0.15 m/s (sigma 0.25). So a
``min_forward_speed`` floor keeps every forward command out of
(-floor, floor) (:func:`draw_outside_floor`, :func:`push_outside_floor`), and
``stand_share`` of the draws are zero on purpose instead, rather than
legged_gym's zeroing of every command below ``zero_below``, which zeroes most
of a slow gait's range.
"""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.sim.config import CommandConfig


def draw_outside_floor(u: Tensor, lo: float, hi: float, floor: float) -> Tensor:
    """Map uniform draws ``u`` in [0, 1) onto [lo, hi] without (-floor, floor), uniformly; a range
    that lies wholly inside the gap gives its nearer edge."""
    left = max(0.0, min(hi, -floor) - lo)  # length of [lo, -floor]
    right_start = max(lo, floor)
    right = max(0.0, hi - right_start)  # length of [floor, hi]
    if left + right <= 0.0:
        return torch.full_like(u, floor if lo + hi >= 0.0 else -floor)
    x = u * (left + right)
    return torch.where(x < left, lo + x, right_start + (x - left))


def push_outside_floor(vx: Tensor, lo: float, hi: float, floor: float) -> Tensor:
    """Forward commands inside (-floor, floor) moved to the nearer edge that [lo, hi] holds (+floor for 0)."""
    inside = vx.abs() < floor
    if floor <= 0.0 or not bool(inside.any()):
        return vx
    positive = (vx >= 0) if (hi >= floor and lo <= -floor) else torch.full_like(inside, hi >= floor)
    return torch.where(inside, torch.where(positive, floor, -floor).to(vx.dtype), vx)


class VelocityCommand:
    def __init__(self, cfg: CommandConfig, num_envs: int, step_dt: float, generator: torch.Generator,
                 device: torch.device | str = "cpu", episode_steps: int = 1) -> None:
        self.cfg = cfg
        #: :meth:`end_episodes` lets the curriculum decide at most once per this many policy steps
        self.episode_steps = max(1, int(episode_steps))
        self._steps_since_decision = 0
        self._ended_tracking_sum = 0.0
        self._ended_episodes = 0
        self.num_envs = num_envs
        self.device = torch.device(device)
        self.generator = generator
        self.resample_steps = max(1, round(cfg.resample_time_s / step_dt))
        #: (N, 3) vx, vy, yaw rate
        self.command = torch.zeros(num_envs, 3, device=self.device)
        self._policy = torch.zeros(num_envs, 6, device=self.device)
        self._steps_left = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self.fixed = False
        lo = torch.tensor([cfg.lin_vel_x[0], cfg.lin_vel_y[0], cfg.yaw_rate[0]])
        hi = torch.tensor([cfg.lin_vel_x[1], cfg.lin_vel_y[1], cfg.yaw_rate[1]])
        self._limit_low, self._limit_high = lo.clone().to(self.device), hi.clone().to(self.device)
        if cfg.curriculum and cfg.curriculum_start is not None:
            lo[0], hi[0] = cfg.curriculum_start
        self._low, self._span = lo.to(self.device), (hi - lo).to(self.device)

    @property
    def vx_range(self) -> tuple[float, float]:
        """The forward commands drawn now (the curriculum's range)."""
        return float(self._low[0]), float(self._low[0] + self._span[0])

    def update_curriculum(self, vx_tracking: float) -> bool:
        """Widen the vx range by ``curriculum_step`` on each side (within ``lin_vel_x``) when the
        mean vx tracking term exp(-err / sigma) of the episodes just ended exceeds the threshold."""
        cfg = self.cfg
        if not cfg.curriculum or self.fixed or not vx_tracking > cfg.curriculum_threshold:
            return False
        lo, hi = self.vx_range
        new_lo, new_hi = max(cfg.lin_vel_x[0], lo - cfg.curriculum_step), min(cfg.lin_vel_x[1], hi + cfg.curriculum_step)
        if (new_lo, new_hi) == (lo, hi):
            return False
        self._low[0], self._span[0] = new_lo, new_hi - new_lo
        return True

    def end_episodes(self, tracking: Tensor) -> bool:
        """Record the curriculum measure of the episodes that just ended ((M,) each: the episode's sum of
        the vx tracking term over the full episode length). Once ``episode_steps`` policy steps have passed
        since the last decision, the mean over every episode that ended in between goes to
        :meth:`update_curriculum`: at most one change per episode length, as legged_gym, which updates
        only on steps that are multiples of the episode length, "since the maximum command is common to
        all envs" (Rudin et al. 2022), instead of at every reset. Returns whether the range changed."""
        self._ended_tracking_sum += float(tracking.sum())
        self._ended_episodes += int(tracking.numel())
        if self._steps_since_decision < self.episode_steps or self._ended_episodes == 0:
            return False
        mean = self._ended_tracking_sum / self._ended_episodes
        self._steps_since_decision, self._ended_tracking_sum, self._ended_episodes = 0, 0.0, 0
        return self.update_curriculum(mean)

    def assign(self, env_ids: Tensor, command: Tensor) -> None:
        """Set the commands (M, 3) of ``env_ids``, clipped into the configured ranges (not pinned:
        they are resampled when their timer runs out)."""
        if self.fixed or env_ids.numel() == 0:
            return
        cmd = torch.maximum(torch.minimum(command.to(self.device, torch.float32), self._limit_high), self._limit_low)
        cmd[:, 0] = push_outside_floor(cmd[:, 0], *self.cfg.lin_vel_x, self.cfg.min_forward_speed)
        small = cmd[:, :2].norm(dim=1) < self.cfg.zero_below
        cmd[:, :2] *= (~small).unsqueeze(1)
        self.command[env_ids] = cmd

    @property
    def policy_command(self) -> Tensor:
        """(N, 6) (vx, vy, 0, 0, 0, yaw rate)."""
        self._policy[:, :2] = self.command[:, :2]
        self._policy[:, 5] = self.command[:, 2]
        return self._policy

    def resample(self, env_ids: Tensor) -> None:
        if self.fixed or env_ids.numel() == 0:
            return
        u = torch.rand(env_ids.numel(), 3, generator=self.generator).to(self.device)
        cmd = self._low + u * self._span
        if self.cfg.min_forward_speed > 0:
            cmd[:, 0] = draw_outside_floor(u[:, 0], *self.vx_range, self.cfg.min_forward_speed)
        small = cmd[:, :2].norm(dim=1) < self.cfg.zero_below
        if self.cfg.stand_share > 0:
            small |= (torch.rand(env_ids.numel(), generator=self.generator) < self.cfg.stand_share).to(self.device)
        cmd[:, :2] *= (~small).unsqueeze(1)
        self.command[env_ids] = cmd
        self._steps_left[env_ids] = self.resample_steps

    def step(self) -> None:
        """Count down one policy step; resample environments whose timer ran out."""
        if self.fixed:
            return
        self._steps_since_decision += 1
        self._steps_left -= 1
        due = (self._steps_left <= 0).nonzero().squeeze(1)
        if due.numel():
            self.resample(due)

    def set_fixed(self, command: Tensor) -> None:
        """Pin the command: (3,) for every environment or (N, 3)."""
        cmd = torch.as_tensor(command, dtype=torch.float32, device=self.device)
        if cmd.shape not in ((3,), (self.num_envs, 3)):
            raise ValueError(f"set_fixed_command: expected shape (3,) or ({self.num_envs}, 3), got {tuple(cmd.shape)}")
        self.command[:] = cmd
        self.fixed = True

    def release(self) -> None:
        """Back to random commands (drawn afresh)."""
        self.fixed = False
        self.resample(torch.arange(self.num_envs, device=self.device))
