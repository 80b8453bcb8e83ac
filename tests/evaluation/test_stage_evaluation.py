"""A tiny trained AMP policy evaluated through the stage (``evaluate_trained_policy``) in real MuJoCo and
PyBullet (issue 22): distinct episodes, the tracking table with falls on their own, the three threshold
searches and their trials, the compute times, all in ``metrics.json``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadgen.metrics.rollout import Rollout
from quadgen.stages.config import load_config
from quadgen.stages.evaluation import evaluate_trained_policy
from quadgen.stages.policy import PolicyJob, train_policy


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory, a1_dataset):
    """Two PPO iterations of 8 robots on the A1 trot clips: a policy that barely walks, but a real one."""
    cfg = load_config("smoke", overrides=["amp.iterations=2", "amp.num_envs=8"])
    out = tmp_path_factory.mktemp("tiny_policy")
    doc = train_policy(PolicyJob("trotting", "mocap", 0), a1_dataset, cfg.amp, out)
    return cfg, out, doc


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_a_tiny_policy_through_the_stage(sim, tiny_policy, a1_dataset, tmp_path):
    cfg, policy_dir, doc = tiny_policy
    result = evaluate_trained_policy(cfg, policy_dir, sim, a1_dataset, tmp_path)
    assert json.loads((tmp_path / "metrics.json").read_text()) == json.loads(json.dumps(result))
    assert result["train_seconds"] == doc["train_seconds"] and result["eval_seconds"] > 0
    assert set(result["claims_seconds"]) == {"tracking", "stability"}

    # tracking: 3 commands x the profile's 2 episodes, each episode its own start (heading) and world
    table = result["tracking_table"]
    assert len(table) == 3 and all(row["episodes"] == cfg.policy_eval.claims.episodes for row in table)
    for row in table:
        assert 0.0 <= row["fall_lo"] <= row["fall_rate"] <= row["fall_hi"] <= 1.0
        assert row["falls"] == row["fall_rate"] * row["episodes"]
    track = Rollout.load(tmp_path / "claims_tracking.npz")
    q = track.base_quat_w[0]
    heading = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    assert np.unique(np.round(heading, 4)).size == track.num_episodes  # no two episodes start alike

    # stability: three searches of 20 trials a tested level, each threshold inside its searched range
    stability = cfg.policy_eval.stability
    rows = {r["perturbation"]: r for r in result["stability_table"]}
    assert set(rows) == {"push", "friction", "payload"}
    for name, row in rows.items():
        lo, hi = getattr(stability, f"{name}_range")
        assert lo <= row["threshold"] <= hi and row["total_trials"] == 20 * len(row["tested"]) >= 20
        assert all(0 <= t["successes"] <= t["trials"] == 20 and t["lo"] <= t["successes"] / 20 <= t["hi"]
                   for t in row["tested"])
        assert result["metrics"][f"claims_{name}_threshold"] == row["threshold"]
    m = result["metrics"]
    assert all(math.isfinite(m[k]) for k in ("claims_track_rmse_vx", "claims_fall_rate", "track_rmse_vx"))
