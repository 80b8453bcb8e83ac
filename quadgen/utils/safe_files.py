"""Reading what a user names, and replacing what quadgen wrote, without hanging or deleting theirs.

Three guards every reader and writer of user-named paths goes through:

* :func:`read_regular_bytes` opens a path without blocking (``O_NONBLOCK``: a
  FIFO with no writer would otherwise hang ``open``), refuses anything that is
  not a regular file (FIFOs, devices such as ``/dev/zero`` whose ``st_size``
  is 0, sockets, directories) and reads at most ``max_bytes + 1`` bytes, so a
  file that grows or lies about its size cannot exhaust memory.
* :func:`read_npz` caps a ``.npz`` archive by its *uncompressed* size: the zip
  central directory's sizes are checked before anything is decompressed, each
  member is read bounded by its declared size, and each ``.npy`` header's shape
  must fit the bytes actually present (a header can claim a terabyte array).
* :data:`OUTPUT_MARKER` is written into every directory :func:`quadgen.utils.io.atomic_dir`
  creates; :func:`check_replaceable_dir` lets ``atomic_dir`` replace an existing
  directory only when it is empty or carries that marker, so ``--out mine/``
  never deletes a user's files.
"""

from __future__ import annotations

import errno
import io
import json
import os
import stat
import zipfile
from pathlib import Path

import numpy as np

from quadgen.errors import QuadgenError

#: file that marks a directory as written by quadgen (and so safe for quadgen to replace)
OUTPUT_MARKER = ".quadgen-output"
#: what a directory written by the project before the marker existed holds, file -> a JSON field only
#: quadgen writes there (a stage's success record, a report's summary, a dataset's manifest)
#: (a generated dataset's manifest names its generator's hash)
LEGACY_OUTPUT_RECORDS = (("_SUCCESS", "stage", None), ("report.json", "format", "quadgen-report"),
                         ("index.json", "format", "quadgen.gait_dataset"), ("manifest.json", "generator_sha256", None))


class UnsafePathError(QuadgenError):
    """A user-named path that quadgen must not read or replace; ``problem`` has no path in it."""

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "is a directory"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe), not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, not a regular file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a regular file"
    return "is not a regular file"


def _os_problem(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "symbolic link loop (the link points back at itself)"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if exc.errno == errno.ENOENT:
        return "file does not exist"
    return f"cannot be read: {exc.strerror or exc}"


def regular_file_problem(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` is not a readable regular file (``stat`` only: never blocks), or None."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return _os_problem(exc)
    return None if stat.S_ISREG(mode) else _kind(mode)


def _size_text(n: int) -> str:
    return f"{n / 2**20:.1f} MiB"


def read_regular_bytes(path: str | os.PathLike[str], max_bytes: int, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them; :class:`UnsafePathError` otherwise."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError as exc:
        raise UnsafePathError(path, _os_problem(exc)) from None
    with os.fdopen(fd, "rb") as fh:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise UnsafePathError(path, _kind(mode))
        size = os.fstat(fd).st_size
        if size > max_bytes:
            raise UnsafePathError(path, f"{what} is {_size_text(size)}, larger than the {_size_text(max_bytes)} "
                                        f"a {what} may be")
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise UnsafePathError(path, f"{what} grew past the {_size_text(max_bytes)} a {what} may be while read")
    return data


def read_text_file(path: str | os.PathLike[str], max_bytes: int, what: str = "file") -> str:
    """:func:`read_regular_bytes` decoded as UTF-8; a file that is not UTF-8 is one :class:`UnsafePathError`."""
    data = read_regular_bytes(path, max_bytes, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise UnsafePathError(path, f"{what} is not UTF-8 text (byte {exc.start}, line {line})") from None


def read_npz(path: str | os.PathLike[str], max_uncompressed: int) -> dict[str, "object"]:
    """The arrays of a ``.npz`` archive (no pickles), refused before decompressing when they would exceed
    ``max_uncompressed`` bytes. Raises :class:`UnsafePathError`, or ``zipfile.BadZipFile`` / ``ValueError``
    for a corrupt archive."""
    data = read_regular_bytes(path, max_uncompressed, "archive")
    if data.startswith(b"\x93NUMPY"):
        raise UnsafePathError(path, "holds a single .npy array, not a .npz archive")
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        members = archive.infolist()
        total = sum(m.file_size for m in members)
        if total > max_uncompressed:
            raise UnsafePathError(path, f"archive unpacks to {_size_text(total)}, more than the "
                                        f"{_size_text(max_uncompressed)} allowed (checked before decompressing)")
        arrays = {}
        for member in members:
            with archive.open(member) as fh:
                raw = fh.read(member.file_size + 1)  # zipfile stops at the declared size; +1 catches a liar
            if len(raw) > member.file_size:
                raise UnsafePathError(path, f"entry {member.filename!r} unpacks past its declared size")
            arrays[member.filename.removesuffix(".npy")] = _npy_array(path, member.filename, raw, np)
    return arrays


def _npy_array(path, name: str, raw: bytes, np):
    buf = io.BytesIO(raw)
    version = np.lib.format.read_magic(buf)
    read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    shape, _fortran, dtype = read_header(buf)
    declared = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize if shape else dtype.itemsize
    if declared > len(raw):
        raise UnsafePathError(path, f"entry {name!r} claims {_size_text(declared)} of array data but holds "
                                    f"{_size_text(len(raw))}")
    buf.seek(0)
    return np.lib.format.read_array(buf, allow_pickle=False)


def is_own_output(path: Path) -> bool:
    """Whether the directory ``path`` was written by quadgen: its marker, or (written before the marker
    existed) one of :data:`LEGACY_OUTPUT_RECORDS` with its quadgen field."""
    if (path / OUTPUT_MARKER).is_file():
        return True
    for name, field, value in LEGACY_OUTPUT_RECORDS:
        if regular_file_problem(path / name) is not None:
            continue
        try:
            doc = json.loads(read_regular_bytes(path / name, 2**20, "record"))
        except (UnsafePathError, ValueError):
            continue
        if isinstance(doc, dict) and field in doc and (value is None or doc[field] == value):
            return True
    return False


def check_replaceable_dir(path: Path, own_files: tuple[str, ...] = ()) -> None:
    """Refuse to replace an existing directory that holds anything and is not quadgen's own output
    (a folder holding only ``own_files``, files the caller itself wrote there before, counts as its own)."""
    if not path.is_dir() or path.is_symlink():
        return  # absent, or not a directory: atomic_dir names that itself
    names = [e.name for e in os.scandir(path)]
    if not names or all(n in own_files for n in names):
        return
    if not is_own_output(path):
        raise UnsafePathError(path, "exists and holds files quadgen did not write; refusing to replace it "
                                    f"(choose a new or empty directory, or one quadgen wrote: it has {OUTPUT_MARKER})")


def check_writable_dir(path: str | os.PathLike[str], what: str) -> Path:
    """Create ``path`` if needed and check it can be written; :class:`UnsafePathError` naming ``what`` otherwise."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UnsafePathError(p, f"{what} cannot be created ({exc.strerror or exc})") from None
    if not p.is_dir():
        raise UnsafePathError(p, f"{what} is not a directory")
    if not os.access(p, os.W_OK | os.X_OK):
        raise UnsafePathError(p, f"{what} is not writable (permission denied)")
    return p
