"""The AMP report built from evaluation results by plain functions: no Prefect flow, no MLflow store.

The rollout the figures read is a real MuJoCo one (a zero-action policy, 1 s); the per-command and
claim numbers are hand-made, as in tests/evaluation/test_targets.py, so every target's outcome is known.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import pytest
import torch

from quadgen.evaluation.amp_report import AmpReportInputs, amp_tables, build_amp_report
from quadgen.evaluation.policy import evaluate_policy
from quadgen.evaluation.sweep import SweepConfig
from quadgen.evaluation.targets import AmpTargets
from quadgen.metrics.locomotion import pattern_from_values
from quadgen.sim.config import EnvConfig
from quadgen.stages.evaluation import comparison_rows
from tests.evaluation.test_targets import result


@pytest.fixture(scope="module")
def rollout_dir(tmp_path_factory):
    sweep = SweepConfig(axes=("vx",), vx_points=2, episodes_per_command=1, seconds=1.0, settle_s=0.2, max_envs=2)
    reference = pattern_from_values([0.5] * 4, [0.0, 0.5, 0.5, 0.0])
    _, rollout = evaluate_policy(lambda obs: torch.zeros(obs.shape[0], 12), "trotting", "mujoco",
                                 EnvConfig(num_threads=1), sweep, reference)
    out = tmp_path_factory.mktemp("evaluation")
    rollout.save(out / "rollout.npz")
    return out


def evaluation_results(rollout_dir):
    # generated tracks within 0.1 m/s everywhere; mocap misses the fastest command by 0.4 m/s
    # in mujoco three seeds per arm, generated tracking clearly better; in pybullet one seed per arm
    rows = [result("trotting", "generated", "mujoco", (0.55 + d, 1.02, 1.45), seed=s)
            for s, d in enumerate((0.0, 0.01, -0.01))]
    rows += [result("trotting", "mocap", "mujoco", (0.5, 1.0, 1.1 + d), seed=s) for s, d in enumerate((0.0, 0.02, -0.02))]
    rows += [result("trotting", "generated", "pybullet", (0.4, 0.8, 1.0), thresholds=(1.5, 0.2, 12.0)),
             result("trotting", "mocap", "pybullet", (0.4, 0.7, 0.9), thresholds=(0.5, 0.4, 8.0))]
    for i, r in enumerate(rows):
        r.update(dir=str(rollout_dir), mlflow_run_id=f"run-{i}")
        r["metrics"].update(fall_rate=0.0, track_rmse_vx=r["metrics"]["claims_track_rmse_vx"])
    return rows


def test_the_amp_report_is_built_without_prefect_or_mlflow(rollout_dir, a1_dataset, tmp_path):
    results = evaluation_results(rollout_dir)
    targets = AmpTargets()
    inputs = AmpReportInputs(profile="smoke", targets=targets, comparison_rows=comparison_rows(results),
                             manifest=a1_dataset.manifest(), provenance={"git_commit": "0123abcd"}, policies={},
                             generated_dir=None, robot="aliengo")
    report, tables = build_amp_report(results, inputs, tmp_path / "figures", tmp_path / "amp")

    again = amp_tables(results, targets)
    # NaN != NaN: compare the claim rows as their JSON text (a NaN prints as NaN in both)
    assert json.dumps(tables.claims) == json.dumps(again.claims)
    assert dataclasses.replace(tables, claims=[]) == dataclasses.replace(again, claims=[])
    speed = {(r["arm"], r["simulator"]): r for r in tables.targets if r["target"] == "worst per-command vx RMSE (m/s)"}
    assert speed[("generated", "mujoco")]["met"] is True and speed[("mocap", "mujoco")]["met"] is False
    met, known = tables.targets_met
    assert known == sum(r["met"] is not None for r in tables.targets) and 0 < met < known

    text = report.markdown.read_text()
    assert "mocap vs generated vs time-scaled mocap (smoke profile)" in text
    for heading in ("decided over policy seeds", "Targets per policy", "Targets met per arm", "Per-command tracking",
                    "Stability thresholds", "Compute"):
        assert heading in text, heading
    assert "Table I" not in text.split("\n## ", 1)[-1].split("\n")[0]
    names = ("claims", "over_seeds", "targets", "verdicts", "per_command", "stability", "compute")
    assert set(report.tables) >= set(names)
    for name in names:
        assert (report.out_dir / f"{name}.csv").is_file(), name
    names = {p.name for p in (report.out_dir / "figures").iterdir()}
    assert {"speed_tracking_mujoco.png", "speed_tracking_pybullet.png", "tracking_trotting_mujoco.png",
            "claim_intervals.png"} <= names
    # the verdicts come from intervals over seeds: three seeds a side decide tracking in mujoco; one seed a
    # side (pybullet) is never a point verdict, however large the gap
    verdict = {(r["simulator"], r["claim"]): r for r in tables.claims}
    assert verdict[("mujoco", "claims_track_rmse_vx")]["verdict"] == "generated better"
    assert verdict[("mujoco", "claims_track_rmse_vx")]["ci_hi"] < 0 < verdict[("mujoco", "claims_track_rmse_vx")]["mde"]
    assert verdict[("mujoco", "claims_push_threshold")]["verdict"] == "no detectable difference"  # equal values
    assert all(r["verdict"].startswith("untested") for (sim, _), r in verdict.items() if sim == "pybullet")
    over = {(r["arm"], r["simulator"], r["quantity"]): r for r in tables.over_seeds}
    fast = over[("mocap", "mujoco", "vx RMSE at 1.5 m/s")]  # seeds miss 1.5 m/s by 0.4, 0.38, 0.42
    assert fast["seeds"] == 3 and fast["mean"] == pytest.approx(0.4) and fast["lo"] < 0.38 and fast["hi"] > 0.42
    one = over[("mocap", "pybullet", "largest push survived (m/s)")]
    assert (one["seeds"], one["mean"], one["lo"]) == (1, 0.5, None)
    # 6 policies (3 seeds of 2 arms; pybullet evaluates seed 0 of each again) of 600 s, 8 evaluations of 60 s
    assert "compute: 6 policies, training wall time 1.00 h" in text.lower() and "8 evaluations, 0.13 h" in text


def test_the_report_module_loads_neither_prefect_nor_mlflow():
    code = ("import sys, quadgen.evaluation.amp_report; "
            "print(sorted(m for m in ('prefect', 'mlflow') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip() == "[]", out.stderr


def test_the_expert_table_gives_each_arms_gate_figures_once(rollout_dir):
    from quadgen.evaluation.amp_report import expert_rows

    results = evaluation_results(rollout_dir)
    gate = {"mocap_passed": 4, "mocap_left_out": ["limp_tripod~mirror[0:49]"], "added_candidates": 28,
            "added_passed": 23, "added_left_out": [f"c{i}" for i in range(5)]}
    for r in results:
        r["expert"] = {"clips": 27, "seconds": 30.5, "gate": gate} if r["arm"] == "generated" else {"clips": 4,
                                                                                                    "seconds": 11.9}
    rows = {(r["gait"], r["arm"]): r for r in expert_rows(results)}
    assert len(rows) == 2  # seeds and simulators share one row per gait and arm
    generated, mocap = rows[("trotting", "generated")], rows[("trotting", "mocap")]
    assert (generated["added_clips_passed"], generated["added_clips_candidates"], generated["added_clips_left_out"]) == (
        23, 28, 5)
    assert generated["mocap_clips_left_out"] == "limp_tripod~mirror[0:49]" and generated["expert_seconds"] == 30.5
    assert mocap["expert_clips"] == 4 and mocap["added_clips_passed"] is None  # a policy from before the gate figures


def test_a_report_of_one_arm_says_it_compares_nothing(rollout_dir, a1_dataset, tmp_path):
    """A unit of the seed grid (one arm trained so far) still gets its report; the claims table says why it
    holds no verdict instead of failing on an empty table."""
    results = [r for r in evaluation_results(rollout_dir) if r["arm"] == "mocap"]
    inputs = AmpReportInputs(profile="cpu", targets=AmpTargets(), comparison_rows=comparison_rows(results),
                             manifest=a1_dataset.manifest(), provenance={"git_commit": "0123abcd"}, policies={},
                             generated_dir=None, robot="aliengo")
    report, tables = build_amp_report(results, inputs, tmp_path / "figures", tmp_path / "amp")
    assert tables.claims == []
    assert "no comparison" in report.markdown.read_text() and "## Targets per policy" in report.markdown.read_text()
