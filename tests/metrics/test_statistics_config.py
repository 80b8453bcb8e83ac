"""StatisticsConfig (issue 22): its ranges, checked when built from a mapping and when made in code."""

import pytest

from quadgen.errors import ConfigError
from quadgen.metrics.config import StatisticsConfig
from quadgen.utils.schema import build_component


def test_defaults_build_and_a_mapping_overrides_them():
    cfg = build_component(StatisticsConfig, {"alpha": 0.1, "ladder_levels": [0.0, 0.5, 1.0],
                                             "search": "ladder"}, "report.statistics")
    assert cfg.alpha == 0.1 and cfg.ladder_levels == (0.0, 0.5, 1.0) and cfg.power == 0.8
    assert cfg.trials_per_level >= 20 and StatisticsConfig().interval == "welch"


@pytest.mark.parametrize("values, key", [
    ({"alpha": 0.0}, "alpha"), ({"power": 1.0}, "power"), ({"success_target": 1.5}, "success_target"),
    ({"trials_per_level": 19}, "trials_per_level"), ({"bootstrap_resamples": 10}, "bootstrap_resamples"),
    ({"bisection_steps": 0}, "bisection_steps"), ({"interval": "z"}, "interval"), ({"search": "grid"}, "search"),
    ({"alphas": 0.05}, "alphas"),
])
def test_a_value_out_of_range_is_one_line_naming_its_key(values, key):
    with pytest.raises(ConfigError) as err:
        build_component(StatisticsConfig, values, "report.statistics", where="configs/cpu.yaml")
    message = str(err.value)
    assert len(message.splitlines()) == 1
    assert message.startswith("configs/cpu.yaml: ") and f"report.statistics.{key}" in message


@pytest.mark.parametrize("levels", [(0.5,), (0.0, 1.0, 1.0), (1.0, 0.0)])
def test_ladder_levels_must_increase(levels):
    with pytest.raises(ConfigError, match="ladder_levels must be two or more"):
        build_component(StatisticsConfig, {"ladder_levels": list(levels)}, "report.statistics")
    with pytest.raises(ValueError, match="ladder_levels"):
        StatisticsConfig(ladder_levels=levels)


def test_a_config_made_in_code_is_checked_too():
    with pytest.raises(ValueError, match="trials_per_level"):
        StatisticsConfig(trials_per_level=5)
    with pytest.raises(ValueError, match="alpha"):
        StatisticsConfig(alpha=1.2)
