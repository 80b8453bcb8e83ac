"""The generator flow end to end on the smoke profile: real Prefect, real MLflow, real mocap."""

import json
import subprocess
import sys
from pathlib import Path

import mlflow
import pytest
import torch
from mlflow.tracking import MlflowClient

from quadgen.stages.config import load_config

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)

TAKES = "[run02, walk00, walk03, trot, pace]"
# The smoke networks, trained for fewer steps so the suite stays quick.
FAST = ["generator.pae_train.steps=60", "generator.cmoe_train.steps=80", "generator.sampler_train.steps=80",
        "generator.phase_predictor_train.steps=40", "generator.progress=false"]


@pytest.fixture(scope="module")
def generator_run(tmp_path_factory, mocap_dir, prefect_server):
    from flows.train_generator import train_generator_flow

    root = tmp_path_factory.mktemp("genruns")
    cfg = load_config("smoke", overrides=[f"paths.run_root={root}", f"paths.data_dir={mocap_dir}",
                                          f"data.takes={TAKES}", *FAST])
    first = train_generator_flow(cfg)
    stamp = (Path(first.generator_dir) / "_SUCCESS").stat().st_mtime_ns
    second = train_generator_flow(cfg)
    return cfg, first, second, stamp


def test_all_four_networks_trained(generator_run):
    _, first, _, _ = generator_run
    doc = json.loads((Path(first.generator_dir) / "generator.json").read_text())
    assert set(doc["networks"]) == {"pae", "cmoe", "sampler", "phase_predictor"}
    for net in doc["networks"].values():
        assert (Path(first.generator_dir) / net["path"]).exists()


def test_evaluation_table_per_gait(generator_run):
    _, first, _, _ = generator_run
    md = Path(first.evaluation_markdown).read_text()
    for gait in ("gallop", "tripod", "trotting", "pacing"):
        assert gait in md
    import csv

    rows = list(csv.DictReader(open(first.evaluation_csv)))
    assert {r["length"] for r in rows} == {"10", "20", "40"}


def test_second_run_is_cached(generator_run):
    _, first, second, stamp = generator_run
    assert second.generator_dir == first.generator_dir
    assert (Path(second.generator_dir) / "_SUCCESS").stat().st_mtime_ns == stamp


def test_mlflow_has_losses_checkpoints_and_model(generator_run):
    cfg, first, _, _ = generator_run
    mlflow.set_tracking_uri(cfg.tracking_uri())
    client = MlflowClient()
    exp = client.get_experiment_by_name("quadgen-generator-smoke")
    runs = {r.info.run_name: r for r in client.search_runs([exp.experiment_id])}
    train = runs["train_generator"]
    assert train.info.status == "FINISHED"
    for net in ("pae", "cmoe", "sampler", "phase_predictor"):
        history = client.get_metric_history(train.info.run_id, f"{net}/loss")
        assert len(history) >= 3, net
        assert all(torch.isfinite(torch.tensor(m.value)) for m in history)
    for key in ("cmoe/kl", "cmoe/foot", "cmoe/pos", "cmoe/rot", "cmoe/ori", "cmoe/root_pos", "cmoe/joint_limit"):
        assert key in train.data.metrics, key
    assert {a.path for a in client.list_artifacts(train.info.run_id, "networks")} >= {
        "networks/pae", "networks/cmoe", "networks/sampler", "networks/phase_predictor"}
    model = mlflow.pyfunc.load_model(f"runs:/{train.info.run_id}/generator")  # from code + state dicts
    doc = json.loads((Path(first.generator_dir) / "generator.json").read_text())
    packed = torch.zeros(1, 42 + len(doc["gaits"]))
    packed[0, 2] = packed[0, 23] = 0.4
    packed[0, [3, 7, 24, 28]] = 1.0
    packed[0, 21] = 0.3
    packed[0, 42] = 1.0
    out = model.predict(packed.numpy())
    assert out.shape == (1, cfg.evaluation.export_frames, 21)
    assert "evaluate_generator" in runs
    assert any(k.endswith("last_l2") or "l2" in k for k in runs["evaluate_generator"].data.metrics)


def test_cli_generate_writes_a_clip(generator_run, tmp_path, mocap_dir):
    cfg, first, _, _ = generator_run
    out = tmp_path / "gen.json"
    proc = subprocess.run(
        [sys.executable, "-m", "quadgen.cli", "generate", "--set", f"paths.run_root={cfg.run_root()}", "--set", f"data.takes={TAKES}",
         *[a for o in FAST for a in ("--set", o)],
         "--from", "arclab_aliengo/walk_turn.txt:20", "--to", "arclab_aliengo/walk_turn.txt:60",
         "--style", "trotting", "--frames", "30", "--out", str(out)],
        capture_output=True, text=True, env={**__import__("os").environ, "QUADGEN_DATA_DIR": str(mocap_dir)},
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    from quadgen.data.formats import read_clip

    clip = read_clip(out)
    assert clip.robot == "aliengo" and clip.num_frames >= 30
    assert "joint-limit violations" in proc.stdout


def test_cli_generate_dataset(generator_run, tmp_path, mocap_dir):
    cfg, first, _, _ = generator_run
    out = tmp_path / "generated"
    proc = subprocess.run(
        [sys.executable, "-m", "quadgen.cli", "generate", "--set", f"paths.run_root={cfg.run_root()}",
         "--set", f"data.takes={TAKES}", *[a for o in FAST for a in ("--set", o)],
         "dataset", "--per-gait", "3", "--out", str(out)],
        capture_output=True, text=True, env={**__import__("os").environ, "QUADGEN_DATA_DIR": str(mocap_dir)},
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    manifest = json.loads((out / "manifest.json").read_text())
    from quadgen.data.formats import read_clip

    clips = sorted(out.rglob("*.json"))
    clips = [p for p in clips if p.name != "manifest.json"]
    assert len(clips) == 12  # 3 per gait, 4 gaits
    assert read_clip(clips[0]).synthetic.all()
    assert "joint_limit" in json.dumps(manifest)
