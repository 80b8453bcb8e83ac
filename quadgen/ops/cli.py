"""The operations subcommands: ``quadgen services up|down|status``, ``quadgen serve``, ``quadgen compare``.

:func:`register` adds them to the ``quadgen`` parser; each sets
``args.ops_handler``, a function ``(cfg, args) -> exit status`` that takes the
loaded config. Errors in user input raise :class:`quadgen.errors.QuadgenError`
subclasses, which the CLI prints as one line with exit status 2.
``python -m quadgen.ops.cli ...`` runs the same commands on their own.

Each handler imports its service module (Prefect, MLflow, pandas) when it
runs, so the ``quadgen`` parser that registers these commands stays cheap.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Callable

from quadgen.errors import QuadgenError, report_user_errors
from quadgen.stages.config import load_config
from quadgen.utils.io import atomic_write_text


class OpsUsageError(QuadgenError):
    """An operations command line that cannot work as given."""


def _default_config_args(p: argparse.ArgumentParser) -> None:
    # Same options as quadgen.cli._add_config_args (used when register() is not handed that one).
    p.add_argument("--profile", default="smoke", help="smoke | cpu | paper (default %(default)s)")
    p.add_argument("--config", default=None, help="a YAML profile file instead of a named profile")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config value, e.g. --set services.prefect_port=4300 (repeatable)")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: must be at least 1")
    return value


def register(subparsers, add_config_args: Callable[[argparse.ArgumentParser], None] | None = None) -> None:
    """Add ``services``, ``serve`` and ``compare`` to the ``quadgen`` subparsers."""
    add_config_args = add_config_args or _default_config_args

    services = subparsers.add_parser("services", help="local Prefect and MLflow servers (dashboards, schedules)")
    ssub = services.add_subparsers(dest="services_command", required=True)
    for action, text in (("up", "start the servers that are not running and wait until they answer"),
                         ("down", "stop the servers that 'services up' started"),
                         ("status", "show each server: running, stopped or stale, with its URL")):
        p = ssub.add_parser(action, help=text)
        add_config_args(p)
        # Checked by quadgen.ops.services (argparse's choices reject an empty nargs='*' on 3.11).
        p.add_argument("names", nargs="*", metavar="SERVICE", help="prefect and/or mlflow (default: both)")
        if action == "status":
            p.add_argument("--json", action="store_true", help="print JSON")
        p.set_defaults(ops_handler=_services)

    serve = subparsers.add_parser("serve", help="register the config's schedules as Prefect deployments and run them")
    add_config_args(serve)
    serve.add_argument("--schedule", dest="schedule_names", action="append", default=[], metavar="NAME",
                       help="serve only this schedule (repeatable; default: every enabled one)")
    serve.add_argument("--once", action="store_true",
                       help="poll the server once, run the flow runs that are due, wait for them and exit")
    serve.add_argument("--limit", type=_positive_int, default=None, metavar="N",
                       help="at most N flow runs at the same time")
    serve.set_defaults(ops_handler=_serve)

    compare = subparsers.add_parser("compare", help="compare the latest flow runs in MLflow side by side")
    add_config_args(compare)
    compare.add_argument("--experiment", default=None,
                         help="experiment or flow name, e.g. generator (default: every quadgen experiment)")
    compare.add_argument("--max-runs", type=_positive_int, default=5, metavar="N")
    compare.add_argument("--metric", dest="metrics", action="append", default=[], metavar="M",
                         help="metric name or glob to show, e.g. loss or 'pae.*' (repeatable; default all)")
    compare.add_argument("--csv", default=None, metavar="FILE", help="also write the comparison to a CSV file")
    compare.set_defaults(ops_handler=_compare)


# ---------------------------------------------------------------- handlers
def _services(cfg, args: argparse.Namespace) -> int:
    from quadgen.ops import services as s

    names = list(dict.fromkeys(args.names)) or None
    if args.services_command == "up":
        statuses = s.services_up(cfg, names=names)
        print(s.format_status(statuses))
        for status in statuses:
            if status.name == "prefect":
                print(f"\nPrefect dashboard: {status.url}   (`quadgen run` and `quadgen serve` report to it "
                      f"while it runs; elsewhere: export PREFECT_API_URL={status.url}/api)")
            if status.name == "mlflow":
                print(f"MLflow dashboard:  {status.url}")
        return 0
    if args.services_command == "down":
        print(s.format_status(s.services_down(cfg, names=names)))
        return 0
    statuses = s.services_status(cfg, names=names)
    if args.json:
        print(json.dumps([st.as_dict() for st in statuses], indent=2))
    else:
        print(s.format_status(statuses))
    # Scriptable: 0 only when every service asked about answers.
    return 0 if all(st.state in ("running", "external") for st in statuses) else 1


def _serve(cfg, args: argparse.Namespace) -> int:
    from quadgen.ops.serve import serve_deployments

    schedules = list(getattr(cfg, "schedules", []))
    if args.schedule_names:
        known = {s.name for s in schedules}
        missing = [n for n in args.schedule_names if n not in known]
        if missing:
            raise OpsUsageError(f"no schedule named {', '.join(missing)} in the config "
                                f"(schedules: {', '.join(sorted(known)) or 'none'})")
        schedules = [s for s in schedules if s.name in args.schedule_names]
    names = serve_deployments(cfg, schedules, limit=args.limit, once=args.once)
    print(f"stopped serving {', '.join(names)}")
    return 0


def _compare(cfg, args: argparse.Namespace) -> int:
    from quadgen.ops.compare import compare_runs, format_comparison

    df = compare_runs(cfg.tracking_uri(), experiment=args.experiment, max_runs=args.max_runs,
                      metrics=args.metrics or None, prefix=cfg.tracking.experiment_prefix)
    print(format_comparison(df))
    if args.csv:
        atomic_write_text(args.csv, df.to_csv())
        print(f"wrote {args.csv}")
    return 0


# -------------------------------------------------------------- standalone
def main(argv: list[str] | None = None) -> int:
    """``python -m quadgen.ops.cli``: the same commands as ``quadgen services|serve|compare``, with the
    same messages and exit codes (:func:`quadgen.errors.report_user_errors`)."""
    parser = argparse.ArgumentParser(prog="quadgen", description="quadgen operations: servers, schedules, comparisons")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return report_user_errors(
        lambda: args.ops_handler(load_config(args.profile, overrides=list(args.overrides), path=args.config), args))


if __name__ == "__main__":
    sys.exit(main())
