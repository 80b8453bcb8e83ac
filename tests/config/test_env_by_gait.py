"""Per-gait environment overrides (``amp.env_by_gait``): merged onto ``amp.env`` for the gaits named only."""

from __future__ import annotations

import json

import pytest

from quadgen.errors import ConfigError
from quadgen.stages.config import load_config
from quadgen.stages.policy import PolicyJob, env_config
from tasks.amp import policy_key

# pacing, which no profile overrides, at values no profile uses: the tests do not depend on configs/cpu.yaml
PACING_REWARDS = "amp.env_by_gait.pacing={rewards: {tracking_sigma: 0.2, task_lerp: 0.4}}"


def test_a_gaits_overrides_merge_key_by_key_onto_the_common_environment():
    cfg = load_config("cpu", overrides=[PACING_REWARDS, "amp.env.rewards.feet_air_time_min_command=0.2"])
    pacing = env_config(cfg.amp.for_gait("pacing"))
    trotting = env_config(cfg.amp.for_gait("trotting"))
    assert (pacing.rewards.tracking_sigma, pacing.rewards.task_lerp) == (0.2, 0.4)
    assert (trotting.rewards.tracking_sigma, trotting.rewards.task_lerp) == (0.25, 0.3)
    # the common keys stay for the gait with overrides, beside its own (nested keys merge one by one)
    assert pacing.rewards.feet_air_time_min_command == trotting.rewards.feet_air_time_min_command == 0.2
    assert pacing.commands.min_forward_speed == trotting.commands.min_forward_speed == 0.35
    assert cfg.amp.for_gait("pacing").for_gait("pacing").env == cfg.amp.for_gait("pacing").env


def test_the_cpu_profile_gives_tripod_and_gallop_their_own_reward_balance():
    amp = load_config("cpu").amp
    for gait in ("tripod", "gallop"):
        rewards = env_config(amp.for_gait(gait)).rewards
        assert (rewards.tracking_sigma, rewards.task_lerp) == (0.1, 0.5)


def test_another_gaits_overrides_leave_a_policys_cache_key_alone(tmp_path):
    dataset = tmp_path / "dataset"
    dataset.mkdir()
    (dataset / "manifest.json").write_text(json.dumps({"content_hash": "abc"}))
    base, over = load_config("cpu"), load_config("cpu", overrides=[PACING_REWARDS])
    trotting, pacing = PolicyJob("trotting", "mocap", 0), PolicyJob("pacing", "mocap", 0)
    assert policy_key(base, trotting, str(dataset), None) == policy_key(over, trotting, str(dataset), None)
    assert policy_key(base, pacing, str(dataset), None) != policy_key(over, pacing, str(dataset), None)
    # the same environment reached through amp.env instead keys the same policy
    direct = load_config("cpu", overrides=["amp.env.rewards.tracking_sigma=0.2", "amp.env.rewards.task_lerp=0.4"])
    assert policy_key(direct, pacing, str(dataset), None) == policy_key(over, pacing, str(dataset), None)


@pytest.mark.parametrize("override, problem", [
    ("amp.env_by_gait={trot: {rewards: {task_lerp: 0.5}}}", "trot"),
    ("amp.env_by_gait.tripod={rewards: {task_lerp: 1.5}}", "task_lerp"),
    ("amp.env_by_gait.tripod={rewards: {tracking_sigma: -1}}", "tracking_sigma"),
    ("amp.env_by_gait.tripod={num_envs: 64}", "num_envs"),
    ("amp.env_by_gait.tripod={rewards: {task_lerpp: 0.5}}", "task_lerpp"),
])
def test_bad_gait_overrides_are_refused_when_the_profile_loads(override, problem):
    with pytest.raises(ConfigError, match=problem):
        load_config("cpu", overrides=[override])
