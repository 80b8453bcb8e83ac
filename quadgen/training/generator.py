"""Training of the motion generator: PAE -> phases -> CMoE decoder -> sampler -> phase predictor.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion" (PAE Network, CMoEs Decoder, Sampler Network, first-frame
phase prediction); training recipe after RSMT (Song et al. 2023): the
manifold CVAE trained autoregressively on 25-frame crops, the sampler
trained with the CVAE frozen on 10 context frames plus a 20 -> 40 frame
transition curriculum.

Layout of an output directory ``out_dir``::

    pae/          last.pt (Trainer checkpoint), spec.json, model.pt (final)
    phases.pt     phase manifold of every train/test frame (from pae/model.pt)
    cmoe/         ... model.pt
    sampler/      ... model.pt
    phase_predictor/ ... model.pt
    generator.json

Everything is resumable: a network whose ``model.pt`` exists is not
retrained, one with a ``last.pt`` continues from it (the
:class:`~quadgen.training.trainer.Trainer` makes the continuation identical
to an uninterrupted run). ``spec.json`` records what a network is being
trained with (model and trainer configs, loss weights, data hash, hashes of
the upstream models); a rerun with anything different stops with
:class:`~quadgen.training.trainer.CheckpointError` instead of mixing runs.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Mapping

import torch
from torch import Tensor, nn

from quadgen.models import state as st
from quadgen.models.cmoe import CMoEDecoder
from quadgen.models.phase_predictor import PhasePredictor
from quadgen.models.sampler import InBetweenSampler
from quadgen.training import losses as L
from quadgen.training.pipeline import (  # noqa: F401 (load_model, model_info, read_model_doc, PAELoss: re-exported)
    MetricsFn,
    PAELoss,
    TrainingContext,
    build_seeded,
    cmoe_spec_extra,
    compute_phases_cached,
    config_from_dict,
    data_licences,
    draw_seed,
    effective_transition_range,
    finished_model,
    frames_with_phases,
    jsonable,
    load_model,
    load_phases,
    model_info,
    network_entries,
    network_spec,
    prefixed_metrics,
    read_model_doc,
    sampler_spec_extra,
    seeded,
    to_device,
    train_cmoe_network,
    train_network,
    train_pae_network,
    train_sampler_network,
)
from quadgen.training.sequences import SegmentFrames, lengths_needed, normalisation_stats, predictor_features
from quadgen.utils.io import atomic_write_json
from quadgen.training.config import (  # noqa: F401 (moved to quadgen.training.config; importable from here too)
    DEFAULT_CMOE_WEIGHTS,
    DEFAULT_PREDICTOR_WEIGHTS,
    DEFAULT_SAMPLER_WEIGHTS,
    ContactLossConfig,
    GeneratorConfig,
)

NETWORKS = ("pae", "cmoe", "sampler", "phase_predictor")
GENERATOR_FORMAT = "quadgen.generator"
GENERATOR_VERSION = 1


# ============================================================================ losses (one callable per network)
class CMoELoss:
    """Autoregressive CVAE loss on crops ``s`` (B, L, 21), ``v`` (B, L, 3), ``p`` (B, L, 2I).

    Frame 0 is the ground truth; frame t+1 is predicted from the model's
    own frame t (fed back), the encoder seeing (own s^t, true s^{t+1}) as in
    RSMT/MVAE. Terms (paper): ``kl``, ``foot`` (foot speed while the toe's
    contact point is below the threshold, FK of the predicted states),
    ``pos`` (FK positions of all links, world), ``rot`` (joint angles),
    ``ori`` (root 6D), ``root_pos``, ``joint_limit`` (beyond the limits
    shrunk by ``contacts.joint_limit_margin``, to ``joint_limit_power``).
    Ours: ``stance`` (horizontal speed of the predicted toes where the ground
    truth has them in contact), and with the model's contact head
    ``contact`` (BCE against the ground-truth contacts) and
    ``contact_consistency`` (predicted contacts must be low, still toes).
    """

    def __init__(self, model: CMoEDecoder, kinematics, lower: Tensor, upper: Tensor, weights: Mapping[str, float],
                 foot_threshold: float, foot_radius: float, dt: float, device: torch.device,
                 contacts: ContactLossConfig | None = None) -> None:
        self.model, self.kin, self.lower, self.upper = model, kinematics, lower, upper
        self.weights = dict(weights)
        self.foot_threshold, self.foot_radius, self.dt, self.device = foot_threshold, foot_radius, dt, device
        self.contacts = contacts or ContactLossConfig()

    def rollout(self, s: Tensor, v: Tensor, p: Tensor, with_contacts: bool = False):
        """Predicted frames 1..L-1 (B, L-1, D), their mu / logvar (and contact logits (B, L-1, 4)
        when ``with_contacts``)."""
        cur = s[:, 0]
        preds, mus, logvars, contacts = [], [], [], []
        for t in range(s.shape[1] - 1):
            out = self.model(cur, s[:, t + 1], v[:, t + 1], p[:, t + 1])
            preds.append(out.state)
            mus.append(out.mu)
            logvars.append(out.logvar)
            contacts.append(out.contact)
            cur = out.state
        rolled = torch.stack(preds, 1), torch.stack(mus, 1), torch.stack(logvars, 1)
        return (*rolled, torch.stack(contacts, 1)) if with_contacts else rolled

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        s, v, p = batch["s"], batch["v"], batch["p"]
        head = self.model.contact is not None
        with seeded(int(batch["seed"]), self.device):
            pred, mu, logvar, *logits = self.rollout(s, v, p, with_contacts=head)
        gt = s[:, 1:]
        seq = torch.cat([s[:, :1], pred], dim=1)
        links, feet = st.state_positions(seq, self.kin)
        gt_links, gt_feet = st.state_positions(s, self.kin)
        gt_links = gt_links[:, 1:]
        c = self.contacts
        height = feet[..., 2] - self.foot_radius
        labels = L.contact_labels(gt_feet, gt_feet[..., 2] - self.foot_radius, self.foot_threshold,
                                  c.speed_threshold, self.dt)
        terms = {
            "kl": L.kl(mu, logvar),
            "foot": L.foot_skating(feet, height, self.foot_threshold, self.dt),
            "pos": L.mean_squared_norm(links[:, 1:], gt_links),
            **L.state_terms(pred, gt),
            "joint_limit": L.joint_limit(pred[..., st.JOINTS], self.lower, self.upper, c.joint_limit_margin,
                                         c.joint_limit_power),
            "stance": L.stance_velocity(feet, labels, self.dt),
        }
        if head:
            terms["contact"] = L.contact_bce(logits[0], labels[:, 1:])
            terms["contact_consistency"] = L.contact_consistency(torch.sigmoid(logits[0]), feet, height,
                                                                 self.foot_threshold, self.dt)
        return L.total_loss(terms, self.weights)


class SamplerLoss:
    """Sampler loss on sequences from :meth:`SegmentFrames.sampler_batch` (CMoE frozen).

    Terms (RSMT): ``pos`` (FK link positions), ``rot``, ``ori``,
    ``root_pos`` over the generated frames, ``last_frame_pos`` and
    ``last_frame`` (whole state) on the target frame -- all L1 by default
    (``distance``) -- ``phase`` (the phase fed to the CMoE), ``amplitude``,
    ``frequency`` (MSE against the PAE manifold), ``foot``, ``joint_limit``
    and ``stance`` as for the CMoE (on the frames after the target
    correction: what a user gets).
    """

    def __init__(self, sampler: InBetweenSampler, cmoe: CMoEDecoder, kinematics, lower: Tensor, upper: Tensor,
                 weights: Mapping[str, float], foot_threshold: float, foot_radius: float, dt: float,
                 context: int, device: torch.device, distance: str = "l1",
                 contacts: ContactLossConfig | None = None) -> None:
        self.contacts = contacts or ContactLossConfig()
        self.sampler, self.cmoe, self.kin = sampler, cmoe, kinematics
        self.lower, self.upper = lower, upper
        self.weights = dict(weights)
        self.foot_threshold, self.foot_radius, self.dt = foot_threshold, foot_radius, dt
        self.context, self.device = context, device
        self.dist = L.mean_abs_norm if distance == "l1" else L.mean_squared_norm

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        C, n = self.context, int(batch["transition"])
        s = batch["s"]
        gt = s[:, C:C + n]
        with seeded(int(batch["seed"]), self.device):
            roll = self.sampler.rollout(self.cmoe, s[:, :C], batch["p"][:, :C], s[:, C + n - 1], n,
                                        style=batch["gait"])
        pred = roll.states
        seq = torch.cat([s[:, C - 1:C], pred], dim=1)
        links, feet = st.state_positions(seq, self.kin)
        gt_links, gt_feet = st.state_positions(s[:, C - 1:C + n], self.kin)
        gt_links = gt_links[:, 1:]
        links = links[:, 1:]
        d = self.dist
        c = self.contacts
        labels = L.contact_labels(gt_feet, gt_feet[..., 2] - self.foot_radius, self.foot_threshold,
                                  c.speed_threshold, self.dt)
        terms = {
            "pos": d(links, gt_links),
            "rot": d(pred[..., st.JOINTS], gt[..., st.JOINTS]),
            "ori": d(pred[..., st.ROOT_ROT6D], gt[..., st.ROOT_ROT6D]),
            "root_pos": d(pred[..., st.ROOT_POS], gt[..., st.ROOT_POS]),
            "last_frame_pos": d(links[:, -1], gt_links[:, -1]),
            "last_frame": L.last_frame(pred, gt, d),
            "phase": L.phase(roll.phases, batch["p"][:, C:C + n]),
            "amplitude": L.amplitude(roll.amplitudes, batch["amplitude"][:, C:C + n]),
            "frequency": L.frequency(roll.frequencies, batch["frequency"][:, C:C + n]),
            "foot": L.foot_skating(feet, feet[..., 2] - self.foot_radius, self.foot_threshold, self.dt),
            "joint_limit": L.joint_limit(pred[..., st.JOINTS], self.lower, self.upper, c.joint_limit_margin,
                                         c.joint_limit_power),
            "stance": L.stance_velocity(feet, labels, self.dt),
        }
        return L.total_loss(terms, self.weights)


class PhasePredictorLoss:
    """MSE of the predicted first-frame phase vector and frequency against the PAE manifold."""

    def __init__(self, model: PhasePredictor, weights: Mapping[str, float], device: torch.device) -> None:
        self.model, self.weights, self.device = model, dict(weights), device

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        with seeded(int(batch["seed"]), self.device):
            out = self.model(batch["features"])
        terms = {"phase": L.phase(out.phase, batch["phase"]), "frequency": L.frequency(out.frequency, batch["frequency"])}
        return L.total_loss(terms, self.weights)


# ============================================================================ 1. PAE
def train_pae(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
              frames: SegmentFrames | None = None) -> Path:
    """Train the PAE on joint-velocity windows of the train split; returns ``out_dir/pae/model.pt``."""
    ctx = TrainingContext(dataset, cfg, out_dir, frames)
    return train_pae_network(ctx, {}, lambda ctx: (ctx.frames, ctx.frames.joint_vel), on_metrics)


# ============================================================================ 2. phases
def compute_phases(dataset, cfg: GeneratorConfig, out_dir: str | Path, frames: SegmentFrames | None = None) -> Path:
    """Phase manifold of every frame of the train and test splits -> ``out_dir/phases.pt`` (cached)."""
    ctx = TrainingContext(dataset, cfg, out_dir, frames)
    return compute_phases_cached(ctx, {}, lambda f, pae, ctx: f.attach_phases(pae, ctx.device))


# ============================================================================ 3. CMoE
def train_cmoe(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
               frames: SegmentFrames | None = None) -> Path:
    """Train the CMoE CVAE autoregressively on crops; returns ``out_dir/cmoe/model.pt``."""
    ctx = TrainingContext(dataset, cfg, out_dir, frames)

    def loss_factory(model: CMoEDecoder, ctx: TrainingContext) -> CMoELoss:
        c = ctx.cfg
        return CMoELoss(model, ctx.kin, ctx.lower, ctx.upper, c.cmoe_loss_weights, c.foot_height_threshold,
                        ctx.foot_radius, ctx.dt, ctx.device, c.contacts)

    return train_cmoe_network(ctx, cmoe_spec_extra(ctx.cfg), loss_factory, on_metrics, phases_fn=compute_phases)


# ============================================================================ 4. sampler
def train_sampler(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
                  frames: SegmentFrames | None = None) -> Path:
    """Train the sampler with the CMoE frozen on rollouts over the transition; returns ``out_dir/sampler/model.pt``."""
    ctx = TrainingContext(dataset, cfg, out_dir, frames)
    c = ctx.cfg

    def loss_factory(model: InBetweenSampler, cmoe: nn.Module, ctx: TrainingContext) -> SamplerLoss:
        c = ctx.cfg
        return SamplerLoss(model, cmoe, ctx.kin, ctx.lower, ctx.upper, c.sampler_loss_weights,
                           c.foot_height_threshold, ctx.foot_radius, ctx.dt, c.sequences.context_frames, ctx.device,
                           c.sampler_distance, c.contacts)

    return train_sampler_network(ctx, {**sampler_spec_extra(c), "distance": c.sampler_distance}, loss_factory,
                                 on_metrics, phases_fn=compute_phases)


# ============================================================================ 5. phase predictor
def train_phase_predictor(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
                          frames: SegmentFrames | None = None) -> Path:
    """Train the first-frame phase predictor (targets: PAE phase and frequency of the frame)."""
    ctx = TrainingContext(dataset, cfg, out_dir, frames)
    c = ctx.cfg
    spec = network_spec(ctx, "phase_predictor", c.phase_predictor, c.phase_predictor_train,
                 {"weights": c.phase_predictor_loss_weights, "style_input": c.phase_predictor_style_input,
                  "style_dropout": c.phase_predictor_style_dropout, "gait_balance": c.sequences.gait_balance,
                  "include_synthetic": c.sequences.include_synthetic}, upstream=("pae",))
    done = finished_model(ctx, "phase_predictor", spec)
    if done:
        return done
    f = frames_with_phases(ctx, compute_phases)
    G = len(f.gaits) if c.phase_predictor_style_input else 0
    model = build_seeded(PhasePredictor, c.phase_predictor, c.phase_predictor_train.seed)
    model.fit_normalizer(predictor_features(f.states, f.gait, G))
    model.to(ctx.device)
    B, bal, dev, drop = c.phase_predictor_train.batch_size, c.sequences.gait_balance, ctx.device, c.phase_predictor_style_dropout

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        b = f.frame_batch(gen, B, bal)
        style = b["gait"]
        if G and drop > 0:
            style = torch.where(torch.rand(B, generator=gen) < drop, torch.full_like(style, G), style)
        out = {"features": predictor_features(b["s"], style, G), "phase": b["phase"], "frequency": b["frequency"],
               "seed": torch.tensor(draw_seed(gen))}
        return to_device(out, dev)

    loss = PhasePredictorLoss(model, c.phase_predictor_loss_weights, dev)
    return train_network(ctx, "phase_predictor", model, c.phase_predictor_train, spec, batch_fn, loss, on_metrics)


# ============================================================================ all


def train_generator(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None) -> Path:
    """Train PAE, phases, CMoE, sampler and phase predictor in order; writes and returns ``out_dir/generator.json``.

    ``on_metrics(step, record)`` receives every logged record with keys
    prefixed by the network (``"cmoe/pos"``, ``"sampler/loss"``, ...).
    Resumable: finished networks (their ``model.pt``) are skipped, an
    interrupted one continues from its ``last.pt``.
    """
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    c = cfg.resolved(dataset.fps, dataset.gaits)
    frames = SegmentFrames(dataset, "train", c.sequences.include_synthetic)
    paths: dict[str, Path] = {}
    paths["pae"] = train_pae(dataset, cfg, out_dir, prefixed_metrics(on_metrics, "pae"), frames=frames)
    compute_phases(dataset, cfg, out_dir, frames=frames)
    paths["cmoe"] = train_cmoe(dataset, cfg, out_dir, prefixed_metrics(on_metrics, "cmoe"), frames=frames)
    paths["sampler"] = train_sampler(dataset, cfg, out_dir, prefixed_metrics(on_metrics, "sampler"), frames=frames)
    paths["phase_predictor"] = train_phase_predictor(dataset, cfg, out_dir, prefixed_metrics(on_metrics, "phase_predictor"),
                                                     frames=frames)
    networks = network_entries(paths, out_dir)
    lo, hi = effective_transition_range(frames, c.sequences)
    licences = data_licences(dataset)
    doc = {
        "format": GENERATOR_FORMAT,
        "version": GENERATOR_VERSION,
        "robot": dataset.robot,
        "fps": float(dataset.fps),
        "gaits": list(dataset.gaits),
        "dataset_hash": dataset.content_hash(),
        # where the dataset is, so a user need not scan manifests for the hash (None: built in memory)
        "dataset": {"path": str(dataset.path) if getattr(dataset, "path", None) else None,
                    "content_hash": dataset.content_hash()},
        "profile": c.profile,
        "networks": networks,
        "phase_predictor_style_input": c.phase_predictor_style_input,
        "foot_height_threshold": c.foot_height_threshold,
        "context_frames": c.sequences.context_frames,
        "transition_range_trained": [lo, hi],
        "train_frames_per_gait": frames.frames_per_gait(),
        "sequences": frames.length_report(lengths_needed(c.sequences, c.pae.window)),
        "joint_velocity_stats": normalisation_stats(frames.joint_vel),
        "data_licences": licences,
        "wall_s_this_call": round(time.perf_counter() - t0, 3),
        "config": c.to_dict(),
    }
    return atomic_write_json(out_dir / "generator.json", doc)
