"""The AMP discriminator: least-squares GAN on (s, s') transitions.

Peng et al. 2021 ("AMP: Adversarial Motion Priors for Stylized
Physics-based Character Control") and Escontrela et al. 2022 ("Adversarial
Motion Priors Make Good Substitutes for Complex Reward Functions"):

* D is an MLP ([1024, 512] ReLU -> 1 logit) on the concatenation of the
  normalised AMP observations of s and s';
* loss ``0.5 (MSE(D(expert), 1) + MSE(D(policy), -1))`` (LSGAN, Mao et al.
  2017) plus ``w_gp * mean ||grad_x D(x)||^2`` on expert inputs, where x is
  the *normalised* concatenated input the MLP sees (as in the reference
  stack, so the penalty does not depend on the scale of each feature);
* unit style reward ``max(0, 1 - 0.25 (d - 1)^2)``: 1 for d = 1 (looks
  expert), 0 for d <= -1 (looks like the policy). Its coefficient (AMP for
  hardware's ``amp_reward_coef`` 2, the paper's table 1) is
  ``RewardConfig.style_reward_scale``, folded into the environment's ``style_weight``.

The observation normaliser is rsl-rl's running mean/std
(:class:`rsl_rl.modules.EmpiricalNormalization`), updated only in training
mode, from both expert and policy samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import torch
from rsl_rl.modules import EmpiricalNormalization
from rsl_rl.utils import resolve_nn_activation
from torch import Tensor, nn

from quadgen.sim.observations import AMP_OBS_DIM


def lsgan_loss(d_expert: Tensor, d_policy: Tensor) -> Tensor:
    """``0.5 * (MSE(d_expert, 1) + MSE(d_policy, -1))``."""
    return 0.5 * ((d_expert - 1.0).square().mean() + (d_policy + 1.0).square().mean())


def gradient_penalty(disc: Callable[[Tensor], Tensor], inputs: Tensor, weight: float = 10.0) -> Tensor:
    """``weight * mean_i ||d disc(x_i) / d x_i||^2`` at the given inputs (differentiable)."""
    inputs = inputs.detach().requires_grad_(True)
    out = disc(inputs)
    (grad,) = torch.autograd.grad(out.sum(), inputs, create_graph=True)
    return weight * grad.square().sum(dim=-1).mean()


def style_reward_from_logits(d: Tensor) -> Tensor:
    """``max(0, 1 - 0.25 (d - 1)^2)`` (unit: the coefficient is the reward config's)."""
    return torch.clamp(1.0 - 0.25 * (d - 1.0).square(), min=0.0)


@dataclass
class DiscriminatorLoss:
    total: Tensor  # lsgan + grad_penalty, differentiable
    lsgan: Tensor
    grad_penalty: Tensor
    expert_d: Tensor  # mean logit on expert pairs (detached)
    policy_d: Tensor  # mean logit on policy pairs (detached)
    #: share of expert pairs with a positive logit and of policy pairs with a negative one (detached)
    expert_accuracy: Tensor
    policy_accuracy: Tensor

    @property
    def accuracy(self) -> Tensor:
        """Mean of the two shares: 0.5 is a discriminator that cannot tell them apart."""
        return 0.5 * (self.expert_accuracy + self.policy_accuracy)


class Discriminator(nn.Module):
    """D(s, s') -> one logit per transition.

    ``hidden=()`` makes D linear in its normalised input (used by the tests).
    """

    def __init__(self, obs_dim: int = AMP_OBS_DIM, hidden: Sequence[int] = (1024, 512), activation: str = "relu",
                 normalizer_eps: float = 1e-2) -> None:
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.normalizer = EmpiricalNormalization(self.obs_dim, eps=normalizer_eps)
        layers: list[nn.Module] = []
        width = 2 * self.obs_dim
        for size in hidden:
            layers += [nn.Linear(width, int(size)), resolve_nn_activation(activation)]
            width = int(size)
        self.trunk = nn.Sequential(*layers)
        self.head = nn.Linear(width, 1)

    # ------------------------------------------------------------- forward
    def normalized_input(self, s: Tensor, s_next: Tensor) -> Tensor:
        """(N, 2 obs_dim): both observations normalised, concatenated."""
        if s.shape[-1] != self.obs_dim or s_next.shape != s.shape:
            raise ValueError(f"discriminator expects s and s' of shape (N, {self.obs_dim}), "
                             f"got {tuple(s.shape)} and {tuple(s_next.shape)}")
        return torch.cat([self.normalizer(s), self.normalizer(s_next)], dim=-1)

    def logits_of_input(self, x: Tensor) -> Tensor:
        """(N,) logits of already normalised, concatenated inputs."""
        return self.head(self.trunk(x)).squeeze(-1)

    def forward(self, s: Tensor, s_next: Tensor) -> Tensor:
        return self.logits_of_input(self.normalized_input(s, s_next))

    @torch.no_grad()
    def style_reward(self, s: Tensor, s_next: Tensor) -> Tensor:
        """(N,) style reward of transitions, without gradients."""
        return style_reward_from_logits(self(s, s_next))

    # ------------------------------------------------------------ training
    def loss(self, expert_s: Tensor, expert_s_next: Tensor, policy_s: Tensor, policy_s_next: Tensor,
             grad_penalty_weight: float = 10.0) -> DiscriminatorLoss:
        expert_x = self.normalized_input(expert_s, expert_s_next)
        policy_x = self.normalized_input(policy_s, policy_s_next)
        if grad_penalty_weight > 0:
            # one forward of the expert batch serves the LSGAN term and the gradient penalty
            # (the same value as gradient_penalty(), without a second forward pass)
            expert_x = expert_x.detach().requires_grad_(True)
        d_expert = self.logits_of_input(expert_x)
        d_policy = self.logits_of_input(policy_x)
        ls = lsgan_loss(d_expert, d_policy)
        if grad_penalty_weight > 0:
            (grad,) = torch.autograd.grad(d_expert.sum(), expert_x, create_graph=True)
            gp = grad_penalty_weight * grad.square().sum(dim=-1).mean()
        else:
            gp = torch.zeros((), device=ls.device)
        d_expert, d_policy = d_expert.detach(), d_policy.detach()
        return DiscriminatorLoss(total=ls + gp, lsgan=ls, grad_penalty=gp,
                                 expert_d=d_expert.mean(), policy_d=d_policy.mean(),
                                 expert_accuracy=(d_expert > 0).float().mean(),
                                 policy_accuracy=(d_policy < 0).float().mean())

    @torch.no_grad()
    def update_normalizer(self, *observations: Tensor) -> None:
        """Fold batches of AMP observations into the running mean/std (training mode only)."""
        self.normalizer.update(torch.cat([o.reshape(-1, self.obs_dim) for o in observations], dim=0))

    def parameter_groups(self, weight_decay: float, logit_weight_decay: float) -> list[dict]:
        """Optimiser groups: the hidden layers and the (more strongly decayed) output layer."""
        groups = [{"params": list(self.head.parameters()), "weight_decay": logit_weight_decay, "name": "disc_head"}]
        trunk = list(self.trunk.parameters())
        if trunk:
            groups.insert(0, {"params": trunk, "weight_decay": weight_decay, "name": "disc_trunk"})
        return groups
