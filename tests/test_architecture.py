"""The package's structure (docs/ARCHITECTURE.md): one error hierarchy, no private imports, no cycles.

The layer order itself is import-linter's contract (pyproject ``[tool.importlinter]``, run by
``.ci/run``); these tests check what it cannot: every user error class is a ``QuadgenError`` and
the command line reports each as its message with exit status 2, no module imports an
underscore name of another module, and the module graph has no import cycle beyond the one the
config move of issue 11 removes.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

import quadgen
from quadgen import cli
from quadgen.errors import QuadgenError
from quadgen.ops import cli as ops_cli

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("quadgen", "tasks", "flows")
#: exceptions of the package that are not user errors, and why
NOT_USER_ERRORS = {
    # control flow: a stop request unwinds the training loops like KeyboardInterrupt (a BaseException)
    "quadgen.utils.interrupt.StopRequested",
    # control flow inside the downloader: one attempt ran past its time limit and is retried like a
    # dropped connection; it never leaves quadgen.data.download (the last failure is a DownloadError)
    "quadgen.data.download._Overdue",
}
#: no module may be part of an import cycle (issue 11's config move removed the last one, which ran
#: through quadgen.stages.config and the components that built their config with it)
CONFIG_CYCLE: set[str] = set()


def _all_modules() -> list[str]:
    names = []
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        names.append(pkg)
        names += [m.name for m in pkgutil.walk_packages(mod.__path__, prefix=f"{pkg}.")]
    return sorted(names)


def _import_all() -> list[object]:
    modules = []
    for name in _all_modules():
        try:
            modules.append(importlib.import_module(name))
        except ModuleNotFoundError as exc:  # an optional extra (mujoco_warp, warp) that is not installed
            if (exc.name or "").split(".")[0] in PACKAGES:
                raise
    return modules


def _exception_classes() -> list[type[BaseException]]:
    found = {}
    for module in _import_all():
        for obj in vars(module).values():
            if inspect.isclass(obj) and issubclass(obj, BaseException) and obj.__module__.split(".")[0] in PACKAGES:
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return [found[k] for k in sorted(found)]


EXCEPTIONS = _exception_classes()
USER_ERRORS = [e for e in EXCEPTIONS if issubclass(e, QuadgenError)]


def test_the_walk_finds_the_errors_of_every_layer():
    names = {e.__name__ for e in USER_ERRORS}
    # one of each layer: library (data, rl), application (config, locate), flows, the command line
    assert {"ConfigError", "ClipError", "MotionFormatError", "DownloadError", "ExportError", "MotionLibraryError",
            "NotFound", "MissingGaitData", "UsageError"} <= names


@pytest.mark.parametrize("exc", EXCEPTIONS, ids=lambda e: f"{e.__module__}.{e.__qualname__}")
def test_every_exception_of_the_package_is_a_user_error(exc):
    if f"{exc.__module__}.{exc.__qualname__}" in NOT_USER_ERRORS:
        assert not issubclass(exc, QuadgenError)
        return
    assert issubclass(exc, QuadgenError), f"{exc.__module__}.{exc.__qualname__} must subclass QuadgenError"


def _instance(exc: type[QuadgenError]) -> QuadgenError:
    try:
        return exc("settings.yaml: field 'x': out of range")
    except TypeError:  # (path, problem) errors such as MotionFormatError
        return exc("settings.yaml", "field 'x': out of range")


@pytest.mark.parametrize("exc", USER_ERRORS, ids=lambda e: e.__qualname__)
@pytest.mark.parametrize("main", [cli.main, ops_cli.main], ids=["quadgen", "ops"])
def test_the_cli_turns_each_user_error_into_its_message_and_exit_2(exc, main, monkeypatch, capsys):
    error = _instance(exc)

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(cli, "_dispatch", fail)
    monkeypatch.setattr(ops_cli, "load_config", fail)
    argv = ["config", "show"] if main is cli.main else ["services", "status"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"quadgen: error: {error}\n"
    assert "Traceback" not in err and "settings.yaml" in err


def test_a_bad_motion_file_is_one_line_and_exit_2_from_the_real_command(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"LoopMode": "Wrap", "FrameDuration": 0.02, "Frames": [[0.0] * 7, [0.0] * 7]}))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", "quadgen.cli", "data", "inspect", str(bad), "--robot", "a1"],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"quadgen: error: {bad}"), proc.stderr


def _private_imports(path: Path) -> list[str]:
    out = []
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module != "__future__":
            out += [f"{path}:{node.lineno} from {node.module} import {a.name}" for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")]
        elif isinstance(node, ast.Import):
            out += [f"{path}:{node.lineno} import {a.name}" for a in node.names
                    if any(part.startswith("_") and not part.startswith("__") for part in a.name.split("."))]
    return out


def test_no_module_imports_a_private_name_of_another():
    found = [hit for pkg in PACKAGES for p in sorted((REPO / pkg).rglob("*.py")) for hit in _private_imports(p)]
    assert not found, "\n".join(found)


def test_the_private_import_check_sees_one(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("from quadgen.training.pipeline import jsonable\nfrom quadgen.utils import _hidden\n")
    assert _private_imports(probe) == [f"{probe}:2 from quadgen.utils import _hidden"]


def _cycles(graph: grimp.ImportGraph) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan), imports inside functions included."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.find_modules_directly_imported_by(v)):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(component)

    for module in sorted(graph.modules):
        if module not in index:
            visit(module)
    return found


def test_no_import_cycle():
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    graph = grimp.build_graph(*PACKAGES, include_external_packages=False)
    assert len(graph.modules) > 100
    for cycle in _cycles(graph):
        assert cycle <= CONFIG_CYCLE, f"import cycle: {sorted(cycle)}"


def test_the_cycle_check_sees_one():
    graph = grimp.ImportGraph()
    for m in ("pkg", "pkg.a", "pkg.b", "pkg.c"):
        graph.add_module(m)
    graph.add_import(importer="pkg.a", imported="pkg.b")
    graph.add_import(importer="pkg.b", imported="pkg.a")
    graph.add_import(importer="pkg.c", imported="pkg.a")
    assert _cycles(graph) == [{"pkg.a", "pkg.b"}]


def test_quadgen_is_importable_without_the_orchestration_layers():
    code = "import sys, quadgen.stages.generate, quadgen.baselines.rsmt; print(sorted(m for m in ('tasks', 'flows') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(REPO)}).stdout
    assert out.strip() == "[]"
    assert quadgen.__name__ == "quadgen"
