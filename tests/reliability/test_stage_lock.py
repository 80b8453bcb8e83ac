"""Two real processes on one stage key: one builds, the other waits and reuses; dead work is cleaned."""

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from quadgen.stages.config import load_config
from tasks import stage

REPO = Path(__file__).resolve().parents[2]

WORKER = textwrap.dedent("""
    import os, sys, time
    from pathlib import Path
    from quadgen.stages.config import load_config
    from tasks import stage

    root, kind, log = sys.argv[1], sys.argv[2], Path(sys.argv[3])
    cfg = load_config("smoke", overrides=[f"paths.run_root={root}"])

    def build(work):
        with log.open("a") as fh:
            fh.write(f"start {os.getpid()}\\n")
        (work / "model.txt").write_text(str(os.getpid()))
        # hold the lock until the second process has started and had time to import and reach it
        started = log.parent / "second_started"
        deadline = time.time() + 60
        while not started.exists() and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(8)
        (work / "spec.txt").write_text(str(os.getpid()))  # must name the same writer as model.txt
        with log.open("a") as fh:
            fh.write(f"end {os.getpid()}\\n")
        return {"builder": os.getpid()}

    run = stage.run_resumable_stage if kind == "resumable" else stage.run_stage
    out, summary, cached = run(cfg, "demo", "k1", build)
    print(f"RESULT {out} {summary['builder']} {cached}", flush=True)
""")


def start_worker(tmp_path: Path, kind: str) -> subprocess.Popen:
    env = os.environ | {"PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.Popen([sys.executable, "-c", WORKER, str(tmp_path / "runs"), kind, str(tmp_path / "builds.log")],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("kind", ["atomic", "resumable"])
def test_second_process_on_the_same_key_waits_and_reuses(tmp_path, kind):
    first = start_worker(tmp_path, kind)
    deadline = time.time() + 60
    while not (tmp_path / "builds.log").exists():  # the first one holds the lock and builds
        assert time.time() < deadline and first.poll() is None, first.communicate()
        time.sleep(0.05)
    second = start_worker(tmp_path, kind)
    (tmp_path / "second_started").write_text(str(second.pid))
    out1, err1 = first.communicate(timeout=120)
    out2, err2 = second.communicate(timeout=120)
    assert first.returncode == 0 and second.returncode == 0, err1 + err2
    log = (tmp_path / "builds.log").read_text().split("\n")
    assert log[:2] == [f"start {first.pid}", f"end {first.pid}"] and len([x for x in log if x]) == 2, log
    r1, r2 = out1.split(), out2.split()
    assert r1[1] == r2[1] and r1[2] == r2[2] == str(first.pid), (out1, out2)
    assert (r1[3], r2[3]) == ("False", "True")
    assert f"being built by process pid {first.pid}" in err2, err2
    done = Path(r1[1])
    assert (done / "model.txt").read_text() == (done / "spec.txt").read_text() == str(first.pid)


def test_work_of_dead_processes_is_cleaned_and_live_or_resumable_work_kept(tmp_path):
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}"])
    root = cfg.stage_dir("demo")
    root.mkdir(parents=True)
    killed_tmp = root / ".tmp-0badc0de-k0"  # a short stage killed mid-write
    (killed_tmp / "half").mkdir(parents=True)
    stage.run_stage(cfg, "demo", "k9", lambda tmp: {})  # k9 complete, so its leftover partial is useless
    superseded = root / "k9.partial"
    superseded.mkdir()
    resumable = root / "k5.partial"  # a killed long stage: a rerun of k5 resumes it
    resumable.mkdir()
    live = root / "k7.partial"  # another process is working in it right now
    live.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import fcntl, os, sys, time
        fd = os.open({str(root / 'k7.lock')!r}, os.O_RDWR | os.O_CREAT)
        fcntl.flock(fd, fcntl.LOCK_EX)
        print('locked', flush=True)
        time.sleep(60)
    """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        live_tmp = root / ".tmp-12345678-k7"
        live_tmp.mkdir()
        stage.run_stage(cfg, "demo", "k1", lambda tmp: {})
        assert not killed_tmp.exists() and not superseded.exists()
        assert resumable.exists() and live.exists() and live_tmp.exists()
    finally:
        holder.kill()
        holder.wait()
    stage.run_stage(cfg, "demo", "k2", lambda tmp: {})
    assert not live_tmp.exists(), "once its process is gone, the temporary is cleaned"


def test_resumed_partial_names_the_dead_owner(tmp_path, capfd):
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}"])

    def killed(work):
        (work / "checkpoint").write_text("5")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        stage.run_resumable_stage(cfg, "train", "k", killed)
    owner = stage.stage_dir(cfg, "train", "k").with_name("k.partial") / stage.OWNER
    assert f'"pid": {os.getpid()}' in owner.read_text()
    out, summary, _ = stage.run_resumable_stage(cfg, "train", "k", lambda work: {"from": (work / "checkpoint").read_text()})
    assert summary["from"] == "5" and not (out / stage.OWNER).exists()
    assert f"resuming the work of process {os.getpid()}" in capfd.readouterr().err


@pytest.mark.e2e
def test_two_data_prep_flows_at_once_build_once(tmp_path, mocap_dir, monkeypatch):
    """Two real `quadgen run data_prep` processes on one run root: one builds each stage, the other waits and reuses."""
    from quadgen.ops.prefect_server import start_temporary_server, stop_server

    root = tmp_path / "runs"
    root.mkdir()
    # the MLflow store exists already: two processes creating a fresh SQLite store at once race in
    # MLflow's own migrations (a separate problem from the stage lock this test is about)
    from mlflow.tracking import MlflowClient

    MlflowClient(f"sqlite:///{root / 'mlflow.db'}").search_experiments()
    monkeypatch.setenv("PREFECT_HOME", str(tmp_path / "prefect-home"))  # the server's own database
    server, api = start_temporary_server(tmp_path / "server.log")  # one server, so both flows start at once
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")} | {
        "QUADGEN_DATA_DIR": str(mocap_dir), "PREFECT_API_URL": api, "PREFECT_HOME": str(tmp_path / "prefect-home"),
        "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    overrides = [f"paths.run_root={root}", "data.takes=[trot, pace, run02, walk03, walk00, run04]"]
    cmd = [sys.executable, "-m", "quadgen.cli", "run", "data_prep", "--profile", "smoke"]
    cmd += [arg for o in overrides for arg in ("--set", o)]
    # Data prep takes about 2 s, less than two processes take to start, so left alone the second
    # would find the first one's output done and never meet the lock. This process holds the
    # retarget stage's lock until both flows wait on it, then lets them go: one builds, one reuses.
    from quadgen.stages.config import load_config
    from tasks import data_prep as data_tasks

    monkeypatch.setenv("QUADGEN_DATA_DIR", str(mocap_dir))
    cfg = load_config("smoke", overrides=overrides)
    retarget_out = stage.stage_dir(cfg, "retarget", data_tasks.retarget_key(cfg))
    errs = [tmp_path / f"err{i}.txt" for i in range(2)]
    try:
        with stage.stage_lock(retarget_out, say=lambda message: None):
            procs = [subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=e.open("w"),
                                      text=True) for e in errs]
            deadline = time.time() + 300
            while not all("is being built by process" in e.read_text() for e in errs):
                assert time.time() < deadline and all(p.poll() is None for p in procs), [e.read_text()[-1500:] for e in errs]
                time.sleep(0.2)
        outs = [(p.communicate(timeout=900)[0], e.read_text()) for p, e in zip(procs, errs)]
    finally:
        stop_server(server)
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
    # both waited on this process's hold; after it, one built the stage and the other waited for it
    holder = f"pid {os.getpid()} on"
    assert all(f"is being built by process {holder}" in err for _, err in outs)
    waits = [(p.pid, other.pid) for p, other, (_, err) in zip(procs, procs[::-1], outs)
             if f"is being built by process pid {other.pid}" in err]
    assert len(waits) <= 1, [err[-1500:] for _, err in outs]  # never both waiting for each other
    import json as _json

    results = [_json.loads(out[out.index("{"):]) for out, _ in outs]
    assert results[0]["dataset_dir"] == results[1]["dataset_dir"]
    assert len(list(root.glob("smoke/*/*/_SUCCESS"))) == 2  # retarget + dataset
    assert not [p for p in root.glob("smoke/*/*") if p.name.startswith(".tmp-") or p.name.endswith(".partial")]
