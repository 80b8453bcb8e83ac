"""Content-addressed stage outputs, and the Prefect cache key built on them.

A stage writes into ``<run_root>/<profile>/<stage>/<key>/`` where ``key``
hashes the stage's config sections, the fingerprints of its inputs and the
source code it runs. The directory is written atomically and marked complete
with ``_SUCCESS``; a rerun with the same key finds it and does nothing, a
changed config, input or code gives a new key and recomputes only that stage.

Prefect's task cache is keyed on the same string, plus a marker that the
directory still exists, so deleting an output directory forces a recompute
instead of returning a path to nothing.

Concurrency: every build of ``<key>`` holds an exclusive ``flock`` on
``<key>.lock`` beside it. A second process (or task) building the same key
waits, saying which PID holds the lock, and then finds the finished output and
reuses it; two writers can never share one ``<key>.partial/``. The lock also
tells a dead build from a running one without trusting PIDs: work directories
(``.partial`` or an atomic write's ``.tmp-``) whose lock nobody holds belong to
no live process, so a new build cleans them (or, for its own key, resumes them).
"""

from __future__ import annotations

import ast
import contextlib
import fcntl
import hashlib
import json
import os
import re
import shutil
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator

from quadgen.errors import user_error_types
from quadgen.stages.config import QuadgenConfig
from quadgen.training.trainer import TrainingDiverged
from quadgen.utils.io import TEMP_PREFIX, atomic_dir, atomic_write_json

SUCCESS = "_SUCCESS"
PROJECT_ROOT = Path(__file__).resolve().parents[1]
#: Top-level packages whose sources count as the project's code.
PROJECT_PACKAGES = ("quadgen", "tasks", "flows")
#: A string naming a project module, as rsl-rl's ``resolve_callable`` or a lazy registry takes it
#: (``"quadgen.rl.amp_ppo:AMPPPO"``): counted like an import.
_MODULE_STRING = re.compile(rf"^(?:{'|'.join(PROJECT_PACKAGES)})(?:\.\w+)+(?::\w+)?$")
PARTIAL = ".partial"
LOCK = ".lock"
#: written into a ``.partial`` directory by the process working in it (host, pid, start time)
OWNER = "_OWNER.json"
REPO_PACKAGES = Path(__file__).resolve().parents[1] / "quadgen"


def _module_file(name: str, root: Path) -> Path | None:
    """The source file of the project module ``name`` (a module or a package's ``__init__``), or None."""
    if name.split(".")[0] not in PROJECT_PACKAGES:
        return None
    base = root.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` but the bodies of ``if TYPE_CHECKING:`` (imports for annotations only,
    never executed)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                todo.extend(child.orelse)
                continue
            todo.append(child)


#: ``ast.parse`` is not thread-safe in CPython 3.11 (concurrent calls fail with "AST constructor
#: recursion depth mismatch"), and flows compute stage keys from worker threads: parse under a lock,
#: and once per file version.
_PARSE_LOCK = threading.Lock()
_IMPORTS: dict[tuple[str, int, int, str], frozenset[str]] = {}


def imported_names(path: Path, module: str) -> set[str]:
    """Every module ``path`` may import: top-level and in-function imports, ``from X import Y`` as
    both ``X`` and ``X.Y`` (Y may be a submodule), relative imports resolved, module-path strings."""
    info = path.stat()
    key = (str(path), info.st_mtime_ns, info.st_size, module)
    with _PARSE_LOCK:
        if key not in _IMPORTS:
            _IMPORTS[key] = frozenset(_parse_imports(path, module))
        return set(_IMPORTS[key])


def _parse_imports(path: Path, module: str) -> set[str]:
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: set[str] = set()
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                source = f"{base}.{node.module}" if node.module else base
            else:
                source = node.module or ""
            names.add(source)
            names.update(f"{source}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _MODULE_STRING.match(node.value):
            names.add(node.value.split(":")[0])
    return names


def import_closure(*entries: str, root: Path | None = None) -> dict[str, Path]:
    """Project modules that running ``entries`` can execute: the modules they import, transitively,
    inside ``quadgen/``, ``tasks/`` and ``flows/`` (imports inside functions included), with the
    packages that contain them (importing ``a.b.c`` runs ``a/__init__`` and ``a/b/__init__``)."""
    root = root or PROJECT_ROOT
    found: dict[str, Path] = {}
    todo = list(entries)
    while todo:
        name = todo.pop()
        parts = name.split(".")
        for i in range(1, len(parts) + 1):  # the module and every package above it
            candidate = ".".join(parts[:i])
            if candidate in found:
                continue
            path = _module_file(candidate, root)
            if path is None:
                if candidate == name and name in entries:
                    raise ValueError(f"code_fingerprint: {name!r} is not a module of {PROJECT_PACKAGES} under {root}")
                continue
            found[candidate] = path
            todo.extend(imported_names(path, candidate))
    return found


def code_fingerprint(*entries: str, root: Path | None = None) -> str:
    """Hash of the source a stage runs: the import closure of its entry modules (e.g.
    ``quadgen.stages.policy``) and the data files (``*.json``) beside those modules."""
    root = root or PROJECT_ROOT
    files = set(import_closure(*entries, root=root).values())
    files |= {data for path in list(files) for data in path.parent.glob("*.json")}
    h = hashlib.sha256()
    for path in sorted(files):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def stage_key(cfg: QuadgenConfig, sections: tuple[str, ...], inputs: dict[str, str], code: str) -> str:
    payload = {"config": cfg.section_hash(*sections), "inputs": inputs, "code": code}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def stage_dir(cfg: QuadgenConfig, stage: str, key: str) -> Path:
    return cfg.stage_dir(stage) / key


def is_complete(path: Path) -> bool:
    return (path / SUCCESS).exists()


def lock_path(out: Path) -> Path:
    return out.with_name(out.name + LOCK)


def _holder(lock: Path) -> str:
    try:
        return lock.read_text().strip() or "unknown"
    except OSError:
        return "unknown"


@contextlib.contextmanager
def stage_lock(out: Path, say: Callable[[str], None] | None = None) -> Iterator[None]:
    """Hold the exclusive lock of stage output ``out`` (blocking; the wait is announced once).

    The lock file is never deleted: removing it while another process waits on
    it would let a third one lock a fresh file and run beside the first.
    """
    say = say or _say
    lock = lock_path(out)
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            started = time.time()
            say(f"[stage] {out.parent.name}/{out.name} is being built by process {_holder(lock)}; "
                f"waiting for it to finish (lock {lock})")
            fcntl.flock(fd, fcntl.LOCK_EX)
            say(f"[stage] {out.parent.name}/{out.name}: lock released after {time.time() - started:.1f} s")
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode())
        yield
    finally:
        os.close(fd)  # releases the flock


def _is_locked(out: Path) -> bool:
    """Whether a live process holds the lock of ``out`` right now (never waits)."""
    lock = lock_path(out)
    if not lock.exists():
        return False
    fd = os.open(lock, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_stage(
    cfg: QuadgenConfig,
    stage: str,
    key: str,
    build: Callable[[Path], dict[str, Any]],
    keep: int | None = 3,
) -> tuple[Path, dict[str, Any], bool]:
    """Run ``build(tmp_dir)`` unless the output exists; returns (dir, summary, cached).

    ``keep``: how many outputs of the stage to keep (older keys are dropped); None keeps
    all, for stages with many outputs side by side (one per policy). A concurrent build
    of the same key is waited for and its output reused."""
    out = stage_dir(cfg, stage, key)
    if is_complete(out):
        return out, json.loads((out / SUCCESS).read_text()), True
    with stage_lock(out):
        if is_complete(out):  # built by the process we waited for
            return out, json.loads((out / SUCCESS).read_text()), True
        clean_stale_work(out.parent, keep=keep)
        started = time.time()
        with atomic_dir(out) as tmp:
            summary = build(Path(tmp)) or {}
            summary = {"stage": stage, "key": key, "seconds": round(time.time() - started, 3)} | summary
            (Path(tmp) / SUCCESS).write_text(json.dumps(summary, indent=1, default=str))
        if keep is not None:
            _prune_siblings(out, keep=keep)
    return out, summary, False


def run_resumable_stage(
    cfg: QuadgenConfig,
    stage: str,
    key: str,
    build: Callable[[Path], dict[str, Any]],
    keep: int | None = 3,
) -> tuple[Path, dict[str, Any], bool]:
    """Like :func:`run_stage`, for long work that checkpoints as it goes.

    The work happens in ``<key>.partial/``, which survives a kill so that a
    rerun resumes from its checkpoints; only a finished build is renamed to
    ``<key>/``. ``build`` must itself be resumable (skip what is done). The
    partial directory names its owner in ``_OWNER.json``; a rerun says whose
    work it resumes.
    """
    out = stage_dir(cfg, stage, key)
    if is_complete(out):
        return out, json.loads((out / SUCCESS).read_text()), True
    with stage_lock(out):
        if is_complete(out):  # built by the process we waited for
            return out, json.loads((out / SUCCESS).read_text()), True
        clean_stale_work(out.parent, keep=keep)
        work = out.with_name(out.name + PARTIAL)
        if (work / OWNER).exists():
            _say(f"[stage] {stage}/{key}: resuming the work of {_owner_text(work)} in {work}")
        work.mkdir(parents=True, exist_ok=True)
        atomic_write_json(work / OWNER, {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()})
        started = time.time()
        summary = build(work) or {}
        summary = {"stage": stage, "key": key, "seconds": round(time.time() - started, 3)} | summary
        (work / SUCCESS).write_text(json.dumps(summary, indent=1, default=str))
        (work / OWNER).unlink(missing_ok=True)
        if out.exists():
            shutil.rmtree(out)
        work.rename(out)
        if keep is not None:
            _prune_siblings(out, keep=keep)
    return out, summary, False


def _owner_text(work: Path) -> str:
    try:
        doc = json.loads((work / OWNER).read_text())
        return f"process {doc['pid']} on {doc['host']} (started {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(doc['started']))})"
    except (OSError, ValueError, KeyError, TypeError):
        return "an earlier process"


def _work_key(path: Path) -> str | None:
    """The stage key a work directory belongs to: ``<key>.partial`` or ``.tmp-<hex>-<key>``."""
    name = path.name
    if name.endswith(PARTIAL):
        return name[: -len(PARTIAL)]
    if name.startswith(TEMP_PREFIX):
        return name[len(TEMP_PREFIX):].partition("-")[2] or None
    if name.startswith(".old-"):
        return name[len(".old-"):].partition("-")[2] or None
    return None


def clean_stale_work(stage_root: Path, keep: int | None) -> list[Path]:
    """Remove work directories of a stage that no live process owns, and that no rerun can use.

    A directory is owned while its key's lock is held (see :func:`stage_lock`).
    Unowned, it is removed when it is an atomic write's temporary (a killed
    short stage: nothing to resume), when its key is already complete, or when
    the stage keeps only ``keep`` outputs and the partial is older than the
    oldest kept one (it would have been pruned had it finished). Other unowned
    ``.partial`` directories are kept: a rerun of their key resumes them.
    """
    if not stage_root.is_dir():
        return []
    complete = sorted((p for p in stage_root.iterdir() if p.is_dir() and is_complete(p)),
                      key=lambda p: (p / SUCCESS).stat().st_mtime, reverse=True)
    oldest_kept = (complete[keep - 1] / SUCCESS).stat().st_mtime if keep and len(complete) >= keep else None
    removed = []
    for path in stage_root.iterdir():
        key = _work_key(path)
        if key is None or not path.is_dir() or _is_locked(stage_root / key):
            continue
        temporary = not path.name.endswith(PARTIAL)
        superseded = is_complete(stage_root / key)
        too_old = oldest_kept is not None and path.stat().st_mtime < oldest_kept
        if temporary or superseded or too_old:
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    if removed:
        _say(f"[stage] removed {len(removed)} work director{'y' if len(removed) == 1 else 'ies'} of dead processes "
             f"under {stage_root}: {', '.join(p.name for p in removed)}")
    return removed


def _prune_siblings(out: Path, keep: int) -> None:
    """Keep the newest ``keep`` complete outputs of a stage; older keys are dropped."""
    siblings = [p for p in out.parent.iterdir() if p.is_dir() and is_complete(p)]
    siblings.sort(key=lambda p: (p / SUCCESS).stat().st_mtime, reverse=True)
    for old in siblings[keep:]:
        shutil.rmtree(old, ignore_errors=True)


def prefect_cache_key(stage: str) -> Callable[[Any, dict[str, Any]], str | None]:
    """A Prefect ``cache_key_fn``: the stage key while its output directory exists, else no caching.

    No key for a missing output means Prefect neither returns a stale path nor
    persists a result record for that run: records exist once per finished key,
    not once per run."""

    def key_fn(context: Any, parameters: dict[str, Any]) -> str | None:
        cfg: QuadgenConfig = parameters["cfg"]
        key: str = parameters["key"]
        out = stage_dir(cfg, stage, key)
        if not is_complete(out):
            return None
        where = hashlib.sha256(str(out).encode()).hexdigest()[:12]
        return f"quadgen-{stage}-{key}-{where}-present"

    return key_fn


def retry_transient(task: Any, task_run: Any, state: Any) -> bool:
    """Prefect ``retry_condition_fn``: retry I/O hiccups, never bad input or a diverged run."""
    try:
        state.result(raise_on_failure=True)
    except user_error_types() + (TrainingDiverged, FileNotFoundError, ValueError, TypeError, KeyError):
        return False
    except Exception:
        return True
    return False
