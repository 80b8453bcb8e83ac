"""The AMP claim's verdicts over policy seeds (issue 22), on synthetic per-seed values (exact control)."""

import math

import numpy as np
import pytest
from scipy import stats

from quadgen.evaluation.claim_verdicts import ClaimComparison, claim_verdicts, comparisons_from_results
from quadgen.metrics.config import StatisticsConfig

RMSE = "claims_track_rmse_vx"  # lower is better
SURVIVAL = "claims_push_threshold"  # higher is better
MOCAP_RMSE = (0.11, 0.13, 0.10, 0.14, 0.12)


def one(claim, generated, control, cfg=None, **kw):
    (row,) = claim_verdicts([ClaimComparison("trotting", "mujoco", claim, "mocap", tuple(generated),
                                             tuple(control), **kw)], cfg)
    return row


@pytest.mark.parametrize("method", ["welch", "bootstrap"])
def test_one_distribution_gives_no_detectable_difference_about_1_minus_alpha_of_the_time(method):
    rng = np.random.default_rng(220)
    draws, seeds = 200, 5 if method == "welch" else 12  # the bootstrap is too narrow with 5 seeds
    cfg = StatisticsConfig(interval=method, bootstrap_resamples=1000)
    words = [one(RMSE, rng.normal(0.1, 0.05, seeds), rng.normal(0.1, 0.05, seeds), cfg)["verdict"]
             for _ in range(draws)]
    false_positives = sum(w != "no detectable difference" for w in words)
    assert set(words) <= {"no detectable difference", "generated better", "generated worse"}
    lo, hi = stats.binom.ppf(0.0005, draws, 0.05), stats.binom.isf(0.0005, draws, 0.05)
    assert lo <= false_positives <= hi


def test_a_clear_shift_is_better_or_worse_by_the_metrics_direction():
    lower_rmse = [v - 0.06 for v in MOCAP_RMSE]
    row = one(RMSE, lower_rmse, MOCAP_RMSE)
    assert row["verdict"] == "generated better" and row["higher_is_better"] is False
    assert row["difference"] == pytest.approx(-0.06) and row["ci_hi"] < 0 and row["p_holm"] == row["p_value"]
    assert row["generated_seeds"] == row["control_seeds"] == 5 and row["family_size"] == 1
    assert 0 < row["mde"] < 0.06 and (row["family_ci_lo"], row["family_ci_hi"]) == (row["ci_lo"], row["ci_hi"])
    assert one(RMSE, MOCAP_RMSE, lower_rmse)["verdict"] == "generated worse"
    survival_generated, survival_mocap = (0.95, 0.9, 1.0, 0.95, 0.9), (0.6, 0.55, 0.7, 0.65, 0.6)
    assert one(SURVIVAL, survival_generated, survival_mocap)["verdict"] == "generated better"
    assert one(SURVIVAL, survival_mocap, survival_generated)["verdict"] == "generated worse"
    # a metric outside the spec list needs its direction given
    assert one("largest_push_mps", survival_generated, survival_mocap, higher_is_better=True)["verdict"] \
        == "generated better"
    with pytest.raises(ValueError, match="LOCOMOTION_SPECS"):
        one("largest_push_mps", survival_generated, survival_mocap)


def test_holm_over_the_family_can_turn_a_raw_difference_into_no_detectable_one():
    worse = tuple(v + 0.025 for v in (0.10, 0.12, 0.14, 0.11, 0.13))  # raw p = 0.037 against MOCAP_RMSE
    alone = one(RMSE, worse, MOCAP_RMSE)
    assert alone["p_value"] == pytest.approx(0.0369, abs=1e-4) and alone["verdict"] == "generated worse"
    family = [ClaimComparison("trotting", "mujoco", RMSE, "mocap", worse, MOCAP_RMSE),
              ClaimComparison("pacing", "mujoco", RMSE, "mocap", (0.10, 0.12, 0.14, 0.11, 0.13),
                              (0.115, 0.125, 0.11, 0.13, 0.12)),  # equal means: p = 1
              # another family (the time-scaled control): not counted in mocap's
              ClaimComparison("trotting", "mujoco", RMSE, "timescaled", worse, MOCAP_RMSE)]
    rows = claim_verdicts(family)
    assert rows[0]["p_holm"] == pytest.approx(2 * alone["p_value"]) and rows[0]["family_size"] == 2
    assert rows[0]["verdict"] == "no detectable difference" and rows[0]["ci_lo"] > 0  # the raw interval excludes 0
    assert rows[1]["p_holm"] == pytest.approx(1.0) and rows[1]["verdict"] == "no detectable difference"
    assert rows[2]["family_size"] == 1 and rows[2]["verdict"] == "generated worse"
    # the family's (Bonferroni, 97.5 %) interval holds the raw one and, at p = 0.037 > 0.025, reaches 0
    assert rows[0]["family_ci_lo"] < 0 < rows[0]["ci_lo"] and rows[0]["family_ci_hi"] > rows[0]["ci_hi"]
    assert (rows[2]["family_ci_lo"], rows[2]["family_ci_hi"]) == (rows[2]["ci_lo"], rows[2]["ci_hi"])
    # one family for all three: the two p = 0.037 sort first, 0.037 x 3, then max(0.037 x 2, that)
    rows = claim_verdicts(family, family_by=())
    assert rows[0]["p_holm"] == rows[2]["p_holm"] == pytest.approx(3 * alone["p_value"])
    assert rows[0]["family_size"] == 3 and rows[2]["verdict"] == "no detectable difference"
    with pytest.raises(ValueError, match="family_by"):
        claim_verdicts(family, family_by=("arm",))


def result(gait, arm, sim, seed, **metrics):
    return {"gait": gait, "arm": arm, "seed": seed, "simulator": sim, "metrics": metrics}


def test_the_family_is_read_from_evaluation_results():
    results = [result("trotting", arm, "mujoco", seed, **{RMSE: rmse + 0.01 * seed, SURVIVAL: 1.0})
               for arm, rmse in (("generated", 0.08), ("mocap", 0.14), ("timescaled", 0.08))
               for seed in (2, 0, 1)]
    results.append(result("trotting", "generated", "mujoco", 3, **{RMSE: math.nan}))  # a NaN seed is left out
    results.append(result("gallop", "generated", "pybullet", 0, **{RMSE: 0.2}))
    results.append(result("gallop", "mocap", "pybullet", 0, **{RMSE: 0.3}))
    results.append(result("pacing", "mocap", "mujoco", 0, **{RMSE: 0.3}))  # no generated arm: no comparison
    family = comparisons_from_results(results, claims=(RMSE, SURVIVAL))
    keys = [(c.gait, c.simulator, c.control, c.claim) for c in family]
    assert keys == [("gallop", "pybullet", "mocap", RMSE), ("gallop", "pybullet", "mocap", SURVIVAL),
                    ("trotting", "mujoco", "mocap", RMSE), ("trotting", "mujoco", "mocap", SURVIVAL),
                    ("trotting", "mujoco", "timescaled", RMSE), ("trotting", "mujoco", "timescaled", SURVIVAL)]
    trot = family[2]
    assert trot.generated == pytest.approx((0.08, 0.09, 0.10))
    assert trot.control_values == pytest.approx((0.14, 0.15, 0.16))
    rows = claim_verdicts(family)
    words = {(r["gait"], r["control"], r["claim"]): r["verdict"] for r in rows}
    assert words[("trotting", "mocap", RMSE)] == "generated better"
    assert words[("trotting", "timescaled", RMSE)] == "no detectable difference"  # the same values
    assert words[("trotting", "mocap", SURVIVAL)] == "no detectable difference"  # 1.0 against 1.0
    # one seed per arm (gallop), or no values at all (survival not recorded): untested, outside the family
    assert words[("gallop", "mocap", RMSE)].startswith("untested")
    assert words[("gallop", "mocap", SURVIVAL)].startswith("untested")
    mocap_family = [r for r in rows if r["control"] == "mocap"]
    assert {r["family_size"] for r in mocap_family} == {2}


def test_a_family_interval_that_excludes_zero_always_comes_with_a_detected_difference():
    rng = np.random.default_rng(221)
    excluded = 0
    for _ in range(40):
        family = [ClaimComparison(f"gait{k}", "mujoco", RMSE, "mocap", tuple(rng.normal(0.1 + 0.03 * (k % 3), 0.03, 5)),
                                  tuple(rng.normal(0.1, 0.03, 5))) for k in range(6)]
        for row in claim_verdicts(family):
            assert row["family_ci_lo"] <= row["ci_lo"] <= row["ci_hi"] <= row["family_ci_hi"]
            if row["family_ci_lo"] > 0 or row["family_ci_hi"] < 0:
                excluded += 1
                assert row["verdict"] != "no detectable difference"
    assert excluded > 0  # the shifts of 0.06 are found now and then, so the implication was exercised


def test_the_verdicts_become_grouped_mlflow_metrics_and_untested_ones_log_nothing():
    from flows.evaluate import verdict_metrics

    rows = claim_verdicts([ClaimComparison("trotting", "mujoco", RMSE, "mocap", (0.08, 0.09, 0.10), MOCAP_RMSE[:3]),
                           ClaimComparison("gallop", "pybullet", RMSE, "timescaled", (0.2,), (0.3,))])
    metrics = verdict_metrics(rows)
    tested = {k for k in metrics if k.startswith(f"trotting/mujoco/{RMSE}.")}
    assert tested == {f"trotting/mujoco/{RMSE}.{s}_vs_mocap" for s in ("difference", "ci_lo", "ci_hi", "p_holm", "mde")}
    assert metrics[f"trotting/mujoco/{RMSE}.difference_vs_mocap"] == pytest.approx(rows[0]["difference"])
    assert not [k for k in metrics if k.startswith("gallop/")]  # one seed a side: no difference to log
