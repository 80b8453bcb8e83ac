"""Configuration of the AMP policy training, and its translation for rsl-rl.

Defaults are the settings of Escontrela et al. 2022 ("Adversarial Motion
Priors Make Good Substitutes for Complex Reward Functions") as summarised in
REFERENCE §3: PPO with 24 steps per env per iteration, 5 epochs of 4
mini-batches, lr 1e-3 with the adaptive-KL schedule (target 0.01), clip 0.2,
gamma 0.99, lambda 0.95, entropy 0.01, actor and critic [512, 256, 128] ELU;
discriminator [1024, 512] ReLU with a gradient penalty of weight 10 and a
replay buffer of 8 iterations of policy transitions (their 1e6 at 5480 robots).

Every class is built from a config mapping with
:func:`quadgen.utils.schema.build_component`, so unknown keys fail naming the key::

    cfg = rl_train_config({"ppo": {"num_steps_per_env": 8}, "max_iterations": 10})
    train_cfg = rsl_rl_train_cfg(cfg)   # the dict OnPolicyRunner(env, train_cfg, ...) takes
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from quadgen.errors import ConfigError
from quadgen.utils.schema import build_component

#: How rsl-rl finds the algorithm: ``rsl_rl.utils.resolve_callable`` imports
#: a "module:Attr" path (names without a module are looked up inside rsl_rl only).
AMP_PPO_CLASS = "quadgen.rl.amp_ppo:AMPPPO"


@dataclass
class PolicyConfig:
    """Actor and critic MLPs (rsl-rl ``MLPModel``)."""

    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    #: Initial standard deviation of the Gaussian action noise (actions are joint offsets, rad).
    init_noise_std: float = 1.0
    #: Running mean/std normalisation of the observations inside actor and critic
    #: (exported with the actor, so a deployed policy takes raw observations).
    obs_normalization: bool = True

    def __post_init__(self) -> None:
        for name in ("actor_hidden_dims", "critic_hidden_dims"):
            dims = tuple(getattr(self, name))
            if not dims or any(int(d) <= 0 for d in dims):
                raise ValueError(f"{name} must be a non-empty list of positive sizes, got {list(dims)}")
            setattr(self, name, tuple(int(d) for d in dims))
        if not self.init_noise_std > 0:
            raise ValueError(f"init_noise_std must be positive, got {self.init_noise_std}")


@dataclass
class PPOConfig:
    """PPO settings (rsl-rl ``PPO`` keyword arguments, plus the rollout length)."""

    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    learning_rate: float = 1e-3
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    desired_kl: float = 0.01
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.01
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    use_clipped_value_loss: bool = True
    optimizer: Literal["adam", "adamw", "sgd", "rmsprop"] = "adam"

    def __post_init__(self) -> None:
        for name in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not 0 < self.gamma <= 1 or not 0 <= self.lam <= 1:
            raise ValueError(f"gamma must be in (0, 1] and lam in [0, 1], got {self.gamma}, {self.lam}")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")


@dataclass
class AMPConfig:
    """Discriminator, its optimiser and the policy replay buffer.

    Two recipes (``optimizer``):

    * ``shared`` (AMP for hardware, Escontrela et al. 2022, ``rsl_rl/algorithms/amp_ppo.py``): the
      discriminator's parameter groups join PPO's optimiser, so they take PPO's learning rate and its
      adaptive-KL schedule, and each PPO mini-batch step is also one discriminator step on as many
      expert and policy pairs as the mini-batch has transitions (``batch_size`` overrides). Here
      ``learning_rate`` is unused and ``num_updates`` must stay null.
    * ``separate`` (this project's first recipe): its own Adam at ``learning_rate`` with no schedule,
      ``num_updates`` steps of ``batch_size`` pairs after PPO's update.
    """

    disc_hidden_dims: tuple[int, ...] = (1024, 512)
    disc_activation: str = "relu"
    #: ``shared``: PPO's optimiser steps the discriminator too; ``separate``: its own (see above).
    optimizer: Literal["separate", "shared"] = "separate"
    #: Adam learning rate of the discriminator with ``optimizer: separate`` (no schedule).
    learning_rate: float = 1e-4
    #: L2 weight decay of the hidden layers and, stronger, of the output layer:
    #: keeps the logits from growing without bound (a saturating discriminator).
    weight_decay: float = 1e-3
    logit_weight_decay: float = 1e-1
    #: Weight of the gradient penalty on expert samples (Peng et al. 2021; Escontrela et al. 2022).
    grad_penalty_weight: float = 10.0
    #: Gradient-norm clip of a discriminator step; 0 disables it (AMP for hardware clips only the actor-critic).
    max_grad_norm: float = 0.0
    #: The policy (s, s') replay buffer holds this many iterations of rollouts (num_envs x
    #: num_steps_per_env pairs each). AMP for hardware's 1e6 pairs at 5480 robots x 24 steps are
    #: ~8 iterations; a fixed 1e6 at 128 robots would be ~325 iterations of stale policies.
    replay_iterations: int = 8
    #: A fixed capacity (pairs) instead; null: ``replay_iterations`` decides.
    replay_capacity: int | None = None
    #: Expert and policy pairs per discriminator mini-batch; None: the PPO mini-batch size.
    batch_size: int | None = None
    #: Discriminator steps per iteration; None: as many as PPO's (epochs x mini-batches).
    #: The [1024, 512] discriminator with its gradient penalty dominates the update time on a CPU.
    num_updates: int | None = None
    #: Observation normaliser epsilon (rsl-rl EmpiricalNormalization).
    normalizer_eps: float = 1e-2

    def __post_init__(self) -> None:
        self.disc_hidden_dims = tuple(int(d) for d in self.disc_hidden_dims)
        if any(d <= 0 for d in self.disc_hidden_dims):
            raise ValueError(f"disc_hidden_dims must be positive sizes, got {list(self.disc_hidden_dims)}")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if self.grad_penalty_weight < 0 or self.weight_decay < 0 or self.logit_weight_decay < 0:
            raise ValueError("grad_penalty_weight, weight_decay and logit_weight_decay must be non-negative")
        if self.replay_capacity is not None and self.replay_capacity < 1:
            raise ValueError(f"replay_capacity must be at least 1 (or null), got {self.replay_capacity}")
        if self.replay_iterations < 1:
            raise ValueError(f"replay_iterations must be at least 1, got {self.replay_iterations}")
        if self.batch_size is not None and self.batch_size < 1:
            raise ValueError(f"batch_size must be at least 1 (or null), got {self.batch_size}")
        if self.num_updates is not None and self.num_updates < 1:
            raise ValueError(f"num_updates must be at least 1 (or null), got {self.num_updates}")
        if self.optimizer not in ("separate", "shared"):
            raise ValueError(f"optimizer must be 'separate' or 'shared', got {self.optimizer!r}")
        if self.optimizer == "shared" and self.num_updates is not None:
            raise ValueError("num_updates must be null with optimizer 'shared' (one discriminator step per PPO "
                             f"mini-batch), got {self.num_updates}")

    def replay_size(self, pairs_per_iteration: int) -> int:
        """Capacity of the replay buffer for rollouts of ``pairs_per_iteration`` (s, s') pairs."""
        if self.replay_capacity is not None:
            return self.replay_capacity
        return self.replay_iterations * max(1, int(pairs_per_iteration))


@dataclass
class RLTrainConfig:
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    amp: AMPConfig = field(default_factory=AMPConfig)
    #: Total learning iterations of a run (a resumed run does only the rest).
    max_iterations: int = 25_000
    #: A checkpoint every this many iterations (and always after the last one).
    save_interval: int = 50
    #: Checkpoints kept in the log directory (the newest ones; at least 1).
    keep_checkpoints: int = 2
    seed: int = 0
    #: Policy step (s) used when the environment has no ``step_dt``.
    policy_dt: float = 0.02
    #: Training device; empty: the environment's device.
    device: str = ""
    #: Console output: one progress line per iteration, rsl-rl's full block, or nothing.
    console: Literal["progress", "rsl_rl", "none"] = "progress"
    check_for_nan: bool = True
    run_name: str = ""
    #: Start training with random episode lengths (rsl-rl's init_at_random_ep_len, as legged_gym
    #: and AMP for hardware train): time-outs, and so resets, spread over the iterations.
    init_at_random_ep_len: bool = True

    def __post_init__(self) -> None:
        if self.max_iterations < 0:
            raise ValueError(f"max_iterations must be non-negative, got {self.max_iterations}")
        if self.save_interval < 1:
            raise ValueError(f"save_interval must be at least 1, got {self.save_interval}")
        if self.keep_checkpoints < 1:
            raise ValueError(f"keep_checkpoints must be at least 1, got {self.keep_checkpoints}")
        if not self.policy_dt > 0:
            raise ValueError(f"policy_dt must be positive, got {self.policy_dt}")


def rl_train_config(values: dict[str, Any] | None = None, key: str = "rl", where: str = "config") -> RLTrainConfig:
    """Build :class:`RLTrainConfig` from a mapping; unknown keys and bad types raise ConfigError."""
    return build_component(RLTrainConfig, dict(values or {}), key, where)


def amp_config(values: dict[str, Any] | AMPConfig | None, key: str = "algorithm.amp_cfg") -> AMPConfig:
    if isinstance(values, AMPConfig):
        return values
    return build_component(AMPConfig, dict(values or {}), key, "rsl-rl train_cfg")


def _plain(value: Any) -> Any:
    """Tuples to lists, so the dict is the same after a YAML/JSON round trip."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def rsl_rl_train_cfg(cfg: RLTrainConfig) -> dict[str, Any]:
    """The ``train_cfg`` dict of rsl-rl 5.5.1's ``OnPolicyRunner``.

    Keys read by the runner: ``num_steps_per_env``, ``save_interval``,
    ``obs_groups`` (observation sets ``actor``/``critic`` <- env groups
    ``policy``/``critic``), ``algorithm`` (``class_name`` plus the algorithm's
    keyword arguments), ``actor`` and ``critic`` (``class_name`` plus
    ``MLPModel`` arguments), ``check_for_nan``, ``run_name`` and ``logger``
    (set by :func:`quadgen.rl.runner.make_runner`).
    """
    if not isinstance(cfg, RLTrainConfig):
        raise ConfigError(f"rsl_rl_train_cfg expects an RLTrainConfig, got {type(cfg).__name__}")
    ppo = dataclasses.asdict(cfg.ppo)
    num_steps = ppo.pop("num_steps_per_env")
    algorithm = {"class_name": AMP_PPO_CLASS, **ppo, "amp_cfg": _plain(dataclasses.asdict(cfg.amp))}
    policy = cfg.policy
    return {
        "num_steps_per_env": num_steps,
        "save_interval": cfg.save_interval,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "check_for_nan": cfg.check_for_nan,
        "run_name": cfg.run_name,
        "algorithm": algorithm,
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(policy.actor_hidden_dims),
            "activation": policy.activation,
            "obs_normalization": policy.obs_normalization,
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": policy.init_noise_std,
                "std_type": "scalar",
            },
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(policy.critic_hidden_dims),
            "activation": policy.activation,
            "obs_normalization": policy.obs_normalization,
        },
    }
