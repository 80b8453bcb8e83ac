"""Issue 25, usability: one key per value (num_envs), `latest` within the profile, generator.json names its
dataset, takes outside the data folder borrow no folder's contact rules, `/`-grouped comparison metrics."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def quadgen(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = os.environ | {"PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "quadgen.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.e2e
def test_num_envs_has_one_key(tmp_path):
    for key, owner in (("amp.env.num_envs", "amp.num_envs"), ("policy_eval.env.num_envs", "policy_eval.sweep")):
        out = quadgen("config", "show", "--set", f"{key}=0", cwd=tmp_path)
        err = out.stderr.strip()
        assert out.returncode == 2 and len(err.splitlines()) == 1, (out.returncode, err[-2000:])
        assert f"--set {key}" in err and owner in err, err
    shown = quadgen("config", "show", "--set", "amp.num_envs=3", cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr[-2000:]
    assert "num_envs: 3" in shown.stdout


def test_num_envs_has_one_default():
    from quadgen.stages.config import AmpConfig
    from quadgen.sim.config import EnvConfig

    assert AmpConfig().num_envs == EnvConfig().num_envs


def test_latest_stays_within_the_profile(tmp_path, tiny_generator):
    from quadgen.stages.config import load_config
    from quadgen.stages.locate import NotFound, resolve_output

    gdir, _ = tiny_generator
    root = tmp_path / "runs"
    smoke_gen = root / "smoke" / "generator" / "k1"
    shutil.copytree(gdir, smoke_gen)
    (smoke_gen / "_SUCCESS").write_text(json.dumps({"stage": "generator", "key": "k1"}))
    smoke = load_config("smoke", overrides=[f"paths.run_root={root}"])
    cpu = load_config("cpu", overrides=[f"paths.run_root={root}"])
    assert resolve_output(smoke, "latest", "generator", "generator.json") == smoke_gen
    with pytest.raises(NotFound, match="--profile cpu"):
        resolve_output(cpu, "latest", "generator", "generator.json")


@pytest.mark.slow
def test_generator_json_names_where_its_dataset_is(tmp_path, a1_dataset):
    from quadgen.stages.config import generator_profile
    from quadgen.data.dataset import GaitDataset
    from quadgen.training.generator import train_generator

    saved = a1_dataset.save(tmp_path / "dataset")
    loaded = GaitDataset.load(saved)
    doc = json.loads(train_generator(loaded, generator_profile("tiny"), tmp_path / "generator").read_text())
    assert doc["dataset"] == {"path": str(saved.resolve()), "content_hash": loaded.content_hash()}
    assert doc["dataset_hash"] == loaded.content_hash()


def test_a_take_outside_the_data_folder_borrows_no_folders_contact_rules(tmp_path, mocap_dir):
    from quadgen.data.formats.dog_keypoints import read_dog_keypoints
    from quadgen.data.gait import ROBOT_CONTACT, SOURCE_CONTACT, contact_config_for, source_group

    original = mocap_dir / "ai4animation_dog_keypoints" / "dog_trot_joint_pos.txt"
    inside = read_dog_keypoints(original)
    assert source_group(inside.source) == "ai4animation_dog_keypoints"
    assert "arclab_aliengo" in SOURCE_CONTACT  # the folder whose video-extracted clips have their own rules
    copy = tmp_path / "arclab_aliengo" / original.name
    copy.parent.mkdir()
    copy.write_bytes(original.read_bytes())
    outside = read_dog_keypoints(copy)
    group = source_group(outside.source)
    assert group != "arclab_aliengo" and outside.source == str(copy), (group, outside.source)
    assert contact_config_for("aliengo", group) == ROBOT_CONTACT["aliengo"]
    elsewhere = tmp_path / "my_takes" / original.name
    elsewhere.parent.mkdir()
    elsewhere.write_bytes(original.read_bytes())
    assert source_group(read_dog_keypoints(elsewhere).source) != "my_takes"


def test_amp_comparison_metrics_are_grouped_by_slash():
    from flows.evaluate import comparison_metrics

    rows = [{"gait": g, "simulator": sim, "metric": m, "mocap": 0.1, "generated": 0.2, "timescaled": None}
            for g in ("gallop", "trotting") for sim in ("mujoco", "pybullet") for m in ("track_rmse_vx", "fall_rate")]
    metrics = comparison_metrics(rows)
    assert len(metrics) == 16
    assert "gallop/mujoco/fall_rate.mocap" in metrics
    assert all(k.split("/")[0] in ("gallop", "trotting") and k.count("/") == 2 for k in metrics), sorted(metrics)
