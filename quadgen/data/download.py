"""Fetch the public motion data into a data directory, verified by sha256.

The file list with checksums lives in ``sources.json`` beside this module (the
data itself is never part of the repository). Downloads go to a temporary
file and are moved into place only after the checksum matches, so an
interrupted or corrupted download never leaves a half-written file; files
already present with the right checksum are skipped, so a rerun resumes.
"""

from __future__ import annotations

import hashlib
import json
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from quadgen.errors import QuadgenError
from quadgen.utils.io import atomic_path

SOURCES_FILE = Path(__file__).with_name("sources.json")


class DownloadError(QuadgenError, RuntimeError):
    pass


@dataclass(frozen=True)
class DataFile:
    path: str
    sha256: str
    bytes: int


def registry() -> tuple[dict, list[DataFile]]:
    data = json.loads(SOURCES_FILE.read_text())
    return data["sources"], [DataFile(**f) for f in data["files"]]


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def verify(data_dir: Path) -> list[str]:
    """Problems with the data directory, one line each; empty when complete and intact."""
    _, files = registry()
    problems = []
    for f in files:
        target = data_dir / f.path
        if not target.exists():
            problems.append(f"{target}: missing")
        elif sha256_of(target) != f.sha256:
            problems.append(f"{target}: sha256 mismatch")
    return problems


def download(
    data_dir: Path,
    base_url: str,
    *,
    timeout_s: float = 60.0,
    retries: int = 3,
    progress: Callable[[str], None] = print,
) -> dict[str, int]:
    """Download every registered file from ``base_url`` (laid out like the data directory)."""
    if not base_url:
        raise DownloadError(
            "no download base URL: pass --base-url or set data.download.base_url "
            "(a mirror laid out like the data directory, e.g. http://host/mocap)"
        )
    _, files = registry()
    data_dir.mkdir(parents=True, exist_ok=True)
    counts = {"downloaded": 0, "present": 0}
    started = time.monotonic()
    for i, f in enumerate(files, 1):
        target = data_dir / f.path
        if target.exists() and sha256_of(target) == f.sha256:
            counts["present"] += 1
            continue
        url = base_url.rstrip("/") + "/" + f.path
        _fetch_verified(url, target, f, timeout_s, retries)
        counts["downloaded"] += 1
        rate = i / max(time.monotonic() - started, 1e-6)
        progress(f"[{i}/{len(files)}] {f.path} ({f.bytes} B) {rate:.1f} files/s")
    return counts


def _fetch_verified(url: str, target: Path, f: DataFile, timeout_s: float, retries: int) -> None:
    last: Exception | None = None
    for attempt in range(retries + 1):
        try:
            with urllib.request.urlopen(url, timeout=timeout_s) as resp:
                payload = resp.read()
            digest = hashlib.sha256(payload).hexdigest()
            if digest != f.sha256:
                raise DownloadError(f"{url}: sha256 {digest} does not match the registry ({f.sha256})")
            target.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(target) as tmp:
                Path(tmp).write_bytes(payload)
            return
        except DownloadError:
            raise
        except (urllib.error.URLError, OSError) as exc:
            last = exc
            time.sleep(min(2.0**attempt * 0.2, 5.0))
    raise DownloadError(f"{url}: failed after {retries + 1} attempts: {last}")
