"""`quadgen data download` against a real, misbehaving HTTP server on 127.0.0.1."""

import hashlib
import http.server
import json
import threading
import time
from pathlib import Path

import pytest

from quadgen.data import download as dl

BODY = bytes(range(256)) * 16  # 4096 bytes, the size of a small registry file


class Misbehaving(http.server.BaseHTTPRequestHandler):
    """GET /<mode>/file.txt: ``ok``, ``huge`` (announces 3 GB), ``endless`` (no length, never ends),
    ``slow`` (a byte a second), ``drop`` (half the body, then the connection closes; honours Range)."""

    protocol_version = "HTTP/1.1"
    requests: list[tuple[str, str | None]] = []

    def log_message(self, *args):
        pass

    def do_GET(self):
        mode = self.path.strip("/").split("/")[0]
        rng = self.headers.get("Range")
        type(self).requests.append((self.path, rng))
        if mode == "huge":
            self.send_response(200)
            self.send_header("Content-Length", str(3 * 10**9))
            self.end_headers()
            self.wfile.write(b"x" * 65536)
        elif mode == "endless":
            self.send_response(200)
            self.send_header("Connection", "close")
            self.end_headers()
            try:
                for _ in range(10**6):  # 64 GB if nobody stopped reading
                    self.wfile.write(b"x" * 65536)
            except (BrokenPipeError, ConnectionResetError):
                pass
        elif mode == "slow":
            self.send_response(200)
            self.send_header("Content-Length", str(len(BODY)))
            self.end_headers()
            try:
                for b in BODY:
                    self.wfile.write(bytes([b]))
                    self.wfile.flush()
                    time.sleep(1.0)
            except (BrokenPipeError, ConnectionResetError):
                pass
        elif mode == "drop":
            if rng:
                start = int(rng.split("=")[1].rstrip("-"))
                self.send_response(206)
                self.send_header("Content-Range", f"bytes {start}-{len(BODY) - 1}/{len(BODY)}")
                self.send_header("Content-Length", str(len(BODY) - start))
                self.end_headers()
                self.wfile.write(BODY[start:])
            else:
                self.send_response(200)
                self.send_header("Content-Length", str(len(BODY)))
                self.end_headers()
                self.wfile.write(BODY[: len(BODY) // 2])
                self.wfile.flush()
                self.close_connection = True
                self.connection.shutdown(2)
        else:
            self.send_response(200)
            self.send_header("Content-Length", str(len(BODY)))
            self.end_headers()
            self.wfile.write(BODY)


@pytest.fixture()
def server():
    Misbehaving.requests = []
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Misbehaving)
    srv.daemon_threads = True
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()


def registry_of(tmp_path: Path, *paths: str) -> Path:
    doc = {"version": 1, "sources": {},
           "files": [{"path": p, "sha256": hashlib.sha256(BODY).hexdigest(), "bytes": len(BODY)} for p in paths]}
    out = tmp_path / "sources.json"
    out.write_text(json.dumps(doc))
    return out


def fetch(tmp_path: Path, base: str, path: str, **kw):
    return dl.download(tmp_path / "data", base, sources_file=registry_of(tmp_path, path),
                       progress=lambda m: None, **({"timeout_s": 5.0, "retries": 1} | kw))


def test_a_well_behaved_server_still_works(tmp_path, server):
    assert fetch(tmp_path, server, "ok/file.txt")["downloaded"] == 1
    assert (tmp_path / "data" / "ok" / "file.txt").read_bytes() == BODY


@pytest.mark.parametrize("mode, said", [("huge", "announces 3000000000 bytes"), ("endless", "cut off")])
def test_an_oversized_answer_is_cut_off_at_the_expected_size(tmp_path, server, mode, said):
    started = time.monotonic()
    with pytest.raises(dl.DownloadError, match=said):
        fetch(tmp_path, server, f"{mode}/file.txt")
    assert time.monotonic() - started < 10
    assert not (tmp_path / "data" / mode / "file.txt").exists()
    assert not list((tmp_path / "data").rglob(".tmp-*")), "the temporary is removed"


def test_a_trickling_server_hits_the_total_time_limit(tmp_path, server):
    started = time.monotonic()
    with pytest.raises(dl.DownloadError, match="took longer than 2 s"):
        fetch(tmp_path, server, "slow/file.txt", timeout_s=2.0, retries=1)
    took = time.monotonic() - started
    assert took < 2 * (2.0 + 1.5) + 1.0, took  # two attempts of 2 s (+ a byte's wait each) and one back-off


def test_a_dropped_connection_resumes_with_a_range_request(tmp_path, server):
    assert fetch(tmp_path, server, "drop/file.txt")["downloaded"] == 1
    assert (tmp_path / "data" / "drop" / "file.txt").read_bytes() == BODY
    assert [r for _, r in Misbehaving.requests] == [None, f"bytes={len(BODY) // 2}-"]


def test_a_dropped_connection_without_retries_is_one_clear_error(tmp_path, server):
    with pytest.raises(dl.DownloadError, match=r"failed after 1 attempts \(2048 of 4096 bytes received\)"):
        fetch(tmp_path, server, "drop/file.txt", retries=0)


@pytest.mark.parametrize("path", ["../escaped.txt", "ok/../../escaped.txt", "/tmp/escaped.txt"])
def test_paths_outside_the_data_directory_are_refused(tmp_path, server, path):
    with pytest.raises(dl.DownloadError, match="inside the data directory"):
        fetch(tmp_path, server, path)
    assert not (tmp_path / "escaped.txt").exists() and Misbehaving.requests == []


def test_a_symlink_out_of_the_data_directory_is_refused(tmp_path, server):
    (tmp_path / "data").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "data" / "ok").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(dl.DownloadError, match="outside the data directory"):
        fetch(tmp_path, server, "ok/file.txt")
    assert not (tmp_path / "elsewhere" / "file.txt").exists()
