"""The AMP claim's interval figure: per claim one panel, per gait, simulator and control arm the
difference generated - control with its 95 % interval over policy seeds (issue 22).

Reads the rows of :func:`quadgen.evaluation.claim_verdicts.claim_verdicts` (plain dicts), so it
sits below the evaluation package; the drawing conventions are :mod:`quadgen.reports.figures`'.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from quadgen.reports.figures import ARM_COLORS, REFERENCE_COLOR, save_figure

__all__ = ["figure_claim_intervals", "plot_claim_intervals"]


def _finite(v: Any) -> bool:
    return v is not None and math.isfinite(float(v))


def figure_claim_intervals(rows: Sequence[Mapping[str, Any]], labels: Mapping[str, str] | None = None):
    """One panel per claim (in the rows' order); in each, one line per (gait, simulator, control):
    the difference (dot) and its interval (bar), the family-wise interval as a thin bar behind it,
    zero dashed. Untested rows (too few seeds) show their point difference as a hollow marker only.
    A title names the direction that favours the generated arm."""
    claims = list(dict.fromkeys(r["claim"] for r in rows))
    if not claims:
        raise ValueError("figure_claim_intervals: no verdict rows")
    keys = list(dict.fromkeys((r["gait"], r["simulator"], r["control"]) for r in rows))
    fig = Figure(figsize=(3.2 * len(claims), 1.4 + 0.28 * len(keys)), dpi=120)
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, len(claims), squeeze=False)[0])
    for ax, claim in zip(axes, claims):
        mine = {(r["gait"], r["simulator"], r["control"]): r for r in rows if r["claim"] == claim}
        for y, key in enumerate(keys):
            r = mine.get(key)
            if r is None:
                continue
            color = ARM_COLORS.get(key[2])
            if not _finite(r.get("ci_lo")) or not _finite(r.get("ci_hi")):
                if _finite(r.get("difference")):
                    ax.plot([r["difference"]], [y], linestyle="none", marker="o", markerfacecolor="white",
                            markeredgecolor=color, markersize=5)
                continue
            if _finite(r.get("family_ci_lo")) and _finite(r.get("family_ci_hi")):
                ax.plot([r["family_ci_lo"], r["family_ci_hi"]], [y, y], color=color, alpha=0.35, linewidth=1.0)
            ax.plot([r["ci_lo"], r["ci_hi"]], [y, y], color=color, linewidth=2.2)
            ax.plot([r["difference"]], [y], marker="o", color=color, markersize=4)
        ax.axvline(0.0, color=REFERENCE_COLOR, linestyle="--", linewidth=1.0)
        better = "higher" if rows and next(r for r in rows if r["claim"] == claim)["higher_is_better"] else "lower"
        ax.set_title(f"{(labels or {}).get(claim, claim)}\n(generated better: {better})", fontsize=8)
        ax.set_yticks(range(len(keys)))
        ax.set_yticklabels([f"{g} {s} vs {c}" for g, s, c in keys] if ax is axes[0] else [], fontsize=7)
        ax.set_ylim(len(keys) - 0.5, -0.5)
        ax.set_xlabel("generated - control", fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(4))
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
        ax.grid(True, axis="x", color="0.9", linewidth=0.6)
        ax.set_axisbelow(True)
        ax.tick_params(labelsize=7)
    fig.suptitle("Arm differences over policy seeds: 95 % interval (thick), family-wise (thin)", fontsize=10)
    fig.tight_layout()
    return fig


def plot_claim_intervals(rows: Sequence[Mapping[str, Any]], path: str | Path,
                         labels: Mapping[str, str] | None = None) -> Path:
    """Write :func:`figure_claim_intervals` to ``path``; returns the path."""
    return save_figure(figure_claim_intervals(rows, labels), path)
