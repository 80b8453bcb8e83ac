"""Fetch the public motion data into a data directory, verified by sha256.

The file list with checksums lives in ``sources.json`` beside this module (the
data itself is never part of the repository). Downloads go to a temporary
file and are moved into place only after the checksum matches, so an
interrupted or corrupted download never leaves a half-written file; files
already present with the right checksum are skipped, so a rerun resumes.

Bounds, because a mirror may be broken or hostile:

* every registry path stays inside the data directory (no absolute path, no
  ``..``, no symlink out of it);
* a body is streamed to disk and cut off as soon as it exceeds the size the
  registry expects, so an oversized answer never sits in memory;
* ``timeout_s`` is the total time one attempt at one file may take, checked
  after every chunk, so a server trickling a byte a second cannot hang it
  (a silent socket is also cut after at most ``STALL_TIMEOUT_S``);
* a dropped connection is retried (``retries`` times), asking with an HTTP
  ``Range`` header for the bytes still missing; a server that ignores the
  range sends the whole file again.
"""

from __future__ import annotations

import http.client
import json
import re
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Callable

from quadgen.data.formats.dog_keypoints import iter_dog_takes
from quadgen.errors import QuadgenError
from quadgen.utils.io import atomic_path, file_sha256

SOURCES_FILE = Path(__file__).with_name("sources.json")
#: the longest a socket may stay silent before the attempt counts as a dropped connection
STALL_TIMEOUT_S = 30.0
CHUNK_BYTES = 1 << 16


class DownloadError(QuadgenError, RuntimeError):
    pass


@dataclass(frozen=True)
class DataFile:
    path: str
    sha256: str
    bytes: int


def registry(sources_file: Path = SOURCES_FILE) -> tuple[dict, list[DataFile]]:
    """The sources and files of the registry; a path that could leave the data directory is refused."""
    data = json.loads(Path(sources_file).read_text())
    files = [DataFile(**f) for f in data["files"]]
    for f in files:
        pure = PurePosixPath(f.path)
        if not f.path or pure.is_absolute() or "\\" in f.path or any(part in ("..", "") for part in f.path.split("/")):
            raise DownloadError(f"{sources_file}: file path {f.path!r} must be relative, inside the data directory "
                                "(no absolute path, no '..')")
        if isinstance(f.bytes, bool) or not isinstance(f.bytes, int) or f.bytes < 0:
            raise DownloadError(f"{sources_file}: file {f.path!r}: 'bytes' must be a size in bytes, got {f.bytes!r}")
    return data["sources"], files


def confined(data_dir: Path, relative: str) -> Path:
    """``data_dir / relative``, refused when it resolves outside ``data_dir`` (e.g. through a symlink)."""
    root = data_dir.resolve()
    target = (root / relative).resolve()
    if not target.is_relative_to(root):
        raise DownloadError(f"{relative}: resolves to {target}, outside the data directory {root}")
    return target


class DataFolderError(QuadgenError):
    """The data directory a flow would read is missing or holds no motion data."""


def check_data_folder(data_dir: Path, key: str = "paths.data_dir") -> None:
    """Refuse, before any work, a data directory the flows cannot read: missing, not a directory, or
    without the raw dog takes that data prep retargets (``ai4animation_dog_keypoints/dog_*_joint_pos.txt``)."""
    hint = "set paths.data_dir / --data-dir / $QUADGEN_DATA_DIR, or fetch it with quadgen data download"
    if not data_dir.exists():
        raise DataFolderError(f"{data_dir}: the motion data folder ({key}) does not exist ({hint})")
    if not data_dir.is_dir():
        raise DataFolderError(f"{data_dir}: the motion data folder ({key}) is not a directory ({hint})")
    if not iter_dog_takes(data_dir):
        raise DataFolderError(f"{data_dir}: not a motion data folder ({key}): no "
                              f"ai4animation_dog_keypoints/dog_*_joint_pos.txt takes in it ({hint})")


def verify(data_dir: Path, sources_file: Path = SOURCES_FILE) -> list[str]:
    """Problems with the data directory, one line each; empty when complete and intact."""
    _, files = registry(sources_file)
    problems = []
    for f in files:
        target = confined(data_dir, f.path)
        if not target.exists():
            problems.append(f"{target}: missing")
        elif file_sha256(target) != f.sha256:
            problems.append(f"{target}: sha256 mismatch")
    return problems


def download(
    data_dir: Path,
    base_url: str,
    *,
    timeout_s: float = 60.0,
    retries: int = 3,
    progress: Callable[[str], None] = print,
    sources_file: Path = SOURCES_FILE,
) -> dict[str, int]:
    """Download every registered file from ``base_url`` (laid out like the data directory).

    ``timeout_s``: the total time one attempt at one file may take; ``retries``: further
    attempts after a dropped connection or a timeout, each resuming where the last stopped."""
    if not base_url:
        raise DownloadError(
            "no download base URL: pass --base-url or set data.download.base_url "
            "(a mirror laid out like the data directory, e.g. http://host/mocap)"
        )
    _, files = registry(sources_file)
    data_dir.mkdir(parents=True, exist_ok=True)
    counts = {"downloaded": 0, "present": 0}
    started = time.monotonic()
    for i, f in enumerate(files, 1):
        target = confined(data_dir, f.path)
        if target.exists() and file_sha256(target) == f.sha256:
            counts["present"] += 1
            continue
        url = base_url.rstrip("/") + "/" + f.path
        _fetch_verified(url, target, f, timeout_s, retries)
        counts["downloaded"] += 1
        rate = i / max(time.monotonic() - started, 1e-6)
        progress(f"[{i}/{len(files)}] {f.path} ({f.bytes} B) {rate:.1f} files/s")
    return counts


def _fetch_verified(url: str, target: Path, f: DataFile, timeout_s: float, retries: int) -> None:
    """Stream ``url`` into a temporary beside ``target``, resuming with Range after a drop; rename when sha256 matches."""
    target.parent.mkdir(parents=True, exist_ok=True)
    last: Exception | None = None
    with atomic_path(target) as tmp:
        tmp = Path(tmp)
        tmp.write_bytes(b"")
        for attempt in range(retries + 1):
            try:
                _fetch_into(url, tmp, f, timeout_s)
                break
            except DownloadError:
                raise
            except (urllib.error.URLError, http.client.HTTPException, OSError) as exc:
                last = exc
                if attempt < retries:
                    time.sleep(min(2.0**attempt * 0.2, 5.0))
        else:
            have = tmp.stat().st_size
            raise DownloadError(f"{url}: failed after {retries + 1} attempts ({have} of {f.bytes} bytes received): "
                                f"{type(last).__name__}: {last}")
        digest = file_sha256(tmp)
        if digest != f.sha256:
            raise DownloadError(f"{url}: sha256 {digest} does not match the registry ({f.sha256})")


class _Overdue(OSError):
    """One attempt ran past its total time; retried like a dropped connection."""


def _fetch_into(url: str, tmp: Path, f: DataFile, timeout_s: float) -> None:
    """One attempt: append the missing bytes of ``url`` to ``tmp`` (a Range request when some are there)."""
    deadline = time.monotonic() + timeout_s
    have = tmp.stat().st_size
    request = urllib.request.Request(url)
    if have:
        request.add_header("Range", f"bytes={have}-")
    try:
        resp = urllib.request.urlopen(request, timeout=min(timeout_s, STALL_TIMEOUT_S))
    except urllib.error.HTTPError as exc:
        if exc.code == 416 and have:  # our partial bytes are not a prefix the server knows: start over
            tmp.write_bytes(b"")
        raise
    with resp:
        start = have if resp.status == 206 and _range_start(resp) == have else 0
        length = resp.headers.get("Content-Length")
        if length is not None and length.isdigit() and start + int(length) > f.bytes:
            raise DownloadError(f"{url}: the server announces {start + int(length)} bytes, the registry expects "
                                f"{f.bytes}; refused without reading it")
        with open(tmp, "r+b" if start else "wb") as out:
            out.seek(start)
            out.truncate()
            received = start
            while True:
                chunk = resp.read1(CHUNK_BYTES)
                if not chunk:
                    break
                received += len(chunk)
                if received > f.bytes:
                    raise DownloadError(f"{url}: more than the {f.bytes} bytes the registry expects; cut off")
                out.write(chunk)
                if time.monotonic() > deadline:
                    raise _Overdue(f"took longer than {timeout_s:g} s ({received} of {f.bytes} bytes)")
        if length is not None and length.isdigit() and received < start + int(length):
            raise http.client.IncompleteRead(b"", start + int(length) - received)


def _range_start(resp) -> int | None:
    match = re.match(r"bytes (\d+)-", resp.headers.get("Content-Range", ""))
    return int(match.group(1)) if match else None
