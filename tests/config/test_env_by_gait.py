"""Per-gait environment overrides (``amp.env_by_gait``): merged onto ``amp.env`` for the gaits named only."""

from __future__ import annotations

import json

import pytest

from quadgen.errors import ConfigError
from quadgen.stages.config import load_config
from quadgen.stages.policy import PolicyJob, env_config
from tasks.amp import policy_key

TRIPOD_REWARDS = "amp.env_by_gait={tripod: {rewards: {tracking_sigma: 0.1, task_lerp: 0.5}}}"


def test_a_gaits_overrides_merge_key_by_key_onto_the_common_environment():
    cfg = load_config("cpu", overrides=[TRIPOD_REWARDS, "amp.env.rewards.feet_air_time_min_command=0.2"])
    tripod = env_config(cfg.amp.for_gait("tripod"))
    trotting = env_config(cfg.amp.for_gait("trotting"))
    assert (tripod.rewards.tracking_sigma, tripod.rewards.task_lerp) == (0.1, 0.5)
    assert (trotting.rewards.tracking_sigma, trotting.rewards.task_lerp) == (0.25, 0.3)
    # the common keys stay for the gait with overrides, beside its own (nested keys merge one by one)
    assert tripod.rewards.feet_air_time_min_command == trotting.rewards.feet_air_time_min_command == 0.2
    assert tripod.commands.min_forward_speed == trotting.commands.min_forward_speed == 0.35
    assert cfg.amp.for_gait("tripod").for_gait("tripod").env == cfg.amp.for_gait("tripod").env


def test_another_gaits_overrides_leave_a_policys_cache_key_alone(tmp_path):
    dataset = tmp_path / "dataset"
    dataset.mkdir()
    (dataset / "manifest.json").write_text(json.dumps({"content_hash": "abc"}))
    base, over = load_config("cpu"), load_config("cpu", overrides=[TRIPOD_REWARDS])
    trotting, tripod = PolicyJob("trotting", "mocap", 0), PolicyJob("tripod", "mocap", 0)
    assert policy_key(base, trotting, str(dataset), None) == policy_key(over, trotting, str(dataset), None)
    assert policy_key(base, tripod, str(dataset), None) != policy_key(over, tripod, str(dataset), None)
    # the same environment reached through amp.env instead keys the same policy
    direct = load_config("cpu", overrides=["amp.env.rewards.tracking_sigma=0.1", "amp.env.rewards.task_lerp=0.5"])
    assert policy_key(direct, tripod, str(dataset), None) == policy_key(over, tripod, str(dataset), None)


@pytest.mark.parametrize("override, problem", [
    ("amp.env_by_gait={trot: {rewards: {task_lerp: 0.5}}}", "trot"),
    ("amp.env_by_gait={tripod: {rewards: {task_lerp: 1.5}}}", "task_lerp"),
    ("amp.env_by_gait={tripod: {rewards: {tracking_sigma: -1}}}", "tracking_sigma"),
    ("amp.env_by_gait={tripod: {num_envs: 64}}", "num_envs"),
    ("amp.env_by_gait={tripod: {rewards: {task_lerpp: 0.5}}}", "task_lerpp"),
])
def test_bad_gait_overrides_are_refused_when_the_profile_loads(override, problem):
    with pytest.raises(ConfigError, match=problem):
        load_config("cpu", overrides=[override])
