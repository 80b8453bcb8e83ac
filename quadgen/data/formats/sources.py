"""Where a motion file comes from: its source folder's robot, licence and contact rules, its clip name,
and the motion files of a data directory (re-exported by :mod:`quadgen.data.formats.common`)."""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from quadgen.data.formats.errors import MotionFormatError
from quadgen.robots.spec import get_robot

BINARY_SUFFIX = ".qclip.npz"


@dataclass(frozen=True)
class SourceInfo:
    folder: str
    robot: str
    licence: str
    description: str


SOURCES: dict[str, SourceInfo] = {
    info.folder: info
    for info in (
        SourceInfo(
            folder="amp_a1",
            robot="a1",
            licence=(
                "Motion: AI4Animation dog motion capture (Zhang et al. 2018), CC BY-NC 4.0 "
                "(attribution, non-commercial use only); retargeted to the Unitree A1 and "
                "shipped by AMP_for_hardware (Escontrela et al. 2022), code BSD-3-Clause"
            ),
            description="AMP_for_hardware A1 clips retargeted from the AI4Animation dog mocap",
        ),
        SourceInfo(
            folder="arclab_aliengo",
            robot="aliengo",
            licence=(
                "Motion: extracted from monocular video by HKU ArcLab, arclab-hku/Imitation_from_video "
                "(GPLv2 repository, academic use only); the licence file shipped beside the data is "
                "the BSD-3-Clause text of legged_gym (ETH Zurich, NVIDIA) that the code derives from"
            ),
            description="AlienGo clips from arclab-hku/Imitation_from_video",
        ),
        SourceInfo(
            folder="motion_imitation_laikago",
            robot="laikago",
            licence=(
                "google-research/motion_imitation (Peng et al. 2020), Apache-2.0; its dog_* clips are "
                "retargeted AI4Animation dog motion capture, CC BY-NC 4.0 (attribution, non-commercial "
                "use only)"
            ),
            description="Laikago reference motions of google-research/motion_imitation",
        ),
    )
}


def _known_folder_index(path: Path) -> int | None:
    """Index in ``path.parts`` of the last part that names a known source folder."""
    parts = path.parts
    for i in range(len(parts) - 2, -1, -1):
        if parts[i] in SOURCES:
            return i
    return None


def source_info(path: str | os.PathLike[str]) -> SourceInfo | None:
    """The :class:`SourceInfo` of the source folder ``path`` lies in, if any."""
    p = Path(path)
    i = _known_folder_index(p)
    return None if i is None else SOURCES[p.parts[i]]


def source_of(path: str | os.PathLike[str]) -> str:
    """``path`` relative to the data directory, e.g. ``'amp_a1/trot0.txt'``.

    The data directory is recognised by its source folders, or as
    ``$QUADGEN_DATA_DIR``; otherwise the path is returned as given, which is
    the most honest record of where the frames came from.
    """
    p = Path(path)
    i = _known_folder_index(p)
    if i is not None:
        return "/".join(p.parts[i:])
    env = os.environ.get("QUADGEN_DATA_DIR")
    if env:
        try:
            return Path(os.path.abspath(p)).relative_to(os.path.abspath(env)).as_posix()
        except ValueError:
            pass
    return str(path)


def clip_name_of(path: str | os.PathLike[str]) -> str:
    """File name without its format suffixes (``trot0.txt`` -> ``trot0``)."""
    name = Path(path).name
    for suffix in (".qclip.npz", ".npz", ".json", ".txt"):
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return Path(name).stem or name


def resolve_robot(path: str | os.PathLike[str], robot: str | None, stored: str | None = None) -> str:
    """Pick the robot: the argument, else what the file stores, else its folder.

    Fails with a clear message when none of them tells, and (once
    :mod:`quadgen.robots` is importable) when the name is not a known robot.
    """
    chosen = robot or stored
    if not chosen:
        info = source_info(path)
        if info is not None:
            chosen = info.robot
    if not chosen:
        known = ", ".join(f"{k}/ -> '{v.robot}'" for k, v in SOURCES.items())
        raise MotionFormatError(
            path,
            f"cannot tell which robot this motion is for: pass robot=... (the file is not in a "
            f"known source folder: {known})",
        )
    try:
        get_robot(chosen)
    except (KeyError, ValueError) as exc:
        raise MotionFormatError(path, f"unknown robot {chosen!r}: {exc}") from exc
    return chosen


def licence_of(path: str | os.PathLike[str]) -> str:
    info = source_info(path)
    return info.licence if info is not None else "unknown (file is not from a known source folder)"


def iter_motion_files(data_dir: str | os.PathLike[str], folders: Sequence[str] | None = None) -> Iterator[Path]:
    """The motion files of the robot source folders under ``data_dir``, sorted.

    Licence files and anything that is not a ``.txt``/``.json``/``.qclip.npz``
    are skipped, so callers can read every yielded path with :func:`read_clip`.
    """
    root = Path(data_dir)
    for folder in folders or tuple(SOURCES):
        d = root / folder
        if not d.is_dir():
            continue
        for p in sorted(d.iterdir()):
            if not p.is_file() or p.name.upper().startswith("LICENSE") or p.name.upper().startswith("LICENCE"):
                continue
            if p.name.endswith((".txt", ".json", BINARY_SUFFIX)):
                yield p
