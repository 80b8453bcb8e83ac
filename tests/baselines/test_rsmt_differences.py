"""docs/RSMT_DIFFERENCES.md states what each profile gives ours and RSMT; these rows are checked against
the profiles, so the document cannot drift from the code (the target correction and the transition
curriculum decide which Table I cells are fair)."""

import re
from pathlib import Path

import pytest

from quadgen.models.sampler import SamplerConfig
from quadgen.reports.table1_arms import ARM_SPECS
from quadgen.stages.config import generator_profile, load_config, rsmt_profile
from quadgen.vocabulary import PROFILES

DOC = Path(__file__).resolve().parents[2] / "docs" / "RSMT_DIFFERENCES.md"
TRAINING_PROFILES = ("tiny", "smoke", "cpu", "paper")


def _row(aspect: str) -> list[str]:
    """The cells (aspect, ours, RSMT published, RSMT here, note) of the table row starting with ``aspect``."""
    for line in DOC.read_text().splitlines():
        if line.startswith(f"| {aspect}"):
            return [c.strip() for c in line.strip().strip("|").split("|")]
    raise AssertionError(f"{DOC.name}: no row '{aspect}'")


def _ranges(cell: str) -> dict[str, tuple[int, int]]:
    return {p: (int(a), int(b)) for p, a, b in re.findall(r"(tiny|smoke|cpu|paper) (\d+) → (\d+)", cell)}


@pytest.mark.parametrize("profile", TRAINING_PROFILES)
def test_target_correction_row_matches_the_profiles(profile):
    _, ours, _, here, note = _row("Target correction")
    assert ours.startswith("linear in every profile") and here.startswith("none in every profile")
    assert generator_profile(profile).sampler.target_correction == "linear"
    assert rsmt_profile(profile).sampler.target_correction == "none"
    # the fair arms the note names: what each sets, trained through the real profile loaders
    stated = dict(re.findall(r"`(rsmt_corrected|ours_uncorrected)` = [^`]*`(linear|none)`", note))
    assert stated == {"rsmt_corrected": "linear", "ours_uncorrected": "none"}, stated
    assert rsmt_profile(profile, overrides=dict(ARM_SPECS["rsmt_corrected"].overrides)).sampler.target_correction \
        == stated["rsmt_corrected"]
    assert generator_profile(profile, overrides=dict(ARM_SPECS["ours_uncorrected"].overrides)).sampler \
        .target_correction == stated["ours_uncorrected"]


def test_target_correction_row_names_the_arms_each_profile_runs():
    """"cpu and paper run both, smoke only `ours_predictor`": the profiles' evaluation.table1_arms."""
    _, _, _, _, note = _row("Target correction")
    assert "cpu and paper run both, smoke only `ours_predictor`" in note
    for name in PROFILES:
        arms = set(load_config(name).evaluation.table1_arms)
        if name == "smoke":
            assert arms == {"ours_predictor"}, arms
        else:
            assert {"rsmt_corrected", "ours_uncorrected"} <= arms, (name, arms)


def test_transition_curriculum_row_matches_the_profiles():
    _, ours, _, here, _ = _row("Transition-length curriculum")
    stated_ours, stated_rsmt = _ranges(ours), _ranges(here)
    assert set(stated_ours) == set(stated_rsmt) == set(TRAINING_PROFILES), (stated_ours, stated_rsmt)
    for profile in TRAINING_PROFILES:
        g, r = generator_profile(profile).sequences, rsmt_profile(profile).sequences
        assert stated_ours[profile] == (g.transition_min, g.transition_max), profile
        assert stated_rsmt[profile] == (r.transition_min, r.transition_max), profile
    # the row says RSMT trains ours' range in every profile (issue 23); so must the profiles, arms included
    assert "as ours in every profile" in here and stated_ours == stated_rsmt
    for profile in TRAINING_PROFILES:
        arm = rsmt_profile(profile, overrides=dict(ARM_SPECS["rsmt_corrected"].overrides)).sequences
        g = generator_profile(profile).sequences
        assert (arm.context_frames, arm.transition_min, arm.transition_max) == \
            (g.context_frames, g.transition_min, g.transition_max), profile


def test_a_bare_sampler_config_is_the_generator_a_user_gets():
    """No silent default that behaves like RSMT: the dataclass default equals every profile's value."""
    assert SamplerConfig().target_correction == "linear"
