"""What every ``quadgen`` subcommand shares: the profile arguments, loading the profile they name, the usage error."""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from quadgen.errors import QuadgenError
from quadgen.stages.config import QuadgenConfig, load_config
from quadgen.utils.schema import MAX_SEED


class UsageError(QuadgenError):
    """A command line that cannot work as given."""


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad command line as one line (``quadgen: error: ...``, exit 2), no usage block."""

    def error(self, message: str):
        where = "" if self.prog == "quadgen" else f"{self.prog.removeprefix('quadgen ')}: "
        self.exit(2, f"quadgen: error: {where}{message} (see {self.prog} --help)\n")


def seed_arg(text: str) -> int:
    """``--seed``: an integer in [0, MAX_SEED] (the range of the config's ``seed``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text} is outside [0, {MAX_SEED}]")
    return value


def add_config_args(p: argparse.ArgumentParser, default_profile: str = "smoke") -> None:
    p.add_argument("--profile", default=default_profile, help="smoke | cpu | paper (default %(default)s)")
    p.add_argument("--config", default=None, help="a YAML profile file instead of a named profile")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config value, e.g. --set data.fps=60 (repeatable)")


def load_profile(args: argparse.Namespace, extra: list[str] | None = None) -> QuadgenConfig:
    """The profile the command line names (``--profile`` / ``--config``, ``--set`` and ``extra`` overrides)."""
    if args.config is not None and Path(args.config).is_dir():
        raise UsageError(f"--config {args.config}: is a directory, expected a YAML profile file")
    try:
        return load_config(args.profile, overrides=list(args.overrides) + (extra or []), path=args.config)
    except yaml.YAMLError as exc:  # a --set value YAML cannot (safely) load, e.g. a !!python tag
        problem = str(exc).splitlines()[0]
        raise UsageError(f"--set: a value is not plain YAML ({problem})") from None
