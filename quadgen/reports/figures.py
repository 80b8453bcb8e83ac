"""Paper-style figures of policy rollouts and AMP training.

The paper ("In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion") shows command tracking (yaw rate, forward and lateral speed
against the command), gait phase diagrams (stance bars of the four feet),
calf joint angle / torque traces and training curves. Each ``figure_*``
function builds one matplotlib ``Figure`` (so tests and notebooks can look at
the plotted data); each ``plot_*`` function builds it, writes ONE file
atomically (``quadgen.utils.io.atomic_path``) and returns the path.

Style: the reference (command, limits) in gray, measured signals in colour,
legends, SI units on the axes. Figures are drawn on matplotlib's Agg canvas
without touching the global backend or pyplot state, so nothing here needs a
display and nothing leaks between figures.

Only the steps an episode was alive are drawn: the rest are NaN (a gap in
the line) and the fall time is marked, because after a fall the simulator
state is meaningless for tracking.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from quadgen.metrics.rollout import Rollout
from quadgen.robots.spec import get_robot
from quadgen.utils.io import atomic_path
from quadgen.vocabulary import ARMS, GAITS, LEG_NAMES, PART_NAMES

__all__ = [
    "REFERENCE_COLOR",
    "FOOT_COLORS",
    "COMMAND_CHANNELS",
    "alive_masked",
    "fall_time",
    "stance_intervals",
    "joint_index",
    "group_learning_curves",
    "figure_command_tracking",
    "figure_gait_phase",
    "figure_gait_phase_grid",
    "figure_joint_traces",
    "figure_learning_curves",
    "plot_command_tracking",
    "plot_gait_phase",
    "plot_gait_phase_grid",
    "plot_joint_traces",
    "plot_learning_curves",
    "save_figure",
]

REFERENCE_COLOR = "0.55"
#: one colour per foot / leg, FR, FL, RR, RL (colour-blind safe Okabe-Ito hues)
FOOT_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7")
MEASURED_COLOR = "#0072B2"
#: (panel label, unit, command column, measured array, measured column)
COMMAND_CHANNELS = (
    ("yaw rate", "rad/s", 2, "base_ang_vel_b", 2),
    ("$v_x$", "m/s", 0, "base_lin_vel_b", 0),
    ("$v_y$", "m/s", 1, "base_lin_vel_b", 1),
)


# ----------------------------------------------------------------------------- helpers
def _new_figure(width: float, height: float, dpi: int = 120):
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _style_axes(ax) -> None:
    """The paper's clean look: no top/right spines, light grid behind the data."""
    ax.spines["top"].set_visible(False)
    ax.spines["right"].set_visible(False)
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_axisbelow(True)
    ax.tick_params(labelsize=8)


def save_figure(fig, path: str | Path, dpi: int | None = None) -> Path:
    """Write ``fig`` atomically to ``path`` (format from the suffix, PNG by default) and return the path."""
    final = Path(path)
    fmt = final.suffix.lstrip(".").lower() or "png"
    with atomic_path(final) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi or fig.dpi)
    return final


def _check_episode(rollout: Rollout, episode: int) -> None:
    if not 0 <= episode < rollout.num_episodes:
        raise IndexError(f"rollout has {rollout.num_episodes} episodes; episode {episode} does not exist")


def alive_masked(values: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """``values`` (T, ...) as float with the steps where ``alive`` (T,) is False set to NaN (gaps when plotted)."""
    out = np.array(values, dtype=float, copy=True)
    out[~np.asarray(alive, dtype=bool)] = np.nan
    return out


def fall_time(rollout: Rollout, episode: int) -> float | None:
    """Time of the first step episode ``episode`` was not alive, None when it survived."""
    dead = ~np.asarray(rollout.alive[:, episode], dtype=bool)
    return float(rollout.time[int(np.argmax(dead))]) if dead.any() else None


def stance_intervals(contact: np.ndarray, time: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """Stance bars of one foot: ``(start, duration)`` in seconds of each run of True in ``contact`` (T,)."""
    c = np.concatenate([[False], np.asarray(contact, dtype=bool), [False]])
    edges = np.flatnonzero(c[1:] != c[:-1])
    starts, ends = edges[0::2], edges[1::2]
    t = np.asarray(time, dtype=float)
    # a run ending at the last step lasts one step past it
    t_end = np.concatenate([t, [t[-1] + dt]]) if len(t) else np.array([0.0])
    return [(float(t[s]), float(t_end[e] - t[s])) for s, e in zip(starts, ends)]


def joint_index(name: str, joint_names: Sequence[str] | None = None) -> int:
    """Canonical index of a joint given as ``"FR_calf"`` (leg_part) or as a robot's own joint name."""
    if joint_names is not None and name in joint_names:
        return list(joint_names).index(name)
    leg, _, part = name.partition("_")
    if leg in LEG_NAMES and part in PART_NAMES:
        return 3 * LEG_NAMES.index(leg) + PART_NAMES.index(part)
    raise ValueError(f"unknown joint {name!r}: use '<leg>_<part>' with leg in {LEG_NAMES}, part in {PART_NAMES}"
                     + (f", or one of {tuple(joint_names)}" if joint_names is not None else ""))


def _title(rollout: Rollout, episode: int, what: str) -> str:
    bits = [str(rollout.meta[k]) for k in ("gait", "simulator", "policy") if rollout.meta.get(k)]
    return f"{what}: " + ", ".join(bits + [f"episode {episode}"])


def _mark_fall(ax, t_fall: float | None) -> None:
    if t_fall is not None:
        ax.axvline(t_fall, color="#B00000", linestyle=":", linewidth=1.0, label="fall")


# ----------------------------------------------------------------------------- command tracking
def figure_command_tracking(rollout: Rollout, episode: int = 0):
    """Three stacked panels, yaw rate / vx / vy: command (gray, dashed) and measured body-frame velocity (colour).

    The command is in the heading frame and the measured velocities in the
    body frame, as in legged-gym style tracking rewards; on flat ground the
    two differ only by the small roll/pitch of the trunk.
    """
    _check_episode(rollout, episode)
    t = np.asarray(rollout.time, dtype=float)
    alive = np.asarray(rollout.alive[:, episode], dtype=bool)
    t_fall = fall_time(rollout, episode)
    fig = _new_figure(7.0, 5.6)
    axes = fig.subplots(len(COMMAND_CHANNELS), 1, sharex=True)
    for ax, (label, unit, cmd_col, arr, col) in zip(axes, COMMAND_CHANNELS):
        cmd = np.asarray(rollout.command[:, episode, cmd_col], dtype=float)
        meas = alive_masked(getattr(rollout, arr)[:, episode, col], alive)
        ax.plot(t, cmd, color=REFERENCE_COLOR, linestyle="--", linewidth=1.4, label="command")
        ax.plot(t, meas, color=MEASURED_COLOR, linewidth=1.1, label="measured")
        _mark_fall(ax, t_fall)
        ax.set_ylabel(f"{label} ({unit})", fontsize=9)
        _style_axes(ax)
    # legends sit above the axes so they never hide data
    axes[0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False, ncol=3)
    axes[-1].set_xlabel("time (s)", fontsize=9)
    axes[-1].set_xlim(t[0], t[-1] if len(t) > 1 else t[0] + rollout.policy_dt)
    fig.suptitle(_title(rollout, episode, "Command tracking"), fontsize=10)
    fig.tight_layout()
    return fig


def plot_command_tracking(rollout: Rollout, path: str | Path, episode: int = 0) -> Path:
    """Write :func:`figure_command_tracking` to ``path``; returns the path."""
    return save_figure(figure_command_tracking(rollout, episode), path)


# ----------------------------------------------------------------------------- gait phase
def _window(rollout: Rollout, seconds: float | None, start: float) -> np.ndarray:
    t = np.asarray(rollout.time, dtype=float)
    keep = t >= t[0] + start
    if seconds is not None:
        if seconds <= 0:
            raise ValueError(f"seconds must be positive, got {seconds}")
        keep &= t < t[0] + start + seconds
    if not keep.any():
        raise ValueError(f"no rollout step in the window start={start} s, seconds={seconds} "
                         f"(rollout spans {t[0]:.3f}..{t[-1]:.3f} s)")
    return keep


def _draw_gait_phase(ax, rollout: Rollout, episode: int, keep: np.ndarray) -> list[list[tuple[float, float]]]:
    """Stance bars FR, FL, RR, RL top to bottom on ``ax``; returns the bars per foot (what was drawn)."""
    t = np.asarray(rollout.time, dtype=float)[keep]
    alive = np.asarray(rollout.alive[:, episode], dtype=bool)[keep]
    contact = np.asarray(rollout.foot_contact[:, episode, :], dtype=bool)[keep] & alive[:, None]
    dt = rollout.policy_dt
    bars_per_foot = []
    for row, foot in enumerate(LEG_NAMES):
        bars = stance_intervals(contact[:, row], t, dt)
        bars_per_foot.append(bars)
        ax.broken_barh(bars, (3 - row - 0.38, 0.76), facecolors=FOOT_COLORS[row], edgecolors="none")
    ax.set_yticks([3, 2, 1, 0])
    ax.set_yticklabels(list(LEG_NAMES), fontsize=8)
    ax.set_ylim(-0.6, 3.6)
    ax.set_xlim(t[0], t[-1] + dt)
    ax.spines["top"].set_visible(False)
    ax.spines["right"].set_visible(False)
    ax.tick_params(labelsize=8)
    if not alive.all():
        ax.axvspan(t[int(np.argmax(~alive))], t[-1] + dt, color="0.85", zorder=0, label="fallen")
    return bars_per_foot


def figure_gait_phase(rollout: Rollout, episode: int = 0, seconds: float | None = None, start: float = 0.0):
    """Contact diagram: a coloured bar while each foot (FR, FL, RR, RL) is in stance, over ``[start, start+seconds)``."""
    _check_episode(rollout, episode)
    keep = _window(rollout, seconds, start)
    fig = _new_figure(7.0, 2.0)
    ax = fig.add_subplot(1, 1, 1)
    _draw_gait_phase(ax, rollout, episode, keep)
    ax.set_xlabel("time (s)", fontsize=9)
    ax.set_title(_title(rollout, episode, "Gait phase (bars: stance)"), fontsize=10)
    fig.tight_layout()
    return fig


def plot_gait_phase(rollout: Rollout, path: str | Path, episode: int = 0, seconds: float | None = None,
                    start: float = 0.0) -> Path:
    """Write :func:`figure_gait_phase` to ``path``; returns the path."""
    return save_figure(figure_gait_phase(rollout, episode, seconds, start), path)


def figure_gait_phase_grid(rollouts_by_gait: Mapping[str, Rollout], episode: int = 0, seconds: float | None = 2.0,
                           start: float = 0.0):
    """One gait phase diagram per gait, stacked in the order given, sharing the time axis."""
    if not rollouts_by_gait:
        raise ValueError("figure_gait_phase_grid: no rollouts given")
    fig = _new_figure(7.0, 1.0 + 1.35 * len(rollouts_by_gait))
    axes = np.atleast_1d(fig.subplots(len(rollouts_by_gait), 1, sharex=True, squeeze=False)[:, 0])
    for ax, (gait, rollout) in zip(axes, rollouts_by_gait.items()):
        _check_episode(rollout, episode)
        _draw_gait_phase(ax, rollout, episode, _window(rollout, seconds, start))
        ax.set_ylabel(gait, fontsize=9, rotation=0, ha="right", va="center", labelpad=18)
    axes[-1].set_xlabel("time (s)", fontsize=9)
    axes[0].set_title("Gait phase per gait (bars: stance)", fontsize=10)
    fig.tight_layout()
    return fig


def plot_gait_phase_grid(rollouts_by_gait: Mapping[str, Rollout], path: str | Path, episode: int = 0,
                         seconds: float | None = 2.0, start: float = 0.0) -> Path:
    """Write :func:`figure_gait_phase_grid` to ``path``; returns the path."""
    return save_figure(figure_gait_phase_grid(rollouts_by_gait, episode, seconds, start), path)


# ----------------------------------------------------------------------------- joint traces
def _torque_limits(rollout: Rollout, idx: list[int], torque_limit: Any, robot: str | None) -> np.ndarray:
    if torque_limit is not None:
        lim = np.asarray(torque_limit, dtype=float).reshape(-1)
        if lim.size == 1:
            return np.full(len(idx), float(lim[0]))
        if lim.size != 12:
            raise ValueError(f"torque_limit must be a scalar or 12 values, got {lim.size}")
        return lim[idx]
    name = robot or rollout.meta.get("robot")
    if not name:
        raise ValueError("plot_joint_traces: the rollout's meta has no 'robot'; pass robot= or torque_limit=")

    return np.asarray(get_robot(name).torque_limit, dtype=float)[idx]


def figure_joint_traces(rollout: Rollout, joints: Sequence[str] = ("FR_calf", "FL_calf", "RR_calf", "RL_calf"),
                        episode: int = 0, torque_limit: Any = None, robot: str | None = None):
    """Joint angle (top) and applied torque (bottom) of ``joints``; the torque limits as gray dashed lines.

    ``torque_limit``: a scalar or 12 values (N m); by default the robot's
    (``robot=`` or ``rollout.meta["robot"]``) ``torque_limit``.
    """
    _check_episode(rollout, episode)
    idx = [joint_index(j) for j in joints]
    limits = _torque_limits(rollout, idx, torque_limit, robot)
    t = np.asarray(rollout.time, dtype=float)
    alive = np.asarray(rollout.alive[:, episode], dtype=bool)
    t_fall = fall_time(rollout, episode)
    fig = _new_figure(7.0, 4.6)
    ax_q, ax_tau = fig.subplots(2, 1, sharex=True)
    for k, (name, j) in enumerate(zip(joints, idx)):
        color = FOOT_COLORS[j // 3] if len(set(i // 3 for i in idx)) == len(idx) else f"C{k}"
        ax_q.plot(t, alive_masked(rollout.joint_pos[:, episode, j], alive), color=color, linewidth=1.1, label=name)
        ax_tau.plot(t, alive_masked(rollout.joint_torque[:, episode, j], alive), color=color, linewidth=1.1,
                    label=name)
    # one dashed pair per distinct limit (all calves of a robot share one)
    for k, lim in enumerate(sorted(set(np.round(limits, 6)))):
        label = "torque limit" if k == 0 else None
        ax_tau.axhline(lim, color=REFERENCE_COLOR, linestyle="--", linewidth=1.2, label=label)
        ax_tau.axhline(-lim, color=REFERENCE_COLOR, linestyle="--", linewidth=1.2)
    for ax in (ax_q, ax_tau):
        _mark_fall(ax, t_fall)
        _style_axes(ax)
    ax_q.set_ylabel("joint angle (rad)", fontsize=9)
    ax_tau.set_ylabel("torque (N m)", fontsize=9)
    ax_tau.set_xlabel("time (s)", fontsize=9)
    ax_q.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False, ncol=len(joints) + 1)
    # the torque panel's lines share the colours above; only the limit needs a key
    limit_handles = [ln for ln in ax_tau.get_lines() if ln.get_label() == "torque limit"]
    ax_tau.legend(handles=limit_handles, loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    fig.suptitle(_title(rollout, episode, "Joint traces"), fontsize=10)
    fig.tight_layout()
    return fig


def plot_joint_traces(rollout: Rollout, path: str | Path,
                      joints: Sequence[str] = ("FR_calf", "FL_calf", "RR_calf", "RL_calf"), episode: int = 0,
                      torque_limit: Any = None, robot: str | None = None) -> Path:
    """Write :func:`figure_joint_traces` to ``path``; returns the path."""
    return save_figure(figure_joint_traces(rollout, joints, episode, torque_limit, robot), path)


# ----------------------------------------------------------------------------- learning curves
ITERATION_KEYS = ("iteration", "iter", "step", "epoch")
#: (panel title, predicate on the lower-cased column name), first match wins
LEARNING_CURVE_PANELS = (
    ("style reward", lambda n: "style" in n),
    ("discriminator", lambda n: "disc" in n or "grad_pen" in n),
    ("losses", lambda n: "loss" in n),
    ("rewards", lambda n: True),
)


def _history_columns(history: Any) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(iterations, {name: values}) from a dict of lists or a pandas DataFrame."""
    if isinstance(history, pd.DataFrame):
        cols = {str(c): history[c].to_numpy(dtype=float) for c in history.columns}
        index = history.index.to_numpy(dtype=float)
    elif isinstance(history, Mapping):
        cols = {str(k): np.asarray(v, dtype=float).reshape(-1) for k, v in history.items()}
        index = None
    else:
        raise TypeError(f"learning curves: expected a dict of lists or a pandas DataFrame, got {type(history).__name__}")
    it_key = next((k for k in cols if k.lower() in ITERATION_KEYS), None)
    iters = cols.pop(it_key) if it_key is not None else index
    if not cols:
        raise ValueError("learning curves: the history has no metric column")
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) != 1:
        raise ValueError(f"learning curves: columns of different lengths {lengths}")
    n = next(iter(lengths.values()))
    if iters is None:
        iters = np.arange(n, dtype=float)
    if len(iters) != n:
        raise ValueError(f"learning curves: {len(iters)} iterations for {n} values")
    return np.asarray(iters, dtype=float), cols


def group_learning_curves(names: Sequence[str],
                          panels: Mapping[str, Sequence[str]] | None = None) -> dict[str, list[str]]:
    """Panel title -> column names. ``panels`` given: used as is (unknown names raise); else by name
    (``style`` -> style reward, ``disc``/``grad_pen`` -> discriminator, ``loss`` -> losses, the rest rewards)."""
    if panels is not None:
        unknown = sorted({c for cs in panels.values() for c in cs} - set(names))
        if unknown:
            raise ValueError(f"learning curves: panels name columns not in the history: {unknown}")
        return {title: list(cs) for title, cs in panels.items() if cs}
    groups: dict[str, list[str]] = {title: [] for title, _ in LEARNING_CURVE_PANELS}
    for name in names:
        title = next(t for t, pred in LEARNING_CURVE_PANELS if pred(name.lower()))
        groups[title].append(name)
    order = ("rewards", "style reward", "discriminator", "losses")
    return {t: groups[t] for t in order if groups[t]}


def figure_learning_curves(history: Any, panels: Mapping[str, Sequence[str]] | None = None,
                           title: str = "AMP training"):
    """Training curves against iteration, one panel per group (:func:`group_learning_curves`)."""
    iters, cols = _history_columns(history)
    groups = group_learning_curves(list(cols), panels)
    fig = _new_figure(7.0, 1.0 + 1.7 * len(groups))
    axes = np.atleast_1d(fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0])
    for ax, (panel, names) in zip(axes, groups.items()):
        for k, name in enumerate(names):
            ax.plot(iters, cols[name], color=f"C{k}", linewidth=1.1, label=name)
        ax.set_ylabel(panel, fontsize=9)
        ax.legend(loc="best", fontsize=7, frameon=False)
        _style_axes(ax)
    axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))  # iterations are whole numbers
    axes[-1].set_xlabel("iteration", fontsize=9)
    axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_learning_curves(history: Any, path: str | Path, panels: Mapping[str, Sequence[str]] | None = None,
                         title: str = "AMP training") -> Path:
    """Write :func:`figure_learning_curves` to ``path``; returns the path."""
    return save_figure(figure_learning_curves(history, panels, title), path)


# ----------------------------------------------------------------------------- speed tracking per arm
#: One colour per data arm (colour-blind safe), in the vocabulary's order.
ARM_COLORS = {"mocap": "#0072B2", "generated": "#D55E00", "timescaled": "#009E73", "lerp": "#CC79A7"}


def figure_speed_tracking(rows: Sequence[Mapping[str, Any]], simulator: str, tolerance: float | None = None):
    """Achieved mean vx (living settled steps) against the commanded vx: one panel per gait, one
    line per arm (seeds averaged), the identity in gray and, with ``tolerance``, its band.

    ``rows``: :func:`quadgen.evaluation.targets.per_command_rows` (``gait, arm, simulator,
    command_vx, mean_vx``)."""
    mine = [r for r in rows if r["simulator"] == simulator and r.get("mean_vx") is not None]
    gaits = [g for g in GAITS if any(r["gait"] == g for r in mine)]
    if not gaits:
        raise ValueError(f"figure_speed_tracking: no tracking rows for simulator {simulator!r}")
    fig = _new_figure(3.0 * len(gaits), 3.0)
    axes = np.atleast_1d(fig.subplots(1, len(gaits), squeeze=False)[0])
    for ax, gait in zip(axes, gaits):
        cmds = sorted({r["command_vx"] for r in mine if r["gait"] == gait})
        lo, hi = min(cmds), max(cmds)
        pad = 0.1 * max(hi - lo, 0.2)
        line = np.array([lo - pad, hi + pad])
        if tolerance:
            ax.fill_between(line, line - tolerance, line + tolerance, color="0.92", linewidth=0)
        ax.plot(line, line, color=REFERENCE_COLOR, linestyle="--", linewidth=1.0)
        for arm in ARMS:
            pts = [r for r in mine if r["gait"] == gait and r["arm"] == arm]
            if not pts:
                continue
            xs = sorted({r["command_vx"] for r in pts})
            ys = [float(np.mean([r["mean_vx"] for r in pts if r["command_vx"] == x])) for x in xs]
            ax.plot(xs, ys, marker="o", markersize=3.5, linewidth=1.2, color=ARM_COLORS.get(arm), label=arm)
        ax.set_title(gait, fontsize=9)
        ax.set_xlabel("commanded $v_x$ (m/s)", fontsize=8)
        _style_axes(ax)
    axes[0].set_ylabel("achieved mean $v_x$ (m/s)", fontsize=8)
    axes[-1].legend(fontsize=7, frameon=False, loc="upper left")
    fig.suptitle(f"Speed tracking per data arm ({simulator})", fontsize=10)
    fig.tight_layout()
    return fig


def plot_speed_tracking(rows: Sequence[Mapping[str, Any]], path: str | Path, simulator: str,
                        tolerance: float | None = None) -> Path:
    """Write :func:`figure_speed_tracking` to ``path``; returns the path."""
    return save_figure(figure_speed_tracking(rows, simulator, tolerance), path)
