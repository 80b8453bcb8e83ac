"""Two flows on one MLflow store at once; bad config rejected before work; corrupt checkpoints named."""

import os
import sqlite3
import subprocess
import sys

import pytest
from mlflow.tracking import MlflowClient

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)

TAKES = "[run02, walk00, walk03, trot, pace]"


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "quadgen.cli", *args]


def sets(*pairs: str) -> list[str]:
    return [a for p in pairs for a in ("--set", p)]


@pytest.mark.slow
def test_two_flows_at_once_share_one_store(tmp_path, mocap_dir):
    root = tmp_path / "runs"
    env = os.environ | {"QUADGEN_DATA_DIR": str(mocap_dir)}
    base = sets(f"paths.run_root={root}", f"data.takes={TAKES}", "amp.gaits=[trotting]", "amp.arms=[mocap]",
                "amp.iterations=2", "amp.num_envs=4")
    prep = subprocess.run(cli("data", "prep", "--profile", "smoke", *base), cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert prep.returncode == 0, prep.stderr[-2000:]
    procs = [subprocess.Popen(cli("run", "amp", "--profile", "smoke", *base, *sets(f"amp.seeds=[{seed}]")),
                              cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for seed in (1, 2)]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    for p, out in zip(procs, outs):
        assert p.returncode == 0, out[-3000:]

    client = MlflowClient(f"sqlite:///{root / 'mlflow.db'}")
    exp = client.get_experiment_by_name("quadgen-amp-smoke")
    runs = client.search_runs([exp.experiment_id], max_results=100)
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    assert len(parents) == 2 and all(r.info.status == "FINISHED" for r in parents)
    trains = {r.info.run_name: r for r in runs if r.info.run_name.startswith("train_policy")}
    assert set(trains) == {"train_policy-trotting-mocap-s1", "train_policy-trotting-mocap-s2"}
    for r in trains.values():
        assert r.info.status == "FINISHED"
        assert r.data.tags["mlflow.parentRunId"] in {p.info.run_id for p in parents}
        assert len(client.get_metric_history(r.info.run_id, "rl/Loss/surrogate")) == 2
    assert len(list(root.glob("smoke/amp/*/policy.json"))) == 2
    with sqlite3.connect(root / "mlflow.db") as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_bad_config_fails_before_any_work(tmp_path):
    root = tmp_path / "runs"
    for bad, named in (("amp.algorithm.ppo.clip=0.3", "amp.algorithm.ppo.clip"),
                       ("amp.num_envs=many", "amp.num_envs"),
                       ("policy_eval.sweep.vx_points=0", "policy_eval.sweep"),
                       ("cluster.kind=slurm", "cluster.kind")):
        out = subprocess.run(cli("run", "paper", "--profile", "smoke", *sets(f"paths.run_root={root}", bad)),
                             cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert out.returncode == 2, (bad, out.stderr)
        assert named in out.stderr, (bad, out.stderr)
        assert not root.exists(), f"{bad}: work started before the config was rejected"


def test_corrupt_checkpoint_is_named_with_the_way_out(tmp_path, mocap_dir):

    from quadgen.data.formats import read_clip
    from quadgen.rl.config import rl_train_config
    from quadgen.rl.motion_library import MotionLibrary
    from quadgen.rl.runner import make_runner, train
    from quadgen.sim.config import EnvConfig
    from quadgen.sim.env import LocomotionEnv
    from quadgen.training.trainer import CheckpointError
    from quadgen.stages.config import build_component

    clip = read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt", robot="aliengo")
    ecfg = build_component(EnvConfig, {"num_envs": 4}, "env")
    lib = MotionLibrary([clip], policy_dt=ecfg.step_dt)
    cfg = rl_train_config({"max_iterations": 2, "save_interval": 1, "console": "none",
                           "policy": {"actor_hidden_dims": [16], "critic_hidden_dims": [16]},
                           "amp": {"disc_hidden_dims": [16], "num_updates": 1},
                           "ppo": {"num_steps_per_env": 4, "num_mini_batches": 1, "num_learning_epochs": 1}})
    env = LocomotionEnv(ecfg, reference=lib)
    train(make_runner(env, lib, cfg, tmp_path / "ck"), 2)
    newest = sorted((tmp_path / "ck").glob("model_*.pt"))[-1]
    newest.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError) as err:
        train(make_runner(env, lib, cfg, tmp_path / "ck"), 3, resume_from=tmp_path / "ck")
    message = str(err.value)
    assert str(newest) in message and "corrupt checkpoint" in message and "previous checkpoint" in message
    env.close()
