"""Atomic file and directory writes.

Every stage of quadgen writes its outputs through these helpers so that a
crash, a kill or an exception in the middle of a write can never leave a
half-written file where a later stage (or a cache lookup) would take it for a
finished one. The recipe is the usual one: write to a temporary name in the
*same directory* (so the final ``os.replace`` is a rename within one file
system, which POSIX makes atomic), ``fsync`` the data, rename, then ``fsync``
the directory so the rename itself survives a power loss. On any error the
temporary is removed and whatever was at the final path before is untouched.

Temporary names start with ``.tmp-`` and end with the final file name, so a
tool that infers the format from the suffix (``np.savez``, ``savefig``) sees
the right extension, and stray temporaries are easy to spot and ignore.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from quadgen.utils.safe_files import OUTPUT_MARKER, check_replaceable_dir

__all__ = [
    "atomic_path",
    "atomic_dir",
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_write_json",
    "TEMP_PREFIX",
]

TEMP_PREFIX = ".tmp-"


def _temp_sibling(path: Path, kind: str = TEMP_PREFIX) -> Path:
    # A random token rather than the pid: two threads of one process may
    # write the same target at once and must not share a temporary.
    return path.with_name(f"{kind}{secrets.token_hex(4)}-{path.name}")


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    # Directories cannot be fsync'ed on every platform (Windows); the rename
    # is still atomic there, only its durability across power loss is weaker.
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; it becomes ``path`` only on success.

    The caller writes the temporary however it likes (by name, so libraries
    that only take a file name work). When the ``with`` block exits normally
    the file is fsync'ed and ``os.replace``'d onto ``path``; when it raises, the
    temporary is deleted and ``path`` keeps its previous content. Parent
    directories are created. Exiting normally without having written the
    temporary is an error (a writer that silently wrote nothing).
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_sibling(final)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"atomic write of {final}: nothing was written to the temporary {tmp}")
        if fsync:
            _fsync_file(tmp)
        os.replace(tmp, final)
    except BaseException:
        _remove(tmp)
        raise
    if fsync:
        _fsync_dir(final.parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically; returns the final path."""
    final = Path(path)
    with atomic_path(final, fsync=False) as tmp:
        # O_EXCL: the temporary name is fresh, never follow someone else's file.
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
    if fsync:
        _fsync_dir(final.parent)
    return final


def atomic_write_text(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8", fsync: bool = True) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8 unless told otherwise)."""
    return atomic_write_bytes(path, text.encode(encoding), fsync=fsync)


def atomic_write_json(
    path: str | os.PathLike[str],
    obj: Any,
    *,
    indent: int | None = 2,
    sort_keys: bool = False,
    fsync: bool = True,
    **dumps_kwargs: Any,
) -> Path:
    """Serialise ``obj`` as JSON and write it atomically.

    The object is serialised *before* anything touches the disk, so an
    unserialisable object raises without creating a temporary. NaN/inf are
    refused by default (``allow_nan=False``): they are not valid JSON and other
    tools would fail to read the file later, far from the cause.
    """
    dumps_kwargs.setdefault("allow_nan", False)
    text = json.dumps(obj, indent=indent, sort_keys=sort_keys, **dumps_kwargs)
    return atomic_write_text(path, text + "\n", fsync=fsync)


def _fsync_tree(root: Path) -> None:
    for dirpath, _dirnames, filenames in os.walk(root):
        for name in filenames:
            p = Path(dirpath) / name
            if not p.is_symlink():
                _fsync_file(p)
        _fsync_dir(Path(dirpath))


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str], *, fsync: bool = True, own_files: tuple[str, ...] = ()) -> Iterator[Path]:
    """Yield a fresh temporary directory that replaces ``path`` as a whole on success.

    Used for outputs made of several files (a dataset shard folder, a report)
    that must appear all together or not at all. On success the tree is
    fsync'ed and renamed onto ``path``; an existing directory at ``path`` is
    first renamed aside and deleted afterwards. POSIX has no portable atomic
    *exchange* of two directories, so there is a window of two renames in
    which ``path`` is absent, but never one in which it is partial. On error
    the temporary directory is deleted and the old ``path`` is untouched.

    Only quadgen's own output is ever replaced: the new directory gets the marker
    :data:`~quadgen.utils.safe_files.OUTPUT_MARKER`, and an existing non-empty directory
    without it (nor a legacy success record or manifest, nor only ``own_files``) is
    refused before anything is written (:func:`~quadgen.utils.safe_files.check_replaceable_dir`).
    """
    final = Path(path)
    check_replaceable_dir(final, own_files)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_sibling(final)
    tmp.mkdir()
    try:
        yield tmp
        (tmp / OUTPUT_MARKER).write_text("written by quadgen; this directory may be replaced by quadgen\n")
        if fsync:
            _fsync_tree(tmp)
        old: Path | None = None
        if final.exists() or final.is_symlink():
            if not final.is_dir() or final.is_symlink():
                raise FileExistsError(f"atomic directory write: {final} exists and is not a directory")
            old = _temp_sibling(final, ".old-")
            os.replace(final, old)
        try:
            os.replace(tmp, final)
        except BaseException:
            if old is not None:
                os.replace(old, final)
            raise
    except BaseException:
        _remove(tmp)
        raise
    if fsync:
        _fsync_dir(final.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def read_json_document(path: str | os.PathLike[str], fmt: str, version: int | None = None,
                       missing_hint: str = "") -> dict[str, Any]:
    """Read a JSON document of ours and check its ``format`` (and ``version``) fields.

    Errors name the file and the field: a missing file raises FileNotFoundError
    (with ``missing_hint`` appended), bad JSON or a wrong format/version ValueError.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: not found{f' ({missing_hint})' if missing_hint else ''}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"{path}: field 'format' is {found!r}, expected {fmt!r}")
    if version is not None and doc.get("version") != version:
        raise ValueError(f"{path}: field 'version' is {doc.get('version')!r}, expected {version}")
    return doc


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes, read in 1 MiB chunks (a data file or model need not fit in memory twice)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
