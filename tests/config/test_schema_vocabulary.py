"""The profile schema takes its gaits, arms, simulators and profiles from quadgen.vocabulary, nowhere else."""

from __future__ import annotations

import ast
import typing
from pathlib import Path

from quadgen import vocabulary as V
from quadgen.stages import config as C

REPO = Path(__file__).resolve().parents[2]


def _choices(model, field: str) -> tuple[str, ...]:
    annotation = model.model_fields[field].annotation
    if typing.get_origin(annotation) is list:
        (annotation,) = typing.get_args(annotation)
    return typing.get_args(annotation)


def test_the_schema_choices_are_the_vocabulary():
    assert _choices(C.QuadgenConfig, "profile") == V.PROFILES == C.PROFILES
    assert _choices(C.AmpConfig, "gaits") == V.GAITS
    assert _choices(C.AmpConfig, "arms") == V.ARMS
    assert _choices(C.PolicyEvalConfig, "simulators") == V.SIMULATORS
    assert _choices(C.ReportConfig, "filmstrip_gaits") == V.GAITS


def test_the_label_table_has_every_raw_label_but_unknown():
    assert sorted(V.LABEL_COLUMNS) == sorted(set(V.GAIT_LABELS) - {"unknown"})


def test_no_name_list_is_typed_out_in_the_schema_or_the_data_stage():
    """A tuple or Literal that spells two or more gait, arm, simulator or profile names is a second list."""
    names = set(V.GAITS) | set(V.ARMS) | set(V.SIMULATORS) | set(V.PROFILES) | set(V.GAIT_LABELS)
    found = []
    for path in (REPO / "quadgen" / "stages" / "config.py", REPO / "quadgen" / "stages" / "data_prep.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            elements = node.elts if isinstance(node, (ast.Tuple, ast.List)) else []
            spelled = [e.value for e in elements if isinstance(e, ast.Constant) and e.value in names]
            if len(spelled) >= 2 and len(spelled) == len(elements) and not _is_default_arms(spelled):
                found.append(f"{path.name}:{node.lineno} {spelled}")
    assert not found, found


def _is_default_arms(spelled: list[str]) -> bool:
    # the default arms of a profile are a choice among the names, not the list of them
    return spelled == ["mocap", "generated", "timescaled"]
