"""The ``quadgen`` command line.

Every flow is ``quadgen run <flow> --profile P``; the data commands are under
``quadgen data``. Errors in user input (config, data files) print one clear
message and exit with status 2; nothing half-written is left behind.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

FLOWS = ("data_prep", "generator", "rsmt", "amp", "evaluate", "report", "paper")
IMPLEMENTED_FLOWS = ("data_prep",)


def _add_config_args(p: argparse.ArgumentParser, default_profile: str = "smoke") -> None:
    p.add_argument("--profile", default=default_profile, help="smoke | cpu | paper (default %(default)s)")
    p.add_argument("--config", default=None, help="a YAML profile file instead of a named profile")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config value, e.g. --set data.fps=60 (repeatable)")


def _load(args: argparse.Namespace, extra: list[str] | None = None):
    from quadgen.config import load_config

    return load_config(args.profile, overrides=list(args.overrides) + (extra or []), path=args.config)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadgen", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a flow")
    run.add_argument("flow", choices=FLOWS)
    _add_config_args(run)

    data = sub.add_parser("data", help="motion data commands")
    dsub = data.add_subparsers(dest="data_command", required=True)
    prep = dsub.add_parser("prep", help="retarget, label, split and write the gait dataset")
    _add_config_args(prep)
    prep.add_argument("--robot", choices=("aliengo", "a1"), default=None)
    prep.add_argument("--data-dir", default=None, help="motion data directory (default: config / $QUADGEN_DATA_DIR)")
    prep.add_argument("--out", default=None, help="also write the dataset to this directory")
    inspect = dsub.add_parser("inspect", help="print a clip's summary and gait label")
    inspect.add_argument("file")
    inspect.add_argument("--robot", default=None, help="robot of the clip when its folder does not tell")
    inspect.add_argument("--json", action="store_true", help="print JSON")
    dl = dsub.add_parser("download", help="fetch the public motion data with sha256 checks")
    _add_config_args(dl)
    dl.add_argument("--data-dir", default=None)
    dl.add_argument("--base-url", default=None, help="mirror laid out like the data directory")
    ver = dsub.add_parser("verify", help="check the data directory against the registered checksums")
    _add_config_args(ver)
    ver.add_argument("--data-dir", default=None)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from quadgen.errors import user_error_types

    try:
        return _dispatch(args)
    except user_error_types() as exc:
        print(f"quadgen: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("quadgen: interrupted", file=sys.stderr)
        return 130


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _run_flow(args)
    if args.command == "data":
        return _data(args)
    raise AssertionError(args.command)


def _run_flow(args: argparse.Namespace) -> int:
    cfg = _load(args)
    if args.flow not in IMPLEMENTED_FLOWS:
        print(f"quadgen: flow '{args.flow}' is not implemented yet (implemented: {', '.join(IMPLEMENTED_FLOWS)})",
              file=sys.stderr)
        return 3
    if args.flow == "data_prep":
        from flows.data_prep import data_prep_flow

        result = data_prep_flow(cfg)
        print(json.dumps(result, indent=2))
    return 0


def _data(args: argparse.Namespace) -> int:
    if args.data_command == "prep":
        extra = []
        if args.robot:
            extra.append(f"data.robot={args.robot}")
        if args.data_dir:
            extra.append(f"paths.data_dir={Path(args.data_dir).resolve()}")
        cfg = _load(args, extra)
        from flows.data_prep import data_prep_flow

        result = data_prep_flow(cfg, out_dir=args.out)
        print(json.dumps(result, indent=2))
        return 0
    if args.data_command == "inspect":
        from quadgen.data.pipeline import inspect_file

        info = inspect_file(Path(args.file), robot=args.robot)
        if args.json:
            print(json.dumps(info, indent=2))
        else:
            width = max(len(k) for k in info)
            for key, value in info.items():
                print(f"{key:<{width}}  {value}")
        return 0
    if args.data_command in ("download", "verify"):
        extra = [f"paths.data_dir={Path(args.data_dir).resolve()}"] if args.data_dir else []
        cfg = _load(args, extra)
        from quadgen.data import download as dl

        data_dir = cfg.data_dir()
        if args.data_command == "download":
            counts = dl.download(
                data_dir,
                args.base_url or cfg.data.download.base_url,
                timeout_s=cfg.data.download.timeout_s,
                retries=cfg.data.download.retries,
            )
            print(f"{data_dir}: {counts['downloaded']} downloaded, {counts['present']} already present")
        problems = dl.verify(data_dir)
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            return 1
        print(f"{data_dir}: all files present, checksums match")
        return 0
    raise AssertionError(args.data_command)


if __name__ == "__main__":
    sys.exit(main())
