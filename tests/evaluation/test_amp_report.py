"""The AMP report built from evaluation results by plain functions: no Prefect flow, no MLflow store.

The rollout the figures read is a real MuJoCo one (a zero-action policy, 1 s); the per-command and
claim numbers are hand-made, as in tests/evaluation/test_targets.py, so every target's outcome is known.
"""

from __future__ import annotations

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
    rows = [result("trotting", "generated", "mujoco", (0.55, 1.02, 1.45)),
            result("trotting", "mocap", "mujoco", (0.5, 1.0, 1.1)),
            result("trotting", "generated", "pybullet", (0.4, 0.8, 1.0), survival=(0.9, 1.0, 1.0)),
            result("trotting", "mocap", "pybullet", (0.4, 0.7, 0.9), survival=(0.5, 1.0, 1.0))]
    for i, r in enumerate(rows):
        r.update(dir=str(rollout_dir), mlflow_run_id=f"run-{i}")
        r["metrics"].update(fall_rate=0.0, track_rmse_vx=r["metrics"]["claims_track_rmse_vx_all"])
    return rows


def test_the_amp_report_is_built_without_prefect_or_mlflow(rollout_dir, a1_dataset, tmp_path):
    results = evaluation_results(rollout_dir)
    targets = AmpTargets()
    inputs = AmpReportInputs(profile="smoke", targets=targets, comparison_rows=comparison_rows(results),
                             manifest=a1_dataset.manifest(), provenance={"git_commit": "0123abcd"}, policies={},
                             generated_dir=None, robot="aliengo")
    report, tables = build_amp_report(results, inputs, tmp_path / "figures", tmp_path / "amp")

    assert tables == amp_tables(results, targets)
    speed = {(r["arm"], r["simulator"]): r for r in tables.targets if r["target"] == "worst |mean vx - command| (m/s)"}
    assert speed[("generated", "mujoco")]["met"] is True and speed[("mocap", "mujoco")]["met"] is False
    met, known = tables.targets_met
    assert known == sum(r["met"] is not None for r in tables.targets) and 0 < met < known

    text = report.markdown.read_text()
    assert "mocap vs generated vs time-scaled mocap (smoke profile)" in text
    for heading in ("Targets per policy", "Which arm is better", "Per-command tracking", "Perturbations"):
        assert heading in text, heading
    assert "Table I" not in text.split("\n## ", 1)[-1].split("\n")[0]
    assert set(report.tables) >= {"targets", "verdicts", "per_command", "stability"}
    for name in ("targets", "verdicts", "per_command", "stability"):
        assert (report.out_dir / f"{name}.csv").is_file(), name
    names = {p.name for p in (report.out_dir / "figures").iterdir()}
    assert {"speed_tracking_mujoco.png", "speed_tracking_pybullet.png", "tracking_trotting_mujoco.png"} <= names


def test_the_report_module_loads_neither_prefect_nor_mlflow():
    code = ("import sys, quadgen.evaluation.amp_report; "
            "print(sorted(m for m in ('prefect', 'mlflow') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip() == "[]", out.stderr
