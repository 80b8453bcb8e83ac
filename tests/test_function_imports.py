"""Imports sit at the top of a module; inside a function only for an optional stack, or in the command line.

An AST scan of quadgen/, tasks/ and flows/ (docs/ARCHITECTURE.md, "Imports inside functions").
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("quadgen", "tasks", "flows")

#: the command line: each handler imports what its command runs, so `quadgen --help` starts fast
COMMAND_LINE = {"quadgen/cli.py", "quadgen/ops/cli.py", "quadgen/commands/generate.py"}
#: optional stacks (extras, or a simulator only some runs use), and the project's adapters of them
OPTIONAL_STACKS = {
    "pybullet", "pybullet_data", "warp", "mujoco_warp", "ray", "prefect_ray", "dask", "distributed", "prefect_dask",
    "playwright", "onnx", "onnxruntime",
    "quadgen.sim.pybullet_backend", "quadgen.sim.mjwarp_backend",
}
#: files of the other parts of issue 24 (B: metrics, reports, evaluation.policy, sim, utils; C: data,
#: models, robots), which hoist their own imports on their branches; emptied when they are merged
HOISTED_ELSEWHERE = {
    "quadgen/data/dataset.py", "quadgen/data/formats/common.py", "quadgen/data/formats/motion_imitation.py",
    "quadgen/evaluation/policy.py", "quadgen/reports/figures.py", "quadgen/reports/filmstrip.py",
    "quadgen/reports/layout.py", "quadgen/reports/paper_report.py", "quadgen/reports/report.py",
    "quadgen/sim/__init__.py", "quadgen/sim/env.py", "quadgen/utils/progress.py", "quadgen/utils/schema.py",
}


def function_imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import statement inside a function of ``path``."""
    found: list[tuple[int, str]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if in_function and isinstance(child, ast.Import):
                found.extend((child.lineno, alias.name) for alias in child.names)
            elif in_function and isinstance(child, ast.ImportFrom):
                found.append((child.lineno, "." * child.level + (child.module or "")))
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(ast.parse(path.read_text(), filename=str(path)), False)
    return found


def allowed(module: str) -> bool:
    return module in OPTIONAL_STACKS or module.split(".")[0] in OPTIONAL_STACKS


def _sources() -> list[str]:
    return sorted(p.relative_to(REPO).as_posix() for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py"))


def test_no_function_level_import_outside_the_allow_list():
    found = [f"{name}:{line} {module}" for name in _sources() if name not in COMMAND_LINE | HOISTED_ELSEWHERE
             for line, module in function_imports(REPO / name) if not allowed(module)]
    assert not found, "imports inside functions (hoist them, or name the optional stack):\n" + "\n".join(found)


def test_the_allow_list_names_only_files_that_need_it():
    """An entry of the file lists that has nothing left to allow is stale: remove it."""
    stale = [name for name in sorted(COMMAND_LINE | HOISTED_ELSEWHERE)
             if not [m for _, m in function_imports(REPO / name) if not allowed(m)]]
    assert not stale, stale


def test_the_scan_sees_imports_in_functions_methods_and_nested_blocks(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("import os\n\n"
                     "def f():\n    import json\n    if True:\n        from quadgen import vocabulary\n\n"
                     "class C:\n    def m(self):\n        try:\n            import pybullet\n        except ImportError:\n"
                     "            pass\n        from . import sibling\n")
    assert function_imports(probe) == [(4, "json"), (6, "quadgen"), (11, "pybullet"), (14, ".")]
    assert [m for _, m in function_imports(probe) if not allowed(m)] == ["json", "quadgen", "."]


def test_the_command_line_loads_neither_prefect_nor_mlflow_nor_the_flows():
    """What the allow-list buys: `quadgen --help` and `quadgen config show` do not import the orchestration stack."""
    code = ("import sys, quadgen.cli; "
            "print(sorted(m for m in ('prefect', 'mlflow', 'pandas', 'flows', 'tasks') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert out.stdout.strip() == "[]", out.stderr
