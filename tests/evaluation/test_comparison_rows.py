"""The AMP arm comparison table from hand-made evaluation results: seed means, spreads, arms, order."""

import statistics

import pytest

from quadgen.stages.evaluation import COMPARISON_METRICS, comparison_rows


def result(gait, sim, arm, seed, **metrics):
    return {"gait": gait, "simulator": sim, "arm": arm, "seed": seed, "metrics": metrics}


def test_rows_average_seeds_per_arm_and_keep_the_spread():
    results = [
        result("trotting", "mujoco", "mocap", 0, fall_rate=0.5, track_rmse_vx=0.4),
        result("trotting", "mujoco", "mocap", 1, fall_rate=0.25, track_rmse_vx=0.6),
        result("trotting", "mujoco", "generated", 0, fall_rate=0.0, track_rmse_vx=0.3),
        result("trotting", "mujoco", "timescaled", 0, fall_rate=0.1),
        result("pacing", "pybullet", "generated", 0, footfall_similarity=0.9),
    ]
    rows = comparison_rows(results)
    by = {(r["gait"], r["simulator"], r["metric"]): r for r in rows}
    fall = by[("trotting", "mujoco", "fall_rate")]
    assert fall["mocap"] == pytest.approx(0.375) and fall["mocap_std"] == pytest.approx(statistics.pstdev([0.5, 0.25]))
    assert fall["mocap_seeds"] == 2 and fall["generated"] == 0.0 and fall["generated_std"] is None
    assert fall["timescaled"] == pytest.approx(0.1)  # a control arm appears once some result has it
    assert fall["higher_is_better"] is False and fall["unit"] == "fraction"
    rmse = by[("trotting", "mujoco", "track_rmse_vx")]
    assert rmse["timescaled"] is None and rmse["timescaled_seeds"] == 0  # that arm has no value for it
    assert "lerp" not in fall  # no result of the optional control: no column
    sim = by[("pacing", "pybullet", "footfall_similarity")]
    assert sim["mocap"] is None and sim["generated"] == pytest.approx(0.9) and sim["higher_is_better"] is True
    # sorted by gait, simulator, then the table's metric order
    assert [(r["gait"], r["simulator"]) for r in rows][0] == ("pacing", "pybullet")
    order = list(COMPARISON_METRICS)
    trot = [r["metric"] for r in rows if r["gait"] == "trotting"]
    assert trot == sorted(trot, key=order.index)
