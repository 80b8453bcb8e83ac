"""The paper flow end to end on the smoke profile (short budgets): every stage, one report, all in MLflow."""

import json
import math
from pathlib import Path

import mlflow
import pytest
from mlflow.tracking import MlflowClient

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)


GAITS = ("gallop", "tripod", "trotting", "pacing")


def test_all_eight_policies_trained_and_exported(paper_run):
    _, first, _, _ = paper_run
    assert set(first.policies) == {f"{g}-{a}-s0" for g in GAITS for a in ("mocap", "generated", "timescaled")}
    for name, d in first.policies.items():
        doc = json.loads((Path(d) / "policy.json").read_text())
        assert doc["iterations_done"] == 2, name
        assert (Path(d) / doc["export"]["torchscript"]).stat().st_size > 0
        assert (Path(d) / doc["export"]["onnx"]).stat().st_size > 0
        gate = doc["expert"]["gate"]  # the feasibility gate's figures of this policy's expert data
        assert gate["mocap_passed"] == len(doc["expert"]["clip_names"]) - doc["expert"]["added_clips"], name
        if doc["arm"] == "generated":
            # the generated clips that pass the gate join the expert (the smoke generator's tripods may all fail)
            assert gate["added_candidates"] > 0 and doc["expert"]["generated_clips"] == gate["added_passed"], name
        else:
            assert doc["expert"]["generated_clips"] == 0, name
    assert sum(json.loads((Path(d) / "policy.json").read_text())["expert"]["generated_clips"] > 0
               for n, d in first.policies.items() if "-generated-" in n) >= 2


def test_report_names_only_files_that_exist(paper_run, mujoco_render_backend):
    cfg, first, _, _ = paper_run
    report = first.report
    md = Path(report.markdown)
    assert md == cfg.reports_dir() / "report.md" and Path(report.html).exists()
    text = md.read_text()
    assert set(report.tables) == {"table1", "amp_comparison", "manifest", "provenance"}
    for rel in report.figures:
        assert (md.parent / rel).stat().st_size > 1000, rel
        assert f"({rel})" in text, rel
    for kind in ("tracking_trotting_mujoco", "tracking_trotting_pybullet", "gait_phase_mujoco",
                 "gait_phase_pybullet", "calf_gallop_mujoco", "calf_tripod_mujoco", "filmstrip_generated_trotting",
                 "filmstrip_policy_trotting", "learning_trotting-generated-s0"):
        assert f"figures/{kind}.png" in report.figures, kind
    assert (md.parent / "table1.tex").exists()
    # the filmstrips are MuJoCo renderings where MuJoCo can render (always in CI), not the stick fallback
    if mujoco_render_backend is not None:
        for kind in ("filmstrip_generated_trotting", "filmstrip_policy_trotting"):
            caption = report.figures[f"figures/{kind}.png"]
            assert caption.endswith("(mujoco rendering)."), (kind, caption)
            assert f"{caption}*" in text, kind


def test_report_numbers_equal_mlflow(paper_run):
    cfg, first, _, _ = paper_run
    doc = json.loads(Path(first.report.json).read_text())
    client = MlflowClient(cfg.tracking_uri())
    prov = {r["key"]: r["value"] for r in doc["tables"]["provenance"]["rows"]}
    comparison = client.get_run(prov["mlflow_amp_comparison_run"]).data.metrics
    rows = doc["tables"]["amp_comparison"]["rows"]
    assert {(r["gait"], r["simulator"]) for r in rows} == {(g, s) for g in GAITS for s in ("mujoco", "pybullet")}
    checked = 0
    for r in rows:
        for arm in ("mocap", "generated", "timescaled"):
            if r[arm] is not None:
                key = f"{r['gait']}/{r['simulator']}/{r['metric']}.{arm}"  # /-grouped (flows.evaluate)
                assert math.isclose(r[arm], comparison[key], rel_tol=1e-9), key
                checked += 1
    assert checked >= 12 * 2 * 5
    # the comparison is the mean of the evaluation runs it names
    runs = json.loads(Path(client.download_artifacts(prov["mlflow_amp_comparison_run"],
                                                      "amp_comparison/evaluation_runs.json")).read_text())
    assert len(runs) == 24
    trot = client.get_run(runs["trotting-generated-s0-pybullet"]).data.metrics
    row = next(r for r in rows if (r["gait"], r["simulator"], r["metric"]) == ("trotting", "pybullet", "fall_rate"))
    assert math.isclose(row["generated"], trot["fall_rate"], rel_tol=1e-9)
    table1 = client.get_run(prov["mlflow_table1_run"]).data.metrics
    for r in doc["tables"]["table1"]["rows"]:
        if r["ours_mean"] is not None:
            assert math.isclose(r["ours_mean"], table1[f"{r['block_key']}.ours.{r['gait']}"], rel_tol=1e-9)


def test_mlflow_parent_nested_tags_registry(paper_run):
    cfg, first, _, _ = paper_run
    mlflow.set_tracking_uri(cfg.tracking_uri())
    client = MlflowClient()
    parent = client.get_run(first.mlflow_parent_run_id)
    assert parent.info.status == "FINISHED"
    tags = parent.data.tags
    assert tags["quadgen.profile"] == "smoke" and tags["quadgen.config_hash"] and tags["quadgen.git_commit"]
    assert tags["prefect.flow_run_id"]
    # what the floats depend on besides code, config and seed
    assert tags["quadgen.machine.cpu_model"] and tags["quadgen.machine.torch_threads"].isdigit()
    assert tags["quadgen.machine.torch_cpu_capability"] and tags["quadgen.machine.onednn"]
    assert "seconds.amp" in parent.data.metrics and "paper_flow_seconds" in parent.data.metrics
    exps = [e.experiment_id for e in client.search_experiments()]
    everything = client.search_runs(exps, max_results=2000)
    assert not [r.info.run_name for r in everything if r.info.status == "RUNNING"]
    stages = [r for r in everything if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    names = {r.info.run_name for r in stages}
    # The whole tree sits in the parent's experiment (sub-flows' stages included), tagged to group by.
    assert {r.info.experiment_id for r in stages} == {parent.info.experiment_id}
    # In the paper flow's experiment: the cold and the cached paper run are the only top-level runs,
    # every other run is a stage of one (other tests may run flows of their own on this store, e.g.
    # Table I alone, whose runs sit in that flow's experiment).
    tops = [r for r in everything if "mlflow.parentRunId" not in r.data.tags
            and r.info.experiment_id == parent.info.experiment_id]
    assert len(tops) == 2, [r.info.run_name for r in tops]
    policy_tags = next(r for r in stages if r.info.run_name == "train_policy-trotting-generated-s0").data.tags
    assert (policy_tags["gait"], policy_tags["arm"], policy_tags["seed"]) == ("trotting", "generated", "0")
    assert {"build_report", "train_policy-trotting-generated-s0", "generate_amp_clips"} <= names
    train = next(r for r in stages if r.info.run_name == "train_policy-pacing-mocap-s0")
    style = client.get_metric_history(train.info.run_id, "rl/Loss/amp_style_reward")
    assert len(style) == 2 and all(math.isfinite(m.value) for m in style)
    registered = {m.name for m in client.search_registered_models()}
    assert {f"quadgen-policy-{g}-{a}-smoke" for g in GAITS for a in ("mocap", "generated")} <= registered
    assert "quadgen-generator-smoke" in registered
    model = mlflow.pyfunc.load_model(f"runs:/{train.info.run_id}/policy")
    import numpy as np

    assert model.predict(np.zeros((3, 48), dtype=np.float32)).shape == (3, 12)


def test_second_run_is_served_from_cache(paper_run):
    _, first, second, stamps = paper_run
    assert second.policies == first.policies
    for name, d in second.policies.items():
        assert (Path(d) / "_SUCCESS").stat().st_mtime_ns == stamps[name], name


def test_evaluate_policy_command_line_holds_a_fixed_command(paper_run, tmp_path, capsys):
    from quadgen.cli import main

    cfg, first, _, _ = paper_run
    policy = first.policies["trotting-generated-s0"]
    exported = str(Path(policy) / "export" / "policy.onnx")  # an exported file finds its policy directory
    rc = main(["evaluate", "policy", exported, "--command", "0.5,0,0", "--seconds", "1", "--episodes", "2",
               "--sim", "both", "--out", str(tmp_path), "--set", f"paths.run_root={cfg.paths.run_root}",
               "--set", f"paths.data_dir={cfg.paths.data_dir}"])
    assert rc == 0
    out = capsys.readouterr().out
    for sim in ("mujoco", "pybullet"):
        doc = json.loads((tmp_path / f"{Path(policy).name}-{sim}" / "metrics.json").read_text())
        assert doc["simulator"] == sim and doc["metrics"]["num_episodes"] == 2
        assert doc["policy_file"] == exported
        assert 0 < doc["metrics"]["survival_time_s"] <= 1.0 + 1e-6
        assert f"| trotting | generated | 0 | {sim} |" in out
    assert main(["evaluate", "policy", policy, "--command", "fast", "--set", f"paths.run_root={cfg.paths.run_root}"]) == 2


def _data_prep_runs(client, parent_run_id):
    """The data-prep MLflow runs nested under ``parent_run_id`` (one per pass through data prep)."""
    # every stage sits in its parent's experiment (one experiment per flow and profile): search them all
    runs = client.search_runs([e.experiment_id for e in client.search_experiments()], max_results=1000)
    return [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent_run_id
            and r.data.tags.get("quadgen.stage") == "data_prep"]


def test_one_paper_run_passes_through_data_prep_once(paper_run):
    """Table I's generator and RSMT flows get the paper flow's dataset passed down instead of
    re-entering data prep: one data-prep run (and dataset upload) per paper run, not one per flow."""
    cfg, first, second, _ = paper_run
    client = MlflowClient(cfg.tracking_uri())
    for result in (first, second):
        runs = _data_prep_runs(client, result.mlflow_parent_run_id)
        assert len(runs) == 1, [r.info.run_id for r in runs]
        assert runs[0].info.status == "FINISHED"
