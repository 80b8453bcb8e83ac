"""Scheduled deployments end to end: a real Prefect server, a served interval schedule, a COMPLETED run."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time

import pytest

from quadgen.stages.config import REPO_ROOT, load_config
from quadgen.stages.ops_config import ScheduleConfig, ServicesConfig
from quadgen.ops.serve import (
    FLOWS_ENV,
    WRAPPER_FLOW,
    ServeError,
    build_deployments,
    flow_by_name,
    serve_deployments,
)
from quadgen.ops.services import services_down, services_up

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)

TINY_FLOWS = '''
import json, os
from prefect import flow

@flow(name="tiny")
def tiny_flow(cfg):
    with open(os.environ["QUADGEN_TINY_MARKER"], "a") as fh:
        fh.write(json.dumps({"profile": cfg.profile, "fps": cfg.data.fps, "pid": os.getpid()}) + "\\n")
    return {"profile": cfg.profile}
'''

SERVE_SCRIPT = '''
import sys
from quadgen.stages.config import load_config
from quadgen.stages.ops_config import ScheduleConfig, ServicesConfig
from quadgen.ops.serve import serve_deployments
cfg = load_config("smoke", overrides=["paths.run_root=" + sys.argv[1]])
schedule = ScheduleConfig(name="tiny-every-5s", flow="data_prep", interval_seconds=5,
                          overrides=["data.fps=60"])
serve_deployments(cfg, [schedule], services=ServicesConfig(prefect_port=int(sys.argv[2]),
                                                           mlflow_port=int(sys.argv[2]) + 1))
'''


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_flow_by_name_maps_implemented_flows_and_rejects_others(monkeypatch):
    from flows.data_prep import data_prep_flow

    assert flow_by_name("data_prep") is data_prep_flow
    with pytest.raises(ServeError, match="unknown flow 'nope'"):
        flow_by_name("nope")
    monkeypatch.setenv(FLOWS_ENV, "amp=json:dumps")
    import json as json_module

    assert flow_by_name("amp") is json_module.dumps
    monkeypatch.setenv(FLOWS_ENV, "amp")
    with pytest.raises(ServeError, match="NAME=module:function"):
        flow_by_name("amp")


def test_build_deployments_carries_schedule_and_parameters():
    schedules = [
        ScheduleConfig(name="nightly", flow="generator", profile="cpu", cron="0 3 * * *", overrides=["seed=1"]),
        ScheduleConfig(name="off", flow="generator", interval_seconds=60, enabled=False),
    ]
    (deployment,) = build_deployments(schedules)
    assert deployment.name == "nightly"
    assert deployment.parameters == {"flow": "generator", "profile": "cpu", "overrides": ["seed=1"]}
    assert deployment.schedules[0].schedule.cron == "0 3 * * *"
    with pytest.raises(ServeError, match="schedule 'bad'"):
        build_deployments([ScheduleConfig(name="bad", flow="generator", cron="99 * * * *")])


def test_serve_without_server_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.delenv("PREFECT_API_URL", raising=False)
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}"])
    schedule = ScheduleConfig(name="x", flow="data_prep", interval_seconds=5)
    with pytest.raises(ServeError, match="no Prefect server answers"):
        serve_deployments(cfg, [schedule], services=ServicesConfig(prefect_port=_free_port()))
    with pytest.raises(ServeError, match="no enabled schedules"):
        serve_deployments(cfg, [])


def test_served_interval_schedule_runs_to_completed(tmp_path):
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import DeploymentFilter, DeploymentFilterId
    from prefect.settings import PREFECT_API_URL, temporary_settings

    started = time.time()
    port = _free_port()
    svc = ServicesConfig(prefect_port=port, mlflow_port=_free_port(), startup_timeout_s=150)
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path / 'runs'}"])
    (tmp_path / "tiny_flows.py").write_text(TINY_FLOWS)
    marker = tmp_path / "marker.jsonl"
    (status,) = services_up(cfg, svc, names=["prefect"])
    api = f"{status.url}/api"
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")} | {
        "PREFECT_HOME": str(tmp_path / "client-home"),
        "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
        "PREFECT_RUNNER_POLL_FREQUENCY": "2",
        "PYTHONPATH": os.pathsep.join([str(tmp_path), str(REPO_ROOT)]),
        FLOWS_ENV: "data_prep=tiny_flows:tiny_flow",
        "QUADGEN_TINY_MARKER": str(marker),
    }
    serve_log = open(tmp_path / "serve.log", "wb")
    server = subprocess.Popen([sys.executable, "-c", textwrap.dedent(SERVE_SCRIPT), str(tmp_path / "runs"), str(port)],
                              env=env, cwd=tmp_path, stdout=serve_log, stderr=subprocess.STDOUT,
                              start_new_session=True)
    try:
        completed = None
        with temporary_settings(updates={PREFECT_API_URL: api}):
            with get_client(sync_client=True) as client:
                deadline = time.time() + 120
                while time.time() < deadline and completed is None:
                    assert server.poll() is None, (tmp_path / "serve.log").read_text()[-3000:]
                    try:
                        deployment = client.read_deployment_by_name(f"{WRAPPER_FLOW}/tiny-every-5s")
                    except Exception:  # not registered yet
                        time.sleep(1)
                        continue
                    runs = client.read_flow_runs(
                        deployment_filter=DeploymentFilter(id=DeploymentFilterId(any_=[deployment.id])))
                    completed = next((r for r in runs if r.state and r.state.is_completed()), None)
                    failed = [r for r in runs if r.state and (r.state.is_failed() or r.state.is_crashed())]
                    assert not failed, (tmp_path / "serve.log").read_text()[-3000:]
                    time.sleep(1)
        assert completed is not None, (tmp_path / "serve.log").read_text()[-3000:]
        assert completed.parameters == {"flow": "data_prep", "profile": "smoke", "overrides": ["data.fps=60"]}
        # The registered flow ran on the config the schedule names, overrides applied.
        record = json.loads(marker.read_text().splitlines()[0])
        assert record == {"profile": "smoke", "fps": 60.0, "pid": record["pid"]}
        assert record["pid"] != server.pid
        # Stopping the server pauses its schedules, so no runs pile up while nobody serves them.
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=60)
        with temporary_settings(updates={PREFECT_API_URL: api}):
            with get_client(sync_client=True) as client:
                assert client.read_deployment_by_name(f"{WRAPPER_FLOW}/tiny-every-5s").paused
    finally:
        if server.poll() is None:
            os.killpg(server.pid, signal.SIGTERM)
            try:
                server.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(server.pid, signal.SIGKILL)
                server.wait()
        serve_log.close()
        services_down(cfg, svc, names=["prefect"])
    print(f"serve test: {time.time() - started:.1f} s, prefect up in {status.startup_s} s")


def test_serve_command_rejects_unknown_schedule(tmp_path, capsys):
    from quadgen.ops.cli import main

    assert main(["serve", "--set", f"paths.run_root={tmp_path}", "--schedule", "nightly"]) == 2
    assert "no schedule named nightly" in capsys.readouterr().err
