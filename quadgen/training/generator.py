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

import contextlib
import copy
import dataclasses
import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Mapping

import torch
from torch import Tensor, nn

from quadgen.models import registry
from quadgen.models import state as st
from quadgen.models.cmoe import CMoEConfig, CMoEDecoder
from quadgen.models.pae import PAEConfig, PeriodicAutoencoder
from quadgen.models.phase_predictor import PhasePredictor, PhasePredictorConfig
from quadgen.models.sampler import InBetweenSampler, SamplerConfig
from quadgen.training import losses as L
from quadgen.training.sequences import (
    PAEWindows,
    SegmentFrames,
    SequenceConfig,
    lengths_needed,
    normalisation_stats,
    predictor_features,
    transition_length,
)
from quadgen.training.trainer import CheckpointError, Trainer, TrainerConfig
from quadgen.utils.io import atomic_path, atomic_write_json
from quadgen.utils.schema import Device, DropoutRate, PositiveFloat

NETWORKS = ("pae", "cmoe", "sampler", "phase_predictor")
GENERATOR_FORMAT = "quadgen.generator"
GENERATOR_VERSION = 1

MetricsFn = Callable[[int, dict[str, float]], None]

DEFAULT_CMOE_WEIGHTS = {"kl": 0.001, "foot": 0.1, "pos": 1.0, "rot": 1.0, "ori": 1.0, "root_pos": 1.0,
                        "joint_limit": 1.0}
DEFAULT_SAMPLER_WEIGHTS = {"pos": 1.0, "rot": 1.0, "ori": 1.0, "root_pos": 1.0, "last_frame_pos": 1.0,
                           "last_frame": 1.0, "phase": 1.0, "amplitude": 0.1, "frequency": 0.1, "foot": 0.1,
                           "joint_limit": 1.0}
DEFAULT_PREDICTOR_WEIGHTS = {"phase": 1.0, "frequency": 0.1}


# ============================================================================ config
@dataclass
class GeneratorConfig:
    """Everything the four trainings need. Derived fields are synced by :meth:`resolved`."""

    profile: str = "custom"
    pae: PAEConfig = field(default_factory=PAEConfig)
    cmoe: CMoEConfig = field(default_factory=CMoEConfig)
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    phase_predictor: PhasePredictorConfig = field(default_factory=PhasePredictorConfig)
    pae_train: TrainerConfig = field(default_factory=TrainerConfig)
    cmoe_train: TrainerConfig = field(default_factory=TrainerConfig)
    sampler_train: TrainerConfig = field(default_factory=TrainerConfig)
    phase_predictor_train: TrainerConfig = field(default_factory=TrainerConfig)
    sequences: SequenceConfig = field(default_factory=SequenceConfig)
    cmoe_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CMOE_WEIGHTS))
    sampler_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_SAMPLER_WEIGHTS))
    phase_predictor_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_PREDICTOR_WEIGHTS))
    #: L_foot counts a foot's horizontal speed while its contact point is below this height (m), delta in the paper.
    foot_height_threshold: PositiveFloat = 0.03
    #: distance of the sampler's state/position terms: RSMT uses L1.
    sampler_distance: Literal["l1", "l2"] = "l1"
    #: phase predictor input = state (+ one-hot of the style when True).
    phase_predictor_style_input: bool = True
    #: training: replace the predictor's style one-hot by "unspecified" (zeros) with this probability.
    phase_predictor_style_dropout: DropoutRate = 0.1
    #: "cpu", "cuda", "cuda:N", "auto" (cuda when available).
    device: Device = "cpu"
    #: torch CPU threads while training (None: leave torch's setting); restored afterwards.
    threads: int | None = None
    progress: bool = True

    # ---------------------------------------------------------------- derived
    def resolved(self, fps: float, gaits: tuple[str, ...] | list[str]) -> "GeneratorConfig":
        """A copy whose shared fields agree: phase channels, latent size, fps / dt, styles, predictor input."""
        c = copy.deepcopy(self)
        n_ph = c.pae.phase_channels
        c.pae.fps = float(fps)
        c.cmoe.phase_dim = 2 * n_ph
        c.sampler.phase_channels = n_ph
        c.sampler.latent_dim = c.cmoe.latent_dim
        c.sampler.dt = 1.0 / float(fps)
        c.sampler.style_names = tuple(gaits)
        c.phase_predictor.phase_channels = n_ph
        c.phase_predictor.input_dim = st.STATE_DIM + (len(gaits) if c.phase_predictor_style_input else 0)
        return c

    def device_obj(self) -> torch.device:
        if self.device == "auto":
            return torch.device("cuda" if torch.cuda.is_available() else "cpu")
        return torch.device(self.device)

    def to_dict(self) -> dict[str, Any]:
        return _jsonable(asdict(self))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "GeneratorConfig":
        """Inverse of :meth:`to_dict` (unknown keys raise ``TypeError`` naming them)."""
        sub = {"pae": PAEConfig, "cmoe": CMoEConfig, "sampler": SamplerConfig, "phase_predictor": PhasePredictorConfig,
               "pae_train": TrainerConfig, "cmoe_train": TrainerConfig, "sampler_train": TrainerConfig,
               "phase_predictor_train": TrainerConfig, "sequences": SequenceConfig}
        return _config_from_dict(cls, d, sub)


def _config_from_dict(cls, d: Mapping[str, Any], sub: Mapping[str, type]):
    """``cls(**d)`` with the nested mappings of ``sub`` (key -> dataclass) built; unknown keys raise ``TypeError``."""
    d = dict(d)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise TypeError(f"{cls.__name__}: unknown keys {unknown}")
    for key, klass in sub.items():
        if key in d and isinstance(d[key], Mapping):
            d[key] = _build_dataclass(klass, d[key], key)
    return cls(**d)


def _build_dataclass(klass, values: Mapping[str, Any], where: str):
    fields = {f.name: f for f in dataclasses.fields(klass)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise TypeError(f"GeneratorConfig.{where}: unknown keys {unknown}")
    out = {}
    for k, v in values.items():
        if isinstance(v, list) and isinstance(fields[k].default, tuple):
            v = tuple(v)
        out[k] = v
    return klass(**out)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, torch.Tensor):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return x


def _deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


# ============================================================================ helpers
@contextlib.contextmanager
def _seeded(seed: int, device: torch.device):
    """Run a block with the global RNG seeded (reparameterisation, target noise, dropout) and restore it after."""
    devices = [device] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(int(seed))
        yield


@contextlib.contextmanager
def _threads(n: int | None):
    if not n:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _draw_seed(gen: torch.Generator) -> int:
    return int(torch.randint(0, 2**62, (1,), generator=gen))


def _to(batch: dict[str, Tensor], device: torch.device) -> dict[str, Tensor]:
    return {k: v.to(device) for k, v in batch.items()}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _config_dict(cfg) -> dict[str, Any]:
    return _jsonable(asdict(cfg))


def n_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


class _Context:
    """Data, robot constants and directories shared by the four trainings of one run."""

    def __init__(self, dataset, cfg: GeneratorConfig, out_dir: str | Path, frames: SegmentFrames | None = None):
        from quadgen.robots import get_kinematics, get_robot

        self.dataset = dataset
        self.cfg = cfg.resolved(dataset.fps, dataset.gaits)
        self.out_dir = Path(out_dir)
        self.device = self.cfg.device_obj()
        self.robot = dataset.robot
        spec = get_robot(dataset.robot)
        self.kin = get_kinematics(dataset.robot)
        self.lower = spec.lower.float().to(self.device)
        self.upper = spec.upper.float().to(self.device)
        self.foot_radius = float(spec.foot_radius)
        self.dt = 1.0 / float(dataset.fps)
        self._frames = frames
        self._hash: str | None = None

    @property
    def frames(self) -> SegmentFrames:
        if self._frames is None:
            self._frames = SegmentFrames(self.dataset, "train", self.cfg.sequences.include_synthetic)
        return self._frames

    @property
    def data_hash(self) -> str:
        if self._hash is None:
            self._hash = self.dataset.content_hash()
        return self._hash

    def model_path(self, name: str) -> Path:
        return self.out_dir / name / "model.pt"

    def require(self, name: str) -> Path:
        p = self.model_path(name)
        if not p.exists():
            raise FileNotFoundError(f"{p}: the {name} network is not trained yet (run train_{name} first)")
        return p

    def load(self, name: str) -> nn.Module:
        return load_model(self.require(name)).to(self.device)


def load_model(path: str | Path) -> nn.Module:
    """Rebuild a network from a ``model.pt`` written by this module (eval mode, CPU)."""
    path = Path(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: model file not found") from None
    except Exception as exc:
        raise CheckpointError(f"{path}: corrupt or unreadable model file ({type(exc).__name__}: {exc})") from None
    if not isinstance(ckpt, dict) or "model" not in ckpt or "state_dict" not in ckpt:
        raise CheckpointError(f"{path}: not a quadgen model file (missing 'model' or 'state_dict')")
    model = registry.from_checkpoint(ckpt)
    model.eval()
    return model


def model_info(path: str | Path) -> dict[str, Any]:
    ckpt = torch.load(Path(path), map_location="cpu", weights_only=True)
    return dict(ckpt.get("quadgen", {}))


def read_model_doc(path_or_dir: str | Path, filename: str, fmt: str, networks: tuple[str, ...],
                   train_hint: str) -> tuple[dict[str, Any], Path, dict[str, nn.Module]]:
    """Read and check a run document (``generator.json``, ``rsmt.json``) and load the networks it lists.

    ``path_or_dir`` is a directory holding ``filename`` or the file itself;
    its ``format`` must be ``fmt`` and it must list every name of
    ``networks``. Returns ``(doc, directory of the doc, {name: network})``;
    ``train_hint`` names the function that writes the document.
    """
    from quadgen.utils.io import read_json_document

    p = Path(path_or_dir)
    doc_path = p / filename if p.is_dir() else p
    doc = read_json_document(doc_path, fmt, missing_hint=f"no {filename} here: train it with {train_hint}")
    root = doc_path.parent
    nets = {}
    for name in networks:
        entry = doc.get("networks", {}).get(name)
        if entry is None:
            raise ValueError(f"{doc_path}: field 'networks.{name}' is missing")
        nets[name] = load_model(root / entry["path"])
    return doc, root, nets


def _check_spec(net_dir: Path, spec: dict[str, Any]) -> None:
    """Write ``spec.json`` on the first run; refuse to continue a run made with a different spec."""
    path = net_dir / "spec.json"
    spec = json.loads(json.dumps(spec))
    if path.exists():
        old = json.loads(path.read_text())
        if old != spec:
            diff = sorted(k for k in set(old) | set(spec) if old.get(k) != spec.get(k))
            raise CheckpointError(
                f"{path}: this directory holds a {spec['network']} run with a different "
                f"configuration (differs in {diff}); use a fresh out_dir or delete {net_dir}")
        return
    atomic_write_json(path, spec)


def _train_network(ctx: _Context, name: str, model: nn.Module, tcfg: TrainerConfig, spec: dict[str, Any],
                   batch_fn, loss_fn, on_metrics: MetricsFn | None) -> Path:
    net_dir = ctx.out_dir / name
    final = net_dir / "model.pt"
    trainer = Trainer(name, model, tcfg, net_dir, batch_fn, loss_fn, on_metrics=on_metrics,
                      progress=ctx.cfg.progress)
    t0 = time.perf_counter()
    resumed_from = 0
    if trainer.checkpoint_path.exists():
        from quadgen.training.trainer import load_checkpoint

        resumed_from = int(load_checkpoint(trainer.checkpoint_path)["step"])
    with _threads(ctx.cfg.threads):
        history = trainer.fit()
    wall = time.perf_counter() - t0
    model.eval()
    last = history[-1] if history else {}
    ckpt = registry.checkpoint(model)
    ckpt["state_dict"] = {k: v.detach().cpu() for k, v in ckpt["state_dict"].items()}
    ckpt["quadgen"] = {
        "network": name,
        "robot": ctx.robot,
        "fps": float(ctx.dataset.fps),
        "steps": int(trainer.step),
        "resumed_from_step": resumed_from,
        "wall_s_this_session": round(wall, 3),
        "final": {k: float(v) for k, v in last.items()},
        "first": {k: float(v) for k, v in history[0].items()} if history else {},
        "parameters": n_parameters(model),
        "loss_history": [[int(h["step"]), float(h["loss"])] for h in history],
        "spec_sha256": hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest(),
    }
    with atomic_path(final) as tmp:
        torch.save(ckpt, tmp)
    return final


def _spec(ctx: _Context, name: str, model_cfg, tcfg: TrainerConfig, extra: dict[str, Any],
          upstream: tuple[str, ...] = ()) -> dict[str, Any]:
    return {
        "network": name,
        "robot": ctx.robot,
        "dataset_hash": ctx.data_hash,
        "model": _config_dict(model_cfg),
        "trainer": _config_dict(tcfg),
        "extra": _jsonable(extra),
        "upstream": {u: _sha256(ctx.require(u)) for u in upstream},
    }


def _finished(ctx: _Context, name: str, spec: dict[str, Any]) -> Path | None:
    net_dir = ctx.out_dir / name
    _check_spec(net_dir, spec)
    final = net_dir / "model.pt"
    return final if final.exists() else None


def _build(klass, cfg, seed: int) -> nn.Module:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return klass(copy.deepcopy(cfg))


# ============================================================================ losses (one callable per network)
class PAELoss:
    """DeepPhase reconstruction MSE on a batch ``{"windows": (B, 12, N)}``."""

    def __init__(self, model: PeriodicAutoencoder, weights: Mapping[str, float] | None = None) -> None:
        self.model = model
        self.weights = dict(weights or {"pae": 1.0})

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        out = self.model(batch["windows"])
        return L.total_loss({"pae": L.pae_reconstruction(out.reconstruction, out.target)}, self.weights)


class CMoELoss:
    """Autoregressive CVAE loss on crops ``s`` (B, L, 21), ``v`` (B, L, 3), ``p`` (B, L, 2I).

    Frame 0 is the ground truth; frame t+1 is predicted from the model's
    own frame t (fed back), the encoder seeing (own s^t, true s^{t+1}) as in
    RSMT/MVAE. Terms (paper): ``kl``, ``foot`` (foot speed while the toe's
    contact point is below the threshold, FK of the predicted states),
    ``pos`` (FK positions of all links, world), ``rot`` (joint angles),
    ``ori`` (root 6D), ``root_pos``, ``joint_limit``.
    """

    def __init__(self, model: CMoEDecoder, kinematics, lower: Tensor, upper: Tensor, weights: Mapping[str, float],
                 foot_threshold: float, foot_radius: float, dt: float, device: torch.device) -> None:
        self.model, self.kin, self.lower, self.upper = model, kinematics, lower, upper
        self.weights = dict(weights)
        self.foot_threshold, self.foot_radius, self.dt, self.device = foot_threshold, foot_radius, dt, device

    def rollout(self, s: Tensor, v: Tensor, p: Tensor):
        cur = s[:, 0]
        preds, mus, logvars = [], [], []
        for t in range(s.shape[1] - 1):
            out = self.model(cur, s[:, t + 1], v[:, t + 1], p[:, t + 1])
            preds.append(out.state)
            mus.append(out.mu)
            logvars.append(out.logvar)
            cur = out.state
        return torch.stack(preds, 1), torch.stack(mus, 1), torch.stack(logvars, 1)

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        s, v, p = batch["s"], batch["v"], batch["p"]
        with _seeded(int(batch["seed"]), self.device):
            pred, mu, logvar = self.rollout(s, v, p)
        gt = s[:, 1:]
        seq = torch.cat([s[:, :1], pred], dim=1)
        links, feet = st.state_positions(seq, self.kin)
        gt_links, _ = st.state_positions(gt, self.kin)
        terms = {
            "kl": L.kl(mu, logvar),
            "foot": L.foot_skating(feet, feet[..., 2] - self.foot_radius, self.foot_threshold, self.dt),
            "pos": L.mean_squared_norm(links[:, 1:], gt_links),
            **L.state_terms(pred, gt),
            "joint_limit": L.joint_limit(pred[..., st.JOINTS], self.lower, self.upper),
        }
        return L.total_loss(terms, self.weights)


class SamplerLoss:
    """Sampler loss on sequences from :meth:`SegmentFrames.sampler_batch` (CMoE frozen).

    Terms (RSMT): ``pos`` (FK link positions), ``rot``, ``ori``,
    ``root_pos`` over the generated frames, ``last_frame_pos`` and
    ``last_frame`` (whole state) on the target frame -- all L1 by default
    (``distance``) -- ``phase`` (the phase fed to the CMoE), ``amplitude``,
    ``frequency`` (MSE against the PAE manifold), ``foot`` and
    ``joint_limit`` as for the CMoE.
    """

    def __init__(self, sampler: InBetweenSampler, cmoe: CMoEDecoder, kinematics, lower: Tensor, upper: Tensor,
                 weights: Mapping[str, float], foot_threshold: float, foot_radius: float, dt: float,
                 context: int, device: torch.device, distance: str = "l1") -> None:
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
        with _seeded(int(batch["seed"]), self.device):
            roll = self.sampler.rollout(self.cmoe, s[:, :C], batch["p"][:, :C], s[:, C + n - 1], n,
                                        style=batch["gait"])
        pred = roll.states
        seq = torch.cat([s[:, C - 1:C], pred], dim=1)
        links, feet = st.state_positions(seq, self.kin)
        gt_links, _ = st.state_positions(gt, self.kin)
        links = links[:, 1:]
        d = self.dist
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
            "joint_limit": L.joint_limit(pred[..., st.JOINTS], self.lower, self.upper),
        }
        return L.total_loss(terms, self.weights)


class PhasePredictorLoss:
    """MSE of the predicted first-frame phase vector and frequency against the PAE manifold."""

    def __init__(self, model: PhasePredictor, weights: Mapping[str, float], device: torch.device) -> None:
        self.model, self.weights, self.device = model, dict(weights), device

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        with _seeded(int(batch["seed"]), self.device):
            out = self.model(batch["features"])
        terms = {"phase": L.phase(out.phase, batch["phase"]), "frequency": L.frequency(out.frequency, batch["frequency"])}
        return L.total_loss(terms, self.weights)


# ============================================================================ 1. PAE
def train_pae(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
              frames: SegmentFrames | None = None) -> Path:
    """Train the PAE on joint-velocity windows of the train split; returns ``out_dir/pae/model.pt``."""
    ctx = _Context(dataset, cfg, out_dir, frames)
    return _train_pae(ctx, {}, lambda ctx: (ctx.frames, ctx.frames.joint_vel), on_metrics)


def _pae_extra(c) -> dict[str, Any]:
    return {"pad_edges": c.sequences.pae_pad_edges, "gait_balance": c.sequences.gait_balance,
            "include_synthetic": c.sequences.include_synthetic}


def _train_pae(ctx: _Context, extra_before: dict[str, Any], pae_input: Callable[[_Context], tuple[Any, Tensor]],
               on_metrics: MetricsFn | None) -> Path:
    """The PAE training of :func:`train_pae` on the input ``pae_input(ctx) -> (windows source, input (N, channels))``;
    ``extra_before`` goes before the common ``spec.json`` extra entries."""
    c = ctx.cfg
    spec = _spec(ctx, "pae", c.pae, c.pae_train, {**extra_before, **_pae_extra(c)})
    done = _finished(ctx, "pae", spec)
    if done:
        return done
    source, inputs = pae_input(ctx)
    windows = PAEWindows(source, c.pae.window, c.sequences.pae_pad_edges)
    model = _build(PeriodicAutoencoder, c.pae, c.pae_train.seed)
    model.input_norm.fit(inputs)
    model.to(ctx.device)
    bal, B, dev = c.sequences.gait_balance, c.pae_train.batch_size, ctx.device

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        return _to(windows.batch(gen, B, bal), dev)

    return _train_network(ctx, "pae", model, c.pae_train, spec, batch_fn, PAELoss(model), on_metrics)


# ============================================================================ 2. phases
def compute_phases(dataset, cfg: GeneratorConfig, out_dir: str | Path, frames: SegmentFrames | None = None) -> Path:
    """Phase manifold of every frame of the train and test splits -> ``out_dir/phases.pt`` (cached)."""
    ctx = _Context(dataset, cfg, out_dir, frames)
    return _compute_phases(ctx, {}, lambda f, pae, ctx: f.attach_phases(pae, ctx.device))


def _compute_phases(ctx: _Context, header: dict[str, Any], attach: Callable[[SegmentFrames, nn.Module, _Context], Any]
                    ) -> Path:
    """The cached phase computation of :func:`compute_phases`; ``attach(frames, pae, ctx)`` sets the phases of
    one split's frames, ``header`` goes into ``phases.pt`` after the hashes."""
    dataset = ctx.dataset
    pae_path = ctx.require("pae")
    pae_sha = _sha256(pae_path)
    path = ctx.out_dir / "phases.pt"
    if path.exists():
        old = torch.load(path, map_location="cpu", weights_only=True)
        if old.get("pae_sha256") == pae_sha and old.get("dataset_hash") == ctx.data_hash:
            return path
    pae = load_model(pae_path).to(ctx.device)
    out: dict[str, Any] = {"pae_sha256": pae_sha, "dataset_hash": ctx.data_hash, **header, "splits": {}}
    for split in ("train", "test"):
        try:
            f = ctx.frames if split == "train" else SegmentFrames(dataset, split, ctx.cfg.sequences.include_synthetic)
        except ValueError:
            continue
        attach(f, pae, ctx)
        out["splits"][split] = {"phase": f.phase, "amplitude": f.amplitude, "frequency": f.frequency,
                                "segment_ids": list(f.segment_ids)}
    with atomic_path(path) as tmp:
        torch.save(out, tmp)
    return path


def load_phases(frames: SegmentFrames, out_dir: str | Path) -> SegmentFrames:
    """Attach the phases stored by :func:`compute_phases` to ``frames`` (same split and segments)."""
    path = Path(out_dir) / "phases.pt"
    if not path.exists():
        raise FileNotFoundError(f"{path}: phases not computed yet (run compute_phases first)")
    data = torch.load(path, map_location="cpu", weights_only=True)
    sp = data["splits"].get(frames.split)
    if sp is None or list(sp["segment_ids"]) != list(frames.segment_ids):
        raise ValueError(f"{path}: stored phases do not match the segments of split {frames.split!r}")
    frames.set_phases(sp["phase"], sp["amplitude"], sp["frequency"])
    return frames


def _frames_with_phases(ctx: _Context, phases_fn: Callable[..., Path] | None = None) -> SegmentFrames:
    """The train frames of ``ctx`` with phases: computed by ``phases_fn`` (default :func:`compute_phases`) or loaded."""
    f = ctx.frames
    if f.phase is None:
        (phases_fn or compute_phases)(ctx.dataset, ctx.cfg, ctx.out_dir, frames=f)
        if f.phase is None:
            load_phases(f, ctx.out_dir)
    return f


# ============================================================================ 3. CMoE
def train_cmoe(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
               frames: SegmentFrames | None = None) -> Path:
    """Train the CMoE CVAE autoregressively on crops; returns ``out_dir/cmoe/model.pt``."""
    ctx = _Context(dataset, cfg, out_dir, frames)

    def loss_factory(model: CMoEDecoder, ctx: _Context) -> CMoELoss:
        c = ctx.cfg
        return CMoELoss(model, ctx.kin, ctx.lower, ctx.upper, c.cmoe_loss_weights, c.foot_height_threshold,
                        ctx.foot_radius, ctx.dt, ctx.device)

    return _train_cmoe(ctx, _cmoe_extra(ctx.cfg), loss_factory, on_metrics)


def _cmoe_extra(c) -> dict[str, Any]:
    return {"weights": c.cmoe_loss_weights, "crop_frames": c.sequences.crop_frames,
            "foot_height_threshold": c.foot_height_threshold, "gait_balance": c.sequences.gait_balance,
            "include_synthetic": c.sequences.include_synthetic}


def _train_cmoe(ctx: _Context, extra: dict[str, Any], loss_factory: Callable[[CMoEDecoder, _Context], Any],
                on_metrics: MetricsFn | None, phases_fn: Callable[..., Path] | None = None) -> Path:
    """The CMoE training of :func:`train_cmoe` with ``spec.json`` extra ``extra`` and the loss
    ``loss_factory(model, ctx)``; phases from ``phases_fn`` (see :func:`_frames_with_phases`)."""
    c = ctx.cfg
    spec = _spec(ctx, "cmoe", c.cmoe, c.cmoe_train, extra, upstream=("pae",))
    done = _finished(ctx, "cmoe", spec)
    if done:
        return done
    f = _frames_with_phases(ctx, phases_fn)
    model = _build(CMoEDecoder, c.cmoe, c.cmoe_train.seed)
    model.fit_normalizers(*f.transitions())
    model.to(ctx.device)
    Lc, B, bal, dev = c.sequences.crop_frames, c.cmoe_train.batch_size, c.sequences.gait_balance, ctx.device
    f.start_weights(Lc, bal)  # fail early when no segment is long enough

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        b = f.crop_batch(gen, B, Lc, bal)
        b["seed"] = torch.tensor(_draw_seed(gen))
        return _to(b, dev)

    return _train_network(ctx, "cmoe", model, c.cmoe_train, spec, batch_fn, loss_factory(model, ctx), on_metrics)


# ============================================================================ 4. sampler
def effective_transition_range(frames: SegmentFrames, seq: SequenceConfig) -> tuple[int, int]:
    """(min, max) transition lengths the data allows: the max is cut to the longest segment."""
    longest = max(frames.segment_lengths)
    hi = min(seq.transition_max, longest - seq.context_frames)
    if hi < seq.transition_min:
        raise ValueError(
            f"the longest train segment has {longest} frames: too short for {seq.context_frames} context + "
            f"{seq.transition_min} transition frames")
    return seq.transition_min, hi


def train_sampler(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
                  frames: SegmentFrames | None = None) -> Path:
    """Train the sampler with the CMoE frozen on rollouts over the transition; returns ``out_dir/sampler/model.pt``."""
    ctx = _Context(dataset, cfg, out_dir, frames)
    c = ctx.cfg

    def loss_factory(model: InBetweenSampler, cmoe: nn.Module, ctx: _Context) -> SamplerLoss:
        c = ctx.cfg
        return SamplerLoss(model, cmoe, ctx.kin, ctx.lower, ctx.upper, c.sampler_loss_weights,
                           c.foot_height_threshold, ctx.foot_radius, ctx.dt, c.sequences.context_frames, ctx.device,
                           c.sampler_distance)

    return _train_sampler(ctx, {**_sampler_extra(c), "distance": c.sampler_distance}, loss_factory, on_metrics)


def _sampler_extra(c) -> dict[str, Any]:
    return {"weights": c.sampler_loss_weights, "sequences": _config_dict(c.sequences),
            "foot_height_threshold": c.foot_height_threshold}


def _train_sampler(ctx: _Context, extra: dict[str, Any],
                   loss_factory: Callable[[InBetweenSampler, nn.Module, _Context], Any], on_metrics: MetricsFn | None,
                   phases_fn: Callable[..., Path] | None = None,
                   check_model: Callable[[InBetweenSampler], None] | None = None) -> Path:
    """The sampler training of :func:`train_sampler` with ``spec.json`` extra ``extra`` and the loss
    ``loss_factory(model, frozen cmoe, ctx)``; ``check_model(model)`` runs right after the model is built."""
    c = ctx.cfg
    spec = _spec(ctx, "sampler", c.sampler, c.sampler_train, extra, upstream=("pae", "cmoe"))
    done = _finished(ctx, "sampler", spec)
    if done:
        return done
    f = _frames_with_phases(ctx, phases_fn)
    cmoe = ctx.load("cmoe")
    cmoe.eval()
    cmoe.requires_grad_(False)
    seq = c.sequences
    lo, hi = effective_transition_range(f, seq)
    seq_eff = dataclasses.replace(seq, transition_min=lo, transition_max=hi)
    model = _build(InBetweenSampler, c.sampler, c.sampler_train.seed)
    if check_model is not None:
        check_model(model)
    gen0 = torch.Generator().manual_seed(c.sampler_train.seed)
    model.fit_normalizers(*f.target_pairs(gen0, hi))
    model.to(ctx.device)
    B, bal, C, dev, steps = c.sampler_train.batch_size, seq.gait_balance, seq.context_frames, ctx.device, c.sampler_train.steps

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        n = transition_length(seq_eff, step, steps, gen)
        b = f.sampler_batch(gen, B, C, n, bal)
        b["seed"] = torch.tensor(_draw_seed(gen))
        return _to(b, dev)

    return _train_network(ctx, "sampler", model, c.sampler_train, spec, batch_fn, loss_factory(model, cmoe, ctx),
                          on_metrics)


# ============================================================================ 5. phase predictor
def train_phase_predictor(dataset, cfg: GeneratorConfig, out_dir: str | Path, on_metrics: MetricsFn | None = None,
                          frames: SegmentFrames | None = None) -> Path:
    """Train the first-frame phase predictor (targets: PAE phase and frequency of the frame)."""
    ctx = _Context(dataset, cfg, out_dir, frames)
    c = ctx.cfg
    spec = _spec(ctx, "phase_predictor", c.phase_predictor, c.phase_predictor_train,
                 {"weights": c.phase_predictor_loss_weights, "style_input": c.phase_predictor_style_input,
                  "style_dropout": c.phase_predictor_style_dropout, "gait_balance": c.sequences.gait_balance,
                  "include_synthetic": c.sequences.include_synthetic}, upstream=("pae",))
    done = _finished(ctx, "phase_predictor", spec)
    if done:
        return done
    f = _frames_with_phases(ctx)
    G = len(f.gaits) if c.phase_predictor_style_input else 0
    model = _build(PhasePredictor, c.phase_predictor, c.phase_predictor_train.seed)
    model.fit_normalizer(predictor_features(f.states, f.gait, G))
    model.to(ctx.device)
    B, bal, dev, drop = c.phase_predictor_train.batch_size, c.sequences.gait_balance, ctx.device, c.phase_predictor_style_dropout

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        b = f.frame_batch(gen, B, bal)
        style = b["gait"]
        if G and drop > 0:
            style = torch.where(torch.rand(B, generator=gen) < drop, torch.full_like(style, G), style)
        out = {"features": predictor_features(b["s"], style, G), "phase": b["phase"], "frequency": b["frequency"],
               "seed": torch.tensor(_draw_seed(gen))}
        return _to(out, dev)

    loss = PhasePredictorLoss(model, c.phase_predictor_loss_weights, dev)
    return _train_network(ctx, "phase_predictor", model, c.phase_predictor_train, spec, batch_fn, loss, on_metrics)


# ============================================================================ all
def _prefixed(on_metrics: MetricsFn | None, name: str) -> MetricsFn | None:
    if on_metrics is None:
        return None
    return lambda step, rec: on_metrics(step, {f"{name}/{k}": v for k, v in rec.items()})


def _network_entries(paths: Mapping[str, Path], out_dir: Path) -> dict[str, dict[str, Any]]:
    """The ``networks`` section of a run document: path, hash and training summary of each ``model.pt``."""
    networks = {}
    for name, p in paths.items():
        info = model_info(p)
        networks[name] = {
            "path": str(p.relative_to(out_dir)),
            "sha256": _sha256(p),
            "steps": info.get("steps"),
            "parameters": info.get("parameters"),
            "final": info.get("final", {}),
            "first": info.get("first", {}),
            "wall_s_last_session": info.get("wall_s_this_session"),
        }
    return networks


def _data_licences(dataset) -> list[str]:
    return sorted({s.clip.licence for s in dataset.segments if s.clip.licence})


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
    paths["pae"] = train_pae(dataset, cfg, out_dir, _prefixed(on_metrics, "pae"), frames=frames)
    compute_phases(dataset, cfg, out_dir, frames=frames)
    paths["cmoe"] = train_cmoe(dataset, cfg, out_dir, _prefixed(on_metrics, "cmoe"), frames=frames)
    paths["sampler"] = train_sampler(dataset, cfg, out_dir, _prefixed(on_metrics, "sampler"), frames=frames)
    paths["phase_predictor"] = train_phase_predictor(dataset, cfg, out_dir, _prefixed(on_metrics, "phase_predictor"),
                                                     frames=frames)
    networks = _network_entries(paths, out_dir)
    lo, hi = effective_transition_range(frames, c.sequences)
    licences = _data_licences(dataset)
    doc = {
        "format": GENERATOR_FORMAT,
        "version": GENERATOR_VERSION,
        "robot": dataset.robot,
        "fps": float(dataset.fps),
        "gaits": list(dataset.gaits),
        "dataset_hash": dataset.content_hash(),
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
