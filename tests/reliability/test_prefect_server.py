"""The temporary Prefect server of a `quadgen run` dies with it, even on SIGKILL; cached results stay bounded."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e  # real flow processes and their Prefect servers

REPO = Path(__file__).resolve().parents[2]
TAKES = "[trot, pace]"


def children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except FileNotFoundError:
        return []
    return [int(x) for x in text.split()]


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except FileNotFoundError:
        return ""


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def flow_env(tmp_path: Path, mocap_dir: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    return env | {"QUADGEN_DATA_DIR": str(mocap_dir), "PREFECT_HOME": str(tmp_path / "prefect-home"),
                  "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
                  "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def data_prep(root: Path) -> list[str]:
    return [sys.executable, "-m", "quadgen.cli", "run", "data_prep", "--profile", "smoke",
            "--set", f"paths.run_root={root}", "--set", f"data.takes={TAKES}"]


def test_sigkill_of_the_flow_takes_its_temporary_server_down(tmp_path, mocap_dir):
    proc = subprocess.Popen(data_prep(tmp_path / "runs"), cwd=tmp_path, env=flow_env(tmp_path, mocap_dir),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    servers: list[int] = []
    while not servers:
        assert proc.poll() is None, f"the flow ended (rc {proc.returncode}) before its server was seen"
        assert time.time() < deadline, "no temporary Prefect server started within 120 s"
        servers = [c for c in children(proc.pid) if "uvicorn" in cmdline(c)]
        time.sleep(0.1)
    time.sleep(1.0)  # the flow is now running against it
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    deadline = time.time() + 5
    while any(alive(s) for s in servers) and time.time() < deadline:
        time.sleep(0.1)
    survivors = [s for s in servers if alive(s)]
    for s in survivors:
        os.kill(s, signal.SIGKILL)
    assert not survivors, f"temporary Prefect server {survivors} outlived its killed flow process"


def test_uncached_reruns_do_not_add_result_files(tmp_path, mocap_dir):
    root = tmp_path / "runs"
    env = flow_env(tmp_path, mocap_dir)

    def run() -> None:
        out = subprocess.run(data_prep(root), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-3000:]

    run()  # uncached: computes both stages
    run()  # cached: the result records of the finished keys
    records = sorted(p.name for p in (root / "prefect-results").rglob("*") if p.is_file())
    shutil.rmtree(root / "smoke" / "dataset")  # force the dataset stage to recompute, twice
    run()
    shutil.rmtree(root / "smoke" / "dataset")
    run()
    after = sorted(p.name for p in (root / "prefect-results").rglob("*") if p.is_file())
    assert after == records and 0 < len(records) <= 2, (records, after)
    assert not (tmp_path / "prefect-home" / "storage").exists(), "results written to $PREFECT_HOME/storage"
