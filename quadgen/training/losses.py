"""Loss terms of the motion generator, one small function each.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", CMoEs loss  L = L_foot + L_pos + L_KL + L_rot + L_ori +
L_root_pos + L_joint_limit, plus the RSMT sampler terms (phase, amplitude,
frequency, last frame).

Reductions: every ``||a - b||^2`` term is the squared norm over the feature
axis averaged over all leading axes (batch, time, links), i.e. the paper's
``1/(N T) sum ||.||_2^2``. For L_ori and L_root_pos the paper writes
``1/T sum_t`` without the batch average; we average over the batch as well
so that every term is batch-size independent. Weights come from a config
dict ``name -> weight`` and are applied only in :func:`total_loss`.
"""

from __future__ import annotations

from typing import Callable, Mapping

import torch
from torch import Tensor

from quadgen.models import state as st


def mean_squared_norm(pred: Tensor, target: Tensor) -> Tensor:
    """mean over leading axes of ||pred - target||^2 over the last axis."""
    return ((pred - target) ** 2).sum(-1).mean()


def mean_abs_norm(pred: Tensor, target: Tensor) -> Tensor:
    """mean over leading axes of ||pred - target||_1 over the last axis (RSMT's L1 terms)."""
    return (pred - target).abs().sum(-1).mean()


# ----------------------------------------------------------------------------- CMoE (paper)
def kl(mu: Tensor, logvar: Tensor) -> Tensor:
    """0.5 sum_i (sigma_i^2 + mu_i^2 - 1 - ln sigma_i^2), summed over the latent, mean over the batch."""
    return 0.5 * (logvar.exp() + mu**2 - 1.0 - logvar).sum(-1).mean()


def foot_skating(foot_pos: Tensor, foot_height: Tensor, threshold: float, dt: float,
                 squared: bool = False) -> Tensor:
    """L_foot: horizontal foot speed while the foot is low.

    ``foot_pos`` (..., T, F, 3) world positions, ``foot_height`` (..., T, F)
    height of the foot's contact point above the ground (e.g. toe z minus
    the foot radius). The speed of the step t -> t+1 counts when the foot is
    below ``threshold`` at both t and t+1. Averaged over every (step, foot),
    low or not, so lifting feet is not rewarded by a smaller denominator.
    """
    speed = toe_speed(foot_pos, dt, squared)
    low = (foot_height[..., 1:, :] < threshold) & (foot_height[..., :-1, :] < threshold)
    return (speed * low.to(speed.dtype)).mean()


def fk_position(pred_state: Tensor, gt_state: Tensor, kinematics) -> Tensor:
    """L_pos: mean squared distance of the world positions of all links (FK of s)."""
    pred_links, _ = st.state_positions(pred_state, kinematics)
    gt_links, _ = st.state_positions(gt_state, kinematics)
    return mean_squared_norm(pred_links, gt_links)


def joint_rotation(pred_joint: Tensor, gt_joint: Tensor) -> Tensor:
    """L_rot: joint angles (..., J)."""
    return mean_squared_norm(pred_joint, gt_joint)


def root_orientation(pred_6d: Tensor, gt_6d: Tensor) -> Tensor:
    """L_ori: root orientation, 6D (..., 6)."""
    return mean_squared_norm(pred_6d, gt_6d)


def root_position(pred_pos: Tensor, gt_pos: Tensor) -> Tensor:
    """L_root_pos: root position (..., 3)."""
    return mean_squared_norm(pred_pos, gt_pos)


def joint_limit(joint_pos: Tensor, lower, upper, margin: float = 0.0, power: int = 2) -> Tensor:
    """L_joint_limit: excess beyond ``[lower + margin, upper - margin]`` to the ``power``, summed over joints.

    0 inside the shrunk range. The paper's term is ``margin = 0``, ``power = 2``: its gradient vanishes
    at the limit, and the data (the retargeted calves sit exactly on their upper limit, knee straight,
    in ~6 % of the frames) pulls the output onto the limit, so about half of those frames land just
    outside it. ``power = 1`` keeps a constant push of the term's weight beyond the bound, and a
    ``margin`` (rad) puts the bound inside the limit, so the output settles inside.
    """
    lower = torch.as_tensor(lower, dtype=joint_pos.dtype, device=joint_pos.device) + margin
    upper = torch.as_tensor(upper, dtype=joint_pos.dtype, device=joint_pos.device) - margin
    excess = torch.relu(joint_pos - upper) + torch.relu(lower - joint_pos)
    return (excess**power).sum(-1).mean()


# ----------------------------------------------------------------------------- contacts (our additions)
def toe_speed(foot_pos: Tensor, dt: float, squared: bool = False) -> Tensor:
    """Horizontal toe speed (..., T - 1, F) of the steps t -> t + 1 of positions (..., T, F, 3)
    (its square with ``squared``)."""
    vel = (foot_pos[..., 1:, :, :2] - foot_pos[..., :-1, :, :2]) / dt
    return (vel**2).sum(-1) if squared else torch.sqrt((vel**2).sum(-1) + 1e-12)


def contact_labels(foot_pos: Tensor, foot_height: Tensor, height_threshold: float, speed_threshold: float,
                   dt: float) -> Tensor:
    """Ground-truth contacts (..., T, F) in {0, 1}: the toe's contact point is below ``height_threshold``
    and its horizontal speed (of the step into the frame; frame 0: of the step out of it) is below
    ``speed_threshold`` -- the height-and-velocity rule of RSMT's / Starke et al.'s contact labels."""
    speed = toe_speed(foot_pos, dt)
    speed = torch.cat([speed[..., :1, :], speed], dim=-2)
    return ((foot_height < height_threshold) & (speed < speed_threshold)).to(foot_pos.dtype)


def stance_velocity(foot_pos: Tensor, contact: Tensor, dt: float) -> Tensor:
    """Horizontal speed of toes in contact: a toe that is in contact (``contact`` (..., T, F), 0..1) at
    both ends of a step should not move. Mean over every (step, foot), so a toe taken out of contact
    never lowers the mean by shrinking a denominator. 0 for a still stance foot."""
    both = contact[..., 1:, :] * contact[..., :-1, :]
    return (toe_speed(foot_pos, dt) * both).mean()


def contact_bce(logits: Tensor, labels: Tensor) -> Tensor:
    """Binary cross-entropy of the predicted contact logits (..., F) against contact labels (..., F)."""
    return torch.nn.functional.binary_cross_entropy_with_logits(logits, labels)


def contact_consistency(prob: Tensor, foot_pos: Tensor, foot_height: Tensor, threshold: float, dt: float) -> Tensor:
    """A predicted contact must be a planted toe: ``p * (speed + height above threshold / dt)`` (m/s).

    ``prob`` (..., T - 1, F): contact probability of frames 1..T-1 of positions ``foot_pos``
    (..., T, F, 3) / ``foot_height`` (..., T, F); the speed is that of the step into the frame. RSMT's
    CVAE has a foot-contact term of this kind (contacts weighting the feet's velocities); here the
    contact is the network's own prediction, so the term ties the motion and the prediction together.
    """
    lift = torch.relu(foot_height[..., 1:, :] - threshold) / dt
    return (prob * (toe_speed(foot_pos, dt) + lift)).mean()


def state_terms(pred_state: Tensor, gt_state: Tensor) -> dict[str, Tensor]:
    """The three state-space terms of the paper: rot, ori, root_pos."""
    return {
        "rot": joint_rotation(pred_state[..., st.JOINTS], gt_state[..., st.JOINTS]),
        "ori": root_orientation(pred_state[..., st.ROOT_ROT6D], gt_state[..., st.ROOT_ROT6D]),
        "root_pos": root_position(pred_state[..., st.ROOT_POS], gt_state[..., st.ROOT_POS]),
    }


# ----------------------------------------------------------------------------- sampler (RSMT)
def phase(pred_phase: Tensor, gt_phase: Tensor) -> Tensor:
    """Phase vector (..., 2I)."""
    return mean_squared_norm(pred_phase, gt_phase)


def amplitude(pred_a: Tensor, gt_a: Tensor) -> Tensor:
    return mean_squared_norm(pred_a, gt_a)


def frequency(pred_f: Tensor, gt_f: Tensor) -> Tensor:
    return mean_squared_norm(pred_f, gt_f)


def last_frame(pred_seq: Tensor, gt_seq: Tensor, fn: Callable[[Tensor, Tensor], Tensor] = mean_squared_norm) -> Tensor:
    """Any term on the last frame of sequences (..., T, D)."""
    return fn(pred_seq[..., -1, :], gt_seq[..., -1, :])


def last_frame_position(pred_states: Tensor, gt_states: Tensor, kinematics) -> Tensor:
    """L_pos on the last frame of state sequences (..., T, D)."""
    return fk_position(pred_states[..., -1, :], gt_states[..., -1, :], kinematics)


def pae_reconstruction(reconstruction: Tensor, target: Tensor) -> Tensor:
    """PAE loss: plain element-wise MSE (DeepPhase)."""
    return ((reconstruction - target) ** 2).mean()


# ----------------------------------------------------------------------------- total
def total_loss(terms: Mapping[str, Tensor], weights: Mapping[str, float],
               default_weight: float | None = None) -> tuple[Tensor, dict[str, float]]:
    """Weighted sum of named terms.

    A term with no weight raises ``KeyError`` unless ``default_weight`` is
    given (no silent weight 1). Weights of absent terms are ignored. Returns
    the total (with graph) and ``{name: float, ..., "total": float}`` of
    detached values for logging (unweighted terms).
    """
    if not terms:
        raise ValueError("total_loss: no terms")
    total = None
    log: dict[str, float] = {}
    for name, value in terms.items():
        if name in weights:
            w = float(weights[name])
        elif default_weight is not None:
            w = float(default_weight)
        else:
            raise KeyError(f"loss term {name!r} has no weight; weights given for {sorted(weights)}")
        log[name] = float(value.detach())
        if w != 0.0:
            total = w * value if total is None else total + w * value
    if total is None:
        total = sum(v * 0.0 for v in terms.values())
    log["total"] = float(total.detach())
    return total, log


LOSSES: dict[str, Callable[..., Tensor]] = {
    "kl": kl,
    "foot": foot_skating,
    "pos": fk_position,
    "rot": joint_rotation,
    "ori": root_orientation,
    "root_pos": root_position,
    "joint_limit": joint_limit,
    "stance": stance_velocity,
    "contact": contact_bce,
    "contact_consistency": contact_consistency,
    "phase": phase,
    "amplitude": amplitude,
    "frequency": frequency,
    "last_frame": last_frame,
    "last_frame_pos": last_frame_position,
    "pae": pae_reconstruction,
}
