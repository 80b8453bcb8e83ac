"""PPO with an adversarial motion prior (AMP), as an rsl-rl 5.5.1 algorithm.

Escontrela et al. 2022 ("Adversarial Motion Priors Make Good Substitutes for
Complex Reward Functions"), after Peng et al. 2021: the reward PPO optimises
is the environment's reward (here already ``0.2 task + 0.5 regularisation``)
plus ``style_weight * r_style(s, s')``, where ``r_style`` comes from a
discriminator trained, alongside PPO, to tell expert motion-clip transitions
from the policy's.

How rsl-rl builds it: ``OnPolicyRunner`` resolves
``train_cfg["algorithm"]["class_name"]`` with ``rsl_rl.utils.resolve_callable``,
which imports fully qualified names (``"quadgen.rl.amp_ppo:AMPPPO"``; a bare
name is only looked up inside rsl_rl), then calls the class's static
``construct_algorithm(obs, env, train_cfg, device)``. Every other key of
``train_cfg["algorithm"]`` becomes a keyword argument of ``__init__``, so the
AMP settings travel as ``amp_cfg`` (a plain dict, see
:class:`quadgen.rl.config.AMPConfig`). :meth:`AMPPPO.construct_algorithm`
keeps the environment (it has ``get_amp_observations()`` and
``style_weight``); the expert :class:`~quadgen.rl.motion_library.MotionLibrary`
is not configuration, so it is attached after construction with
:meth:`AMPPPO.attach_expert` (``quadgen.rl.runner.AMPOnPolicyRunner`` does it).

Per environment step (``process_env_step``): s is the AMP observation of the
state the action was taken in (read from the env in :meth:`act`, i.e. after
the previous step's resets), s' is ``extras["amp_obs_next"]``, the state the
step reached *before* any reset, so an episode's last transition is real.
The pairs are kept for the rollout; before the returns (``compute_returns``)
the current discriminator scores them all in one batch, the style reward is
added to the stored rewards, and the pairs go into the replay buffer.

Per iteration (``update``), one of the two recipes of
:class:`~quadgen.rl.config.AMPConfig` (``amp_cfg.optimizer``):

* ``shared`` (AMP for hardware): the discriminator's parameter groups (weight
  decay 1e-3 on the trunk, 1e-1 on the head) are part of PPO's optimiser, so
  the adaptive-KL schedule sets their learning rate too. A step pre-hook on
  that optimiser adds the discriminator's loss gradient on one batch of expert
  and policy pairs to every PPO mini-batch step, and a post-hook folds the
  batch into the normaliser: one discriminator step per PPO mini-batch, in
  the same Adam step, without copying rsl-rl's PPO update;
* ``separate``: PPO's update, then ``amp_cfg.num_updates`` (default: as many
  as PPO had mini-batches) steps of the discriminator's own Adam, the
  normaliser updated after each.

Either way each batch holds expert pairs from the motion library and policy
pairs from the replay buffer, and the iteration logs (``Loss/amp_*``) the mean
expert and policy logits, the discriminator's accuracy, its LSGAN loss, the
gradient penalty and the mean style reward of the rollout.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from rsl_rl.algorithms import PPO

from quadgen.rl.config import amp_config
from quadgen.rl.discriminator import Discriminator
from quadgen.rl.replay_buffer import ReplayBuffer
from quadgen.sim.observations import AMP_OBS_DIM


class AMPPPO(PPO):
    def __init__(self, actor, critic, storage, amp_cfg: dict | None = None, **ppo_kwargs) -> None:
        if ppo_kwargs.get("multi_gpu_cfg") is not None:
            raise NotImplementedError("AMPPPO does not synchronise its discriminator across GPUs; train on one device")
        if ppo_kwargs.get("symmetry_cfg") or ppo_kwargs.get("rnd_cfg"):
            raise NotImplementedError("AMPPPO is not combined with rsl-rl's RND or symmetry extensions")
        super().__init__(actor, critic, storage, **ppo_kwargs)
        self.amp_cfg = amp_config(amp_cfg)
        c = self.amp_cfg
        self.discriminator = Discriminator(AMP_OBS_DIM, c.disc_hidden_dims, c.disc_activation,
                                           normalizer_eps=c.normalizer_eps).to(self.device)
        groups = self.discriminator.parameter_groups(c.weight_decay, c.logit_weight_decay)
        self.disc_optimizer: torch.optim.Optimizer | None = None
        if c.optimizer == "shared":
            for group in groups:
                self.optimizer.add_param_group({**group, "lr": self.learning_rate})
            self.optimizer.register_step_pre_hook(self._shared_disc_backward)
            self.optimizer.register_step_post_hook(self._shared_disc_after_step)
        else:
            self.disc_optimizer = torch.optim.Adam(
                groups, lr=c.learning_rate,
                foreach=True)  # one batched update of all parameters (the per-tensor loop is the CPU default)
        self._in_update = False  # the shared hooks act only inside this algorithm's update
        self._disc_batch: tuple[torch.Tensor, ...] | None = None
        self._disc_sums: dict[str, float] = {}
        self._disc_steps = 0
        pairs_per_iteration = storage.num_envs * storage.num_transitions_per_env
        self.replay_buffer = ReplayBuffer(AMP_OBS_DIM, c.replay_size(pairs_per_iteration), self.device)
        # the rollout's (s, s') pairs, scored by the discriminator once per rollout
        shape = (storage.num_transitions_per_env, storage.num_envs, AMP_OBS_DIM)
        self._rollout_s = torch.zeros(shape, device=self.device)
        self._rollout_s_next = torch.zeros(shape, device=self.device)
        self.env = None
        self.expert = None
        self._amp_obs: torch.Tensor | None = None  # s of the step being taken
        self._style_sum = 0.0
        self._style_count = 0

    # --------------------------------------------------------- construction
    @staticmethod
    def construct_algorithm(obs: TensorDict, env, cfg: dict, device: str) -> "AMPPPO":
        alg = PPO.construct_algorithm(obs, env, cfg, device)
        if not isinstance(alg, AMPPPO):
            raise TypeError(f"train_cfg['algorithm']['class_name'] resolves to {type(alg).__name__}, not AMPPPO")
        alg.attach_env(env)
        return alg

    def attach_env(self, env) -> None:
        for name in ("get_amp_observations", "style_weight"):
            if not hasattr(env, name):
                raise TypeError(f"AMPPPO needs an environment with '{name}'; {type(env).__name__} has none")
        self.env = env
        self._amp_obs = None

    def attach_expert(self, expert) -> None:
        """The expert motion data: anything with ``sample_amp_pairs(n) -> (s, s')`` and ``obs_dim``."""
        if getattr(expert, "obs_dim", AMP_OBS_DIM) != AMP_OBS_DIM:
            raise ValueError(f"expert AMP observations have {expert.obs_dim} dims, the discriminator {AMP_OBS_DIM}")
        self.expert = expert

    def _require_attached(self) -> None:
        if self.env is None:
            raise RuntimeError("AMPPPO has no environment: build it with construct_algorithm or call attach_env")
        if self.expert is None:
            raise RuntimeError("AMPPPO has no expert motion data: call attach_expert(motion_library) before learning")

    # ------------------------------------------------------------- rollout
    def act(self, obs: TensorDict) -> torch.Tensor:
        self._require_attached()
        if self._amp_obs is None:
            self._amp_obs = self._current_amp_obs()
        return super().act(obs)

    def _current_amp_obs(self) -> torch.Tensor:
        amp = self.env.get_amp_observations().to(self.device)
        if amp.ndim != 2 or amp.shape[1] != AMP_OBS_DIM:
            raise ValueError(f"env.get_amp_observations() returned shape {tuple(amp.shape)}, expected (N, {AMP_OBS_DIM})")
        return amp.clone()

    def process_env_step(self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        if "amp_obs_next" not in extras:
            raise KeyError("AMPPPO needs extras['amp_obs_next'] (AMP observation before resets) from env.step()")
        s = self._amp_obs
        if s is None:
            raise RuntimeError("process_env_step before act(): no AMP observation of the state acted in")
        step = self.storage.step  # the row PPO's storage is about to fill
        self._rollout_s[step] = s
        self._rollout_s_next[step] = extras["amp_obs_next"]
        self._amp_obs = self._current_amp_obs()
        super().process_env_step(obs, rewards, dones, extras)

    def compute_returns(self, obs: TensorDict) -> None:
        """Score the rollout's (s, s') pairs with the discriminator in one batch, add
        ``style_weight`` x the style reward to the stored rewards, keep the pairs in the
        replay buffer, then PPO's returns. The discriminator does not change during a
        rollout, so this equals scoring every step as it happens, in one large matrix
        product instead of ``num_steps_per_env`` small ones."""
        steps = self.storage.step
        s = self._rollout_s[:steps].reshape(-1, AMP_OBS_DIM)
        s_next = self._rollout_s_next[:steps].reshape(-1, AMP_OBS_DIM)
        style = self.discriminator.style_reward(s, s_next)
        self._style_sum += float(style.sum())
        self._style_count += style.numel()
        rewards = self.storage.rewards[:steps]
        rewards += float(self.env.style_weight) * style.view(steps, -1, 1).to(rewards.dtype)
        self.replay_buffer.insert(s, s_next)
        super().compute_returns(obs)

    # -------------------------------------------------------------- update
    def _disc_batch_size(self) -> int:
        if self.amp_cfg.batch_size is not None:
            return self.amp_cfg.batch_size
        batch = self.storage.num_envs * self.storage.num_transitions_per_env
        return max(1, batch // self.num_mini_batches)

    def _disc_loss(self, batch_size: int):
        """The discriminator's loss on ``batch_size`` policy pairs (replay buffer) and as many expert pairs,
        and the four tensors (for the normaliser)."""
        policy_s, policy_s_next = self.replay_buffer.sample(batch_size)
        expert_s, expert_s_next = self.expert.sample_amp_pairs(batch_size)
        expert_s, expert_s_next = expert_s.to(self.device), expert_s_next.to(self.device)
        out = self.discriminator.loss(expert_s, expert_s_next, policy_s, policy_s_next,
                                      self.amp_cfg.grad_penalty_weight)
        return out, (expert_s, expert_s_next, policy_s, policy_s_next)

    def _clip_disc_gradients(self) -> None:
        if self.amp_cfg.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(list(self.discriminator.parameters()), self.amp_cfg.max_grad_norm)

    def _record(self, out) -> None:
        for key, value in (("amp_disc", out.lsgan), ("amp_grad_penalty", out.grad_penalty),
                           ("amp_expert_d", out.expert_d), ("amp_policy_d", out.policy_d),
                           ("amp_disc_accuracy", out.accuracy), ("amp_expert_accuracy", out.expert_accuracy),
                           ("amp_policy_accuracy", out.policy_accuracy)):
            self._disc_sums[key] = self._disc_sums.get(key, 0.0) + value.item()
        self._disc_steps += 1

    def _shared_disc_backward(self, optimizer, args, kwargs) -> None:
        """Before each PPO mini-batch step (``shared``): the discriminator's gradients, which PPO's
        ``zero_grad`` cleared with the rest, so the one Adam step moves both (AMP for hardware)."""
        if not self._in_update:
            return
        out, self._disc_batch = self._disc_loss(self._disc_batch_size())
        out.total.backward()
        self._clip_disc_gradients()
        self._record(out)

    def _shared_disc_after_step(self, optimizer, args, kwargs) -> None:
        if self._in_update and self._disc_batch is not None:
            self.discriminator.update_normalizer(*self._disc_batch)
            self._disc_batch = None

    def update(self) -> dict[str, float]:
        self._require_attached()
        batch_size = self._disc_batch_size()
        self._disc_sums, self._disc_steps = {}, 0
        if self.disc_optimizer is None:  # shared: the hooks step the discriminator inside PPO's update
            self._in_update = True
            try:
                loss_dict = super().update()
            finally:
                self._in_update, self._disc_batch = False, None
        else:
            loss_dict = super().update()
            for _ in range(self.amp_cfg.num_updates or self.num_learning_epochs * self.num_mini_batches):
                out, batch = self._disc_loss(batch_size)
                self.disc_optimizer.zero_grad()
                out.total.backward()
                self._clip_disc_gradients()
                self.disc_optimizer.step()
                self.discriminator.update_normalizer(*batch)
                self._record(out)
        steps = max(self._disc_steps, 1)
        loss_dict.update({k: v / steps for k, v in self._disc_sums.items()})
        loss_dict["amp_style_reward"] = self._style_sum / max(self._style_count, 1)
        self._style_sum, self._style_count = 0.0, 0
        return loss_dict

    # --------------------------------------------------------------- modes
    def train_mode(self) -> None:
        super().train_mode()
        self.discriminator.train()

    def eval_mode(self) -> None:
        super().eval_mode()
        self.discriminator.eval()

    # -------------------------------------------------------- checkpoints
    def save(self) -> dict:
        saved = super().save()
        # the normaliser's running statistics are buffers of the discriminator module
        saved["discriminator_state_dict"] = self.discriminator.state_dict()
        if self.disc_optimizer is not None:  # shared: its state is in PPO's optimizer_state_dict
            saved["discriminator_optimizer_state_dict"] = self.disc_optimizer.state_dict()
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        load_iteration = super().load(loaded_dict, load_cfg, strict)
        if load_cfg is None or load_cfg.get("discriminator"):
            if "discriminator_state_dict" not in loaded_dict:
                if strict:
                    raise KeyError("checkpoint has no 'discriminator_state_dict' (not an AMPPPO checkpoint); "
                                   "load with strict=False or load_cfg without 'discriminator' to skip it")
            else:
                self.discriminator.load_state_dict(loaded_dict["discriminator_state_dict"], strict=strict)
                if self.disc_optimizer is not None and (load_cfg is None or load_cfg.get("optimizer")):
                    if "discriminator_optimizer_state_dict" not in loaded_dict:
                        raise KeyError("checkpoint has no 'discriminator_optimizer_state_dict': it was trained with "
                                       "amp.optimizer 'shared'; resume it with the same recipe")
                    self.disc_optimizer.load_state_dict(loaded_dict["discriminator_optimizer_state_dict"])
        return load_iteration
