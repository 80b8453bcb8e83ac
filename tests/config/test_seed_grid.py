"""The AMP seed grid: per-gait seed lists replace ``amp.seeds`` for the gaits they name (issue 22)."""

from __future__ import annotations

import pytest

from quadgen.errors import ConfigError
from quadgen.stages.config import load_config
from quadgen.stages.policy import policy_jobs


def test_seeds_by_gait_replaces_the_common_seeds_for_named_gaits_only():
    cfg = load_config("cpu", overrides=["amp.seeds=[0, 1, 2]", "amp.seeds_by_gait={trotting: [0, 1, 2, 3, 4]}",
                                        "amp.gaits=[trotting, gallop]", "amp.arms=[mocap, generated]"])
    jobs = policy_jobs(cfg.amp)
    by_gait = {g: sorted({j.seed for j in jobs if j.gait == g}) for g in ("trotting", "gallop")}
    assert by_gait == {"trotting": [0, 1, 2, 3, 4], "gallop": [0, 1, 2]}
    assert len(jobs) == (5 + 3) * 2
    assert len({j.name for j in jobs}) == len(jobs)


def test_seeds_by_gait_refuses_an_unknown_gait_and_an_empty_list():
    with pytest.raises(ConfigError, match="seeds_by_gait"):
        load_config("cpu", overrides=["amp.seeds_by_gait={trot: [0]}"])
    with pytest.raises(ConfigError, match="seeds_by_gait"):
        load_config("cpu", overrides=["amp.seeds_by_gait={trotting: []}"])


def test_the_grid_settings_do_not_change_a_policys_cache_key(tmp_path):
    """Adding seeds or gaits to the grid (or training more at once) keeps every finished policy's key, so a
    grid split across sessions resumes instead of retraining; the policy's own seed does change it."""
    import json

    from quadgen.stages.policy import PolicyJob
    from tasks.amp import policy_key

    dataset = tmp_path / "dataset"
    dataset.mkdir()
    (dataset / "manifest.json").write_text(json.dumps({"content_hash": "abc"}))
    job = PolicyJob("tripod", "mocap", 1)
    base = load_config("cpu")
    grid = load_config("cpu", overrides=["amp.seeds=[0, 1, 2]", "amp.seeds_by_gait={trotting: [0, 1, 2, 3, 4]}",
                                         "amp.max_workers=2", "amp.gaits=[tripod]"])
    assert policy_key(base, job, str(dataset), None) == policy_key(grid, job, str(dataset), None)
    assert policy_key(base, job, str(dataset), None) != policy_key(base, PolicyJob("tripod", "mocap", 2),
                                                                   str(dataset), None)
