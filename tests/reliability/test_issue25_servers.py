"""Issue 25, servers: the temporary Prefect server of every `quadgen run` checks Host, sends no wildcard CORS
and keeps its database under the run root; `services up` names a host that is not on this machine; the
`services up` MLflow refuses foreign-origin writes it can refuse. Real servers on 127.0.0.1."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e  # real server processes
REPO = Path(__file__).resolve().parents[2]


def clean_env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PREFECT_", "MLFLOW_"))}
    return env | {"PREFECT_HOME": str(tmp_path / "prefect-home"), "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
                  "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


PROBE = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import httpx
    from quadgen.ops.prefect_server import flow_runtime

    root = Path(sys.argv[1])
    with flow_runtime(root) as api:
        port = api.rsplit(":", 1)[1].split("/")[0]
        evil = httpx.post(f"{api}/flow_runs/filter", json={}, headers={"Origin": "http://localhost:3000"})
        rebind = httpx.post(f"{api}/flow_runs/filter", json={}, headers={"Host": f"attacker.example:{port}"})
        own = httpx.post(f"{api}/flow_runs/filter", json={})
        print(json.dumps({"evil_status": evil.status_code, "evil_acao": evil.headers.get("access-control-allow-origin"),
                          "rebind_status": rebind.status_code, "own_status": own.status_code}))
""")


def test_the_temporary_prefect_server_checks_host_and_origin_and_keeps_its_database_in_the_run_root(tmp_path):
    root = tmp_path / "runs"
    out = subprocess.run([sys.executable, "-c", PROBE, str(root)], cwd=tmp_path, env=clean_env(tmp_path),
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert seen["own_status"] == 200, seen
    assert seen["rebind_status"] == 400, seen  # a foreign Host header (DNS rebinding) never reaches the API
    assert seen["evil_acao"] not in ("*", "http://localhost:3000"), seen  # a foreign page cannot read answers
    assert (root / "prefect-server" / "prefect.db").is_file()
    assert not (tmp_path / "prefect-home" / "prefect.db").exists(), "the run used the shared ~/.prefect database"


def test_services_up_names_a_host_that_is_not_on_this_machine(tmp_path):
    env = clean_env(tmp_path)
    for host, problem in (("203.0.113.5", "not an address of this machine"), ("no-such-host.invalid", "resolved")):
        out = subprocess.run([sys.executable, "-m", "quadgen.cli", "services", "up", "--set", f"services.host={host}",
                              "--set", f"paths.run_root={tmp_path / 'runs'}"], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=120)
        err = out.stderr.strip()
        assert out.returncode == 2 and len(err.splitlines()) == 1, (out.returncode, err[-2000:])
        assert problem in err and host in err and "in use by another program" not in err, err


@pytest.mark.slow
def test_services_up_mlflow_refuses_writes_from_foreign_origins(tmp_path):
    """What MLflow 3.18 can refuse (a non-loopback origin) is refused; the loopback case it cannot refuse
    is the residual risk the README states."""
    import httpx

    from quadgen.ops.prefect_server import free_port

    env = clean_env(tmp_path)
    port = free_port()
    base = [sys.executable, "-m", "quadgen.cli", "services"]
    sets = ["--set", f"paths.run_root={tmp_path / 'runs'}", "--set", f"services.mlflow_port={port}",
            "--set", "services.mlflow_workers=1"]
    up = subprocess.run([*base, "up", "mlflow", *sets], cwd=tmp_path, env=env, capture_output=True, text=True,
                        timeout=300)
    try:
        assert up.returncode == 0, up.stderr[-3000:]
        url = f"http://127.0.0.1:{port}/api/2.0/mlflow/experiments/create"
        evil = httpx.post(url, json={"name": "from-a-web-page"}, headers={"Origin": "http://attacker.example"})
        assert evil.status_code == 403, (evil.status_code, evil.text[:300])
        own = httpx.post(url, json={"name": "from-the-client"})
        assert own.status_code == 200, own.text[:300]
    finally:
        subprocess.run([*base, "down", "mlflow", *sets], cwd=tmp_path, env=env, capture_output=True, timeout=120)
    readme = " ".join((REPO / "README.md").read_text().split())
    assert "Origin: http://localhost:3000" in readme and "residual risk" in readme
