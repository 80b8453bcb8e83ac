"""RSMT's training losses on our networks: element-wise means, no joint-limit term (Song et al. 2023).

The rollouts are ours (:class:`~quadgen.training.generator.CMoELoss`,
:class:`~quadgen.training.generator.SamplerLoss`); the terms and their reduction are RSMT's
(``docs/RSMT_DIFFERENCES.md``).
"""

from __future__ import annotations

from typing import Mapping

import torch
from torch import Tensor

from quadgen.models import state as st
from quadgen.models.cmoe import CMoEDecoder
from quadgen.models.sampler import InBetweenSampler
from quadgen.training import losses as L
from quadgen.training.generator import CMoELoss, SamplerLoss
from quadgen.training.pipeline import seeded

#: the CMoE's rot term covers every rotation of the frame: root 6D + joint angles.
ROTATIONS = slice(3, None)


def _mse(a: Tensor, b: Tensor) -> Tensor:
    return ((a - b) ** 2).mean()


def _l1(a: Tensor, b: Tensor) -> Tensor:
    return (a - b).abs().mean()


class RSMTCMoELoss(CMoELoss):
    """RSMT's manifold CVAE loss on our CMoE: ``pos``, ``rot``, ``kl``, ``foot`` (no joint limits).

    Same autoregressive rollout over the crop as ours (:meth:`CMoELoss.rollout`).
    ``pos``: element-wise MSE of the world FK link positions; ``rot``:
    element-wise MSE of root 6D + joint angles; ``kl`` as ours; ``foot``:
    the horizontal speed of low feet (:func:`quadgen.training.losses.foot_skating`).
    """

    def __init__(self, model: CMoEDecoder, kinematics, weights: Mapping[str, float], foot_threshold: float,
                 foot_radius: float, dt: float, device: torch.device) -> None:
        super().__init__(model, kinematics, None, None, weights, foot_threshold, foot_radius, dt, device)

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        s, v, p = batch["s"], batch["v"], batch["p"]
        with seeded(int(batch["seed"]), self.device):
            pred, mu, logvar = self.rollout(s, v, p)
        gt = s[:, 1:]
        links, feet = st.state_positions(torch.cat([s[:, :1], pred], dim=1), self.kin)
        gt_links, _ = st.state_positions(gt, self.kin)
        terms = {
            "pos": _mse(links[:, 1:], gt_links),
            "rot": _mse(pred[..., ROTATIONS], gt[..., ROTATIONS]),
            "kl": L.kl(mu, logvar),
            "foot": L.foot_skating(feet, feet[..., 2] - self.foot_radius, self.foot_threshold, self.dt),
        }
        return L.total_loss(terms, self.weights)


class RSMTSamplerLoss(SamplerLoss):
    """RSMT's sampler loss (CMoE frozen, no style, no joint limits).

    ``pos`` / ``last_frame_pos``: element-wise L1 of FK link positions divided
    by ``position_scale``; ``rot`` / ``last_frame_rot``: element-wise L1 of root
    6D + joint angles; ``phase`` / ``amplitude`` / ``frequency``: element-wise
    MSE against the PAE manifold; ``foot`` as for the CMoE.
    """

    def __init__(self, sampler: InBetweenSampler, cmoe: CMoEDecoder, kinematics, weights: Mapping[str, float],
                 foot_threshold: float, foot_radius: float, dt: float, context: int, device: torch.device,
                 position_scale: float) -> None:
        super().__init__(sampler, cmoe, kinematics, None, None, weights, foot_threshold, foot_radius, dt, context,
                         device, "l1")
        self.position_scale = float(position_scale)

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        C, n = self.context, int(batch["transition"])
        s = batch["s"]
        gt = s[:, C:C + n]
        with seeded(int(batch["seed"]), self.device):
            roll = self.sampler.rollout(self.cmoe, s[:, :C], batch["p"][:, :C], s[:, C + n - 1], n, style=None)
        pred = roll.states
        links, feet = st.state_positions(torch.cat([s[:, C - 1:C], pred], dim=1), self.kin)
        gt_links, _ = st.state_positions(gt, self.kin)
        links = links[:, 1:] / self.position_scale
        gt_links = gt_links / self.position_scale
        terms = {
            "pos": _l1(links, gt_links),
            "rot": _l1(pred[..., ROTATIONS], gt[..., ROTATIONS]),
            "last_frame_pos": _l1(links[:, -1], gt_links[:, -1]),
            "last_frame_rot": _l1(pred[:, -1, ROTATIONS], gt[:, -1, ROTATIONS]),
            "phase": _mse(roll.phases, batch["p"][:, C:C + n]),
            "amplitude": _mse(roll.amplitudes, batch["amplitude"][:, C:C + n]),
            "frequency": _mse(roll.frequencies, batch["frequency"][:, C:C + n]),
            "foot": L.foot_skating(feet, feet[..., 2] - self.foot_radius, self.foot_threshold, self.dt),
        }
        return L.total_loss(terms, self.weights)
