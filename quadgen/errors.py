"""Errors caused by user input (bad config, bad data files, missing downloads).

The CLI turns any of these into one clear line and exit status 2; everything
else is a bug and keeps its traceback.
"""


class QuadgenError(Exception):
    """Base of every error whose message is meant for the user."""


class ConfigError(QuadgenError, ValueError):
    """A configuration problem; the message names the file (or ``--set KEY``) and the key."""


def user_error_types() -> tuple[type[BaseException], ...]:
    from quadgen.data.clip import ClipError
    from quadgen.data.download import DownloadError
    from quadgen.data.formats import MotionFormatError

    return (QuadgenError, ConfigError, ClipError, DownloadError, MotionFormatError, FileNotFoundError)
