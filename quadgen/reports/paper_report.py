"""The paper's results, regenerated: figures from the evaluation rollouts and the report's inputs.

:func:`make_figures` draws, from the evaluation outputs of one profile:

* per gait and simulator, command tracking (yaw rate, vx, vy against the
  command) of the ``generated``-arm policy, in the episode with the fastest
  forward command (the paper's Fig. of AMP command tracking);
* per simulator, the gait phase (contact) diagram of every gait;
* per gait, calf joint angles and torques in MuJoCo (the paper shows them for
  gallop and tripod on the real robot);
* per policy, the AMP learning curves;
* filmstrips of a generated in-between motion and of a policy rollout.

:func:`report_inputs` gathers Table I, the AMP comparison, those figures, the
data manifest and the provenance into :class:`~quadgen.reports.report.ReportInputs`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from quadgen.data.formats import read_clip
from quadgen.metrics.rollout import Rollout
from quadgen.reports import figures as fig
from quadgen.reports.filmstrip import filmstrip_from_clip, filmstrip_from_rollout
from quadgen.reports.report import ReportFigure, ReportInputs
from quadgen.vocabulary import ARMS, GAITS

PREFERRED_ARM = "generated"


def _pick(results: Sequence[dict[str, Any]], gait: str, sim: str) -> dict[str, Any] | None:
    """The evaluation shown in the per-gait figures: the generated arm, lowest seed (else mocap)."""
    cands = [r for r in results if r["gait"] == gait and r["simulator"] == sim]
    cands.sort(key=lambda r: (r["arm"] != PREFERRED_ARM, r["seed"]))
    return cands[0] if cands else None


def fastest_episode(rollout: Rollout) -> int:
    return int(np.argmax(rollout.command[0, :, 0]))


def make_figures(results: Sequence[dict[str, Any]], out_dir: str | Path, generated_dir: str | None = None,
                 policy_dirs: dict[str, str] | None = None, filmstrip_gaits: Sequence[str] = ("trotting",),
                 filmstrip_method: str = "auto", robot: str = "aliengo", log=print) -> list[ReportFigure]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[ReportFigure] = []
    gaits = sorted({r["gait"] for r in results}, key=GAITS.index)
    sims = sorted({r["simulator"] for r in results})
    rollouts: dict[tuple[str, str], tuple[dict[str, Any], Rollout]] = {}
    for gait in gaits:
        for sim in sims:
            r = _pick(results, gait, sim)
            if r is not None:
                rollouts[(gait, sim)] = (r, Rollout.load(Path(r["dir"]) / "rollout.npz"))
    for (gait, sim), (r, ro) in rollouts.items():
        ep = fastest_episode(ro)
        cmd = ro.command[0, ep]
        who = f"{gait}, {r['arm']} arm, seed {r['seed']}, {sim}"
        figures.append(ReportFigure(fig.plot_command_tracking(ro, out / f"tracking_{gait}_{sim}.png", episode=ep),
                                    f"Command tracking ({who}): command vx {cmd[0]:.2f} m/s, vy {cmd[1]:.2f} m/s, "
                                    f"yaw rate {cmd[2]:.2f} rad/s, in gray."))
        if sim == "mujoco":
            figures.append(ReportFigure(fig.plot_joint_traces(ro, out / f"calf_{gait}_{sim}.png", episode=ep),
                                        f"Calf joint angles and torques ({who}); dashed: torque limit."))
    for sim in sims:
        by_gait = {g: ro for (g, s), (_, ro) in rollouts.items() if s == sim}
        if by_gait:
            first = {g: ro.episode(fastest_episode(ro)) for g, ro in by_gait.items()}
            figures.append(ReportFigure(fig.plot_gait_phase_grid(first, out / f"gait_phase_{sim}.png"),
                                        f"Gait phase (stance bars FR, FL, RR, RL) of each gait's policy in {sim}."))
    for name, pdir in sorted((policy_dirs or {}).items()):
        hist_path = Path(pdir) / "history.json"
        if not hist_path.exists():
            continue
        history = _history_table(json.loads(hist_path.read_text()))
        if history:
            figures.append(ReportFigure(fig.plot_learning_curves(history, out / f"learning_{name}.png",
                                                                 title=f"AMP training: {name}"),
                                        f"Learning curves of the {name} policy."))
    for gait in filmstrip_gaits:
        clip = _first_generated_clip(generated_dir, gait, robot)
        if clip is not None:
            res = filmstrip_from_clip(clip, out / f"filmstrip_generated_{gait}.png", method=filmstrip_method,
                                      title=f"Generated in-between motion ({gait})")
            figures.append(ReportFigure(res.path, f"A generated {gait} in-between clip ({res.method} rendering)."))
            if res.fallback_reason:
                log(f"[report] filmstrip fell back to {res.method}: {res.fallback_reason}")
        if (gait, "mujoco") in rollouts:
            r, ro = rollouts[(gait, "mujoco")]
            res = filmstrip_from_rollout(ro, out / f"filmstrip_policy_{gait}.png", episode=fastest_episode(ro),
                                         method=filmstrip_method, title=f"Policy rollout ({gait}, {r['arm']} arm)")
            figures.append(ReportFigure(res.path, f"A {gait} policy rollout in MuJoCo ({res.method} rendering)."))
    return figures


def _history_table(history: dict[str, list[list[float]]]) -> dict[str, list[float]]:
    """``{tag: [[it, value], ...]}`` -> columns ``iteration`` + the tags worth plotting."""
    keep = [t for t in history if t.startswith(("Loss/amp_", "Train/mean_reward", "Train/mean_episode_length",
                                                 "reward/task", "reward/regularization"))
            and not t.endswith("/time")]
    if not keep:
        return {}
    its = sorted({int(s) for t in keep for s, _ in history[t]})
    table: dict[str, list[float]] = {"iteration": [float(i) for i in its]}
    for t in keep:
        values = {int(s): float(v) for s, v in history[t]}
        table[t] = [values.get(i, float("nan")) for i in its]
    return table


def _first_generated_clip(generated_dir: str | None, gait: str, robot: str):
    if not generated_dir:
        return None

    files = sorted((Path(generated_dir) / gait).glob("*.json"))
    return read_clip(files[0], robot=robot) if files else None


def report_inputs(profile: str, table1: dict[str, Any] | None, comparison_rows: list[dict[str, Any]],
                  figures: Sequence[ReportFigure], manifest: dict[str, Any] | None, provenance: dict[str, Any],
                  notes: Sequence[str], mlflow_ui_url: str | None = None,
                  evaluations: Sequence[dict[str, Any]] = ()) -> ReportInputs:
    """``evaluations``: the evaluation results (gait, arm, seed, simulator, mlflow_run_id) the AMP table links."""
    keys = ("gait", "simulator", "metric", "unit", *ARMS, *(f"{a}_std" for a in ARMS), *(f"{a}_seeds" for a in ARMS),
            "higher_is_better")
    rows = [{k: r[k] for k in keys if k in r} for r in comparison_rows]
    runs = [{k: e.get(k) for k in ("gait", "arm", "seed", "simulator", "mlflow_run_id")} for e in evaluations]
    return ReportInputs(profile=profile, table1=table1, amp_comparison=rows, figures=list(figures),
                        manifest=manifest, provenance=provenance, notes=list(notes),
                        title=f"quadgen report: in-between motion generation and AMP ({profile} profile)",
                        mlflow_ui_url=mlflow_ui_url, amp_evaluations=runs)


#: Caveats every report states (the numbers come from the run; these say how to read them).
STANDING_NOTES = (
    "Policies are trained in MuJoCo (the paper used Isaac Gym) and evaluated in MuJoCo and PyBullet with the same "
    "URDF, PD law, gains and observation code; a policy that walks in one and falls in the other is reported as is.",
    "Table I's L2 is the mean per-link distance in metres of our forward kinematics, not RSMT's normalised L2P; "
    "the paper's numbers are printed beside ours only as a labelled reference.",
    "Tripod training data is mostly synthetic (the mocap has one 50-frame real tripod clip); see the data manifest.",
)
