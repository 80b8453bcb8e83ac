"""The records flows and tasks hand each other (tasks/results.py): the JSON the command line prints, and
what Prefect does with them (its pickle serializer for cached results, its walk over task parameters)."""

import dataclasses
import json
from pathlib import Path

import pytest
from prefect import flow, task
from prefect.serializers import PickleSerializer
from prefect.settings import PREFECT_RESULTS_LOCAL_STORAGE_PATH, temporary_settings
from prefect.utilities.collections import visit_collection

from tasks import results as R

DATA = R.DataPrepRun(retarget_dir="/runs/smoke/retarget/k1", dataset_dir="/runs/smoke/dataset/k2",
                     manifest="/runs/smoke/dataset/k2/manifest.json", mlflow_run_id="r1", mlflow_parent_run_id="p1",
                     seconds=1.25)
REPORT = R.ReportBuild(markdown="/reports/smoke/report.md", html="/reports/smoke/report.html",
                       json="/reports/smoke/report.json", figures={"figures/speed.png": "speed"},
                       tables=["table1", "amp_comparison"], mlflow_run_id="r2")
AMP = R.AmpRun(dataset_dir=DATA.dataset_dir, generator_dir="/runs/smoke/generator/k3", generated_dir=None,
               policies={"trotting-mocap-s0": "/runs/smoke/amp/k4"}, mlflow_parent_run_id="p2", seconds=3.0)
EVALUATION = R.EvaluationRun(results=[{"gait": "trotting", "arm": "mocap", "seed": 0, "simulator": "mujoco",
                                       "metrics": {"survival": 1.0}, "dir": "/e", "mlflow_run_id": "r3"}],
                             comparison_rows=[{"gait": "trotting", "metric": "survival", "mocap": 1.0}],
                             comparison={"md": "/runs/smoke/evaluation/comparison.md"}, comparison_run_id="r4",
                             amp=AMP, mlflow_parent_run_id="p3", seconds=4.0)
PAPER = R.PaperRun(report=REPORT, table1={"md": "/reports/smoke/table1.md"}, comparison=EVALUATION.comparison,
                   evaluation_results=EVALUATION.results, policies=AMP.policies, mlflow_parent_run_id="p0", seconds=9.5)
RECORDS = [DATA, REPORT, AMP, EVALUATION, PAPER, dataclasses.replace(DATA, out_dir="/exported"),
           R.AmpReportBuild(markdown="/a.md", html="/a.html", tables=["targets"], figures={}, mlflow_run_id="r5")]


def test_summary_keeps_the_keys_the_command_line_printed_in_their_order():
    assert list(DATA.summary()) == ["retarget_dir", "dataset_dir", "manifest", "mlflow_run_id",
                                    "mlflow_parent_run_id", "seconds"]  # no out_dir: nothing was exported
    assert dataclasses.replace(DATA, out_dir="/exported").summary()["out_dir"] == "/exported"
    paper = json.loads(json.dumps(PAPER.summary()))
    assert paper["report"]["markdown"] == REPORT.markdown and paper["policies"] == AMP.policies
    assert json.loads(json.dumps(EVALUATION.summary()))["amp"]["policies"] == AMP.policies
    amp_report = R.AmpReportBuild(markdown="/a.md", html="/a.html", tables=[], figures={}, mlflow_run_id="r5")
    assert "mlflow_parent_run_id" not in amp_report.summary()
    assert dataclasses.replace(amp_report, mlflow_parent_run_id="p5").summary()["mlflow_parent_run_id"] == "p5"


@pytest.mark.parametrize("record", RECORDS, ids=lambda r: type(r).__name__)
def test_records_survive_prefects_result_serializer_and_parameter_walk(record):
    serializer = PickleSerializer()
    assert serializer.loads(serializer.dumps(record)) == record
    assert visit_collection(record, visit_fn=lambda x: x, return_data=True) == record
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(record, dataclasses.fields(record)[0].name, None)


RUNS: list[str] = []


def _key(record: R.AmpRun) -> str:
    return f"results-{Path(record.dataset_dir).name}"


@task(persist_result=True, cache_key_fn=lambda context, parameters: _key(parameters["record"]))
def _echo_task(record: R.AmpRun) -> R.AmpRun:
    RUNS.append(record.dataset_dir)
    return dataclasses.replace(record, seconds=(record.seconds or 0.0) + 1.0)


@flow(validate_parameters=False)
def _handoff_flow(record: R.AmpRun) -> R.EvaluationRun:
    first, cached = _echo_task(record), _echo_task(record)  # the second call is served from the persisted result
    return dataclasses.replace(EVALUATION, amp=first, seconds=cached.seconds)


@pytest.mark.e2e  # a real Prefect server
def test_a_real_flow_passes_records_through_a_cached_task(prefect_server, tmp_path):
    record = dataclasses.replace(AMP, dataset_dir=str(tmp_path))
    storage = tmp_path / "prefect-results"
    with temporary_settings(updates={PREFECT_RESULTS_LOCAL_STORAGE_PATH: str(storage)}):
        out = _handoff_flow(record)
    assert [p.name for p in storage.iterdir()] == [_key(record)]  # one persisted record, under its cache key
    assert RUNS.count(str(tmp_path)) == 1  # the second call read the persisted record back
    assert isinstance(out, R.EvaluationRun) and out.amp == dataclasses.replace(record, seconds=4.0)
    assert out.seconds == 4.0
