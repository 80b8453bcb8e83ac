"""The claims evaluation (issue 13) with a policy that only holds the default pose, in both simulators."""

import numpy as np
import pytest
import torch

from quadgen.stages.config import build_component
from quadgen.evaluation.claims import ClaimsConfig, evaluate_claims, push_schedule, tracking_commands
from quadgen.evaluation.policy import evaluation_env_config
from quadgen.sim.config import EnvConfig


def hold(obs):
    return torch.zeros(obs.shape[0], 12)


def test_commands_and_push_schedule():
    cfg = ClaimsConfig(seconds=20.0, push_first_s=4.0, push_interval_s=4.0, recovery_window_s=2.0)
    assert tracking_commands(cfg, (0.0, 2.0)) == [0.2, 1.0, 1.8]
    assert push_schedule(cfg, 0.02) == [200, 400, 600, 800]  # 4, 8, 12, 16 s; 20 s leaves no recovery window
    with pytest.raises(ValueError, match="tracking_commands"):
        ClaimsConfig(tracking_commands=2)


def test_thigh_contact_is_a_fall_in_evaluation():
    trained = build_component(EnvConfig, {"terminations": {"body_contact_parts": ["trunk"]}}, "env")
    assert set(evaluation_env_config(trained, 2, 5.0).terminations.body_contact_parts) == {"trunk", "hip", "thigh"}


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_standing_policy_ignores_commands_and_the_pushes_hit_only_their_robots(sim):
    env_cfg = build_component(EnvConfig, {"num_threads": 1}, "env")
    cfg = ClaimsConfig(episodes=1, seconds=1.5, settle_s=0.5, push_first_s=0.5, push_interval_s=10.0,
                       recovery_window_s=0.5, frictions=(0.4, 1.2), payload_kg=5.0, push_delta_v=0.3)
    out = evaluate_claims(hold, "trotting", sim, env_cfg, cfg, (0.0, 2.0))
    speeds = [r["command_vx"] for r in out["tracking"]]
    assert speeds == [0.2, 1.0, 1.8]
    m = out["metrics"]
    # a robot that stands ignores its command: slope ~0, the gap is the fastest command, 1.8 m/s
    assert abs(m["claims_track_vx_slope"]) < 0.1 and m["claims_track_vx_slope_error"] > 0.9
    assert m["claims_track_vx_max_gap"] == pytest.approx(1.8, abs=0.1)
    assert [r["condition"] for r in out["stability"]] == ["push", "friction_0.4", "friction_1.2", "payload"]
    stab = out["rollouts"]["stability"]
    step = push_schedule(cfg, env_cfg.step_dt)[0]
    vy = stab.base_lin_vel_b[step, :, 1]
    assert vy[0] > 0.1 and np.abs(vy[1:]).max() < 0.05  # only the pushed robot moves sideways
    assert m["claims_friction_survival"] == 1.0 and m["claims_payload_survival"] == 1.0
    assert out["stability"][0]["push_events"] == 1.0  # one push, one robot
