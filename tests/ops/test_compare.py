"""Run comparison on a real SQLite MLflow store filled by the flows' own tracking helpers."""

from __future__ import annotations

import math
import time

import mlflow
import pytest

from quadgen.stages.config import load_config
from quadgen.ops.compare import CompareError, compare_runs, format_comparison
from tasks import tracking


@pytest.fixture
def restore_tracking_uri():
    previous = mlflow.get_tracking_uri()
    yield
    mlflow.set_tracking_uri(previous)


def _flow_run(cfg, flow: str, loss: float, stage_metrics: dict[str, dict[str, float]], fail: bool = False) -> str:
    """A parent run as the flows log it, with one nested run per stage."""
    try:
        with tracking.flow_run(cfg, flow) as run:
            parent = run.info.run_id
            tracking.log_metrics(parent, {"flow_seconds": 1.5, "loss": loss})
            for stage, values in stage_metrics.items():
                with tracking.stage_run(cfg, flow, stage, parent) as stage_id:
                    tracking.log_metrics(stage_id, values)
            if fail:
                raise RuntimeError("stage blew up")
    except RuntimeError:
        pass
    time.sleep(0.01)  # distinct start times: newest-first order is by start time
    return parent


def test_compare_latest_parent_runs_side_by_side(tmp_path, restore_tracking_uri):
    base = [f"paths.run_root={tmp_path}"]
    cfg0 = load_config("smoke", overrides=base)
    cfg1 = load_config("smoke", overrides=base + ["seed=7"])
    old = _flow_run(cfg0, "generator", 0.9, {"pae": {"loss": 0.5}, "cmoe": {"loss": 0.4, "mse": 0.1}})
    mid = _flow_run(cfg0, "generator", 0.8, {"pae": {"loss": 0.3}}, fail=True)
    new = _flow_run(cfg1, "generator", 0.7, {"pae": {"loss": 0.2}, "cmoe": {"loss": 0.1, "mse": 0.05}})
    _flow_run(cfg0, "data_prep", 0.0, {"retarget": {"foot_error": 0.01}})
    uri = cfg0.tracking_uri()

    df = compare_runs(uri, experiment="generator", max_runs=2)
    assert list(df.index) == [new, mid]  # newest first, children never listed as runs
    assert list(df["status"]) == ["FINISHED", "FAILED"]
    assert list(df["profile"]) == ["smoke", "smoke"]
    assert list(df["experiment"]) == ["quadgen-generator-smoke"] * 2
    assert df.loc[new, "config_hash"] == cfg1.section_hash()
    assert df.loc[mid, "config_hash"] == cfg0.section_hash()
    assert df.loc[new, "git_commit"] == tracking.git_commit()
    # Only the differing parameter is shown.
    assert [c for c in df.columns if c.startswith("param.")] == ["param.seed"]
    assert list(df["param.seed"]) == ["7", "0"]
    # Parent metrics, then stage metrics prefixed by the stage.
    assert df.loc[new, "loss"] == pytest.approx(0.7)
    assert df.loc[new, "pae.loss"] == pytest.approx(0.2)
    assert df.loc[new, "cmoe.mse"] == pytest.approx(0.05)
    assert df.loc[mid, "pae.loss"] == pytest.approx(0.3)
    assert math.isnan(df.loc[mid, "cmoe.mse"])  # the failed run never reached that stage

    everything = compare_runs(uri, max_runs=10)
    assert set(everything["experiment"]) == {"quadgen-generator-smoke", "quadgen-data_prep-smoke"}
    assert len(everything) == 4 and old in everything.index
    assert "retarget.foot_error" in everything.columns

    only_loss = compare_runs(uri, experiment="quadgen-generator-smoke", max_runs=3, metrics=["loss"])
    metric_columns = [c for c in only_loss.columns if c not in ("run_name", "experiment", "status", "start_time",
                                                                 "profile", "config_hash", "git_commit")
                      and not c.startswith("param.")]
    assert sorted(metric_columns) == ["cmoe.loss", "loss", "pae.loss"]

    text = format_comparison(df)
    lines = text.splitlines()
    assert lines[0].split() == [new[:8], mid[:8]]
    assert any(line.startswith("pae.loss") and "0.2" in line and "0.3" in line for line in lines)
    assert any(line.startswith("cmoe.mse") and line.split()[-1] == "-" for line in lines)


def test_compare_errors_and_empty_store(tmp_path, restore_tracking_uri):
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}"])
    uri = cfg.tracking_uri()
    tracking.experiment_id(cfg, "generator")
    assert compare_runs(uri).empty
    assert format_comparison(compare_runs(uri)) == "no runs to compare"
    with pytest.raises(CompareError, match="no experiment 'amp'.*quadgen-generator-smoke"):
        compare_runs(uri, experiment="amp")
    with pytest.raises(CompareError, match="max_runs 0"):
        compare_runs(uri, max_runs=0)


def test_compare_command(tmp_path, restore_tracking_uri, capsys):
    from quadgen.ops.cli import main

    run_root = f"paths.run_root={tmp_path}"
    assert main(["compare", "--set", run_root]) == 2
    assert "no MLflow store at" in capsys.readouterr().err
    cfg = load_config("smoke", overrides=[run_root])
    parent = _flow_run(cfg, "rsmt", 0.25, {"train": {"loss": 0.125}})
    csv = tmp_path / "cmp.csv"
    assert main(["compare", "--set", run_root, "--experiment", "rsmt", "--metric", "train.*",
                 "--csv", str(csv)]) == 0
    out = capsys.readouterr().out
    assert parent[:8] in out and "train.loss" in out and "flow_seconds" not in out
    import pandas as pd

    table = pd.read_csv(csv, index_col="run_id")
    assert list(table.index) == [parent] and table.loc[parent, "train.loss"] == 0.125
    assert main(["compare", "--set", run_root, "--experiment", "nope"]) == 2
    assert "no experiment 'nope'" in capsys.readouterr().err
