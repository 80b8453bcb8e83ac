"""The vocabulary agrees with every place that must spell the same names (schemas, registries, readers)."""

from __future__ import annotations

import typing

from quadgen import vocabulary as V
from quadgen.baselines import interpolation
from quadgen.stages.config import Arm, PolicyEvalConfig
from quadgen.data.gait import IDEAL_PATTERNS
from quadgen.reports import table1
from quadgen.sim.registry import BACKENDS
from tasks.baselines import BASELINES


def test_the_config_schema_accepts_exactly_the_vocabulary():
    assert typing.get_args(Arm) == V.ARMS
    simulators = typing.get_args(PolicyEvalConfig.model_fields["simulators"].annotation)[0]
    assert typing.get_args(simulators) == V.SIMULATORS


def test_every_evaluation_simulator_has_a_backend():
    assert set(V.SIMULATORS) <= set(BACKENDS)


def test_every_style_has_a_raw_label_and_an_ideal_footfall_pattern():
    assert sorted(V.STYLE_OF_LABEL.values()) == sorted(V.GAITS)
    for label in V.STYLE_OF_LABEL:
        assert label in V.GAIT_LABELS
        offsets, duty = IDEAL_PATTERNS[label]
        assert len(offsets) == len(V.FOOT_NAMES) and 0 < duty <= 1


def test_the_method_registry_drives_table1_and_the_baselines_task():
    trivial = [m for m in V.METHOD_REGISTRY.values() if m.kind == "trivial"]
    assert trivial, "Table I needs its trivial in-betweens"
    for method in trivial:  # the function each trivial method names exists and in-betweens
        assert callable(getattr(interpolation, method.interpolation))
    assert table1.METHODS == V.TABLE_METHODS and V.GROUND_TRUTH not in table1.METHODS
    assert set(table1.METHOD_LABELS) == set(V.METHOD_REGISTRY)
    assert set(BASELINES) == {n for n, m in V.METHOD_REGISTRY.items() if m.kind != "learned"}
    assert V.OURS in V.REQUIRED_METHODS and all(V.METHOD_REGISTRY[m].kind == "learned" for m in V.REQUIRED_METHODS)


def test_control_arms_and_generated_arms_are_arms():
    assert set(V.CONTROL_ARMS) <= set(V.ARMS) and set(V.ARMS_FROM_GENERATED) <= set(V.ARMS)
