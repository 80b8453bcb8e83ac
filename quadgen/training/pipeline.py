"""The public training API shared by every in-between method (our generator, RSMT, the next baseline).

A method trains a chain of networks (PAE -> phases -> CMoE -> sampler, ...)
into one output directory; this module holds everything about that chain that
does not depend on the method:

* :class:`TrainingContext` -- data, robot constants and directories of one run;
* train one network: :func:`network_spec` / :func:`finished_model` (the
  ``spec.json`` that refuses a changed configuration), :func:`train_network`
  (the resumable :class:`~quadgen.training.trainer.Trainer` run that writes
  ``model.pt``), and the per-network recipes :func:`train_pae_network`,
  :func:`train_cmoe_network`, :func:`train_sampler_network` whose method
  specific parts (PAE input, losses, extra spec entries) are arguments;
* phases: :func:`compute_phases_cached`, :func:`load_phases`,
  :func:`frames_with_phases`;
* model documents: :func:`load_model`, :func:`model_info`,
  :func:`read_model_doc`, :func:`network_entries`, :func:`data_licences`;
* the trained model: :class:`TrainedInbetweenModel`, the networks of a run
  document frozen for inference (``Generator`` and ``RSMTModel`` extend it).

:mod:`quadgen.training.generator` (the paper's generator) and
:mod:`quadgen.baselines.rsmt` (the Table I baseline, Song et al. 2023) are
both written against it; neither reaches into the other's internals.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import hashlib
import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping, Protocol, Self

import torch
from torch import Tensor, nn

from quadgen.models import registry
from quadgen.models.cmoe import CMoEDecoder
from quadgen.models.fused_rollout import FusedRollout
from quadgen.models.pae import PeriodicAutoencoder
from quadgen.models.sampler import InBetweenSampler
from quadgen.robots import get_kinematics, get_robot
from quadgen.training import losses as L
from quadgen.training.sequences import PAEWindows, SegmentFrames, SequenceConfig, transition_length
from quadgen.training.trainer import CheckpointError, Trainer, TrainerConfig, load_checkpoint
from quadgen.utils.io import atomic_path, atomic_write_json, file_sha256, read_json_document

MetricsFn = Callable[[int, dict[str, float]], None]
#: ``phases_fn(dataset, cfg, out_dir, frames=...)``: a method's phase computation (writes ``out_dir/phases.pt``).
PhasesFn = Callable[..., Path]


class MethodConfig(Protocol):
    """What this module reads of a method's config (:class:`~quadgen.training.generator.GeneratorConfig`,
    :class:`~quadgen.baselines.rsmt.RSMTConfig`): the networks' model and trainer configs and the shared fields."""

    pae: Any
    cmoe: Any
    sampler: Any
    pae_train: TrainerConfig
    cmoe_train: TrainerConfig
    sampler_train: TrainerConfig
    sequences: SequenceConfig
    cmoe_loss_weights: dict[str, float]
    sampler_loss_weights: dict[str, float]
    foot_height_threshold: float
    threads: int | None
    progress: bool

    def resolved(self, fps: float, gaits: tuple[str, ...] | list[str]) -> MethodConfig: ...

    def device_obj(self) -> torch.device: ...


def config_from_dict(cls, d: Mapping[str, Any], sub: Mapping[str, type]):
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


def jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, torch.Tensor):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return x


@contextlib.contextmanager
def seeded(seed: int, device: torch.device):
    """Run a block with the global RNG seeded (reparameterisation, target noise, dropout) and restore it after."""
    devices = [device] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(int(seed))
        yield


@contextlib.contextmanager
def torch_threads(n: int | None):
    if not n:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def draw_seed(gen: torch.Generator) -> int:
    return int(torch.randint(0, 2**62, (1,), generator=gen))


def to_device(batch: dict[str, Tensor], device: torch.device) -> dict[str, Tensor]:
    return {k: v.to(device) for k, v in batch.items()}


def config_dict(cfg) -> dict[str, Any]:
    return jsonable(asdict(cfg))


def n_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


class TrainingContext:
    """Data, robot constants and directories shared by the four trainings of one run."""

    def __init__(self, dataset, cfg: MethodConfig, out_dir: str | Path, frames: SegmentFrames | None = None):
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


@dataclasses.dataclass
class TrainedInbetweenModel:
    """What every trained in-between method holds at inference: its networks and what they were trained on.

    The PAE, CMoE and sampler of :mod:`quadgen.models` (the paper's generator adds its phase
    predictor, :class:`quadgen.stages.generate.Generator`; RSMT, Song et al. 2023, has none,
    :class:`quadgen.baselines.rsmt.RSMTModel`), frozen in eval mode; the robot, frame rate and
    gaits of the data; the run document (``info``) and its directory (``path``). A subclass
    names its networks in :attr:`NETWORKS` (the order of its run document) and writes its own
    phases and ``generate``; the rollout of the sampler through the frozen CMoE is shared
    (:meth:`fused_rollout`).
    """

    #: the networks a subclass adds after ``pae, cmoe, sampler`` are fields of its own, and named here
    NETWORKS: ClassVar[tuple[str, ...]] = ("pae", "cmoe", "sampler")

    pae: nn.Module
    cmoe: nn.Module
    sampler: nn.Module
    robot: str = dataclasses.field(kw_only=True)
    fps: float = dataclasses.field(kw_only=True)
    gaits: tuple[str, ...] = dataclasses.field(kw_only=True)
    path: Path | None = dataclasses.field(default=None, kw_only=True)
    info: dict[str, Any] = dataclasses.field(default_factory=dict, kw_only=True)
    device: torch.device = dataclasses.field(default_factory=lambda: torch.device("cpu"), kw_only=True)
    #: use :class:`quadgen.models.fused_rollout.FusedRollout` (same maths, fewer and larger ops); False: the
    #: modules step by step.
    fast: bool = dataclasses.field(default=True, kw_only=True)

    def __post_init__(self) -> None:
        for m in self.modules():
            m.eval()
            m.requires_grad_(False)
        self._fused: FusedRollout | None = None

    @classmethod
    def load(cls, path_or_dir: str | Path, device: str | torch.device, filename: str, fmt: str,
             train_hint: str) -> Self:
        """The model of the run document ``filename`` (:func:`read_model_doc`), on ``device``."""
        doc, root, nets = read_model_doc(path_or_dir, filename, fmt, cls.NETWORKS, train_hint)
        model = cls(**nets, robot=doc["robot"], fps=float(doc["fps"]), gaits=tuple(doc["gaits"]), path=root, info=doc)
        return model.to(device)

    def modules(self) -> list[nn.Module]:
        return [getattr(self, name) for name in self.NETWORKS]

    def to(self, device: str | torch.device) -> Self:
        self.device = torch.device(device)
        for m in self.modules():
            m.to(self.device)
        self._fused = None
        return self

    @property
    def phase_channels(self) -> int:
        return int(self.pae.cfg.phase_channels)

    @property
    def context_frames(self) -> int:
        """Context frames the sampler was trained with (its run document's ``context_frames``)."""
        return int(self.info.get("context_frames", 10))

    def fused_rollout(self) -> FusedRollout:
        """The sampler and CMoE as one :class:`FusedRollout`, built once per device."""
        if self._fused is None:
            self._fused = FusedRollout(self.sampler, self.cmoe)
        return self._fused


def check_spec(net_dir: Path, spec: dict[str, Any]) -> None:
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


def train_network(ctx: TrainingContext, name: str, model: nn.Module, tcfg: TrainerConfig, spec: dict[str, Any],
                   batch_fn, loss_fn, on_metrics: MetricsFn | None) -> Path:
    net_dir = ctx.out_dir / name
    final = net_dir / "model.pt"
    trainer = Trainer(name, model, tcfg, net_dir, batch_fn, loss_fn, on_metrics=on_metrics,
                      progress=ctx.cfg.progress)
    t0 = time.perf_counter()
    resumed_from = 0
    if trainer.checkpoint_path.exists():
        resumed_from = int(load_checkpoint(trainer.checkpoint_path)["step"])
    with torch_threads(ctx.cfg.threads):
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


def network_spec(ctx: TrainingContext, name: str, model_cfg, tcfg: TrainerConfig, extra: dict[str, Any],
          upstream: tuple[str, ...] = ()) -> dict[str, Any]:
    return {
        "network": name,
        "robot": ctx.robot,
        "dataset_hash": ctx.data_hash,
        "model": config_dict(model_cfg),
        "trainer": config_dict(tcfg),
        "extra": jsonable(extra),
        "upstream": {u: file_sha256(ctx.require(u)) for u in upstream},
    }


def finished_model(ctx: TrainingContext, name: str, spec: dict[str, Any]) -> Path | None:
    net_dir = ctx.out_dir / name
    check_spec(net_dir, spec)
    final = net_dir / "model.pt"
    return final if final.exists() else None


def build_seeded(klass, cfg, seed: int) -> nn.Module:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return klass(copy.deepcopy(cfg))


class PAELoss:
    """DeepPhase reconstruction MSE on a batch ``{"windows": (B, 12, N)}``."""

    def __init__(self, model: PeriodicAutoencoder, weights: Mapping[str, float] | None = None) -> None:
        self.model = model
        self.weights = dict(weights or {"pae": 1.0})

    def __call__(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        out = self.model(batch["windows"])
        return L.total_loss({"pae": L.pae_reconstruction(out.reconstruction, out.target)}, self.weights)


def pae_spec_extra(c) -> dict[str, Any]:
    return {"pad_edges": c.sequences.pae_pad_edges, "gait_balance": c.sequences.gait_balance,
            "include_synthetic": c.sequences.include_synthetic}


def train_pae_network(ctx: TrainingContext, extra_before: dict[str, Any], pae_input: Callable[[TrainingContext], tuple[Any, Tensor]],
               on_metrics: MetricsFn | None) -> Path:
    """The PAE training of :func:`quadgen.training.generator.train_pae` on the input ``pae_input(ctx) -> (windows source, input (N, channels))``;
    ``extra_before`` goes before the common ``spec.json`` extra entries."""
    c = ctx.cfg
    spec = network_spec(ctx, "pae", c.pae, c.pae_train, {**extra_before, **pae_spec_extra(c)})
    done = finished_model(ctx, "pae", spec)
    if done:
        return done
    source, inputs = pae_input(ctx)
    windows = PAEWindows(source, c.pae.window, c.sequences.pae_pad_edges)
    model = build_seeded(PeriodicAutoencoder, c.pae, c.pae_train.seed)
    model.input_norm.fit(inputs)
    model.to(ctx.device)
    bal, B, dev = c.sequences.gait_balance, c.pae_train.batch_size, ctx.device

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        return to_device(windows.batch(gen, B, bal), dev)

    return train_network(ctx, "pae", model, c.pae_train, spec, batch_fn, PAELoss(model), on_metrics)


def compute_phases_cached(ctx: TrainingContext, header: dict[str, Any], attach: Callable[[SegmentFrames, nn.Module, TrainingContext], Any]
                    ) -> Path:
    """The cached phase computation of a method (``phases.pt`` next to ``pae/``); ``attach(frames, pae, ctx)`` sets the phases of
    one split's frames, ``header`` goes into ``phases.pt`` after the hashes."""
    dataset = ctx.dataset
    pae_path = ctx.require("pae")
    pae_sha = file_sha256(pae_path)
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
    """Attach the phases stored by :func:`compute_phases_cached` to ``frames`` (same split and segments)."""
    path = Path(out_dir) / "phases.pt"
    if not path.exists():
        raise FileNotFoundError(f"{path}: phases not computed yet (run compute_phases first)")
    data = torch.load(path, map_location="cpu", weights_only=True)
    sp = data["splits"].get(frames.split)
    if sp is None or list(sp["segment_ids"]) != list(frames.segment_ids):
        raise ValueError(f"{path}: stored phases do not match the segments of split {frames.split!r}")
    frames.set_phases(sp["phase"], sp["amplitude"], sp["frequency"])
    return frames


def frames_with_phases(ctx: TrainingContext, phases_fn: PhasesFn) -> SegmentFrames:
    """The train frames of ``ctx`` with phases: computed by the method's ``phases_fn`` or loaded."""
    f = ctx.frames
    if f.phase is None:
        phases_fn(ctx.dataset, ctx.cfg, ctx.out_dir, frames=f)
        if f.phase is None:
            load_phases(f, ctx.out_dir)
    return f


def cmoe_spec_extra(c) -> dict[str, Any]:
    return {"weights": c.cmoe_loss_weights, "crop_frames": c.sequences.crop_frames,
            "foot_height_threshold": c.foot_height_threshold, "gait_balance": c.sequences.gait_balance,
            "include_synthetic": c.sequences.include_synthetic}


def train_cmoe_network(ctx: TrainingContext, extra: dict[str, Any], loss_factory: Callable[[CMoEDecoder, TrainingContext], Any],
                on_metrics: MetricsFn | None, phases_fn: PhasesFn) -> Path:
    """The CMoE training of :func:`quadgen.training.generator.train_cmoe` with ``spec.json`` extra ``extra`` and the loss
    ``loss_factory(model, ctx)``; phases from ``phases_fn`` (see :func:`frames_with_phases`)."""
    c = ctx.cfg
    spec = network_spec(ctx, "cmoe", c.cmoe, c.cmoe_train, extra, upstream=("pae",))
    done = finished_model(ctx, "cmoe", spec)
    if done:
        return done
    f = frames_with_phases(ctx, phases_fn)
    model = build_seeded(CMoEDecoder, c.cmoe, c.cmoe_train.seed)
    model.fit_normalizers(*f.transitions())
    model.to(ctx.device)
    Lc, B, bal, dev = c.sequences.crop_frames, c.cmoe_train.batch_size, c.sequences.gait_balance, ctx.device
    f.start_weights(Lc, bal)  # fail early when no segment is long enough

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        b = f.crop_batch(gen, B, Lc, bal)
        b["seed"] = torch.tensor(draw_seed(gen))
        return to_device(b, dev)

    return train_network(ctx, "cmoe", model, c.cmoe_train, spec, batch_fn, loss_factory(model, ctx), on_metrics)


def effective_transition_range(frames: SegmentFrames, seq: SequenceConfig) -> tuple[int, int]:
    """(min, max) transition lengths the data allows: the max is cut to the longest segment."""
    longest = max(frames.segment_lengths)
    hi = min(seq.transition_max, longest - seq.context_frames)
    if hi < seq.transition_min:
        raise ValueError(
            f"the longest train segment has {longest} frames: too short for {seq.context_frames} context + "
            f"{seq.transition_min} transition frames")
    return seq.transition_min, hi


def sampler_spec_extra(c) -> dict[str, Any]:
    return {"weights": c.sampler_loss_weights, "sequences": config_dict(c.sequences),
            "foot_height_threshold": c.foot_height_threshold}


def train_sampler_network(ctx: TrainingContext, extra: dict[str, Any],
                   loss_factory: Callable[[InBetweenSampler, nn.Module, TrainingContext], Any], on_metrics: MetricsFn | None,
                   phases_fn: PhasesFn,
                   check_model: Callable[[InBetweenSampler], None] | None = None) -> Path:
    """The sampler training of :func:`quadgen.training.generator.train_sampler` with ``spec.json`` extra ``extra`` and the loss
    ``loss_factory(model, frozen cmoe, ctx)``; ``check_model(model)`` runs right after the model is built."""
    c = ctx.cfg
    spec = network_spec(ctx, "sampler", c.sampler, c.sampler_train, extra, upstream=("pae", "cmoe"))
    done = finished_model(ctx, "sampler", spec)
    if done:
        return done
    f = frames_with_phases(ctx, phases_fn)
    cmoe = ctx.load("cmoe")
    cmoe.eval()
    cmoe.requires_grad_(False)
    seq = c.sequences
    lo, hi = effective_transition_range(f, seq)
    seq_eff = dataclasses.replace(seq, transition_min=lo, transition_max=hi)
    model = build_seeded(InBetweenSampler, c.sampler, c.sampler_train.seed)
    if check_model is not None:
        check_model(model)
    gen0 = torch.Generator().manual_seed(c.sampler_train.seed)
    model.fit_normalizers(*f.target_pairs(gen0, hi))
    model.to(ctx.device)
    B, bal, C, dev, steps = c.sampler_train.batch_size, seq.gait_balance, seq.context_frames, ctx.device, c.sampler_train.steps

    def batch_fn(gen: torch.Generator, step: int) -> dict[str, Tensor]:
        n = transition_length(seq_eff, step, steps, gen)
        b = f.sampler_batch(gen, B, C, n, bal)
        b["seed"] = torch.tensor(draw_seed(gen))
        return to_device(b, dev)

    return train_network(ctx, "sampler", model, c.sampler_train, spec, batch_fn, loss_factory(model, cmoe, ctx),
                          on_metrics)


def prefixed_metrics(on_metrics: MetricsFn | None, name: str) -> MetricsFn | None:
    if on_metrics is None:
        return None
    return lambda step, rec: on_metrics(step, {f"{name}/{k}": v for k, v in rec.items()})


def network_entries(paths: Mapping[str, Path], out_dir: Path) -> dict[str, dict[str, Any]]:
    """The ``networks`` section of a run document: path, hash and training summary of each ``model.pt``."""
    networks = {}
    for name, p in paths.items():
        info = model_info(p)
        networks[name] = {
            "path": str(p.relative_to(out_dir)),
            "sha256": file_sha256(p),
            "steps": info.get("steps"),
            "parameters": info.get("parameters"),
            "final": info.get("final", {}),
            "first": info.get("first", {}),
            "wall_s_last_session": info.get("wall_s_this_session"),
        }
    return networks


def data_licences(dataset) -> list[str]:
    return sorted({s.clip.licence for s in dataset.segments if s.clip.licence})

