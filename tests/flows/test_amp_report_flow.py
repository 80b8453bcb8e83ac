"""``quadgen report amp``: the AMP experiment's own report from the smoke paper run's policies."""

import csv
import json
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from quadgen.stages.locate import NotFound, latest_policies

pytestmark = pytest.mark.e2e


@pytest.fixture(scope="module")
def amp_reports(paper_run):
    from flows.amp_report import amp_report_flow

    cfg, first, _, _ = paper_run
    latest = amp_report_flow(cfg, policies="latest")
    trained = amp_report_flow(cfg)  # every policy and evaluation cached by the paper run
    return cfg, first, latest, trained


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_latest_finds_the_paper_runs_policies_and_names_what_is_missing(paper_run):
    cfg, first, _, _ = paper_run
    assert {k: str(v) for k, v in latest_policies(cfg).items()} == first.policies
    more = cfg.model_copy(update={"amp": cfg.amp.model_copy(update={"seeds": [0, 7]})})
    with pytest.raises(NotFound, match="gallop-mocap-s7"):
        latest_policies(more)


def test_report_tables_and_figures(amp_reports):
    cfg, first, latest, trained = amp_reports
    out = cfg.reports_dir() / "amp"
    assert Path(latest.markdown) == out / "report.md" == Path(trained.markdown)
    assert set(trained.tables) == {"amp_comparison", "claims", "over_seeds", "targets", "verdicts", "per_command",
                                   "stability", "compute", "expert", "manifest", "provenance"}
    md = (out / "report.md").read_text()
    assert "Table I" not in md and "## Targets per policy" in md
    for rel in trained.figures:
        assert (out / rel).stat().st_size > 1000, rel
    names = set(trained.figures)
    assert {"figures/speed_tracking_mujoco.png", "figures/speed_tracking_pybullet.png"} <= names
    assert sum(n.startswith("figures/learning_") for n in names) == len(first.policies)


def test_target_values_are_the_evaluations_numbers(amp_reports):
    cfg, first, _, trained = amp_reports
    out = cfg.reports_dir() / "amp"
    runs = json.loads((out / "report.json").read_text())["tables"]
    evaluations = {(r["gait"], r["arm"], r["simulator"]): r for r in first.evaluation_results}
    gaps = [r for r in runs["targets"]["rows"] if r["target"].startswith("worst")]
    assert len(gaps) == len(first.policies)  # one per policy, in MuJoCo
    for row in gaps:
        m = evaluations[(row["gait"], row["arm"], "mujoco")]["metrics"]
        if row["value"] is not None:
            assert row["value"] == pytest.approx(m["claims_track_vx_worst_rmse"])
            assert row["met"] == (row["value"] <= cfg.report.amp_targets.vx_tolerance)
    survived = [r for r in runs["targets"]["rows"] if r["target"] == "episodes survived"]
    for row in survived:
        m = evaluations[(row["gait"], row["arm"], "pybullet")]["metrics"]
        assert row["value"] == pytest.approx(1.0 - m["claims_fall_rate"])
    per_command = read_csv(out / "per_command.csv")
    assert len(per_command) == sum(len(r["tracking_table"]) for r in first.evaluation_results)
    assert all(0.0 <= float(r["fall_lo"]) <= float(r["fall_rate"]) <= float(r["fall_hi"]) <= 1.0 for r in per_command)
    verdicts = runs["verdicts"]["rows"]
    assert {(v["gait"], v["simulator"]) for v in verdicts} == {(g, s) for g, _, s in evaluations}
    assert all(v["most_targets"] in ("mocap", "generated", "timescaled") for v in verdicts)
    claims = runs["claims"]["rows"]
    assert claims and all(c["verdict"] in ("generated better", "generated worse", "no detectable difference")
                          or c["verdict"].startswith("untested") for c in claims)


def test_provenance_names_each_policys_training_run_and_commit(amp_reports):
    cfg, first, _, trained = amp_reports
    prov = {r["key"]: r["value"] for r in read_csv(cfg.reports_dir() / "amp" / "provenance.csv")}
    client = MlflowClient(tracking_uri=cfg.tracking_uri())
    for name in first.policies:
        run_id = prov[f"policies.{name}.mlflow_training_run"]
        run = client.get_run(run_id)
        assert run.data.tags["arm"] == name.split("-")[1]
        assert prov[f"policies.{name}.training_commit"] == run.data.tags["commit"]
        # the machine the policy trained on, as its run recorded it: processor, kernels, torch and MuJoCo threads
        line = prov[f"policies.{name}.training_machine"]
        assert run.data.tags["quadgen.machine.cpu_model"] in line and "MuJoCo threads" in line
        assert run.data.tags["quadgen.machine.torch_cpu_capability"] in line
        # torch's update threads follow amp.env.num_threads (one core a policy, not every core each)
        assert run.data.tags["quadgen.machine.torch_threads"] == run.data.tags["quadgen.machine.mujoco_threads"] == "1"
    assert prov["machine"] and prov["git_commit"]
    report_run = client.get_run(trained.mlflow_run_id)
    assert report_run.data.metrics["targets"] > 0
