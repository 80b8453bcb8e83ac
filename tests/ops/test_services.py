"""Ops config models, and the local Prefect + MLflow servers started, reported and stopped for real."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from pydantic import TypeAdapter, ValidationError

from quadgen.stages.config import load_config
from quadgen.stages.ops_config import ClusterConfig, ScheduleConfig, Schedules, ServicesConfig
from quadgen.ops.services import (
    ServiceError,
    _group_members,
    format_status,
    service_specs,
    services_down,
    services_status,
    services_up,
)

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cfg(tmp_path: Path, *extra: str):
    return load_config("smoke", overrides=[f"paths.run_root={tmp_path / 'runs'}", *extra])


# ------------------------------------------------------------------ config
def test_services_config_defaults_and_errors(tmp_path):
    svc = ServicesConfig()
    assert (svc.host, svc.prefect_port, svc.mlflow_port) == ("127.0.0.1", 4200, 5000)
    assert svc.resolve_state_dir(tmp_path) == tmp_path / "services"
    assert ServicesConfig(state_dir=str(tmp_path / "s")).resolve_state_dir(Path("/x")) == tmp_path / "s"
    with pytest.raises(ValidationError, match="extra_forbidden|Extra inputs"):
        ServicesConfig.model_validate({"prefect_prot": 1})
    with pytest.raises(ValidationError, match="prefect_port"):
        ServicesConfig.model_validate({"prefect_port": "not a port"})
    with pytest.raises(ValidationError, match="less than or equal to 65535"):
        ServicesConfig(mlflow_port=70000)
    with pytest.raises(ValidationError, match="must differ"):
        ServicesConfig(prefect_port=5000)
    with pytest.raises(ValidationError, match="frozen"):
        svc.host = "0.0.0.0"


def test_allowed_hosts_and_origins_of_the_servers(tmp_path):
    cfg = _cfg(tmp_path)
    local = service_specs(cfg, ServicesConfig(prefect_port=4201, mlflow_port=5001))
    assert [a for a in local["prefect"].argv if a.startswith("--allowed-host")] == [
        "--allowed-host=127.0.0.1", "--allowed-host=localhost"]
    assert local["prefect"].env["PREFECT_SERVER_CORS_ALLOWED_ORIGINS"] == "http://127.0.0.1:4201,http://localhost:4201"
    assert local["prefect"].env["PREFECT_SERVER_CSRF_PROTECTION_ENABLED"] == "true"
    argv = local["mlflow"].argv
    assert argv[argv.index("--allowed-hosts") + 1] == "127.0.0.1:5001,localhost:5001"
    assert argv[argv.index("--cors-allowed-origins") + 1] == "http://127.0.0.1:5001,http://localhost:5001"
    # On every interface: this machine's name and the configured names are answered, nothing else.
    shared = service_specs(cfg, ServicesConfig(host="0.0.0.0", allowed_hosts=["10.0.0.7"]))
    hosts = [a.split("=", 1)[1] for a in shared["prefect"].argv if a.startswith("--allowed-host")]
    assert hosts[:2] == ["127.0.0.1", "localhost"] and socket.gethostname() in hosts and hosts[-1] == "10.0.0.7"
    assert "0.0.0.0" not in hosts and "*" not in hosts


def test_schedule_config_validation():
    ok = ScheduleConfig.model_validate({"name": "nightly", "flow": "paper", "profile": "paper", "cron": "0 3 * * *",
                                        "overrides": ["seed=1"]})
    assert ok.enabled and ok.interval_seconds is None
    bad = [
        ({"name": "x", "flow": "paper"}, "exactly one of cron or interval_seconds"),
        ({"name": "x", "flow": "paper", "cron": "0 3 * * *", "interval_seconds": 5}, "exactly one"),
        ({"name": "x", "flow": "train", "interval_seconds": 5}, "flow"),
        ({"name": "x", "flow": "paper", "interval_seconds": 0}, "greater than 0"),
        ({"name": "x", "flow": "paper", "interval_seconds": "often"}, "interval_seconds"),
        ({"name": "x", "flow": "paper", "cron": "0 3 * *"}, "5 fields"),
        ({"name": "x", "flow": "paper", "cron": "0 3 * * *", "overrides": ["seed"]}, "KEY=VALUE"),
        ({"name": "a/b", "flow": "paper", "cron": "0 3 * * *"}, "no '/'"),
        ({"name": "x", "flow": "paper", "cron": "0 3 * * *", "when": "now"}, "extra"),
        ({"name": "x", "flow": "paper", "cron": "0 3 * * *", "profile": "huge"}, "profile"),
    ]
    for values, message in bad:
        with pytest.raises(ValidationError, match=message):
            ScheduleConfig.model_validate(values)
    schedules = TypeAdapter(Schedules)
    assert len(schedules.validate_python([{"name": "a", "flow": "rsmt", "interval_seconds": 60},
                                          {"name": "b", "flow": "rsmt", "interval_seconds": 60}])) == 2
    with pytest.raises(ValidationError, match="'a' is used twice"):
        schedules.validate_python([{"name": "a", "flow": "rsmt", "interval_seconds": 60}] * 2)


def test_cluster_config_validation():
    assert ClusterConfig() == ClusterConfig(kind="local", address="", n_workers=2, threads_per_worker=1)
    assert ClusterConfig(kind="ray", address="ray://head:10001").address == "ray://head:10001"
    with pytest.raises(ValidationError, match="kind is 'local'"):
        ClusterConfig(address="tcp://head:8786")
    with pytest.raises(ValidationError, match="kind"):
        ClusterConfig.model_validate({"kind": "slurm"})
    with pytest.raises(ValidationError, match="n_workers"):
        ClusterConfig.model_validate({"n_workers": 0})
    with pytest.raises(ValidationError, match="n_workers"):
        ClusterConfig.model_validate({"n_workers": "two"})
    with pytest.raises(ValidationError, match="extra"):
        ClusterConfig.model_validate({"workers": 2})


# -------------------------------------------------------- without servers
def test_port_taken_by_another_program_is_a_clear_error(tmp_path):
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        svc = ServicesConfig(prefect_port=port, mlflow_port=_free_port())
        cfg = _cfg(tmp_path)
        (status,) = services_status(cfg, svc, names=["prefect"])
        assert status.state == "stopped" and f"port {port} is in use" in status.detail
        with pytest.raises(ServiceError, match=f"prefect: port {port} on 127.0.0.1 is in use.*services.prefect_port"):
            services_up(cfg, svc, names=["prefect"])
    assert not (svc.resolve_state_dir(cfg.run_root()) / "prefect.json").exists()


def test_mlflow_port_taken_starts_no_prefect(tmp_path):
    """A refusal leaves nothing running: Prefect is not started when MLflow's port is taken."""
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        mlflow_port = other.getsockname()[1]
        svc = ServicesConfig(prefect_port=_free_port(), mlflow_port=mlflow_port)
        cfg = _cfg(tmp_path)
        with pytest.raises(ServiceError, match=f"mlflow: port {mlflow_port} on 127.0.0.1 is in use"):
            services_up(cfg, svc)
    state = svc.resolve_state_dir(cfg.run_root())
    assert not list(state.glob("*.json"))
    assert not (state / "prefect.log").exists()  # never started, not started and stopped
    assert [s.state for s in services_status(cfg, svc)] == ["stopped", "stopped"]


def test_stale_pid_files_are_reported_and_never_signalled(tmp_path):
    cfg = _cfg(tmp_path)
    svc = ServicesConfig(prefect_port=_free_port(), mlflow_port=_free_port())
    state = svc.resolve_state_dir(cfg.run_root())
    state.mkdir(parents=True)
    bystander = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        spec = service_specs(cfg, svc)["prefect"]
        # A PID file naming a live process that is not the server (its PID was reused).
        (state / "prefect.json").write_text(json.dumps({"pid": bystander.pid, "argv": spec.argv, "start_ticks": 1}))
        # A PID file naming a process that has exited.
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        (state / "mlflow.json").write_text(json.dumps({"pid": dead.pid, "argv": ["mlflow"], "start_ticks": 1}))
        statuses = {s.name: s for s in services_status(cfg, svc)}
        assert statuses["prefect"].state == "stale" and "another program" in statuses["prefect"].detail
        assert statuses["mlflow"].state == "stale" and "exited" in statuses["mlflow"].detail
        down = services_down(cfg, svc)
        assert all("nothing was signalled" in s.detail for s in down)
        assert bystander.poll() is None  # left alone
        assert not (state / "prefect.json").exists() and not (state / "mlflow.json").exists()
        assert [s.state for s in services_status(cfg, svc)] == ["stopped", "stopped"]
    finally:
        bystander.kill()
        bystander.wait()


def test_external_tracking_server_is_not_started(tmp_path):
    url = f"http://127.0.0.1:{_free_port()}"
    cfg = _cfg(tmp_path, f"tracking.tracking_uri={url}")
    svc = ServicesConfig(prefect_port=_free_port(), mlflow_port=_free_port())
    spec = service_specs(cfg, svc)["mlflow"]
    assert spec.external and spec.argv == []
    (status,) = services_status(cfg, svc, names=["mlflow"])
    assert status.state == "unreachable"
    with pytest.raises(ServiceError, match=f"tracking server {url} does not answer"):
        services_up(cfg, svc, names=["mlflow"])
    with pytest.raises(ServiceError, match="unknown service"):
        services_status(cfg, svc, names=["redis"])


# ----------------------------------------------------------- real servers
def test_up_status_down_real_servers(tmp_path):
    from mlflow.tracking import MlflowClient

    from tasks import tracking

    cfg = _cfg(tmp_path)
    svc = ServicesConfig(prefect_port=_free_port(), mlflow_port=_free_port(), startup_timeout_s=150)
    state = svc.resolve_state_dir(cfg.run_root())
    # A run logged straight to the SQLite store before the server exists.
    tracking.experiment_id(cfg, "generator")

    first = {s.name: s for s in services_up(cfg, svc)}
    try:
        assert [first[n].state for n in ("prefect", "mlflow")] == ["running", "running"]
        assert all(first[n].startup_s is not None for n in first)
        with urllib.request.urlopen(f"{first['prefect'].url}/api/health", timeout=5) as r:
            assert r.status == 200
        with urllib.request.urlopen(f"{first['mlflow'].url}/health", timeout=5) as r:
            assert r.status == 200
        # The Prefect server keeps its state under the state dir, not in ~/.prefect.
        environ = Path(f"/proc/{first['prefect'].pid}/environ").read_bytes().split(b"\0")
        assert f"PREFECT_HOME={state / 'prefect-home'}".encode() in environ
        assert b"PREFECT_SERVER_ANALYTICS_ENABLED=false" in environ
        assert (state / "prefect-home" / "prefect.db").exists()
        # The MLflow server shows the store the flows write to.
        names = [e.name for e in MlflowClient(tracking_uri=first["mlflow"].url).search_experiments()]
        assert "quadgen-generator-smoke" in names

        again = {s.name: s for s in services_up(cfg, svc)}  # idempotent: no second copy
        assert {n: s.pid for n, s in again.items()} == {n: s.pid for n, s in first.items()}
        assert all(s.startup_s is None for s in again.values())
        text = format_status(services_status(cfg, svc))
        assert f"prefect   running      {svc.prefect_url()}  pid {first['prefect'].pid}" in text
        assert f"mlflow    running      {svc.mlflow_url()}  pid {first['mlflow'].pid}" in text
        _check_origin_and_host(first["prefect"].url, "/api/health", svc.prefect_port)
        _check_origin_and_host(first["mlflow"].url, "/api/2.0/mlflow/experiments/search?max_results=1",
                               svc.mlflow_port, other_local_ports_refused=False)
        # The Prefect client (CSRF tokens on) can run a flow against it, and the run shows in its API.
        _run_flow_against(f"{first['prefect'].url}/api", tmp_path)
        # MLflow runs its web workers as children in the same process group.
        assert len(_group_members(first["mlflow"].pid)) >= 2
    finally:
        down = services_down(cfg, svc)
    assert [s.state for s in down] == ["stopped", "stopped"]
    for s in first.values():
        assert _group_members(s.pid) == []  # the whole process group is gone
    assert [s.state for s in services_status(cfg, svc)] == ["stopped", "stopped"]
    assert not list(state.glob("*.json"))
    # Each server's output went to its log in the state dir.
    assert f"Check out the dashboard at {svc.prefect_url()}" in (state / "prefect.log").read_text()
    assert "--allowed-hosts 127.0.0.1:" in (state / "mlflow.log").read_text()
    assert f"--port {svc.mlflow_port}" in (state / "mlflow.log").read_text()
    print(f"startup: prefect {first['prefect'].startup_s} s, mlflow {first['mlflow'].startup_s} s")


def _request(url: str, headers: dict[str, str], method: str = "GET"):
    """(status, headers) of one request; an HTTP error status is an answer, not an exception."""
    request = urllib.request.Request(url, headers=headers, method=method)
    try:
        with urllib.request.urlopen(request, timeout=10) as r:
            return r.status, r.headers
    except urllib.error.HTTPError as err:
        return err.code, err.headers


def _check_origin_and_host(base: str, path: str, port: int, other_local_ports_refused: bool = True) -> None:
    """CORS answers only the server's own origin; a foreign Host header (DNS rebinding) is refused.

    MLflow 3.18 always lets ``http://localhost:<any port>`` make CORS requests (a
    built-in pattern no setting removes), so for it only non-local origins are checked.
    """
    own = f"http://127.0.0.1:{port}"
    status, headers = _request(base + path, {"Origin": own})
    assert status == 200 and headers.get("Access-Control-Allow-Origin") == own, (base, status, dict(headers))
    foreigners = ["http://evil.example"] + ([f"http://localhost:{port + 1}"] if other_local_ports_refused else [])
    for foreign in foreigners:
        status, headers = _request(base + path, {"Origin": foreign})
        assert headers.get("Access-Control-Allow-Origin") is None, (base, foreign, dict(headers))
        # The CORS preflight of a state-changing request from that page is not granted either.
        status, headers = _request(base + path, {"Origin": foreign, "Access-Control-Request-Method": "POST"},
                                   method="OPTIONS")
        assert headers.get("Access-Control-Allow-Origin") is None, (base, foreign, status)
    status, _ = _request(base + path, {"Host": f"evil.example:{port}"})
    assert status in (400, 403), (base, status)
    status, _ = _request(base + path, {"Host": f"localhost:{port}"})
    assert status == 200, (base, status)


def _run_flow_against(api: str, tmp_path: Path) -> None:
    code = (
        "from prefect import flow\n"
        "@flow(name='services-probe')\n"
        "def probe():\n    return 41 + 1\n"
        "assert probe() == 42\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")} | {
        "PREFECT_API_URL": api, "PREFECT_HOME": str(tmp_path / "client-home")}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    runs = _post_json(f"{api}/flow_runs/filter", {"flows": {"name": {"any_": ["services-probe"]}}})
    assert [r["state_type"] for r in runs] == ["COMPLETED"]


def _post_json(url: str, body: dict) -> list:
    """A filter query: refused without Prefect's CSRF token, answered with one."""
    data = json.dumps(body).encode()
    status, _ = _request_body(url, data, {"Content-Type": "application/json"})
    assert status == 403
    api = url.split("/api/")[0] + "/api"
    with urllib.request.urlopen(f"{api}/csrf-token?client=quadgen-test", timeout=10) as r:
        token = json.loads(r.read())["token"]
    headers = {"Content-Type": "application/json", "Prefect-Csrf-Token": token, "Prefect-Csrf-Client": "quadgen-test"}
    with urllib.request.urlopen(urllib.request.Request(url, data=data, headers=headers, method="POST"),
                                timeout=10) as r:
        return json.loads(r.read())


def _request_body(url: str, data: bytes, headers: dict[str, str]):
    try:
        with urllib.request.urlopen(urllib.request.Request(url, data=data, headers=headers, method="POST"),
                                    timeout=10) as r:
            return r.status, r.headers
    except urllib.error.HTTPError as err:
        return err.code, err.headers


def test_services_command_status_and_errors(tmp_path, capsys):
    from quadgen.ops.cli import main

    run_root = f"paths.run_root={tmp_path}"
    assert main(["services", "status", "--set", run_root, "--json"]) == 1  # nothing running
    statuses = json.loads(capsys.readouterr().out)
    assert [(s["name"], s["state"]) for s in statuses] == [("prefect", "stopped"), ("mlflow", "stopped")]
    assert main(["services", "status", "redis", "--set", run_root]) == 2
    assert "unknown service redis" in capsys.readouterr().err
    assert main(["services", "down", "--set", run_root]) == 0
