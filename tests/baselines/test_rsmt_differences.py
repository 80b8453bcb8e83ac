"""docs/RSMT_DIFFERENCES.md states what each profile gives ours and RSMT; these rows are checked against
the profiles, so the document cannot drift from the code (the target correction and the transition
curriculum decide which Table I cells are fair)."""

import re
from pathlib import Path

import pytest

from quadgen.models.sampler import SamplerConfig
from quadgen.stages.config import generator_profile, rsmt_profile

DOC = Path(__file__).resolve().parents[2] / "docs" / "RSMT_DIFFERENCES.md"
PROFILES = ("tiny", "smoke", "cpu", "paper")


def _row(aspect: str) -> list[str]:
    """The cells (aspect, ours, RSMT published, RSMT here, note) of the table row starting with ``aspect``."""
    for line in DOC.read_text().splitlines():
        if line.startswith(f"| {aspect}"):
            return [c.strip() for c in line.strip().strip("|").split("|")]
    raise AssertionError(f"{DOC.name}: no row '{aspect}'")


def _ranges(cell: str) -> dict[str, tuple[int, int]]:
    return {p: (int(a), int(b)) for p, a, b in re.findall(r"(tiny|smoke|cpu|paper) (\d+) → (\d+)", cell)}


@pytest.mark.parametrize("profile", PROFILES)
def test_target_correction_row_matches_the_profiles(profile):
    _, ours, _, here, _ = _row("Target correction")
    assert ours.startswith("linear in every profile") and here.startswith("none in every profile")
    assert generator_profile(profile).sampler.target_correction == "linear"
    assert rsmt_profile(profile).sampler.target_correction == "none"


def test_transition_curriculum_row_matches_the_profiles():
    _, ours, _, here, _ = _row("Transition-length curriculum")
    stated_ours, stated_rsmt = _ranges(ours), _ranges(here)
    assert set(stated_ours) == set(stated_rsmt) == set(PROFILES), (stated_ours, stated_rsmt)
    for profile in PROFILES:
        g, r = generator_profile(profile).sequences, rsmt_profile(profile).sequences
        assert stated_ours[profile] == (g.transition_min, g.transition_max), profile
        assert stated_rsmt[profile] == (r.transition_min, r.transition_max), profile


def test_a_bare_sampler_config_is_the_generator_a_user_gets():
    """No silent default that behaves like RSMT: the dataclass default equals every profile's value."""
    assert SamplerConfig().target_correction == "linear"
