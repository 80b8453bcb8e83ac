import json

import pytest
from mlflow.tracking import MlflowClient

from quadgen.rl.mlflow_writer import MlflowLogWriter, sanitize_metric_name
from quadgen.rl.motion_library import MotionLibrary
from quadgen.rl.runner import make_runner, train

from .test_amp_ppo import SyntheticAMPEnv, small_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("mlflow")
    uri = f"sqlite:///{root / 'mlflow.db'}"
    client = MlflowClient(uri)
    experiment = client.create_experiment("rl-writer", artifact_location=(root / "artifacts").as_uri())
    return uri, client, experiment


def test_sanitize_metric_name():
    assert sanitize_metric_name("/reward/task") == "reward/task"
    assert sanitize_metric_name("Loss/value") == "Loss/value"
    assert sanitize_metric_name("Train/mean_reward/time", prefix="rl") == "rl/Train/mean_reward/time"
    assert sanitize_metric_name("a//b/") == "a/b"
    assert sanitize_metric_name("feet air-time [s]: FR") == "feet air-time _s__ FR"
    assert sanitize_metric_name("../x/./y") == "_/x/_/y"
    assert sanitize_metric_name("") == "_"
    assert len(sanitize_metric_name("x" * 400)) == 250


def test_writer_logs_batched_metrics(store):
    uri, client, experiment = store
    run = client.create_run(experiment)
    writer = MlflowLogWriter(run_id=run.info.run_id, tracking_uri=uri, prefix="rl")
    for step in range(3):
        writer.add_scalar("/reward/task", 0.5 * step, step)
        writer.add_scalar("Loss/value", 1.0 + step, step)
    assert writer.metrics_logged == 0  # batched: nothing sent before a flush
    writer.stop()
    assert writer.metrics_logged == 6
    history = client.get_metric_history(run.info.run_id, "rl/reward/task")
    assert [(m.step, m.value) for m in history] == [(0, 0.0), (1, 0.5), (2, 1.0)]
    assert client.get_run(run.info.run_id).data.metrics["rl/Loss/value"] == 3.0
    # more than MLflow's 1000 metrics per batch are split
    for i in range(1203):
        writer.add_scalar("Perf/fps", float(i), i)
    writer.flush()
    assert len(client.get_metric_history(run.info.run_id, "rl/Perf/fps")) == 1203
    assert client.get_run(run.info.run_id).info.status == "RUNNING"  # the tracking code ends runs, not the writer


def test_writer_needs_an_existing_run(store):
    uri, _, _ = store
    with pytest.raises(Exception, match="deadbeef"):
        MlflowLogWriter(run_id="deadbeef", tracking_uri=uri)


def test_training_logs_into_mlflow(store, tmp_path, mocap_dir):
    from quadgen.data.formats import read_clip

    uri, client, experiment = store
    run_id = client.create_run(experiment).info.run_id
    expert = MotionLibrary([read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt")], policy_dt=0.02)
    writer = MlflowLogWriter(run_id=run_id, tracking_uri=uri, prefix="rl")
    runner = make_runner(SyntheticAMPEnv(), expert, small_cfg(console="none"), log_dir=tmp_path, writer=writer)
    train(runner, iterations=2)
    metrics = client.get_run(run_id).data.metrics
    for name in ("rl/Loss/amp_style_reward", "rl/Loss/amp_disc", "rl/Loss/amp_grad_penalty", "rl/Loss/surrogate",
                 "rl/Train/mean_reward", "rl/Perf/total_fps", "rl/reward/task", "rl/Episode/resets"):
        assert name in metrics, name
    style = client.get_metric_history(run_id, "rl/Loss/amp_style_reward")
    assert [m.step for m in style] == [0, 1]
    assert all(0.0 <= m.value <= 2.0 for m in style)
    local = client.download_artifacts(run_id, "rl/rsl_rl_train_cfg.json", str(tmp_path / "dl"))
    cfg = json.loads(open(local).read())
    assert cfg["train_cfg"]["algorithm"]["class_name"] == "quadgen.rl.amp_ppo:AMPPPO"
