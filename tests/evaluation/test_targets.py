"""The AMP acceptance targets and arm verdicts, on hand-made evaluation results (exact control)."""

import math

import pytest

from quadgen.evaluation.targets import AmpTargets, arm_verdicts, per_command_rows, stability_rows, target_rows


def result(gait, arm, sim, achieved, commands=(0.5, 1.0, 1.5), fall_rate=0.0, similarity=0.9, raised=None,
           survival=(1.0, 1.0, 1.0), seed=0):
    table = [{"command_vx": c, "episodes": 2.0, "falls": 0.0, "mean_vx": a, "mean_vx_all": a, "rmse_vx": abs(a - c)}
             for c, a in zip(commands, achieved)]
    rmse = math.sqrt(sum((a - c) ** 2 for c, a in zip(commands, achieved)) / len(commands))
    metrics = {"claims_fall_rate": fall_rate, "claims_footfall_similarity": similarity,
               "claims_track_rmse_vx_all": rmse,
               "claims_track_vx_max_gap": max(abs(a - c) for c, a in zip(commands, achieved)),
               "claims_push_survival": survival[0], "claims_friction_survival": survival[1],
               "claims_payload_survival": survival[2]}
    if raised is not None:
        metrics["claims_raised_foot_contact_fraction"] = raised
    return {"gait": gait, "arm": arm, "seed": seed, "simulator": sim, "metrics": metrics, "tracking_table": table,
            "stability_table": [{"condition": "push", "survival": survival[0], "push_recovery_rate": 0.5}]}


def by_target(rows, name):
    (row,) = [r for r in rows if r["target"] == name]
    return row


def test_speed_target_uses_the_worst_command_and_its_threshold():
    rows = target_rows([result("trotting", "mocap", "mujoco", (0.6, 1.1, 1.3))])
    gap = by_target(rows, "worst |mean vx - command| (m/s)")
    assert gap["value"] == pytest.approx(0.2) and gap["threshold"] == 0.15 and gap["met"] is False
    rows = target_rows([result("trotting", "mocap", "mujoco", (0.6, 1.1, 1.4))])
    assert by_target(rows, "worst |mean vx - command| (m/s)")["met"] is True
    # a looser tolerance from the config turns the first one into a pass
    rows = target_rows([result("trotting", "mocap", "mujoco", (0.6, 1.1, 1.3))], AmpTargets(vx_tolerance=0.25))
    assert by_target(rows, "worst |mean vx - command| (m/s)")["met"] is True


def test_too_few_commands_or_a_missing_one_is_not_a_pass():
    rows = target_rows([result("pacing", "mocap", "mujoco", (0.5, 1.0), commands=(0.5, 1.0))])
    assert by_target(rows, "worst |mean vx - command| (m/s)")["met"] is None
    r = result("pacing", "mocap", "mujoco", (0.5, 1.0, 1.5))
    r["tracking_table"][1]["mean_vx_all"] = None
    assert by_target(target_rows([r]), "worst |mean vx - command| (m/s)")["met"] is None


def test_falls_similarity_and_the_tripod_foot():
    rows = target_rows([result("tripod", "generated", "mujoco", (0.5, 1.0, 1.5), fall_rate=0.5, similarity=0.7,
                               raised=0.02)])
    assert by_target(rows, "tracking episodes with a fall")["met"] is False
    assert by_target(rows, "footfall similarity")["met"] is False
    assert by_target(rows, "raised foot contact fraction")["met"] is True
    rows = target_rows([result("trotting", "generated", "mujoco", (0.5, 1.0, 1.5))])
    assert not [r for r in rows if r["target"] == "raised foot contact fraction"]  # only tripod has one


def test_transfer_simulator_counts_survived_episodes():
    rows = target_rows([result("gallop", "mocap", "pybullet", (0.0, 0.0, 0.0), fall_rate=0.25)])
    assert [r["target"] for r in rows] == ["episodes survived"]
    assert rows[0]["value"] == pytest.approx(0.75) and rows[0]["met"] is False


def test_verdicts_pick_the_better_arm_and_test_the_claim_against_both_controls():
    results = [result("trotting", "mocap", "mujoco", (0.9, 1.2, 1.4), survival=(0.5, 1.0, 1.0)),
               result("trotting", "generated", "mujoco", (0.55, 1.05, 1.45), survival=(1.0, 1.0, 1.0)),
               result("trotting", "timescaled", "mujoco", (0.5, 1.0, 1.5), survival=(0.0, 1.0, 1.0))]
    (v,) = arm_verdicts(results)
    assert v["generated_targets_met"] == "3/3" and v["mocap_targets_met"] == "2/3"
    assert v["better_arm"] == "timescaled"  # 3/3 too, with the smaller worst gap
    assert v["generated_tracks_better_than_mocap"] is True
    assert v["generated_tracks_better_than_timescaled"] is False
    assert v["generated_more_stable_than_mocap"] is True and v["generated_more_stable_than_timescaled"] is True
    assert v["generated_seeds"] == 1


def test_flat_tables_carry_who_and_what():
    r = result("pacing", "timescaled", "pybullet", (0.4, 1.0, 1.7))
    rows = per_command_rows([r])
    assert [x["command_vx"] for x in rows] == [0.5, 1.0, 1.5]
    assert rows[2]["gap"] == pytest.approx(0.2) and rows[2]["arm"] == "timescaled" and rows[2]["simulator"] == "pybullet"
    (s,) = stability_rows([r])
    assert s["condition"] == "push" and s["gait"] == "pacing"


def test_out_of_range_thresholds_are_refused():
    with pytest.raises(ValueError, match="min_footfall_similarity"):
        AmpTargets(min_footfall_similarity=1.5)
