"""The data arms of the AMP experiment: what each adds to the mocap, and the tables that compare them."""

from types import SimpleNamespace

import pytest

from quadgen.stages.config import AmpConfig, load_config
from quadgen.data.gait import ideal_clip
from quadgen.stages.policy import PolicyJob, motion_library


def _dataset():
    mocap = [ideal_clip("aliengo", "trot", 61, name="trot_a"), ideal_clip("aliengo", "trot", 91, name="trot_b")]
    # a dataset never gated: every clip is expert data (GaitDataset.expert_clips, .feasibility_config)
    return SimpleNamespace(robot="aliengo", clips=lambda gait, split: list(mocap), expert_clips=lambda gait: list(mocap),
                           feasibility_config=lambda: None, expert_left_out=lambda gait: []), mocap


def test_timescaled_arm_adds_every_mocap_clip_at_every_factor_with_the_added_share():
    dataset, mocap = _dataset()
    amp = AmpConfig(timescale_factors=[0.5, 1.2], added_clip_share=0.5)
    lib, added = motion_library(dataset, PolicyJob("trot", "timescaled", 0), None, 0.02, amp=amp)
    assert added == 4 and lib.num_clips == 6
    assert sorted(lib.clip_names[2:]) == ["trot_a@x0.5", "trot_a@x1.2", "trot_b@x0.5", "trot_b@x1.2"]
    assert float(lib.clip_probability[2:].sum()) == pytest.approx(0.5)
    mocap_only, none_added = motion_library(dataset, PolicyJob("trot", "mocap", 0), None, 0.02, amp=amp)
    assert none_added == 0 and mocap_only.num_clips == 2


def test_lerp_arm_needs_and_uses_the_generated_clips(tmp_path):
    from quadgen.data.formats import write_amp_json

    dataset, _ = _dataset()
    gen = ideal_clip("aliengo", "trot", 40, name="trot_00000", speed=1.5)
    write_amp_json(gen, tmp_path / "trot" / "trot_00000.json")
    lib, added = motion_library(dataset, PolicyJob("trot", "lerp", 0), tmp_path, 0.02, amp=AmpConfig())
    assert added == 1 and lib.clip_names[-1].endswith("-lerp")
    with pytest.raises(ValueError, match="lerp arm needs generated clips"):
        motion_library(dataset, PolicyJob("trot", "lerp", 0), tmp_path / "none", 0.02, amp=AmpConfig())


def test_arms_reach_the_comparison_tables():
    from quadgen.stages.evaluation import comparison_rows
    from quadgen.reports.report import amp_comparison_rows

    cfg = load_config("cpu")
    assert cfg.amp.arms == ["mocap", "generated", "timescaled"]
    results = [{"gait": "trotting", "simulator": "mujoco", "arm": arm, "seed": 0,
                "metrics": {"track_rmse_vx": v, "survival_time_s": 20.0}}
               for arm, v in (("mocap", 0.9), ("generated", 0.4), ("timescaled", 0.3))]
    rows = comparison_rows(results)
    rmse = next(r for r in rows if r["metric"] == "track_rmse_vx")
    assert (rmse["mocap"], rmse["generated"], rmse["timescaled"]) == (0.9, 0.4, 0.3) and "lerp" not in rmse
    checked = next(r for r in amp_comparison_rows(rows) if r["metric"] == "track_rmse_vx")
    assert checked["generated_minus_timescaled"] == pytest.approx(0.1)
    assert checked["point_leader"] == "generated" and checked["best_arm"] == "timescaled"  # lower RMSE is better
