"""The Prefect API a ``quadgen`` flow process talks to, and a temporary server that dies with it.

Without ``PREFECT_API_URL``, Prefect starts a temporary ("ephemeral") API
server itself: a ``uvicorn`` child process that is stopped by an ``atexit``
hook. A process killed by SIGKILL or the out-of-memory killer runs no hook, so
that server (about 230 MB and a port) outlived every killed flow. Here quadgen
starts the same temporary server itself, before Prefect would, with the
Linux parent-death signal (``prctl(PR_SET_PDEATHSIG)``): the kernel sends the
server SIGKILL the moment the flow process dies, however it dies. Prefect then
finds ``PREFECT_API_URL`` set and uses that server instead of starting one.

Task results that Prefect persists for its cache go under the run root
(``<run_root>/prefect-results``), beside the outputs they point at, instead of
``~/.prefect/storage``; so does the server's database (``<run_root>/prefect-server/prefect.db``,
unless ``$PREFECT_API_DATABASE_CONNECTION_URL`` names one): a run never sees or serves the flow
runs of other run roots from a shared ``~/.prefect/prefect.db``. The server checks the ``Host``
header (:func:`quadgen.ops.prefect_service.temporary_app`, against DNS rebinding) and allows
cross-origin reads from its own origin only (Prefect's default is ``*``).
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import prefect
import prefect.context
from prefect.events.worker import EventsWorker
from prefect.logging.handlers import APILogHandler
from prefect.settings import (
    PREFECT_API_URL,
    PREFECT_HOME,
    PREFECT_RESULTS_LOCAL_STORAGE_PATH,
    PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS,
    temporary_settings,
)

from quadgen.errors import QuadgenError

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
#: the least time the server gets to start (its migrations take tens of seconds on a loaded machine);
#: Prefect's own PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS raises it
MIN_STARTUP_TIMEOUT_S = 120.0


class PrefectServerError(QuadgenError):
    """The temporary Prefect server did not come up."""


def _die_with_parent(parent_pid: int) -> None:
    """``preexec_fn`` of the server: SIGKILL when the process that started it dies. Not SIGTERM: uvicorn
    catches that from the moment it starts and finishes its startup (database migrations, 10+ s) before
    it exits; a server whose flow is gone has nothing to finish (its SQLite database is journaled)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def free_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def server_command(port: int) -> list[str]:
    """The command of Prefect's own temporary server (prefect.server.api.server.SubprocessASGIServer),
    its app behind a Host header check."""
    return [sys.executable, "-m", "uvicorn", "--app-dir", str(Path(prefect.__file__).parent.parent),
            "--factory", "quadgen.ops.prefect_service:temporary_app", "--host", "127.0.0.1", "--port", str(port),
            "--log-level", "error", "--lifespan", "on"]


def server_database_url(run_root: Path) -> str:
    """The temporary server's database: under the run root, unless the user configured one."""
    own = os.environ.get("PREFECT_API_DATABASE_CONNECTION_URL") or os.environ.get("PREFECT_SERVER_DATABASE_CONNECTION_URL")
    return own or f"sqlite+aiosqlite:///{Path(run_root) / 'prefect-server' / 'prefect.db'}"


def start_temporary_server(log: Path | None = None, timeout_s: float | None = None,
                           run_root: Path | None = None) -> tuple[subprocess.Popen, str]:
    """Start a temporary Prefect API server bound to 127.0.0.1 that dies with this process; (process, api url).
    ``run_root``: where its database lives (default: beside ``log``, else Prefect's home)."""
    if timeout_s is None:
        timeout_s = max(float(PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS.value()), MIN_STARTUP_TIMEOUT_S)
    if run_root is None and log is not None:
        run_root = log.parent
    with _startup_lock(run_root):
        return _start(log, timeout_s, run_root)


@contextlib.contextmanager
def _startup_lock(run_root: Path | None = None) -> Iterator[None]:
    """One server at a time migrates the database of a run root (two flows started at once on a fresh
    run root otherwise race in the migration and one fails)."""
    if run_root is None:
        home = Path(PREFECT_HOME.value()).expanduser()
    else:
        home = Path(run_root) / "prefect-server"
    home.mkdir(parents=True, exist_ok=True)
    fd = os.open(home / ".quadgen-server-start.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _start(log: Path | None, timeout_s: float, run_root: Path | None = None) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = os.environ | {"PREFECT_UI_ENABLED": "0", "PREFECT__SERVER_EPHEMERAL": "1", "PREFECT__SERVER_FINAL": "1",
                        "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
                        # no wildcard CORS: only the server's own origin may read its answers cross-origin
                        "PREFECT_SERVER_CORS_ALLOWED_ORIGINS": f"http://127.0.0.1:{port}"}
    if run_root is not None:
        env["PREFECT_API_DATABASE_CONNECTION_URL"] = server_database_url(run_root)
    env.pop("PREFECT_API_URL", None)
    out = log.open("ab") if log else subprocess.DEVNULL
    parent = os.getpid()
    proc = subprocess.Popen(server_command(port), env=env, stdout=out, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, preexec_fn=lambda: _die_with_parent(parent))
    if log:
        out.close()
    api = f"http://127.0.0.1:{port}/api"
    deadline = time.monotonic() + timeout_s
    with httpx.Client(timeout=2.0) as client:
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise PrefectServerError(f"the temporary Prefect server exited with code {proc.returncode} "
                                         f"at startup{f' (see {log})' if log else ''}")
            try:
                if client.get(f"{api}/health").status_code == 200:
                    return proc, api
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
    stop_server(proc)
    raise PrefectServerError(f"the temporary Prefect server did not answer at {api} within {timeout_s:g} s")


def stop_server(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def flow_runtime(run_root: Path) -> Iterator[str]:
    """Where this process's flows report to; yields the Prefect API URL.

    ``$PREFECT_API_URL`` when set (a ``quadgen services up`` server or yours);
    otherwise a temporary server started here, stopped on exit and killed by
    the kernel if this process dies first. Cached task results go to
    ``<run_root>/prefect-results`` unless ``$PREFECT_RESULTS_LOCAL_STORAGE_PATH`` says otherwise.
    """
    saved = {k: os.environ.get(k) for k in ("PREFECT_API_URL", "PREFECT_RESULTS_LOCAL_STORAGE_PATH")}
    saved_global = prefect.context.GLOBAL_SETTINGS_CONTEXT  # e.g. a test harness's, put back on exit
    storage = os.environ.get("PREFECT_RESULTS_LOCAL_STORAGE_PATH") or str(Path(run_root) / "prefect-results")
    proc = None
    api = os.environ.get("PREFECT_API_URL", "").strip()
    try:
        if not api:
            Path(run_root).mkdir(parents=True, exist_ok=True)
            proc, api = start_temporary_server(Path(run_root) / "prefect-temporary-server.log", run_root=Path(run_root))
        # the environment for worker processes (process-pool task runner), the settings for this one
        os.environ["PREFECT_API_URL"] = api
        os.environ["PREFECT_RESULTS_LOCAL_STORAGE_PATH"] = storage
        # and for this process's threads that start with an empty context: they read Prefect's global
        # settings, built when prefect was imported (no API URL). The process-pool task runner forwards
        # its workers' events and logs from such a thread, which then started an ephemeral server of its
        # own, whose empty database refused the task runs ("FOREIGN KEY constraint failed") and which
        # outlived the flow.
        prefect.context.refresh_global_settings_context()
        with temporary_settings(updates={PREFECT_API_URL: api, PREFECT_RESULTS_LOCAL_STORAGE_PATH: storage}):
            yield api
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        if proc is not None:
            _drain_prefect_workers()
            stop_server(proc)
        prefect.context.GLOBAL_SETTINGS_CONTEXT = saved_global


def _drain_prefect_workers(timeout_s: float = 10.0) -> None:
    """Send the flow's last logs and events before the server they go to stops (else Prefect prints
    'Error logging to API' at exit)."""
    for logger in [logging.getLogger(), *(logging.getLogger(n) for n in list(logging.root.manager.loggerDict))]:
        for handler in getattr(logger, "handlers", []):
            if isinstance(handler, APILogHandler):
                handler.flush()
                break
    try:
        EventsWorker.drain_all(timeout=timeout_s)
    except Exception:  # noqa: BLE001 - best effort at shutdown; the flow's own result is already final
        pass
