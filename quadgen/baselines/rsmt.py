"""RSMT (Song et al. 2023) retrained on the quadruped data: the baseline of the paper's Table I.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Table I compares the paper's generator with "RSMT retrained on
the same quadruped skeleton and protocol". This module is that retraining.
It reuses the project's networks (:class:`~quadgen.models.pae.PeriodicAutoencoder`,
:class:`~quadgen.models.cmoe.CMoEDecoder`,
:class:`~quadgen.models.sampler.InBetweenSampler`), the shared
:class:`~quadgen.training.trainer.Trainer` and the resumable per-network
plumbing of :mod:`quadgen.training.generator`, and keeps separate only what
RSMT does differently (``docs/RSMT_DIFFERENCES.md`` lists every difference):

* **PAE input**: 3D keypoint velocities -- the FK positions of *all* URDF
  links in the root (body) frame, differentiated in time (DeepPhase /
  RSMT: ``(x_t in R_t - x_{t-1} in R_{t-1}) / dt``; here central
  differences, as for our joint velocities) -- instead of joint angular
  velocities; **10 phase channels** (RSMT's human setting) instead of 5.
* **Representation**: global root position + rotations in 6D. For a robot
  the local rotations of the skeleton *are* the joint angles (one hinge
  each), so RSMT's frame is the same 21-dim state as ours: root position,
  root 6D, 12 joint angles (see :mod:`quadgen.models.state`).
* **Losses**: RSMT's only. Manifold CVAE (our CMoE class):
  ``MSE(pos) + MSE(rot) + 0.001 KL + 0.1 foot`` with ``pos`` the world FK
  link positions and ``rot`` all rotations of the frame (root 6D + joint
  angles); no separate orientation / root-position terms and **no
  joint-limit penalty**. Sampler: L1 of positions (divided by the mean
  link length, as RSMT divides by its mean bone length) and rotations over
  the transition, the same on the last frame, MSE of phase / amplitude /
  frequency, foot; weights of RSMT's code (:data:`DEFAULT_SAMPLER_WEIGHTS`).
  Every term is an element-wise mean (``nn.MSELoss`` / ``nn.L1Loss``
  reduction) instead of our squared-norm-per-vector reduction.
* **Phase handling**: phases come from the PAE manifold of the context
  frames; there is no first-frame phase predictor. At inference the phase
  of the context is computed by the PAE on the context frames only (its
  ends padded by repetition), so RSMT needs context frames (``C >= 2``).
* **No style conditioning**: the sampler is built with ``style_names=()``
  (no style embedding, ``style=None``). See the differences document for
  what this leaves out of RSMT (its FiLM style code from a style clip).
* **Curriculum**: ours in every profile (context frames and transition
  range copied from the generator: ``cpu``/``paper`` 10 context frames and
  10 -> 40), not RSMT's 20 -> 40, so that no Table I cell is outside RSMT's
  trained range and inside ours (issue 23; ``docs/RSMT_DIFFERENCES.md``).
* **Target correction**: none (RSMT's raw rollout), except in Table I's
  ``rsmt_corrected`` arm (``rsmt.sampler.target_correction: linear``), which
  trains and evaluates RSMT through the same correction as ours.

The training budget (steps and batch of the PAE, CMoE and sampler, learning
rates, schedules and seeds) of :func:`rsmt_from_generator` is copied from
the generator config of the same profile (``quadgen.stages.config.rsmt_profile``), so
Table I compares methods, not budgets. Our generator additionally trains
its first-frame phase predictor (RSMT has none).

This module holds RSMT's config and its trainings; the pieces it does differently are in
:mod:`quadgen.baselines.rsmt_keypoints` (the PAE input) and :mod:`quadgen.baselines.rsmt_losses`,
its trained model in :mod:`quadgen.baselines.rsmt_model` (all importable from here).

Layout of an output directory::

    pae/ phases.pt cmoe/ sampler/ rsmt.json

Resumable exactly like :func:`~quadgen.training.generator.train_generator`:
a network whose ``model.pt`` exists is skipped, an interrupted one continues
from ``last.pt``, a changed configuration is refused.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from types import SimpleNamespace

import torch
from torch import Tensor, nn

from quadgen.baselines.rsmt_keypoints import (
    PAE_INPUT,
    frames_keypoint_velocity,
    keypoint_velocity,
    keypoint_velocity_source,
    mean_link_length,
)
from quadgen.baselines.rsmt_losses import RSMTCMoELoss, RSMTSamplerLoss
from quadgen.baselines.rsmt_model import RSMT_FORMAT, RSMT_VERSION, RSMTModel, load_rsmt
from quadgen.models.cmoe import CMoEDecoder
from quadgen.models.sampler import InBetweenSampler
from quadgen.robots.spec import get_kinematics
from quadgen.training.pipeline import (
    MetricsFn,
    TrainingContext,
    cmoe_spec_extra,
    compute_phases_cached,
    data_licences,
    effective_transition_range,
    network_entries,
    prefixed_metrics,
    sampler_spec_extra,
    train_cmoe_network,
    train_pae_network,
    train_sampler_network,
)
from quadgen.training.sequences import SegmentFrames, lengths_needed
from quadgen.utils.io import atomic_write_json
from quadgen.baselines.config import (  # noqa: F401 (moved to quadgen.baselines.config; importable from here too)
    DEFAULT_CMOE_WEIGHTS,
    DEFAULT_SAMPLER_WEIGHTS,
    NETWORKS,
    RSMTConfig,
    rsmt_from_generator,
)

__all__ = [
    "RSMTConfig", "rsmt_from_generator", "rsmt_for_robot", "DEFAULT_CMOE_WEIGHTS", "DEFAULT_SAMPLER_WEIGHTS", "NETWORKS",
    "train_rsmt", "train_rsmt_pae", "compute_rsmt_phases", "train_rsmt_cmoe", "train_rsmt_sampler",
    # the pieces RSMT does differently, and its trained model (importable from here too)
    "PAE_INPUT", "keypoint_velocity", "frames_keypoint_velocity", "mean_link_length", "RSMTCMoELoss",
    "RSMTSamplerLoss", "RSMT_FORMAT", "RSMT_VERSION", "RSMTModel", "load_rsmt",
]


def rsmt_for_robot(cfg: RSMTConfig, robot: str) -> RSMTConfig:
    """A copy of ``cfg`` with ``pae.input_channels`` = 3 x number of URDF links of ``robot``."""
    c = copy.deepcopy(cfg)
    channels = 3 * get_kinematics(robot).num_links
    if c.pae.input_channels not in (0, channels):
        raise ValueError(f"RSMTConfig.pae.input_channels is {c.pae.input_channels}, but the keypoint velocities "
                         f"of {robot} have {channels} channels (3 x links); leave it 0")
    c.pae.input_channels = channels
    return c


# ============================================================================ training
def _context(dataset, cfg: RSMTConfig, out_dir, frames: SegmentFrames | None) -> TrainingContext:
    return TrainingContext(dataset, rsmt_for_robot(cfg, dataset.robot), out_dir, frames)


def train_rsmt_pae(dataset, cfg: RSMTConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
                   frames: SegmentFrames | None = None) -> Path:
    """Train RSMT's PAE on keypoint-velocity windows of the train split -> ``out_dir/pae/model.pt``."""
    ctx = _context(dataset, cfg, out_dir, frames)

    def pae_input(ctx: TrainingContext) -> tuple[SimpleNamespace, Tensor]:
        kv = frames_keypoint_velocity(ctx.frames, ctx.kin)
        return keypoint_velocity_source(ctx.frames, kv), kv

    return train_pae_network(ctx, {"method": "rsmt", "input": PAE_INPUT, "links": list(ctx.kin.link_names)}, pae_input,
                      on_metrics)


def compute_rsmt_phases(dataset, cfg: RSMTConfig, out_dir: str | Path, frames: SegmentFrames | None = None) -> Path:
    """Phase manifold (RSMT PAE on keypoint velocities) of every train/test frame -> ``out_dir/phases.pt``.

    Same file layout as :func:`quadgen.training.generator.compute_phases`
    (so :func:`~quadgen.training.generator.load_phases` reads it), cached on
    the PAE's and the data set's hashes.
    """
    ctx = _context(dataset, cfg, out_dir, frames)
    return compute_phases_cached(ctx, {"pae_input": PAE_INPUT, "method": "rsmt"}, _attach_rsmt_phases)


def _attach_rsmt_phases(f: SegmentFrames, pae: nn.Module, ctx: TrainingContext) -> None:
    """Set the phases of ``f`` from the PAE manifold of its keypoint velocities, segment by segment."""
    kv = frames_keypoint_velocity(f, ctx.kin)
    phase, amp, freq = [], [], []
    with torch.no_grad():
        for off, T in zip(f.offsets.tolist(), f.segment_lengths):
            m = pae.sequence_manifold(kv[off:off + T].to(ctx.device))
            phase.append(m.phase.float().cpu())
            amp.append(m.amplitude.float().cpu())
            freq.append(m.frequency.float().cpu())
    f.set_phases(torch.cat(phase), torch.cat(amp), torch.cat(freq))


def train_rsmt_cmoe(dataset, cfg: RSMTConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
                    frames: SegmentFrames | None = None) -> Path:
    """Train the manifold CVAE (our CMoE class) with RSMT's loss -> ``out_dir/cmoe/model.pt``."""
    ctx = _context(dataset, cfg, out_dir, frames)

    def loss_factory(model: CMoEDecoder, ctx: TrainingContext) -> RSMTCMoELoss:
        c = ctx.cfg
        return RSMTCMoELoss(model, ctx.kin, c.cmoe_loss_weights, c.foot_height_threshold, ctx.foot_radius, ctx.dt,
                            ctx.device)

    extra = {"method": "rsmt", **cmoe_spec_extra(ctx.cfg), "reduction": "elementwise_mean"}
    return train_cmoe_network(ctx, extra, loss_factory, on_metrics, phases_fn=compute_rsmt_phases)


def _position_scale(c: RSMTConfig, kinematics) -> float:
    return float(c.position_scale) if c.position_scale else mean_link_length(kinematics)


def train_rsmt_sampler(dataset, cfg: RSMTConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
                       frames: SegmentFrames | None = None) -> Path:
    """Train the sampler (CMoE frozen, no style) with RSMT's loss and curriculum -> ``out_dir/sampler/model.pt``."""
    ctx = _context(dataset, cfg, out_dir, frames)
    c = ctx.cfg
    scale = _position_scale(c, ctx.kin)

    def loss_factory(model: InBetweenSampler, cmoe: nn.Module, ctx: TrainingContext) -> RSMTSamplerLoss:
        c = ctx.cfg
        return RSMTSamplerLoss(model, cmoe, ctx.kin, c.sampler_loss_weights, c.foot_height_threshold, ctx.foot_radius,
                               ctx.dt, c.sequences.context_frames, ctx.device, scale)

    extra = {"method": "rsmt", **sampler_spec_extra(c), "position_scale": scale, "distance": "l1",
             "reduction": "elementwise_mean"}
    return train_sampler_network(ctx, extra, loss_factory, on_metrics, phases_fn=compute_rsmt_phases,
                          check_model=_check_no_style)


def _check_no_style(model: InBetweenSampler) -> None:
    if model.num_styles:
        raise AssertionError("the RSMT sampler must have no style conditioning")


def train_rsmt(dataset, cfg: RSMTConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None) -> Path:
    """Train RSMT's PAE, phases, CMoE and sampler in order; writes and returns ``out_dir/rsmt.json``.

    ``on_metrics(step, record)`` gets every logged record with keys prefixed
    by the network (``"cmoe/pos"``, ``"sampler/loss"``, ...). Resumable:
    finished networks are skipped, an interrupted one continues from ``last.pt``.
    """
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    c = rsmt_for_robot(cfg, dataset.robot).resolved(dataset.fps, dataset.gaits)
    frames = SegmentFrames(dataset, "train", c.sequences.include_synthetic)
    paths = {
        "pae": train_rsmt_pae(dataset, cfg, out_dir, prefixed_metrics(on_metrics, "pae"), frames=frames),
    }
    compute_rsmt_phases(dataset, cfg, out_dir, frames=frames)
    paths["cmoe"] = train_rsmt_cmoe(dataset, cfg, out_dir, prefixed_metrics(on_metrics, "cmoe"), frames=frames)
    paths["sampler"] = train_rsmt_sampler(dataset, cfg, out_dir, prefixed_metrics(on_metrics, "sampler"), frames=frames)
    networks = network_entries(paths, out_dir)
    kin = get_kinematics(dataset.robot)
    lo, hi = effective_transition_range(frames, c.sequences)
    licences = data_licences(dataset)
    doc = {
        "format": RSMT_FORMAT,
        "version": RSMT_VERSION,
        "method": "RSMT (Song et al. 2023), retrained on this quadruped data set",
        "robot": dataset.robot,
        "fps": float(dataset.fps),
        "gaits": list(dataset.gaits),
        "dataset_hash": dataset.content_hash(),
        "profile": c.profile,
        "networks": networks,
        "pae_input": {"kind": PAE_INPUT, "links": list(kin.link_names), "channels": c.pae.input_channels},
        "phase_channels": c.pae.phase_channels,
        "phase_source": "PAE on the context frames (no first-frame predictor)",
        "style_conditioning": None,
        "position_scale_m": _position_scale(c, kin),
        "context_frames": c.sequences.context_frames,
        "transition_range_trained": [lo, hi],
        "budget": c.budget(),
        "train_frames_per_gait": frames.frames_per_gait(),
        "sequences": frames.length_report(lengths_needed(c.sequences, c.pae.window)),
        "data_licences": licences,
        "wall_s_this_call": round(time.perf_counter() - t0, 3),
        "config": c.to_dict(),
    }
    return atomic_write_json(out_dir / "rsmt.json", doc)


