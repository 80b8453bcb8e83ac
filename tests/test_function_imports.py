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
#: imports that must wait for a setting: (file, module) -> why
DEFERRED = {
    # the filmstrip worker process sets MUJOCO_GL first; mujoco picks its GL backend once, at import
    ("quadgen/reports/filmstrip.py", "mujoco"): "MUJOCO_GL",
    ("quadgen/reports/filmstrip.py", "quadgen.robots.mujoco_model"): "MUJOCO_GL",
    # Prefect's server app is built only in the temporary server's uvicorn child (--factory), not in every
    # quadgen process that imports the service module
    ("quadgen/ops/prefect_service.py", "prefect.server.api.server"): "server child",
    ("quadgen/ops/prefect_service.py", "starlette.middleware.trustedhost"): "server child",
}
#: files still being hoisted on a branch that has not merged (empty when none is)
HOISTED_ELSEWHERE: set[str] = set()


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
             for line, module in function_imports(REPO / name)
             if not allowed(module) and (name, module) not in DEFERRED]
    assert not found, "imports inside functions (hoist them, or name the optional stack):\n" + "\n".join(found)


def test_the_allow_list_names_only_files_that_need_it():
    """An entry of the file lists that has nothing left to allow is stale: remove it."""
    stale = [name for name in sorted(COMMAND_LINE | HOISTED_ELSEWHERE)
             if not [m for _, m in function_imports(REPO / name) if not allowed(m)]]
    stale += [f"{name}: {module}" for name, module in sorted(DEFERRED)
              if module not in [m for _, m in function_imports(REPO / name)]]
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
