"""Errors caused by user input (bad config, bad data files, missing downloads).

Every error whose message is meant for the user subclasses :class:`QuadgenError`
(the component that raises it defines it: ``quadgen.stages.config.ConfigError``,
``quadgen.data.clip.ClipError``, ``quadgen.data.formats.MotionFormatError``,
``quadgen.data.download.DownloadError``, ``quadgen.rl.export.ExportError``,
``quadgen.rl.motion_library.MotionLibraryError``, ...). The command line turns
any of them into the message's lines and exit status 2
(:func:`report_user_errors`); everything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import sys
from typing import Callable

#: exit status of a command that stopped on a user error.
USER_ERROR_EXIT = 2
#: exit status of a command interrupted with Ctrl-C (128 + SIGINT).
INTERRUPTED_EXIT = 130


class QuadgenError(Exception):
    """Base of every error whose message is meant for the user."""


class ConfigError(QuadgenError, ValueError):
    """A configuration problem; the message names the file (or ``--set KEY``) and the key."""


def user_error_types() -> tuple[type[BaseException], ...]:
    """The exceptions a command reports as one message instead of a traceback (a missing input file included)."""
    return (QuadgenError, FileNotFoundError)


def report_user_errors(command: Callable[[], int], prog: str = "quadgen") -> int:
    """Run ``command()``; a user error prints ``<prog>: error: <message>`` on stderr and returns
    :data:`USER_ERROR_EXIT`, Ctrl-C prints ``<prog>: interrupted`` and returns :data:`INTERRUPTED_EXIT`."""
    try:
        return command()
    except user_error_types() as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return USER_ERROR_EXIT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return INTERRUPTED_EXIT
