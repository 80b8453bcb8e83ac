"""Gait phase diagrams: one row per foot, black bars while the foot is in contact.

Rendered with matplotlib's Agg canvas (no display, no global backend switch) and written
atomically; :func:`plot_gait_diagrams` draws one per gait of a dataset (the data-prep figures).
"""

from __future__ import annotations

from pathlib import Path

import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.dataset import GaitDataset
from quadgen.data.gait import FOOT_NAMES, clip_contacts
from quadgen.utils.io import atomic_path


def plot_gait_diagrams(dataset: GaitDataset, out_dir: str | Path, split: str | None = None,
                       seconds: float = 3.0) -> dict[str, Path]:
    """One contact diagram per gait of ``dataset`` (its longest real segment, else its longest), ``<gait>.png``."""
    out: dict[str, Path] = {}
    for g in dataset.gaits:
        segs = dataset.segments_for(g, split)
        if not segs:
            continue
        seg = max(segs, key=lambda s: (s.synthetic_frames == 0, s.num_frames))
        n = min(seg.num_frames, max(2, int(round(seconds * dataset.fps))))
        clip = seg.clip.slice(0, n, name=seg.clip.name)
        contacts = clip_contacts(clip, dataset.config.gait)
        title = f"{g}: {seg.clip.name} ({seg.split}{', synthetic' if seg.synthetic_frames else ''})"
        out[g] = plot_gait_diagram(clip, contacts, Path(out_dir) / f"{g}.png", title=title)
    return out


def plot_gait_diagram(clip: MotionClip, contacts: Tensor, path: str | Path, title: str | None = None) -> Path:
    """Gait phase diagram of ``contacts`` (T, 4) of ``clip``: rows FR, FL, RR, RL top to bottom,
    black bars while in contact. Returns the path."""
    contacts = torch.as_tensor(contacts, dtype=torch.bool)
    if contacts.dim() != 2 or contacts.shape[1] != 4:
        raise ValueError(f"{clip.name}: contacts must be (T, 4), got {tuple(contacts.shape)}")
    T = contacts.shape[0]
    dt = 1.0 / clip.fps
    fig = Figure(figsize=(8, 2.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for row, foot in enumerate(FOOT_NAMES):
        c = contacts[:, row]
        m = torch.cat([torch.tensor([False]), c, torch.tensor([False])])
        change = (m[1:] != m[:-1]).nonzero().view(-1).tolist()
        bars = [(s * dt, (e - s) * dt) for s, e in zip(change[0::2], change[1::2])]
        y = 3 - row
        ax.broken_barh(bars, (y - 0.4, 0.8), facecolors="black")
    ax.set_yticks([3, 2, 1, 0])
    ax.set_yticklabels(list(FOOT_NAMES))
    ax.set_ylim(-0.6, 3.6)
    ax.set_xlim(0, T * dt)
    ax.set_xlabel("time (s)")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    final = Path(path)
    with atomic_path(final) as tmp:
        fig.savefig(tmp, format=final.suffix.lstrip(".") or "png")
    return final
