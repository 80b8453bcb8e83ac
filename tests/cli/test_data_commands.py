"""`quadgen data ...` as a user types it: exit codes, messages, nothing half-written."""

import functools
import http.server
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from quadgen.data import download as dl


def quadgen(*args: str, cwd: Path | None = None, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    import os

    env = dict(os.environ) | (env_extra or {})
    return subprocess.run([sys.executable, "-m", "quadgen.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


@pytest.fixture()
def http_mirror(mocap_dir):
    """A real HTTP server on 127.0.0.1 serving the data directory."""
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(mocap_dir))
    handler.log_message = lambda *a, **k: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def test_download_fetches_verifies_and_resumes(http_mirror, tmp_path):
    target = tmp_path / "mocap"
    out = quadgen("data", "download", "--data-dir", str(target), "--base-url", http_mirror)
    assert out.returncode == 0, out.stderr
    assert "all files present, checksums match" in out.stdout
    _, files = dl.registry()
    assert all((target / f.path).exists() for f in files)
    # Delete one file and corrupt another: a rerun fetches just those two.
    (target / files[0].path).unlink()
    (target / files[1].path).write_text("garbage")
    out = quadgen("data", "download", "--data-dir", str(target), "--base-url", http_mirror)
    assert out.returncode == 0, out.stderr
    assert "2 downloaded" in out.stdout
    assert dl.verify(target) == []


def test_download_rejects_a_checksum_mismatch_and_leaves_nothing(http_mirror, tmp_path, mocap_dir):
    # A mirror whose first file differs from the registry.
    _, files = dl.registry()
    bad_root = tmp_path / "badmirror"
    shutil.copytree(mocap_dir, bad_root)
    (bad_root / files[0].path).write_text("tampered")
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(bad_root))
    handler.log_message = lambda *a, **k: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        target = tmp_path / "mocap"
        out = quadgen("data", "download", "--data-dir", str(target),
                      "--base-url", f"http://127.0.0.1:{server.server_address[1]}")
    finally:
        server.shutdown()
        server.server_close()
    assert out.returncode == 2
    assert "sha256" in out.stderr and files[0].path in out.stderr
    assert not (target / files[0].path).exists()
    assert not list(target.rglob(".tmp-*"))


def test_download_without_url_is_a_clear_error(tmp_path):
    out = quadgen("data", "download", "--data-dir", str(tmp_path))
    assert out.returncode == 2 and "base URL" in out.stderr


def test_verify_reports_missing_files(tmp_path):
    out = quadgen("data", "verify", "--data-dir", str(tmp_path))
    assert out.returncode == 1 and "missing" in out.stderr


@pytest.mark.parametrize(
    "content, message",
    [
        ('{"FrameDuration": 0.03, "Frames": [[0, 0', "truncated or malformed JSON"),
        ("", "empty"),
        ('{"FrameDuration": 0.03, "Frames": [[1, 2, 3]]}', "3 values"),
        ("just some text", "JSON"),
    ],
)
def test_inspect_bad_files(tmp_path, content, message):
    path = tmp_path / "clip.txt"
    path.write_text(content)
    out = quadgen("data", "inspect", str(path), "--robot", "a1")
    assert out.returncode == 2
    assert str(path) in out.stderr and message in out.stderr


def test_inspect_real_clip(mocap_dir):
    out = quadgen("data", "inspect", str(mocap_dir / "amp_a1" / "trot1.txt"), "--json")
    assert out.returncode == 0, out.stderr
    assert '"dataset_gait": "trotting"' in out.stdout


def test_prep_with_a_corrupt_take_fails_cleanly(tmp_path, mocap_dir):
    data = tmp_path / "mocap"
    shutil.copytree(mocap_dir, data)
    take = data / "ai4animation_dog_keypoints" / "dog_trot_joint_pos.txt"
    lines = take.read_text().splitlines()
    lines[3] = ",".join(lines[3].split(",")[:-5])  # a short row
    take.write_text("\n".join(lines) + "\n")
    runs = tmp_path / "runs"
    out = quadgen("data", "prep", "--data-dir", str(data), "--set", f"paths.run_root={runs}",
                  "--set", "data.takes=[trot, pace]")
    assert out.returncode == 2, out.stderr[-2000:]
    assert "dog_trot_joint_pos.txt" in out.stderr
    stage_dirs = [p for p in (runs / "smoke").rglob("*") if p.is_dir() and p.parent.name in ("retarget", "dataset")]
    assert stage_dirs == []  # nothing half-written
