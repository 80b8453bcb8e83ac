"""The fair arms of Table I: what each changes in the real profiles, and which rows end on the target."""

import pytest

from quadgen.errors import ConfigError
from quadgen.reports.table1_arms import ARM_SPECS, arm_spec, endpoint_corrected_methods
from quadgen.stages.config import generator_config, load_config, rsmt_config, with_section_overrides
from quadgen.vocabulary import METHOD_REGISTRY, TABLE1_ARMS


@pytest.mark.parametrize("profile", ["smoke", "cpu", "paper"])
def test_each_arm_changes_one_setting_of_one_training_and_keeps_the_budget(profile):
    cfg = load_config(profile)
    for name in TABLE1_ARMS:
        arm = arm_spec(name)
        assert METHOD_REGISTRY[name].variant_of == arm.trains
        if not arm.retrains:  # evaluates the headline networks another way: nothing to train
            assert arm.phase_source == "predictor" and arm.trains == "ours"
            continue
        section = "generator" if arm.trains == "ours" else "rsmt"
        arm_cfg = with_section_overrides(cfg, section, dict(arm.overrides))
        # only the arm's own section changes: the headline's trainings (and their caches) are untouched
        other = "rsmt" if section == "generator" else "generator"
        assert arm_cfg.section_hash(section) != cfg.section_hash(section)
        assert arm_cfg.section_hash(other) == cfg.section_hash(other)
        g, ga = generator_config(cfg), generator_config(arm_cfg)
        r, ra = rsmt_config(cfg), rsmt_config(arm_cfg)
        for net in ("pae", "cmoe", "sampler"):
            assert getattr(ga, f"{net}_train") == getattr(g, f"{net}_train")  # the same budget
            assert getattr(ra, f"{net}_train") == getattr(r, f"{net}_train")
        if name == "rsmt_corrected":
            assert (r.sampler.target_correction, ra.sampler.target_correction) == ("none", "linear")
            assert ra.sequences == r.sequences and ra.pae == r.pae  # still RSMT's recipe otherwise
        if name == "ours_uncorrected":
            assert (g.sampler.target_correction, ga.sampler.target_correction) == ("linear", "none")


def test_a_bad_arm_override_is_one_config_error_and_unknown_arms_are_refused():
    cfg = load_config("smoke")
    with pytest.raises(ConfigError, match="target_correction"):
        with_section_overrides(cfg, "generator", {"sampler": {"target_correction": "cubic"}})
    with pytest.raises(ValueError, match="unknown Table I arm"):
        arm_spec("ours_best")
    with pytest.raises(ConfigError, match="table1_arms"):
        load_config("smoke", ["evaluation.table1_arms=[ours_predictor,ours_predictor]"])


def test_endpoint_corrected_rows_follow_the_settings():
    assert endpoint_corrected_methods("linear", "none", list(ARM_SPECS)) == ("ours", "rsmt_corrected",
                                                                            "ours_predictor")
    # a profile that switched the correction off for ours: its headline and predictor rows are measured
    assert endpoint_corrected_methods("none", "none", list(ARM_SPECS)) == ("rsmt_corrected",)
