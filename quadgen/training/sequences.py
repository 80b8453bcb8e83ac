"""Dataset segments -> stacked training tensors for the four generator networks.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion" (PAE on joint angular velocities, CMoE decoder on consecutive
frames with the phase manifold, sampler on start/target sequences, first-
frame phase predictor); crop and window sizes after RSMT (Song et al. 2023):
61-frame PAE windows, 25-frame CVAE crops, 10 context frames plus a
transition of 20 up to 40 frames for the sampler.

Every frame of every segment of one split is concatenated once into
:class:`SegmentFrames` (float32 tensors, one row per frame, with the index of
its segment, its position in it and how many frames of the segment remain
from it). A training example is then just a start row: a crop of ``L``
frames starting at row ``i`` is valid when ``remaining[i] >= L``, so it never
crosses a segment boundary. Starts are drawn with ``torch.multinomial`` from
the ``torch.Generator`` the :class:`~quadgen.training.trainer.Trainer`
passes to its ``batch_fn``, which makes every batch a pure function of
``(seed, step)`` (resumed runs see the same batches).

Gait scarcity: starts are weighted so that, with ``gait_balance = 1``,
each gait present gets the same share of a batch whatever its number of
frames (tripod and gallop are a few percent of the frames otherwise);
``gait_balance = 0`` samples in proportion to the frames, values between
mix the two.

Segments too short for an example of a given length are counted by
:meth:`SegmentFrames.length_report` (they simply contribute no start).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor

from quadgen.models import state as st
from quadgen.training.config import (  # noqa: F401 (moved to quadgen.training.config; importable from here too)
    SequenceConfig,
)


def transition_length(cfg: SequenceConfig, step: int, steps: int, gen: torch.Generator) -> int:
    """Transition length of the sampler batch of ``step`` (curriculum, drawn from ``gen``)."""
    lo, hi = cfg.transition_min, cfg.transition_max
    ramp = max(1, int(round(cfg.curriculum_fraction * steps)))
    cur_max = hi if cfg.curriculum_fraction == 0 else lo + int(round((hi - lo) * min(1.0, step / ramp)))
    return int(torch.randint(lo, cur_max + 1, (1,), generator=gen))


# ------------------------------------------------------------------ frames of one split
class SegmentFrames:
    """Every frame of the segments of one split, concatenated (float32 rows).

    Attributes (N = frames): ``states`` (N, 21), ``joint_vel`` (N, 12)
    (central differences within each segment), ``velocity`` (N, 3) (row t:
    velocity from frame t-1 to t of the same segment,
    :func:`quadgen.models.state.sequence_velocity`), ``gait`` (N,) index into
    :attr:`gaits`, ``segment`` (N,) index into ``dataset.segments``,
    ``position`` (N,) frame in the segment, ``remaining`` (N,) frames of the
    segment from this one on (itself included). After
    :meth:`attach_phases`: ``phase`` (N, 2I), ``amplitude`` / ``frequency``
    (N, I), the PAE phase manifold of every frame.
    """

    def __init__(self, dataset, split: str, include_synthetic: bool = True) -> None:
        self.split = split
        self.gaits: tuple[str, ...] = tuple(dataset.gaits)
        self.fps = float(dataset.fps)
        self.robot = dataset.robot
        dt = 1.0 / self.fps
        states, jvel, vel, gait, seg, pos, rem = [], [], [], [], [], [], []
        self.segment_ids: list[int] = []
        self.segment_lengths: list[int] = []
        self.segment_gaits: list[int] = []
        self.excluded_synthetic = 0
        for idx, s in enumerate(dataset.segments):
            if s.split != split or s.gait not in self.gaits:
                continue
            c = s.clip
            if not include_synthetic and bool(c.synthetic.any()):
                self.excluded_synthetic += 1
                continue
            T = c.num_frames
            x = st.pack_state(c.root_pos, c.root_quat, c.joint_pos)  # float64
            states.append(x.float())
            jvel.append(st.joint_velocity(c.joint_pos, dt).float())
            vel.append(st.sequence_velocity(x, dt).float() if T > 1 else torch.zeros(T, 3))
            g = self.gaits.index(s.gait)
            gait.append(torch.full((T,), g, dtype=torch.long))
            seg.append(torch.full((T,), idx, dtype=torch.long))
            pos.append(torch.arange(T, dtype=torch.long))
            rem.append(torch.arange(T, 0, -1, dtype=torch.long))
            self.segment_ids.append(idx)
            self.segment_lengths.append(T)
            self.segment_gaits.append(g)
        if not states:
            raise ValueError(f"dataset has no segments in split {split!r} for gaits {self.gaits}")
        self.states = torch.cat(states)
        self.joint_vel = torch.cat(jvel)
        self.velocity = torch.cat(vel)
        self.gait = torch.cat(gait)
        self.segment = torch.cat(seg)
        self.position = torch.cat(pos)
        self.remaining = torch.cat(rem)
        self.offsets = torch.tensor([0] + self.segment_lengths[:-1], dtype=torch.long).cumsum(0)
        self.phase: Tensor | None = None
        self.amplitude: Tensor | None = None
        self.frequency: Tensor | None = None
        self._weights: dict[tuple[int, float], Tensor] = {}

    # ------------------------------------------------------------ info
    @property
    def num_frames(self) -> int:
        return int(self.states.shape[0])

    def frames_per_gait(self) -> dict[str, int]:
        return {g: int((self.gait == i).sum()) for i, g in enumerate(self.gaits)}

    def length_report(self, lengths: dict[str, int]) -> dict[str, Any]:
        """Per use (name -> frames needed): segments and frames per gait too short to give an example."""
        out: dict[str, Any] = {}
        for name, L in lengths.items():
            per_gait = {}
            for gi, g in enumerate(self.gaits):
                lens = [n for n, sg in zip(self.segment_lengths, self.segment_gaits) if sg == gi]
                short = [n for n in lens if n < L]
                per_gait[g] = {"segments": len(lens), "skipped_segments": len(short),
                               "skipped_frames": int(sum(short)),
                               "starts": int(sum(max(0, n - L + 1) for n in lens))}
            out[name] = {"frames_needed": int(L), "skipped_segments": sum(v["skipped_segments"] for v in per_gait.values()),
                         "per_gait": per_gait}
        return out

    # ------------------------------------------------------------ phases
    @torch.no_grad()
    def attach_phases(self, pae, device: str | torch.device = "cpu") -> None:
        """Phase manifold of every frame, segment by segment (:meth:`PAE.sequence_manifold`)."""
        phase, amp, freq = [], [], []
        for off, T in zip(self.offsets.tolist(), self.segment_lengths):
            m = pae.sequence_manifold(self.joint_vel[off:off + T].to(device))
            phase.append(m.phase.float().cpu())
            amp.append(m.amplitude.float().cpu())
            freq.append(m.frequency.float().cpu())
        self.set_phases(torch.cat(phase), torch.cat(amp), torch.cat(freq))

    def set_phases(self, phase: Tensor, amplitude: Tensor, frequency: Tensor) -> None:
        for name, x in (("phase", phase), ("amplitude", amplitude), ("frequency", frequency)):
            if x.shape[0] != self.num_frames:
                raise ValueError(f"SegmentFrames.set_phases: {name} has {x.shape[0]} rows, expected {self.num_frames}")
        self.phase, self.amplitude, self.frequency = phase, amplitude, frequency

    def _require_phases(self) -> None:
        if self.phase is None:
            raise RuntimeError("phases are not attached: call attach_phases(pae) (or compute_phases) first")

    # ------------------------------------------------------------ sampling
    def start_weights(self, length: int, balance: float) -> Tensor:
        """Sampling weights (N,) of the rows that start a valid example of ``length`` frames."""
        key = (int(length), float(balance))
        w = self._weights.get(key)
        if w is not None:
            return w
        valid = self.remaining >= length
        n_valid = int(valid.sum())
        if n_valid == 0:
            longest = max(self.segment_lengths)
            raise ValueError(
                f"no segment of split {self.split!r} has {length} frames (longest has {longest}); "
                f"use shorter crops/transitions or more data")
        counts = torch.bincount(self.gait[valid], minlength=len(self.gaits)).double()
        present = int((counts > 0).sum())
        per_gait = torch.where(counts > 0, balance / (present * counts.clamp_min(1)), torch.zeros_like(counts))
        w = valid.double() * ((1.0 - balance) / n_valid + per_gait[self.gait])
        self._weights[key] = w
        return w

    def sample_starts(self, gen: torch.Generator, batch: int, length: int, balance: float = 1.0) -> Tensor:
        return torch.multinomial(self.start_weights(length, balance), batch, replacement=True, generator=gen)

    @staticmethod
    def gather(x: Tensor, starts: Tensor, length: int) -> Tensor:
        """Rows ``starts[b] + 0..length-1`` of ``x`` -> (B, length, ...)."""
        idx = starts.unsqueeze(1) + torch.arange(length, dtype=torch.long)
        return x[idx]

    # ------------------------------------------------------------ batches
    def crop_batch(self, gen: torch.Generator, batch: int, length: int, balance: float = 1.0) -> dict[str, Tensor]:
        """CMoE crops: ``s`` (B, L, 21), ``v`` (B, L, 3), ``p`` (B, L, 2I), ``gait`` (B,)."""
        self._require_phases()
        i = self.sample_starts(gen, batch, length, balance)
        return {"s": self.gather(self.states, i, length), "v": self.gather(self.velocity, i, length),
                "p": self.gather(self.phase, i, length), "gait": self.gait[i]}

    def sampler_batch(self, gen: torch.Generator, batch: int, context: int, transition: int,
                      balance: float = 1.0) -> dict[str, Tensor]:
        """Sampler sequences of ``context + transition`` frames.

        Frames ``0..context-1`` are the context (the last one is the start),
        frames ``context..context+transition-1`` the ground truth of the
        generated frames; the last one is the target. Keys: ``s``, ``p``,
        ``amplitude``, ``frequency``, ``v`` (B, L, .), ``gait`` (B,), and
        ``transition`` (a 0-d long tensor).
        """
        self._require_phases()
        L = context + transition
        i = self.sample_starts(gen, batch, L, balance)
        return {"s": self.gather(self.states, i, L), "p": self.gather(self.phase, i, L),
                "amplitude": self.gather(self.amplitude, i, L), "frequency": self.gather(self.frequency, i, L),
                "v": self.gather(self.velocity, i, L), "gait": self.gait[i],
                "transition": torch.tensor(transition)}

    def frame_batch(self, gen: torch.Generator, batch: int, balance: float = 1.0) -> dict[str, Tensor]:
        """Single frames with their phase: ``s`` (B, 21), ``phase`` (B, 2I), ``frequency`` (B, I), ``gait``."""
        self._require_phases()
        i = self.sample_starts(gen, batch, 1, balance)
        return {"s": self.states[i], "phase": self.phase[i], "frequency": self.frequency[i], "gait": self.gait[i]}

    def transitions(self) -> tuple[Tensor, Tensor, Tensor]:
        """All consecutive pairs (s^t, s^{t+1}, v^{t+1}) inside segments (for normaliser statistics)."""
        ok = self.remaining >= 2
        i = ok.nonzero().squeeze(1)
        return self.states[i], self.states[i + 1], self.velocity[i + 1]

    def target_pairs(self, gen: torch.Generator, max_offset: int, max_pairs: int = 200_000) -> tuple[Tensor, Tensor, Tensor]:
        """(s^t, s^{t+k}, v^{t+1}) with k drawn in [1, max_offset] (clipped to the segment) -- sampler statistics."""
        ok = (self.remaining >= 2).nonzero().squeeze(1)
        if ok.numel() > max_pairs:
            ok = ok[torch.randperm(ok.numel(), generator=gen)[:max_pairs]]
        k = torch.randint(1, max_offset + 1, (ok.numel(),), generator=gen)
        k = torch.minimum(k, self.remaining[ok] - 1)
        return self.states[ok], self.states[ok + k], self.velocity[ok + 1]


# ------------------------------------------------------------------ PAE windows
class PAEWindows:
    """Joint-velocity windows (B, 12, N) for the PAE, one centred on every usable frame.

    With ``pad_edges`` each segment is padded by repeating its first/last
    velocity ((N-1)//2 frames before, the rest after), so every frame has a
    window, exactly as :meth:`PAE.sequence_manifold` computes the manifold;
    without, only windows inside a segment are used and shorter segments
    are skipped (see :attr:`skipped_segments`).
    """

    def __init__(self, frames: SegmentFrames, window: int, pad_edges: bool = True) -> None:
        self.window = int(window)
        self.pad_edges = bool(pad_edges)
        left = (window - 1) // 2 if pad_edges else 0
        right = window - 1 - left if pad_edges else 0
        padded, starts, gaits = [], [], []
        offset = 0
        self.skipped_segments = 0
        self.skipped_frames = 0
        for off, T, g in zip(frames.offsets.tolist(), frames.segment_lengths, frames.segment_gaits):
            x = frames.joint_vel[off:off + T]
            if pad_edges:
                x = F.pad(x.t().unsqueeze(0), (left, right), mode="replicate")[0].t()
            n_win = x.shape[0] - window + 1
            if n_win <= 0:
                self.skipped_segments += 1
                self.skipped_frames += T
                continue
            padded.append(x)
            starts.append(offset + torch.arange(n_win, dtype=torch.long))
            gaits.append(torch.full((n_win,), g, dtype=torch.long))
            offset += x.shape[0]
        if not padded:
            raise ValueError(f"no segment of split {frames.split!r} is as long as the PAE window ({window} frames)")
        self.values = torch.cat(padded)  # (M, 12)
        self.starts = torch.cat(starts)
        self.gait = torch.cat(gaits)
        self.num_gaits = len(frames.gaits)
        self._w: dict[float, Tensor] = {}

    @property
    def num_windows(self) -> int:
        return int(self.starts.shape[0])

    def weights(self, balance: float) -> Tensor:
        w = self._w.get(balance)
        if w is None:
            counts = torch.bincount(self.gait, minlength=self.num_gaits).double()
            present = int((counts > 0).sum())
            per = torch.where(counts > 0, balance / (present * counts.clamp_min(1)), torch.zeros_like(counts))
            w = (1.0 - balance) / self.num_windows + per[self.gait]
            self._w[balance] = w
        return w

    def batch(self, gen: torch.Generator, batch: int, balance: float = 1.0) -> dict[str, Tensor]:
        """``windows`` (B, 12, N) and ``gait`` (B,)."""
        j = torch.multinomial(self.weights(balance), batch, replacement=True, generator=gen)
        idx = self.starts[j].unsqueeze(1) + torch.arange(self.window, dtype=torch.long)
        return {"windows": self.values[idx].transpose(1, 2).contiguous(), "gait": self.gait[j]}

    def all_frames(self) -> Tensor:
        """The raw velocities of the real frames (padding excluded when possible) for normalisation."""
        return self.values


def normalisation_stats(x: Tensor, min_std: float = 1e-4) -> dict[str, list[float]]:
    """Per-channel mean/std of samples (..., C), as the StateNormalizer would fit them."""
    flat = x.reshape(-1, x.shape[-1]).double()
    std = flat.std(0, unbiased=False)
    std = torch.where(std < min_std, torch.ones_like(std), std)
    return {"mean": flat.mean(0).tolist(), "std": std.tolist()}


# ------------------------------------------------------------------ phase predictor features
def predictor_features(states: Tensor, style_idx: Tensor | None, num_styles: int) -> Tensor:
    """Phase predictor input: the state in its own heading frame, plus a style one-hot when ``num_styles``.

    ``style_idx`` (B,) long; index ``num_styles`` (or any out-of-range value)
    means "unspecified" and gives an all-zero one-hot.
    """
    f = st.relative_state(states, states)
    if num_styles <= 0:
        return f
    if style_idx is None:
        return torch.cat([f, f.new_zeros(f.shape[:-1] + (num_styles,))], dim=-1)
    idx = style_idx.to(device=f.device, dtype=torch.long)
    known = (idx >= 0) & (idx < num_styles)
    onehot = F.one_hot(idx.clamp(0, num_styles - 1), num_styles).to(f.dtype) * known.unsqueeze(-1).to(f.dtype)
    return torch.cat([f, onehot], dim=-1)


def lengths_needed(cfg: SequenceConfig, pae_window: int) -> dict[str, int]:
    return {
        "pae": 1 if cfg.pae_pad_edges else int(pae_window),
        "cmoe": cfg.crop_frames,
        "sampler_min": cfg.sampler_min_frames,
        "sampler_max": cfg.sampler_max_frames,
    }
