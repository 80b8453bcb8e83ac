"""The AMP acceptance targets and arm verdicts, on hand-made evaluation results (exact control)."""

import math

import pytest

from quadgen.evaluation.targets import AmpTargets, arm_verdicts, per_command_rows, stability_rows, target_rows


def result(gait, arm, sim, achieved, commands=(0.5, 1.0, 1.5), fall_rate=0.0, similarity=0.9, raised=None,
           thresholds=(1.0, 0.3, 10.0), seed=0):
    """A hand-made evaluation result: per command, its vx RMSE is |achieved - command| (a robot that
    holds ``achieved`` exactly); the push, friction and payload thresholds as given."""
    table = [{"command_vx": c, "episodes": 10.0, "falls": 10.0 * fall_rate, "fall_rate": fall_rate,
              "fall_lo": max(0.0, fall_rate - 0.1), "fall_hi": min(1.0, fall_rate + 0.3), "mean_vx": a,
              "rmse_vx": abs(a - c)} for c, a in zip(commands, achieved)]
    rmse = math.sqrt(sum((a - c) ** 2 for c, a in zip(commands, achieved)) / len(commands))
    metrics = {"claims_fall_rate": fall_rate, "claims_footfall_similarity": similarity,
               "claims_track_rmse_vx": rmse,
               "claims_track_vx_worst_rmse": max(abs(a - c) for c, a in zip(commands, achieved)),
               "claims_push_threshold": thresholds[0], "claims_friction_threshold": thresholds[1],
               "claims_payload_threshold": thresholds[2]}
    if raised is not None:
        metrics["claims_raised_foot_contact_fraction"] = raised
    stability = [{"perturbation": name, "threshold": value, "censored": None, "successes": 18, "trials": 20,
                  "tested": [{"level": value, "successes": 18, "trials": 20}]}
                 for name, value in zip(("push", "friction", "payload"), thresholds)]
    return {"gait": gait, "arm": arm, "seed": seed, "simulator": sim, "metrics": metrics, "tracking_table": table,
            "stability_table": stability, "train_seconds": 600.0, "eval_seconds": 60.0}


def by_target(rows, name):
    (row,) = [r for r in rows if r["target"] == name]
    return row


def test_speed_target_uses_the_worst_command_and_its_threshold():
    rows = target_rows([result("trotting", "mocap", "mujoco", (0.6, 1.1, 1.3))])
    gap = by_target(rows, "worst per-command vx RMSE (m/s)")
    assert gap["value"] == pytest.approx(0.2) and gap["threshold"] == 0.15 and gap["met"] is False
    rows = target_rows([result("trotting", "mocap", "mujoco", (0.6, 1.1, 1.4))])
    assert by_target(rows, "worst per-command vx RMSE (m/s)")["met"] is True
    # a looser tolerance from the config turns the first one into a pass
    rows = target_rows([result("trotting", "mocap", "mujoco", (0.6, 1.1, 1.3))], AmpTargets(vx_tolerance=0.25))
    assert by_target(rows, "worst per-command vx RMSE (m/s)")["met"] is True


def test_too_few_commands_or_a_missing_one_is_not_a_pass():
    rows = target_rows([result("pacing", "mocap", "mujoco", (0.5, 1.0), commands=(0.5, 1.0))])
    assert by_target(rows, "worst per-command vx RMSE (m/s)")["met"] is None
    r = result("pacing", "mocap", "mujoco", (0.5, 1.0, 1.5))
    r["tracking_table"][1]["rmse_vx"] = None
    assert by_target(target_rows([r]), "worst per-command vx RMSE (m/s)")["met"] is None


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


def test_targets_met_per_arm_and_the_arm_that_met_most():
    results = [result("trotting", "mocap", "mujoco", (0.9, 1.2, 1.4)),
               result("trotting", "generated", "mujoco", (0.55, 1.05, 1.45)),
               result("trotting", "timescaled", "mujoco", (0.5, 1.0, 1.5))]
    (v,) = arm_verdicts(results)
    assert v["generated_targets_met"] == "3/3" and v["mocap_targets_met"] == "2/3"
    assert v["most_targets"] == "timescaled"  # 3/3 too, with the smaller worst per-command RMSE
    assert v["generated_seeds"] == 1 and v["mocap_worst_rmse_vx"] == pytest.approx(0.4)
    # the claim itself is not decided here (point estimates), but over seeds (claim_verdicts)
    assert not any("better_than" in key for key in v)


def test_flat_tables_carry_who_and_what():
    r = result("pacing", "timescaled", "pybullet", (0.4, 1.0, 1.7))
    rows = per_command_rows([r])
    assert [x["command_vx"] for x in rows] == [0.5, 1.0, 1.5]
    assert rows[2]["rmse_vx"] == pytest.approx(0.2) and rows[2]["arm"] == "timescaled"
    assert rows[2]["simulator"] == "pybullet" and rows[2]["fall_rate"] == 0.0 and rows[2]["fall_hi"] > 0
    push, friction, payload = stability_rows([r])
    assert (push["perturbation"], friction["threshold"], payload["gait"]) == ("push", 0.3, "pacing")
    assert "tested" not in push  # the per-level trials stay in metrics.json


def test_out_of_range_thresholds_are_refused():
    with pytest.raises(ValueError, match="min_footfall_similarity"):
        AmpTargets(min_footfall_similarity=1.5)
