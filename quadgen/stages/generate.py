"""User API of the motion generator: load a trained generator, make in-between clips, make data sets.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion": the sampler drives the frozen CMoE decoder from a start frame
to a target frame; the first frame's phase comes from the phase predictor
(deployment: only start and target are known) or, when context frames are
given, from the PAE phase manifold of the context.

    from quadgen.stages.generate import load_generator, inbetween
    gen = load_generator("runs/smoke/generator")            # dir with generator.json
    clips = inbetween((clip, 10), (clip2, 40), "trotting", 30, generator=gen)

Conventions: a transition of ``n_frames`` generates frames 1..n_frames after
the start; frame ``n_frames`` is at the target's time (it should reach the
target). Returned clips hold ``n_frames + 1`` frames: frame 0 is the start
state exactly as given, then the generated frames. Every frame is marked
``synthetic``.
"""

from __future__ import annotations

import hashlib
import logging
import math
from pathlib import Path
from typing import Any, Callable, Sequence

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.feasibility.config import FeasibilityConfig
from quadgen.data.feasibility.gate import gate_clip
from quadgen.data.formats import to_jsonable, write_amp_json
from quadgen.data.statistics import gait_velocity_ranges
from quadgen.models import state as st
from quadgen.robots.spec import get_robot
from quadgen.training.trained_generator import Generator, load_generator
from quadgen.utils import rotations as rot
from quadgen.utils.io import atomic_dir, atomic_write_json
from quadgen.utils.progress import ProgressLine

log = logging.getLogger(__name__)

GENERATOR_SOURCE = "quadgen.generate"

__all__ = ["GENERATOR_SOURCE", "Generator", "ProgressLine", "clip_state", "displaced_targets", "generate_dataset",
           "inbetween", "joint_limit_report", "load_generator", "states_to_clip"]


# ============================================================================ inputs
def clip_state(clip: MotionClip, frame: int) -> Tensor:
    """State (21,) float64 of one frame of a clip."""
    n = clip.num_frames
    if not -n <= frame < n:
        raise IndexError(f"{clip.source or clip.name}: frame {frame} out of range (clip has {n} frames)")
    return st.pack_state(clip.root_pos[frame], clip.root_quat[frame], clip.joint_pos[frame])


def _is_pair(x) -> bool:
    return isinstance(x, tuple) and len(x) == 2 and isinstance(x[0], MotionClip)


def _parse(x, what: str) -> tuple[Tensor, list[dict[str, Any]], list[tuple[MotionClip, int]] | None]:
    """-> states (B, 21) float64, provenance per row, (clip, frame) pairs when all rows came from clips."""
    if _is_pair(x):
        x = [x]
    if isinstance(x, Tensor):
        t = x.detach().to(torch.float64)
        if t.dim() == 1:
            t = t.unsqueeze(0)
        if t.dim() != 2 or t.shape[-1] != st.STATE_DIM:
            raise ValueError(f"{what}: a state tensor must be ({st.STATE_DIM},) or (B, {st.STATE_DIM}), got {tuple(x.shape)}")
        return t, [{"kind": "state", "index": i} for i in range(t.shape[0])], None
    if isinstance(x, (list, tuple)) and x:
        rows, prov, pairs = [], [], []
        for i, item in enumerate(x):
            if _is_pair(item):
                clip, frame = item
                frame = int(frame) % clip.num_frames
                rows.append(clip_state(clip, frame))
                prov.append({"kind": "clip", "clip": clip.name, "source": clip.source, "frame": frame})
                pairs.append((clip, frame))
            elif isinstance(item, Tensor) and item.shape[-1:] == (st.STATE_DIM,) and item.dim() == 1:
                rows.append(item.detach().to(torch.float64))
                prov.append({"kind": "state", "index": i})
            else:
                raise TypeError(f"{what}[{i}]: expected a (MotionClip, frame) pair or a ({st.STATE_DIM},) state tensor, "
                                f"got {type(item).__name__}")
        return torch.stack(rows), prov, (pairs if len(pairs) == len(rows) else None)
    raise TypeError(f"{what}: expected a (MotionClip, frame) pair, a state tensor (B, {st.STATE_DIM}) or a list of those, "
                    f"got {type(x).__name__}")


def _broadcast(t: Tensor, prov: list, B: int, what: str):
    if t.shape[0] == B:
        return t, prov
    if t.shape[0] == 1:
        return t.expand(B, -1), prov * B
    raise ValueError(f"{what}: {t.shape[0]} rows for a batch of {B}")


# ============================================================================ in-between
def joint_limit_report(joint_pos: Tensor, lower: Tensor, upper: Tensor, tolerance: float = 1e-6) -> dict[str, Any]:
    """Violations of [lower, upper] in joint angles (..., T, 12): counts, frame rate and worst excess."""
    lower = lower.to(joint_pos.dtype)
    upper = upper.to(joint_pos.dtype)
    excess = torch.relu(joint_pos - upper) + torch.relu(lower - joint_pos)
    bad = excess > tolerance
    frames = bad.any(-1)
    return {
        "values": int(bad.sum()),
        "frames": int(frames.sum()),
        "total_frames": int(frames.numel()),
        "frame_rate": float(frames.float().mean()) if frames.numel() else 0.0,
        "max_excess_rad": float(excess.max()) if excess.numel() else 0.0,
    }


def states_to_clip(states: Tensor, robot: str, fps: float, name: str, meta: dict[str, Any] | None = None,
                   licence: str = "") -> MotionClip:
    """State sequence (T, 21) -> canonical MotionClip, every frame synthetic."""
    states = states.detach().to("cpu", torch.float64)
    pos, quat, joints = st.unpack_state(states)
    return MotionClip(name=name, robot=robot, fps=fps, root_pos=pos, root_quat=quat, joint_pos=joints,
                      source=GENERATOR_SOURCE, licence=licence,
                      synthetic=torch.ones(states.shape[0], dtype=torch.bool), meta=dict(meta or {}))


def _context(context, s0: Tensor, pairs: list[tuple[MotionClip, int]] | None, gen: Generator,
             B: int) -> tuple[Tensor, Tensor | None, int]:
    """The context states (B, C, 21), their PAE phases (from whole clips, else None) and C, for
    :func:`inbetween`'s ``context`` argument (None, an int C, or states)."""
    ctx_phase = None
    if context is None:
        ctx = s0.unsqueeze(1)
        ctx_len = 1
    elif isinstance(context, int):
        if pairs is None:
            raise ValueError("context=int needs the starts as (MotionClip, frame) pairs")
        C = int(context)
        if C < 1:
            raise ValueError(f"context must be >= 1, got {C}")
        rows, phases = [], []
        cache: dict[int, Tensor] = {}
        for clip, frame in pairs:
            if frame < C - 1:
                raise ValueError(f"{clip.source or clip.name}: start frame {frame} has fewer than {C - 1} frames before it")
            rows.append(torch.stack([clip_state(clip, f) for f in range(frame - C + 1, frame + 1)]))
            key = id(clip)
            if key not in cache:
                with torch.inference_mode():
                    jv = st.joint_velocity(clip.joint_pos.to(gen.device, torch.float32), 1.0 / clip.fps)
                    cache[key] = gen.pae.sequence_manifold(jv).phase
            phases.append(cache[key][frame - C + 1:frame + 1])
        ctx = torch.stack(rows)
        ctx_phase = torch.stack(phases)
        ctx_len = C
    elif isinstance(context, Tensor):
        ctx = context.detach().to(torch.float64)
        if ctx.dim() == 2:
            ctx = ctx.unsqueeze(0)
        if ctx.dim() != 3 or ctx.shape[-1] != st.STATE_DIM or ctx.shape[0] not in (1, B):
            raise ValueError(f"context: expected (B, C, {st.STATE_DIM}) states, got {tuple(context.shape)}")
        ctx = ctx.expand(B, -1, -1)
        ctx_len = ctx.shape[1]
    else:
        raise TypeError(f"context: expected None, an int or a (B, C, {st.STATE_DIM}) tensor, got {type(context).__name__}")
    return ctx, ctx_phase, ctx_len


def inbetween(start, target, style, n_frames: int, generator: Generator | str | Path, context=None,
              seed: int | None = None, *, clamp_joint_limits: bool = False, phase_source: str = "auto",
              latent_noise: float = 0.0, batch_size: int = 4096, name: str = "inbetween",
              progress: Callable[[int, int], None] | None = None) -> list[MotionClip]:
    """Generate in-between clips from start to target states, batched over all of them at once.

    ``start`` / ``target``: a ``(MotionClip, frame)`` pair, a state tensor
    (21,) / (B, 21) (layout of :mod:`quadgen.models.state`), or a list of
    pairs / (21,) tensors; a single start or target is broadcast over the
    batch. ``style``: a gait name, a list of names (one per sequence) or
    None (unspecified). ``context``: None (the first phase comes from the
    phase predictor, no ground-truth phase needed), an int C (the C frames of
    the start clips ending at the start frame; phases from the PAE manifold
    of those whole clips), or states (B, C, 21) (phases from the PAE on the
    context only); the start is then the context's last frame.

    Joint limits are never hidden: each clip's ``meta["joint_limits"]``
    counts the generated values outside the robot's limits;
    ``clamp_joint_limits=True`` clamps them and says so there
    (``clamped: true``, counts are those before clamping). ``progress(done, total)``:
    called after every generated frame (see :class:`ProgressLine`).
    """
    gen = generator if isinstance(generator, Generator) else load_generator(generator)
    s0, prov_s, pairs = _parse(start, "start")
    tgt, prov_t, _ = _parse(target, "target")
    B = max(s0.shape[0], tgt.shape[0])
    s0, prov_s = _broadcast(s0, prov_s, B, "start")
    tgt, prov_t = _broadcast(tgt, prov_t, B, "target")
    if pairs is not None and len(pairs) == 1 and B > 1:
        pairs = pairs * B
    styles = list(style) if isinstance(style, (list, tuple)) else [style] * B
    if len(styles) != B:
        raise ValueError(f"style: {len(styles)} entries for a batch of {B}")

    ctx, ctx_phase, ctx_len = _context(context, s0, pairs, gen, B)
    start_states = ctx[:, -1]

    with torch.inference_mode():
        out = gen.generate(ctx, tgt, n_frames, styles if any(s is not None for s in styles) else None,
                           context_phase=ctx_phase, phase_source=phase_source, latent_noise=latent_noise, seed=seed,
                           batch_size=batch_size, progress=progress)
    out = out.to("cpu", torch.float64)
    spec = get_robot(gen.robot)
    rep_all = joint_limit_report(out[..., st.JOINTS], spec.lower, spec.upper)
    if rep_all["values"]:
        log.warning("inbetween: %d of %d generated frames exceed the joint limits of %s (max excess %.4f rad)%s",
                    rep_all["frames"], rep_all["total_frames"], gen.robot, rep_all["max_excess_rad"],
                    "; clamped" if clamp_joint_limits else "")
    licences = gen.info.get("data_licences") or []
    clips = []
    for b in range(B):
        gen_states = out[b]
        rep = joint_limit_report(gen_states[:, st.JOINTS], spec.lower, spec.upper)
        rep["clamped"] = bool(clamp_joint_limits)
        if clamp_joint_limits:
            j = torch.maximum(torch.minimum(gen_states[:, st.JOINTS], spec.upper), spec.lower)
            gen_states = torch.cat([gen_states[:, :st.ROOT_DIM], j], dim=-1)
        states = torch.cat([start_states[b:b + 1], gen_states], dim=0)
        meta = {
            "style": styles[b],
            "start": prov_s[b],
            "target": prov_t[b],
            "target_state": tgt[b].tolist(),
            "n_frames": int(n_frames),
            "context_frames": int(ctx_len),
            "phase_source": "clip_manifold" if ctx_phase is not None else phase_source,
            "generator": str(gen.path) if gen.path else None,
            "joint_limits": rep,
            "seed": seed,
            "latent_noise": latent_noise,
        }
        clips.append(states_to_clip(states, gen.robot, gen.fps, f"{name}_{b:05d}", meta,
                                    licence="; ".join(f"derived from {l}" for l in licences)))
    return clips


# ============================================================================ data sets
def _heading_frame(xy: Tensor, yaw: Tensor, like: Tensor) -> Tensor:
    """States (B, 21) of a level body at (x, y, 0) with heading ``yaw`` (for :func:`state.from_relative`)."""
    q = rot.yaw_quaternion(yaw.to(like.dtype))
    pos = torch.cat([xy.to(like.dtype), torch.zeros_like(xy[:, :1]).to(like.dtype)], dim=-1)
    return st.pack_state(pos, q, like[:, st.JOINTS])


def displaced_targets(start: Tensor, pose: Tensor, speed: Tensor, heading: Tensor, n_frames: Tensor | int,
                      fps: float) -> Tensor:
    """Targets (B, 21): ``pose`` frames moved to where the start would be after ``n_frames`` at ``speed``.

    The body turns by ``heading`` (rad) over the transition along an arc of
    length ``speed * n_frames / fps``; the target lies at the arc's chord,
    ``length * sinc(heading / 2)`` along the start heading + heading / 2,
    with its heading = start heading + ``heading``. Height, tilt and joints
    are those of ``pose`` (its own heading frame).
    """
    dur = torch.as_tensor(n_frames, dtype=start.dtype) / fps
    length = speed.to(start.dtype) * dur
    h = heading.to(start.dtype)
    half = 0.5 * h
    sinc = torch.where(half.abs() < 1e-6, torch.ones_like(half), torch.sin(half) / torch.where(half == 0, torch.ones_like(half), half))
    chord = length * sinc
    yaw0 = st.heading_of(start)
    direction = yaw0 + half
    xy = start[:, 0:2] + torch.stack([chord * torch.cos(direction), chord * torch.sin(direction)], dim=-1)
    frame = _heading_frame(xy, yaw0 + h, start)
    rel = st.relative_state(pose, pose)
    return st.from_relative(rel, frame)


def generate_dataset(generator: Generator | str | Path, dataset, per_gait: int, out_dir: str | Path, *,
                     velocity_ranges: dict[str, tuple[float, float]] | None = None,
                     heading_range: tuple[float, float] = (-0.5, 0.5),
                     n_frames: int | tuple[int, int] = (30, 60),
                     splits: Sequence[str] = ("train", "test"),
                     gaits: Sequence[str] | None = None,
                     use_context: bool = True,
                     clamp_joint_limits: bool = False,
                     seed: int = 0, batch_size: int = 256) -> Path:
    """Many in-between clips per gait over a range of target velocities and headings, as AMP JSON.

    For each clip: a start frame and a target pose frame of the gait are
    drawn from ``splits``; a forward speed from the gait's
    ``velocity_ranges`` (default: its 10-90 % forward-speed quantiles in the
    data), a heading change from ``heading_range`` and a length from
    ``n_frames``; the target is the pose displaced to the end of that arc
    (:func:`displaced_targets`). With ``use_context`` the generator's
    context frames before the start frame (of the same clip) are given.
    Writes ``out_dir/<gait>/<gait>_<i>.json`` (:func:`write_amp_json`) and
    ``out_dir/manifest.json``, all at once (the directory is replaced
    atomically). Returns the manifest path.
    """
    gen = generator if isinstance(generator, Generator) else load_generator(generator)
    if dataset.robot != gen.robot:
        raise ValueError(f"dataset is for robot {dataset.robot!r}, generator for {gen.robot!r}")
    rng = torch.Generator().manual_seed(int(seed))
    vranges = dict(gait_velocity_ranges(dataset, splits))
    if velocity_ranges:
        vranges.update({k: tuple(v) for k, v in velocity_ranges.items()})
    lo_n, hi_n = (n_frames, n_frames) if isinstance(n_frames, int) else (int(n_frames[0]), int(n_frames[1]))
    C = gen.context_frames if use_context else 1
    gaits = list(gaits or dataset.gaits)
    manifest: dict[str, Any] = {"generator": str(gen.path) if gen.path else None,
                                "generator_sha256": _file_sha(gen.path / "generator.json") if gen.path else None,
                                "robot": gen.robot, "fps": gen.fps, "seed": seed, "splits": list(splits),
                                "dataset_hash": dataset.content_hash(), "heading_range_rad": list(heading_range),
                                "n_frames_range": [lo_n, hi_n], "context_frames": C,
                                "clamp_joint_limits": clamp_joint_limits, "gaits": {}}
    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        for g in gaits:
            segs = [s for sp in splits for s in dataset.segments_for(g, sp) if s.num_frames >= C]
            if not segs or g not in vranges:
                manifest["gaits"][g] = {"clips": 0, "frames": 0, "reason": f"no segment of {C}+ frames in {list(splits)}"}
                continue
            manifest["gaits"][g] = _gait_clips(gen, g, segs, vranges[g], per_gait, C, rng, heading_range, (lo_n, hi_n),
                                               seed, batch_size, clamp_joint_limits, tmp, dataset.feasibility_config())
        tot_clips = sum(v["clips"] for v in manifest["gaits"].values())
        manifest["totals"] = {"clips": tot_clips, "frames": sum(v["frames"] for v in manifest["gaits"].values())}
        atomic_write_json(tmp / "manifest.json", to_jsonable(manifest), fsync=False)
    return out_dir / "manifest.json"


def _gait_clips(gen: Generator, g: str, segs: list, vrange: tuple[float, float], per_gait: int, C: int,
                rng: torch.Generator, heading_range: tuple[float, float], n_range: tuple[int, int], seed: int,
                batch_size: int, clamp_joint_limits: bool, out: Path,
                feasibility: FeasibilityConfig | None = None) -> dict[str, Any]:
    """:func:`generate_dataset` for one gait: draw ``per_gait`` starts, target poses, speeds, headings and
    lengths from ``rng``, write the clips under ``out/<g>/`` and return the gait's manifest entry.

    With ``feasibility`` (the gate data prep ran with) every clip is gated as an expert clip of ``g``; all
    are written, the entry says how many passed and which failed (the AMP stage leaves those out)."""
    lens = torch.tensor([s.num_frames - (C - 1) for s in segs], dtype=torch.float64)
    pose_lens = torch.tensor([s.num_frames for s in segs], dtype=torch.float64)
    vmin, vmax = vrange
    lo_n, hi_n = n_range
    seg_i = torch.multinomial(lens, per_gait, replacement=True, generator=rng)
    frame_i = [C - 1 + int(torch.randint(0, int(lens[i]), (1,), generator=rng)) for i in seg_i.tolist()]
    pose_s = torch.multinomial(pose_lens, per_gait, replacement=True, generator=rng)
    pose_f = [int(torch.randint(0, int(pose_lens[i]), (1,), generator=rng)) for i in pose_s.tolist()]
    speed = vmin + (vmax - vmin) * torch.rand(per_gait, generator=rng, dtype=torch.float64)
    heading = heading_range[0] + (heading_range[1] - heading_range[0]) * torch.rand(per_gait, generator=rng, dtype=torch.float64)
    lengths = torch.randint(lo_n, hi_n + 1, (per_gait,), generator=rng)
    starts = [(segs[i].clip, f) for i, f in zip(seg_i.tolist(), frame_i)]
    start_states = torch.stack([clip_state(c, f) for c, f in starts])
    poses = torch.stack([clip_state(segs[i].clip, f) for i, f in zip(pose_s.tolist(), pose_f)])
    targets = displaced_targets(start_states, poses, speed, heading, lengths, gen.fps)
    frames_total = viol_frames = gen_frames = 0
    achieved = []
    gated: list = []
    written = 0
    for n in sorted(set(lengths.tolist())):
        idx = (lengths == n).nonzero().squeeze(1).tolist()
        for j in range(0, len(idx), batch_size):
            part = idx[j:j + batch_size]
            clips = inbetween([starts[i] for i in part], targets[part], g, n, gen,
                              context=C if C > 1 else None, seed=seed + j + 1000 * n,
                              clamp_joint_limits=clamp_joint_limits, name=g)
            for i, clip in zip(part, clips):
                clip.name = f"{g}_{i:05d}"
                clip.meta.update({"gait": g, "target_speed_mps": float(speed[i]),
                                  "target_heading_change_rad": float(heading[i]),
                                  "target_pose": {"clip": segs[pose_s[i]].clip.name, "frame": pose_f[i]}})
                write_amp_json(clip, out / g / f"{g}_{i:05d}.json")
                if feasibility is not None:
                    gated.append(gate_clip(clip, g, feasibility))
                written += 1
                frames_total += clip.num_frames
                jl = clip.meta["joint_limits"]
                viol_frames += jl["frames"]
                gen_frames += jl["total_frames"]
                disp = (clip.root_pos[-1, :2] - clip.root_pos[0, :2]).norm()
                achieved.append(float(disp) * gen.fps / n)
    ach = torch.tensor(achieved)
    gate = None if feasibility is None else {
        "clips": len(gated), "passed": sum(r.passed for r in gated),
        "failed_checks": {c: sum(c in r.failed for r in gated) for c in sorted({c for r in gated for c in r.failed})},
        "failed": {r.clip: r.failed for r in gated if not r.passed},
    }
    return {
        "clips": written,
        "feasibility": gate,
        "frames": frames_total,
        "velocity_range_mps": [vmin, vmax],
        "joint_limit_violation_rate": viol_frames / max(gen_frames, 1),
        "achieved_mean_speed_mps": {"min": float(ach.min()), "mean": float(ach.mean()), "max": float(ach.max())},
        "mean_abs_speed_error_mps": float((ach - speed * torch.as_tensor([
            math.sin(h / 2) / (h / 2) if abs(h) > 1e-6 else 1.0 for h in heading.tolist()],
            dtype=torch.float64)).abs().mean()),
    }


def _file_sha(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except FileNotFoundError:
        return None
