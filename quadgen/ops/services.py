"""Local Prefect and MLflow servers: start, stop and report them (``quadgen services``).

Both run as detached subprocesses (their own session and process group) that
outlive the command that started them. Everything they keep lives in the state
directory (``<run_root>/services`` by default)::

    prefect.json / mlflow.json   PID file: pid, argv, start time, URL
    prefect.log  / mlflow.log    stdout + stderr
    prefect-home/                PREFECT_HOME of the server (its SQLite database),
                                 so the user's ~/.prefect is never touched

The MLflow server serves the same store the flows write to
(``cfg.tracking_uri()``), so its dashboard shows every run whether or not the
flows were pointed at it. When the tracking URI is already an ``http(s)`` server
it is reported as external and nothing is started.

``services_down`` stops only processes this module started: the PID file must
name a live process whose command line and start time are the ones recorded.
A PID that the system has since given to another program is left alone.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

from quadgen.errors import QuadgenError
from quadgen.stages.ops_config import ServicesConfig
from quadgen.utils.io import atomic_write_json

SERVICES = ("prefect", "mlflow")
_POLL_S = 0.25
#: Popen handles of the servers started by this process: polled so they are reaped, not left as zombies.
_CHILDREN: dict[int, subprocess.Popen] = {}


class ServiceError(QuadgenError):
    """A service that cannot be started, reached or stopped as asked."""


@dataclass(frozen=True)
class ServiceSpec:
    """How to run one server."""

    name: str
    argv: list[str]
    env: dict[str, str]
    #: Dashboard URL shown to the user.
    url: str
    health_url: str
    host: str
    port: int
    #: Set when the service is not ours to run (an MLflow tracking server elsewhere).
    external: bool = False


@dataclass(frozen=True)
class ServiceStatus:
    name: str
    #: ``running`` | ``starting`` (alive, health check failing) | ``stopped`` | ``stale``
    #: (a PID file whose process is gone or is another program) | ``external`` | ``unreachable``.
    state: str
    url: str
    pid: int | None = None
    log: str = ""
    detail: str = ""
    #: Seconds from start to a passing health check (``services_up`` only, when it started the server).
    startup_s: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# ------------------------------------------------------------------- specs
def state_dir(cfg, services: ServicesConfig | None = None) -> Path:
    return _services(cfg, services).resolve_state_dir(cfg.run_root())


def _services(cfg, services: ServicesConfig | None) -> ServicesConfig:
    if services is not None:
        return services
    return getattr(cfg, "services", None) or ServicesConfig()


def allowed_hosts(host: str, extra: Sequence[str] = ()) -> list[str]:
    """Host header values a server on ``host`` answers: the loopback names, the host itself (on
    ``0.0.0.0``: this machine's name) and ``extra`` (``services.allowed_hosts``)."""
    hosts = ["127.0.0.1", "localhost"]
    if host == "0.0.0.0":
        hosts += [socket.gethostname(), socket.getfqdn()]
    elif host not in hosts:
        hosts.append(host)
    return list(dict.fromkeys(hosts + [h for h in extra if h]))


def own_origins(host: str, port: int, extra: Sequence[str] = ()) -> list[str]:
    """The browser origins of a dashboard on ``host:port`` (the only ones allowed cross-origin reads)."""
    return [f"http://{h}:{port}" for h in allowed_hosts(host, extra)]


def service_specs(cfg, services: ServicesConfig | None = None,
                  names: Sequence[str] | None = None) -> dict[str, ServiceSpec]:
    """The Prefect and MLflow server commands for this config (``names``: a subset of both)."""
    unknown = sorted(set(names or ()) - set(SERVICES))
    if unknown:
        raise ServiceError(f"unknown service {', '.join(unknown)}: choose from {', '.join(SERVICES)}")
    svc = _services(cfg, services)
    state = svc.resolve_state_dir(cfg.run_root())
    base_env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}

    prefect_home = state / "prefect-home"
    prefect_api = f"{svc.prefect_url()}/api"
    prefect_hosts = allowed_hosts(svc.host, svc.allowed_hosts)
    prefect = ServiceSpec(
        name="prefect",
        # Prefect's server app behind a Host header check (Prefect has no setting for it).
        argv=[sys.executable, "-m", "quadgen.ops.prefect_service", "--host", svc.host,
              "--port", str(svc.prefect_port), *[f"--allowed-host={h}" for h in prefect_hosts]],
        env=base_env | {
            "PREFECT_HOME": str(prefect_home),
            "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
            "PREFECT_API_URL": prefect_api,
            # Only the dashboard's own origin may read answers cross-origin (Prefect's default is *),
            # and state-changing requests need Prefect's CSRF token, which its UI and client fetch.
            "PREFECT_SERVER_CORS_ALLOWED_ORIGINS": ",".join(own_origins(svc.host, svc.prefect_port,
                                                                        svc.allowed_hosts)),
            "PREFECT_SERVER_CSRF_PROTECTION_ENABLED": "true",
            "PYTHONUNBUFFERED": "1",
        },
        url=svc.prefect_url(),
        health_url=f"{prefect_api}/health",
        host=svc.host,
        port=svc.prefect_port,
    )

    uri = cfg.tracking_uri()
    if uri.startswith(("http://", "https://")):
        mlflow = ServiceSpec(name="mlflow", argv=[], env={}, url=uri.rstrip("/"),
                             health_url=f"{uri.rstrip('/')}/health", host="", port=0, external=True)
    else:
        mlflow = ServiceSpec(
            name="mlflow",
            argv=[sys.executable, "-m", "mlflow", "server",
                  "--backend-store-uri", uri,
                  "--artifacts-destination", str(cfg.run_root() / "mlartifacts"),
                  "--host", svc.host, "--port", str(svc.mlflow_port),
                  "--workers", str(svc.mlflow_workers),
                  # Explicit rather than MLflow's defaults (any localhost port may make CORS requests).
                  "--allowed-hosts", ",".join(f"{h}:{svc.mlflow_port}"
                                              for h in allowed_hosts(svc.host, svc.allowed_hosts)),
                  "--cors-allowed-origins", ",".join(own_origins(svc.host, svc.mlflow_port, svc.allowed_hosts))],
            # Job execution would add a job-runner process per worker; nothing here uses it.
            env=base_env | {"MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false", "PYTHONUNBUFFERED": "1"},
            url=svc.mlflow_url(),
            health_url=f"{svc.mlflow_url()}/health",
            host=svc.host,
            port=svc.mlflow_port,
        )
    specs = {"prefect": prefect, "mlflow": mlflow}
    return {name: spec for name, spec in specs.items() if not names or name in names}


# ------------------------------------------------------------- processes
def _proc_stat(pid: int) -> tuple[str, int, int] | None:
    """(state letter, process group, start time in clock ticks) of a live process, None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    # The command name (field 2) is in parentheses and may hold spaces: split after it.
    fields = text[text.rindex(")") + 2 :].split()
    return fields[0], int(fields[2]), int(fields[19])


def _proc_cmdline(pid: int) -> list[str] | None:
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    return [part.decode(errors="replace") for part in raw.split(b"\0") if part]


def _alive(pid: int) -> bool:
    _reap(pid)
    stat = _proc_stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")


def _reap(pid: int) -> None:
    child = _CHILDREN.get(pid)
    if child is not None and child.poll() is not None:
        _CHILDREN.pop(pid, None)


def _group_members(pgid: int) -> list[int]:
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _proc_stat(int(entry.name))
            if stat is not None and stat[1] == pgid and stat[0] not in ("Z", "X"):
                members.append(int(entry.name))
    return members


def _is_ours(record: dict[str, Any]) -> tuple[bool, str]:
    """Whether the PID file's process still is the server we started, and why not."""
    if not Path("/proc").is_dir():
        raise ServiceError("cannot check process identity without /proc (Linux only); "
                           f"stop pid {record.get('pid')} by hand if it is the server")
    pid = int(record["pid"])
    stat = _proc_stat(pid)
    if stat is None or not _alive(pid):
        return False, f"process {pid} has exited"
    if _proc_cmdline(pid) != record["argv"] or stat[2] != record["start_ticks"]:
        return False, f"pid {pid} now belongs to another program"
    return True, ""


def _read_record(path: Path) -> dict[str, Any] | None:
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (json.JSONDecodeError, OSError) as exc:
        raise ServiceError(f"{path}: unreadable PID file ({exc}); delete it if no server is running") from None
    for key in ("pid", "argv", "start_ticks"):
        if key not in record:
            raise ServiceError(f"{path}: PID file lacks '{key}'; delete it if no server is running")
    return record


def host_problem(host: str) -> str | None:
    """Why a server cannot listen on ``host`` here (not an address of this machine, unresolvable), or None."""
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        return f"host {host!r} cannot be resolved ({exc.strerror or exc})"
    family, _type, _proto, _name, address = infos[0]
    try:
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind(address[:2] if family == socket.AF_INET else address)
    except OSError as exc:
        if exc.errno == errno.EADDRNOTAVAIL:
            return f"host {host} is not an address of this machine"
        return f"cannot listen on host {host} ({exc.strerror or exc})"
    return None


def _port_in_use(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.5):
            return True
    except OSError:
        return False


def is_healthy(url: str, timeout: float = 2.0) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response:
            return response.status == 200
    except (urllib.error.URLError, OSError, ValueError):
        return False


def _log_tail(path: Path, lines: int = 15) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except FileNotFoundError:
        return "(no log)"
    return "\n".join(text[-lines:])


# ------------------------------------------------------------------ status
def _status_of(spec: ServiceSpec, state: Path) -> ServiceStatus:
    log = state / f"{spec.name}.log"
    if spec.external:
        ok = is_healthy(spec.health_url)
        return ServiceStatus(spec.name, "external" if ok else "unreachable", spec.url,
                             detail="tracking URI is a server; not started here")
    record = _read_record(state / f"{spec.name}.json")
    if record is None:
        detail = host_problem(spec.host) or (
            f"port {spec.port} is in use by another program" if _port_in_use(spec.host, spec.port) else "")
        return ServiceStatus(spec.name, "stopped", spec.url, log=str(log), detail=detail)
    ours, why = _is_ours(record)
    if not ours:
        return ServiceStatus(spec.name, "stale", spec.url, pid=record["pid"], log=str(log), detail=why)
    if record.get("url") != spec.url:
        # Started from another config (ports changed since): still ours, shown where it really is.
        spec_url = record.get("url", spec.url)
        return ServiceStatus(spec.name, "running" if is_healthy(record.get("health_url", "")) else "starting",
                             spec_url, pid=record["pid"], log=str(log),
                             detail=f"started with another config; configured URL is {spec.url}")
    state_name = "running" if is_healthy(spec.health_url) else "starting"
    return ServiceStatus(spec.name, state_name, spec.url, pid=record["pid"], log=str(log))


def services_status(cfg, services: ServicesConfig | None = None,
                    names: Sequence[str] | None = None) -> list[ServiceStatus]:
    """Each service: running / starting / stopped / stale / external, with its URL and PID."""
    state = state_dir(cfg, services)
    return [_status_of(spec, state) for spec in service_specs(cfg, services, names).values()]


def running_prefect_api(cfg, services: ServicesConfig | None = None) -> str | None:
    """The API URL of the Prefect server ``services up`` started, when it runs and answers; else None.

    Flow commands report to it (``PREFECT_API_URL``), so their runs show in its
    dashboard instead of a temporary server's that vanishes with the command.
    """
    spec = service_specs(cfg, services, ["prefect"])["prefect"]
    status = _status_of(spec, state_dir(cfg, services))
    return f"{status.url}/api" if status.state == "running" else None


# --------------------------------------------------------------------- up
def _start(spec: ServiceSpec, state: Path) -> dict[str, Any]:
    state.mkdir(parents=True, exist_ok=True)
    if spec.name == "prefect":
        Path(spec.env["PREFECT_HOME"]).mkdir(parents=True, exist_ok=True)
    log_path = state / f"{spec.name}.log"
    with open(log_path, "ab") as log:
        log.write(f"\n--- {time.strftime('%Y-%m-%d %H:%M:%S')} starting: {' '.join(spec.argv)}\n".encode())
        log.flush()
        # start_new_session: own session and process group, so the server outlives this
        # command and `down` can stop it with everything it spawned (uvicorn workers).
        child = subprocess.Popen(spec.argv, env=spec.env, cwd=state, stdin=subprocess.DEVNULL,
                                 stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    _CHILDREN[child.pid] = child
    stat = _proc_stat(child.pid)
    record = {
        "pid": child.pid,
        "pgid": child.pid,
        "argv": spec.argv,
        "start_ticks": stat[2] if stat else -1,
        "started_at": time.time(),
        "url": spec.url,
        "health_url": spec.health_url,
    }
    atomic_write_json(state / f"{spec.name}.json", record)
    return record


def services_up(cfg, services: ServicesConfig | None = None,
                names: Sequence[str] | None = None) -> list[ServiceStatus]:
    """Start whichever of the two servers is not running, wait for their health checks.

    Idempotent: a server that is already up is left as it is. A port taken by
    another program is an error naming the port and the config key to change.
    """
    svc = _services(cfg, services)
    state = svc.resolve_state_dir(cfg.run_root())
    specs = service_specs(cfg, svc, names)
    if "mlflow" in specs and not specs["mlflow"].external and cfg.tracking_uri().startswith("sqlite:///"):
        Path(cfg.tracking_uri().removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)

    results: dict[str, ServiceStatus] = {}
    waiting: dict[str, dict[str, Any]] = {}
    to_start: list[str] = []
    # Every check before anything starts, so a refusal (a taken port) leaves nothing running.
    for name, spec in specs.items():
        current = _status_of(spec, state)
        if current.state in ("running", "external"):
            results[name] = current
            continue
        if current.state == "unreachable":
            raise ServiceError(f"mlflow: the tracking server {spec.url} does not answer {spec.health_url}; "
                               "start it, or set tracking.tracking_uri to a local store")
        if current.state == "starting":  # an earlier `up` is still waiting for it
            waiting[name] = _read_record(state / f"{name}.json")
            continue
        if current.state == "stale":
            (state / f"{name}.json").unlink(missing_ok=True)
        problem = host_problem(spec.host)
        if problem:
            raise ServiceError(f"{name}: {problem} (services.host); use 127.0.0.1, 0.0.0.0 or one of this "
                               "machine's own addresses")
        if _port_in_use(spec.host, spec.port):
            raise ServiceError(f"{name}: port {spec.port} on {spec.host} is in use by another program; "
                               f"stop it or choose another port (services.{name}_port)")
        to_start.append(name)

    started: list[str] = []
    errors = []
    try:
        for name in to_start:
            waiting[name] = _start(specs[name], state)
            started.append(name)
        for name, record in waiting.items():
            try:
                seconds = _wait_healthy(specs[name], record, state, svc.startup_timeout_s)
                results[name] = ServiceStatus(name, "running", specs[name].url, pid=record["pid"],
                                              log=str(state / f"{name}.log"),
                                              startup_s=round(seconds, 2) if name in started else None)
            except ServiceError as exc:
                errors.append(str(exc))
    except BaseException:
        # Ctrl-C or a failed start while waiting: stop what this call started.
        for name in started:
            _stop(name, state, svc.stop_timeout_s)
        raise
    if errors:
        # Leave nothing half-up: stop the servers this call started.
        for name in started:
            _stop(name, state, svc.stop_timeout_s)
        raise ServiceError("\n".join(errors))
    return [results[name] for name in specs]


def _wait_healthy(spec: ServiceSpec, record: dict[str, Any], state: Path, timeout_s: float) -> float:
    log_path = state / f"{spec.name}.log"
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if is_healthy(spec.health_url, timeout=min(2.0, timeout_s)):
            return time.time() - record["started_at"]
        if not _alive(record["pid"]):
            (state / f"{spec.name}.json").unlink(missing_ok=True)
            raise ServiceError(f"{spec.name}: the server exited while starting; last lines of {log_path}:\n"
                               f"{_log_tail(log_path)}")
        time.sleep(_POLL_S)
    _stop(spec.name, state, 5.0)
    raise ServiceError(f"{spec.name}: no healthy answer from {spec.health_url} within {timeout_s:g} s "
                       f"(services.startup_timeout_s); last lines of {log_path}:\n{_log_tail(log_path)}")


# ------------------------------------------------------------------- down
def _stop(name: str, state: Path, timeout_s: float, url: str = "") -> ServiceStatus:
    pid_file = state / f"{name}.json"
    record = _read_record(pid_file)
    if record is None:
        return ServiceStatus(name, "stopped", url, detail="not running")
    ours, why = _is_ours(record)
    if not ours:
        pid_file.unlink(missing_ok=True)
        return ServiceStatus(name, "stopped", record.get("url", ""), pid=record["pid"],
                             detail=f"stale PID file removed ({why}); nothing was signalled")
    pgid = int(record.get("pgid", record["pid"]))
    _signal_group(pgid, signal.SIGTERM)
    deadline = time.time() + timeout_s
    while time.time() < deadline and (_alive(record["pid"]) or _group_members(pgid)):
        time.sleep(_POLL_S)
    forced = bool(_group_members(pgid)) or _alive(record["pid"])
    if forced:
        _signal_group(pgid, signal.SIGKILL)
        for _ in range(40):
            if not (_alive(record["pid"]) or _group_members(pgid)):
                break
            time.sleep(_POLL_S)
    pid_file.unlink(missing_ok=True)
    return ServiceStatus(name, "stopped", record.get("url", ""), pid=record["pid"],
                         detail="killed after SIGTERM timeout" if forced else "stopped")


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


def services_down(cfg, services: ServicesConfig | None = None,
                  names: Sequence[str] | None = None) -> list[ServiceStatus]:
    """Stop the servers ``services_up`` started (their whole process groups); nothing else."""
    svc = _services(cfg, services)
    state = svc.resolve_state_dir(cfg.run_root())
    out = []
    for name, spec in service_specs(cfg, svc, names).items():
        if spec.external:
            out.append(ServiceStatus(name, "external", spec.url, detail="not started here; left running"))
            continue
        out.append(_stop(name, state, svc.stop_timeout_s, spec.url))
    return out


def format_status(statuses: list[ServiceStatus]) -> str:
    """One line per service for the terminal."""
    lines = []
    for s in statuses:
        parts = [f"{s.name:<8}", f"{s.state:<11}", s.url or "-"]
        if s.pid:
            parts.append(f"pid {s.pid}")
        if s.startup_s is not None:
            parts.append(f"up in {s.startup_s:g} s")
        if s.detail:
            parts.append(f"({s.detail})")
        lines.append("  ".join(parts))
    return "\n".join(lines)
