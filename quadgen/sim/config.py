"""Configuration of the locomotion environment (every number a user may change).

Build from a config mapping with
``quadgen.stages.config.build_component(EnvConfig, values, "rl.env")``; nested
sections are mappings of their own. Defaults follow the AMP setups for the
AlienGo (REFERENCE.md section 3) and the paper's reward (section 1.4).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from quadgen.vocabulary import BODY_PARTS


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
    #: ask to stand (legged_gym does the same with 0.2 m/s). For a slow gait it zeroes most of the
    #: range (tripod's interquartile speeds -0.12..0.21 m/s: 96 %); the AMP profiles set it to 0 and
    #: use ``min_forward_speed`` and ``stand_share`` instead.
    zero_below: float = 0.2
    #: No forward command in (-min_forward_speed, min_forward_speed): a draw there is taken from the
    #: rest of the range (uniformly), an assigned one moves to the nearer edge, so that standing is a
    #: poor answer to a command to walk. 0: off.
    min_forward_speed: float = 0.0
    #: Share of the drawn commands set to zero linear velocity on purpose (stand; the yaw rate kept).
    stand_share: float = 0.0
    #: Command curriculum on vx (after legged_gym's update_command_curriculum, Rudin et al. 2022):
    #: forward commands start in ``curriculum_start`` (the AMP stage sets it to the gait data's
    #: interquartile speed range) and widen by ``curriculum_step`` on each side, up to ``lin_vel_x``,
    #: when the episodes that ended summed exp(-err / sigma) of the vx tracking to more than
    #: ``curriculum_threshold`` x the episode length on average (legged_gym's measure: an episode that
    #: falls early counts as poor tracking). It decides at most once per episode length, over every
    #: episode that ended since its last decision (legged_gym: on steps that are multiples of the
    #: episode length). Off, or without a start range: uniform over ``lin_vel_x``.
    curriculum: bool = True
    curriculum_start: tuple[float, float] | None = None
    curriculum_threshold: float = 0.7
    curriculum_step: float = 0.1  # m/s

    def __post_init__(self) -> None:
        for name in ("lin_vel_x", "lin_vel_y", "yaw_rate"):
            _check_range(f"commands.{name}", getattr(self, name))
        if not self.resample_time_s > 0:
            raise ValueError(f"commands.resample_time_s must be positive, got {self.resample_time_s}")
        if self.zero_below < 0 or self.min_forward_speed < 0:
            raise ValueError(f"commands.zero_below and commands.min_forward_speed must be >= 0, "
                             f"got {self.zero_below}, {self.min_forward_speed}")
        if not 0.0 <= self.stand_share <= 1.0:
            raise ValueError(f"commands.stand_share must be in [0, 1], got {self.stand_share}")
        if self.curriculum_start is not None:
            self.curriculum_start = tuple(float(v) for v in self.curriculum_start)
            _check_range("commands.curriculum_start", self.curriculum_start)
            lo, hi = self.lin_vel_x
            # a start range outside lin_vel_x is clipped into it (an explicit lin_vel_x wins)
            self.curriculum_start = (min(max(self.curriculum_start[0], lo), hi),
                                     max(min(self.curriculum_start[1], hi), lo))
        if not 0.0 < self.curriculum_threshold <= 1.0:
            raise ValueError(f"commands.curriculum_threshold must be in (0, 1], got {self.curriculum_threshold}")
        if not self.curriculum_step > 0:
            raise ValueError(f"commands.curriculum_step must be positive, got {self.curriculum_step}")


def _regularization_terms() -> dict[str, float]:
    """The paper's regularisation (REFERENCE.md section 1.4): legged_gym's terms and scales."""
    return {
        "torques": -1e-5,
        "action_rate": -0.01,
        "dof_acc": -2.5e-7,
        "torque_limits": -5e-5,
        "feet_air_time": 1.0,
    }


#: Named reward balances; every field left unset (None) in :class:`RewardConfig` comes from its preset.
#:
#: ``amp_for_hardware`` (the default): Escontrela et al. 2022, AMP_for_hardware
#: ``legged_gym/envs/a1/a1_amp_config.py`` and ``rsl_rl/algorithms/amp_discriminator.py``:
#: reward = (1 - lerp) * amp_reward_coef * max(0, 1 - (d - 1)^2 / 4) + lerp * r_task with
#: ``amp_task_reward_lerp = 0.3``, ``amp_reward_coef = 2.0``, and tracking scales
#: ``tracking_lin_vel = 1.5 / (0.005 * 6)``, ``tracking_ang_vel = 0.5 / (0.005 * 6)`` which legged_gym
#: multiplies by its dt (0.005 * 6), i.e. 1.5 and 0.5 per policy step (``scale_task_by_dt`` False with
#: those per-step values gives the same at any dt). AMP_for_hardware sets every regularisation scale
#: to 0; the paper's regularisation terms are kept here, multiplied by dt as legged_gym does.
#:
#: ``paper``: the paper's "0.2 task + 0.8 style + 0.5 regularisation" with its table's term scales
#: (tracking 1.0 and 0.5, style 1.0), regularisation multiplied by dt as in legged_gym.
REWARD_PRESETS: dict[str, dict] = {
    "amp_for_hardware": {
        "combination": "lerp", "task_lerp": 0.3, "style_reward_scale": 2.0,
        "task_weight": 0.3, "style_weight": 0.7, "regularization_weight": 0.3,
        "task_terms": {"track_lin_vel_xy_exp": 1.5, "track_ang_vel_z_exp": 0.5},
        "scale_task_by_dt": False, "scale_regularization_by_dt": True,
    },
    "paper": {
        "combination": "weighted", "task_lerp": 0.2, "style_reward_scale": 1.0,
        "task_weight": 0.2, "style_weight": 0.8, "regularization_weight": 0.5,
        "task_terms": {"track_lin_vel_xy_exp": 1.0, "track_ang_vel_z_exp": 0.5},
        "scale_task_by_dt": False, "scale_regularization_by_dt": True,
    },
}


#: Each reward term's parameters (``quadgen.sim.rewards``: ``term(env, **params)``) and the
#: :class:`RewardConfig` field each one is read from. The profile keys stay flat
#: (``amp.env.rewards.tracking_sigma``, ...); a term not listed takes no parameter.
REWARD_TERM_PARAMS: dict[str, dict[str, str]] = {
    "track_lin_vel_xy_exp": {"sigma": "tracking_sigma"},
    "track_ang_vel_z_exp": {"sigma": "tracking_sigma"},
    "torque_limits": {"soft_limit": "soft_torque_limit"},
    "feet_air_time": {"target_s": "feet_air_time_target", "min_command": "feet_air_time_min_command"},
}


@dataclass
class RewardConfig:
    """How task, style and regularisation rewards combine, and the term scales.

    ``combination``:

    * ``lerp`` (AMP for hardware): r = (1 - task_lerp) * style_reward_scale * r_style
      + task_lerp * (sum task terms + sum regularisation terms);
    * ``weighted`` (the paper): r = task_weight * sum task terms + style_weight * style_reward_scale
      * r_style + regularization_weight * sum regularisation terms;

    with r_style = max(0, 1 - (d - 1)^2 / 4) in [0, 1] from the AMP discriminator (added by the
    learning algorithm, which reads the environment's ``style_weight`` = :attr:`style_coefficient`).
    Term scales: term name -> scale; a term missing from the mapping is not computed. Every field
    left ``None`` takes the value of ``preset`` (:data:`REWARD_PRESETS`).
    """

    preset: Literal["amp_for_hardware", "paper"] = "amp_for_hardware"
    combination: Literal["lerp", "weighted"] | None = None
    task_lerp: float | None = None
    #: The discriminator reward's coefficient (AMP for hardware's amp_reward_coef 2; the paper's table 1).
    style_reward_scale: float | None = None
    task_weight: float | None = None
    style_weight: float | None = None
    regularization_weight: float | None = None
    task_terms: dict[str, float] | None = None
    regularization_terms: dict[str, float] = field(default_factory=_regularization_terms)
    #: Multiply the task terms / the regularisation terms by the policy step (legged_gym's convention).
    scale_task_by_dt: bool | None = None
    scale_regularization_by_dt: bool | None = None
    #: exp(-err / sigma): 0.25 gives the paper's exp(-4 err).
    tracking_sigma: float = 0.25
    #: torque_limits penalises |tau| above this fraction of the limit. The
    #: simulator clips torques at the limit, so 1.0 would make the term zero.
    soft_torque_limit: float = 0.9
    #: feet_air_time rewards (t_air - target) at each touchdown; the AMP stage sets it to the gait's
    #: own swing time (its training clips' mean air time) unless given: legged_gym's 0.5 s works
    #: against a 0.25 s trot swing.
    feet_air_time_target: float = 0.5
    #: ... only while the commanded |v_xy| exceeds this (legged_gym: 0.1).
    feet_air_time_min_command: float = 0.1

    def __post_init__(self) -> None:
        if self.preset not in REWARD_PRESETS:
            raise ValueError(f"rewards.preset {self.preset!r}: choose from {sorted(REWARD_PRESETS)}")
        for name, value in REWARD_PRESETS[self.preset].items():
            if getattr(self, name) is None:
                setattr(self, name, dict(value) if isinstance(value, dict) else value)
        for name in ("task_lerp", "style_reward_scale", "task_weight", "style_weight", "regularization_weight"):
            setattr(self, name, float(getattr(self, name)))
        if self.combination not in ("lerp", "weighted"):
            raise ValueError(f"rewards.combination must be 'lerp' or 'weighted', got {self.combination!r}")
        if not 0.0 <= self.task_lerp <= 1.0:
            raise ValueError(f"rewards.task_lerp must be in [0, 1], got {self.task_lerp}")
        if self.style_reward_scale < 0 or self.style_weight < 0:
            raise ValueError("rewards.style_reward_scale and rewards.style_weight must be >= 0")
        if not self.tracking_sigma > 0:
            raise ValueError(f"rewards.tracking_sigma must be positive, got {self.tracking_sigma}")
        if not self.feet_air_time_target > 0:
            raise ValueError(f"rewards.feet_air_time_target must be positive, got {self.feet_air_time_target}")

    def term_params(self, term: str) -> dict[str, float]:
        """The keyword parameters of reward term ``term`` (:data:`REWARD_TERM_PARAMS`)."""
        return {param: getattr(self, key) for param, key in REWARD_TERM_PARAMS.get(term, {}).items()}

    @property
    def task_coefficient(self) -> float:
        """Multiplier of the summed task terms in the per-step reward."""
        return self.task_lerp if self.combination == "lerp" else self.task_weight

    @property
    def regularization_coefficient(self) -> float:
        return self.task_lerp if self.combination == "lerp" else self.regularization_weight

    @property
    def style_coefficient(self) -> float:
        """Multiplier of the unit discriminator reward max(0, 1 - (d - 1)^2 / 4)."""
        share = 1.0 - self.task_lerp if self.combination == "lerp" else self.style_weight
        return share * self.style_reward_scale


@dataclass
class TerminationConfig:
    body_contact: bool = True
    #: Parts whose ground contact ends an episode (any of trunk, hip, thigh, calf). AMP for hardware
    #: (Escontrela et al. 2022, legged_gym/envs/a1/a1_amp_config.py) terminates on contacts of the
    #: base, every thigh and every calf. Trunk, hips and thighs here: with the rear thigh at 1.0 the
    #: default pose stands clear of the ground at Kp 40 (tests/sim/test_default_pose.py). Not the
    #: calves: the AlienGo URDF's calf collision box runs down to the toe sphere's centre, so an
    #: inclined calf "touches" in ordinary stance (measured: 1-4 of 64 robots standing from the
    #: default pose with 0.1 rad joint noise and zero action, in steps 6-11), which would end
    #: episodes of a robot that stands.
    body_contact_parts: tuple[str, ...] = ("trunk", "hip", "thigh")
    #: Angle between the trunk's z axis and the world's z axis (rad).
    max_tilt_rad: float = 1.0
    #: Trunk origin height (m) below which an episode ends.
    min_base_height: float = 0.15

    def __post_init__(self) -> None:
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
    #: Fraction of the reference resets whose first command is the reference frame's own velocity
    #: (vx, vy in the trunk frame, yaw rate, clipped into the command ranges): the state and the
    #: command then agree, instead of a ~1.9 m/s clip state with an unrelated command.
    reference_command_fraction: float = 0.5

    def __post_init__(self) -> None:
        for name in ("reference_fraction", "reference_command_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"init.{name} must be in [0, 1], got {getattr(self, name)}")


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


@dataclass
class MjwarpConfig:
    """MuJoCo Warp backend settings (:class:`quadgen.sim.mjwarp_backend.MjwarpBackend`), from ``amp.mjwarp``."""

    #: Contacts allocated per robot. An AlienGo lying on its side touches the ground with about 20
    #: (mesh-plane pairs give up to 4 each); overflowing drops contacts and prints a warning.
    nconmax: int = 64
    #: Constraint rows allocated per robot: 4 per pyramidal condim-3 contact, plus joint limits.
    njmax: int = 256
    #: Replay one captured CUDA graph per policy step (CUDA only; needs Warp's memory pool).
    cuda_graph: bool = True

    def __post_init__(self) -> None:
        if not (1 <= self.nconmax <= 4096 and 1 <= self.njmax <= 16384):
            raise ValueError(f"mjwarp.nconmax must be in [1, 4096] and njmax in [1, 16384], "
                             f"got {self.nconmax}, {self.njmax}")
