"""Configuration of the locomotion environment (every number a user may change).

Build from a config mapping with
``quadgen.config.build_component(EnvConfig, values, "rl.env")``; nested
sections are mappings of their own. Defaults follow the AMP setups for the
AlienGo (REFERENCE.md section 3) and the paper's reward (section 1.4).
"""

from __future__ import annotations

from dataclasses import dataclass, field


def _check_range(name: str, lo_hi: tuple[float, float]) -> None:
    if len(lo_hi) != 2 or not lo_hi[0] <= lo_hi[1]:
        raise ValueError(f"{name} must be (low, high) with low <= high, got {lo_hi}")


@dataclass
class CommandConfig:
    """Heading-free velocity commands, drawn uniformly per environment."""

    lin_vel_x: tuple[float, float] = (-1.0, 2.0)  # m/s, trunk frame
    lin_vel_y: tuple[float, float] = (-0.3, 0.3)  # m/s
    yaw_rate: tuple[float, float] = (-1.57, 1.57)  # rad/s
    #: Each environment draws a new command every this many seconds (and at reset).
    resample_time_s: float = 10.0
    #: Linear commands with |v_xy| below this are set to zero, so some episodes
    #: ask to stand (legged_gym does the same with 0.2 m/s).
    zero_below: float = 0.2

    def __post_init__(self) -> None:
        for name in ("lin_vel_x", "lin_vel_y", "yaw_rate"):
            _check_range(f"commands.{name}", getattr(self, name))
        if not self.resample_time_s > 0:
            raise ValueError(f"commands.resample_time_s must be positive, got {self.resample_time_s}")


def _task_terms() -> dict[str, float]:
    return {"track_lin_vel_xy_exp": 1.0, "track_ang_vel_z_exp": 0.5}


def _regularization_terms() -> dict[str, float]:
    return {
        "torques": -1e-5,
        "action_rate": -0.01,
        "dof_acc": -2.5e-7,
        "torque_limits": -5e-5,
        "feet_air_time": 1.0,
    }


@dataclass
class RewardConfig:
    """Reward = task_weight * sum(task terms) + regularization_weight * sum(reg terms).

    The style term (weight ``style_weight``) comes from the AMP discriminator
    and is added by the learning algorithm, not by the environment. Term
    scales: term name -> scale (the paper's values); a term missing from the
    mapping is not computed.
    """

    task_weight: float = 0.2
    style_weight: float = 0.8
    regularization_weight: float = 0.5
    task_terms: dict[str, float] = field(default_factory=_task_terms)
    regularization_terms: dict[str, float] = field(default_factory=_regularization_terms)
    #: exp(-err / sigma): 0.25 gives the paper's exp(-4 err).
    tracking_sigma: float = 0.25
    #: torque_limits penalises |tau| above this fraction of the limit. The
    #: simulator clips torques at the limit, so 1.0 would make the term zero.
    soft_torque_limit: float = 0.9
    #: feet_air_time rewards (t_air - target) at each touchdown ...
    feet_air_time_target: float = 0.5
    #: ... only while the commanded |v_xy| exceeds this (legged_gym: 0.1).
    feet_air_time_min_command: float = 0.1
    #: Multiply every term by the policy step (legged_gym's convention). Off:
    #: the paper gives plain scales and the AMP style reward is not dt-scaled.
    scale_by_dt: bool = False

    def __post_init__(self) -> None:
        if not self.tracking_sigma > 0:
            raise ValueError(f"rewards.tracking_sigma must be positive, got {self.tracking_sigma}")


@dataclass
class TerminationConfig:
    body_contact: bool = True
    #: Parts whose ground contact ends an episode (any of trunk, hip, thigh, calf). AMP for hardware
    #: (Escontrela et al. 2022, legged_gym/envs/a1/a1_amp_config.py) terminates on contacts of the
    #: base, every thigh and every calf; with the rear thigh at 1.0 the default pose stands clear of
    #: the ground at Kp 40 (tests/sim/test_default_pose.py), so nothing forces an exception any more.
    body_contact_parts: tuple[str, ...] = ("trunk", "hip", "thigh", "calf")
    #: Angle between the trunk's z axis and the world's z axis (rad).
    max_tilt_rad: float = 1.0
    #: Trunk origin height (m) below which an episode ends.
    min_base_height: float = 0.15

    def __post_init__(self) -> None:
        from quadgen.sim.backend import BODY_PARTS

        self.body_contact_parts = tuple(self.body_contact_parts)
        unknown = [p for p in self.body_contact_parts if p not in BODY_PARTS]
        if unknown:
            raise ValueError(f"terminations.body_contact_parts {unknown}: choose from {BODY_PARTS}")


@dataclass
class InitConfig:
    """Where a reset puts a robot: a reference-motion state or the standing pose."""

    #: Fraction of resets drawn from the reference sampler (needs one; the
    #: rest start in the default pose). AMP for hardware uses 0.85.
    reference_fraction: float = 0.85
    #: Uniform noise (rad) added to the default joint angles.
    joint_pos_noise: float = 0.1
    #: Height (m) above the resting standing height at which default resets start.
    base_height_offset: float = 0.02
    #: Draw the initial heading uniformly in [-pi, pi).
    random_yaw: bool = True
    #: Lift reference states so that no toe sphere is below the ground.
    lift_reference_above_ground: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.reference_fraction <= 1.0:
            raise ValueError(f"init.reference_fraction must be in [0, 1], got {self.reference_fraction}")


@dataclass
class RandomizationConfig:
    """Domain randomisation (REFERENCE.md section 3), drawn per environment at reset."""

    enabled: bool = True
    friction_range: tuple[float, float] = (0.25, 1.75)
    added_base_mass_range: tuple[float, float] = (-1.0, 1.0)  # kg
    kp_scale_range: tuple[float, float] = (0.9, 1.1)
    kd_scale_range: tuple[float, float] = (0.9, 1.1)
    #: Every push_interval_s a robot's trunk gets a random horizontal velocity kick of at most push_max_vel_xy.
    push_interval_s: float = 15.0
    push_max_vel_xy: float = 1.0  # m/s
    randomize_friction: bool = True
    randomize_base_mass: bool = True
    randomize_gains: bool = True
    push_robots: bool = True

    def __post_init__(self) -> None:
        for name in ("friction_range", "added_base_mass_range", "kp_scale_range", "kd_scale_range"):
            _check_range(f"randomization.{name}", getattr(self, name))
        if not self.push_interval_s > 0:
            raise ValueError(f"randomization.push_interval_s must be positive, got {self.push_interval_s}")


@dataclass
class EnvConfig:
    num_envs: int = 64
    robot: str = "aliengo"
    physics_dt: float = 0.005
    #: Physics steps per policy step (0.005 x 4 = 50 Hz policy).
    decimation: int = 4
    episode_length_s: float = 20.0
    #: Joint target = default pose + action_scale * action.
    action_scale: float = 0.25
    #: Actions are clipped to +-clip_actions before scaling.
    clip_actions: float = 100.0
    #: Simulation threads; None uses every CPU.
    num_threads: int | None = None
    commands: CommandConfig = field(default_factory=CommandConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    terminations: TerminationConfig = field(default_factory=TerminationConfig)
    init: InitConfig = field(default_factory=InitConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)

    def __post_init__(self) -> None:
        if self.num_envs < 1:
            raise ValueError(f"env.num_envs must be >= 1, got {self.num_envs}")
        if self.decimation < 1:
            raise ValueError(f"env.decimation must be >= 1, got {self.decimation}")
        if not (self.physics_dt > 0 and self.episode_length_s > 0):
            raise ValueError("env.physics_dt and env.episode_length_s must be positive")

    @property
    def step_dt(self) -> float:
        return self.physics_dt * self.decimation
