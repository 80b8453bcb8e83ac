"""The import-linter layers contract (pyproject.toml) names every package and top-level module of the project.

import-linter checks the order of what a contract names; a module it does not name is in no layer and
goes unchecked (issue 24 found evaluation.targets and two ops modules so). The contract names packages,
so this test only has to look at the children of quadgen/ and the two other root packages.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def contract(contract_id: str) -> dict:
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]
    (found,) = [c for c in config["contracts"] if c["id"] == contract_id]
    return found


def layer_names(layers: list[str]) -> set[str]:
    return {name.strip() for layer in layers for name in layer.replace("|", ":").split(":")}


def children(package: Path, prefix: str) -> set[str]:
    modules = {f"{prefix}.{p.stem}" for p in package.glob("*.py") if p.name != "__init__.py"}
    packages = {f"{prefix}.{p.name}" for p in package.iterdir() if (p / "__init__.py").is_file()}
    return modules | packages


def test_every_child_of_quadgen_and_both_other_roots_is_in_a_layer():
    named = layer_names(contract("layers")["layers"])
    expected = children(REPO / "quadgen", "quadgen") | {"flows", "tasks"}
    assert expected - named == set(), "in no layer"
    assert named - expected == set(), "named but not a module or package"


def test_the_library_order_of_issue_24():
    layers = contract("layers")["layers"]
    library = layers[layers.index("quadgen.stages") + 1:layers.index("quadgen.utils")]
    assert library == ["quadgen.evaluation", "quadgen.rl", "quadgen.baselines | quadgen.reports",
                       "quadgen.sim | quadgen.training | quadgen.metrics", "quadgen.data | quadgen.models",
                       "quadgen.robots"]


def test_no_contract_ignores_an_import():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]
    assert [c["id"] for c in config["contracts"] if c.get("ignore_imports")] == []
