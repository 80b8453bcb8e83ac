"""`quadgen config show --profile P` prints the same effective values as the recorded fixtures.

The fixtures in tests/fixtures/config_show/ were recorded before the profile numbers moved from
Python into configs/*.yaml (issue 11): every number a profile trains and evaluates with, the
generator's, RSMT's and the AMP environment's and trainer's included. A change of any of them
fails here; re-record only for an intended change of a profile.
"""

from pathlib import Path

import pytest
import yaml

from quadgen.cli import main

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "config_show"


def _differences(expected, actual, where=""):
    """Paths where the two documents differ in value or in type (1 vs 1.0 counts)."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        out = [f"{where}.{k}: missing" for k in expected if k not in actual]
        out += [f"{where}.{k}: unexpected" for k in actual if k not in expected]
        for k in expected.keys() & actual.keys():
            out += _differences(expected[k], actual[k], f"{where}.{k}")
        return out
    if isinstance(expected, list) and isinstance(actual, list) and len(expected) == len(actual):
        return [d for i, (e, a) in enumerate(zip(expected, actual)) for d in _differences(e, a, f"{where}[{i}]")]
    if type(expected) is not type(actual) or expected != actual:
        return [f"{where}: expected {expected!r}, got {actual!r}"]
    return []


@pytest.mark.parametrize("profile", ["smoke", "cpu", "paper"])
def test_config_show_matches_recorded_values(profile, capsys, monkeypatch):
    monkeypatch.delenv("QUADGEN_CONFIG_DIR", raising=False)
    assert main(["config", "show", "--profile", profile]) == 0
    actual = yaml.safe_load(capsys.readouterr().out)
    expected = yaml.safe_load((FIXTURES / f"{profile}.yaml").read_text())
    assert _differences(expected, actual) == []


def test_config_show_comparison_sees_a_changed_number(capsys):
    """The comparison is not vacuous: one changed step count is reported by its path."""
    assert main(["config", "show", "--profile", "smoke", "--set", "generator.cmoe_train.steps=301"]) == 0
    actual = yaml.safe_load(capsys.readouterr().out)
    expected = yaml.safe_load((FIXTURES / "smoke.yaml").read_text())
    diffs = _differences(expected, actual)
    assert any(d.startswith(".generator.cmoe_train.steps") for d in diffs)
    assert any(d.startswith(".rsmt.cmoe_train.steps") for d in diffs)  # RSMT's budget follows the generator's
