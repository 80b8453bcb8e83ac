"""The ``quadgen`` command line.

Every flow is ``quadgen run <flow> --profile P``; the data commands are under
``quadgen data``. Errors in user input (config, data files) print one clear
message and exit with status 2; nothing half-written is left behind.

Each command imports the flows and the torch-backed library it runs inside
its handler: the orchestration stack (Prefect, MLflow, torch) takes seconds
to import, which ``quadgen --help`` and ``quadgen config show`` never need.
The ``generate`` and ``evaluate`` handlers are in :mod:`quadgen.commands.generate`,
the operations subcommands in :mod:`quadgen.ops.cli`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import threading
from pathlib import Path

import yaml

from quadgen.commands.args import OneLineParser, add_config_args, load_profile
from quadgen.commands.generate import add_evaluate_parser, add_generate_parser, evaluate_command, generate_command
from quadgen.errors import report_user_errors
from quadgen.ops.cli import register as register_ops
from quadgen.robots.zoo import CONTROLLED_ROBOTS
from quadgen.stages.config import component_configs
from quadgen.utils.interrupt import request_stop
from quadgen.utils.safe_files import check_replaceable_dir, check_writable_dir

FLOWS = ("data_prep", "generator", "rsmt", "amp", "evaluate", "report", "paper")
IMPLEMENTED_FLOWS = FLOWS


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="quadgen", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a flow")
    run.add_argument("flow", choices=FLOWS)
    add_config_args(run)

    data = sub.add_parser("data", help="motion data commands")
    dsub = data.add_subparsers(dest="data_command", required=True)
    prep = dsub.add_parser("prep", help="retarget, label, split and write the gait dataset")
    add_config_args(prep)
    prep.add_argument("--robot", choices=CONTROLLED_ROBOTS, default=None)
    prep.add_argument("--data-dir", default=None, help="motion data directory (default: config / $QUADGEN_DATA_DIR)")
    prep.add_argument("--out", default=None, help="also write the dataset to this directory")
    inspect = dsub.add_parser("inspect", help="print a clip's summary and gait label")
    inspect.add_argument("file")
    inspect.add_argument("--robot", default=None, help="robot of the clip when its folder does not tell")
    inspect.add_argument("--json", action="store_true", help="print JSON")
    dl = dsub.add_parser("download", help="fetch the public motion data with sha256 checks")
    add_config_args(dl)
    dl.add_argument("--data-dir", default=None)
    dl.add_argument("--base-url", default=None, help="mirror laid out like the data directory")
    ver = dsub.add_parser("verify", help="check the data directory against the registered checksums")
    add_config_args(ver)
    ver.add_argument("--data-dir", default=None)

    add_generate_parser(sub)

    rep = sub.add_parser("report", help="regenerate the paper's tables")
    rsub = rep.add_subparsers(dest="report_command", required=True)
    t1 = rsub.add_parser("table1", help="Table I: ours vs RSMT retrained, per gait, over seeds")
    add_config_args(t1)
    rb = rsub.add_parser("build", help="the whole report: Table I, AMP comparison in both simulators, figures "
                                       "(reports/<profile>/report.md and .html)")
    add_config_args(rb)
    ra = rsub.add_parser("amp", help="the AMP experiment alone: mocap vs generated vs time-scaled control in both "
                                     "simulators, targets, per-command tables (reports/<profile>/amp/)")
    ra.add_argument("--policies", choices=("train", "latest"), default="train",
                    help="train: the profile's policies (trained when missing, else cached); latest: the newest "
                         "finished policy of every gait, arm and seed, whatever code trained it")
    add_config_args(ra)

    conf = sub.add_parser("config", help="configuration commands")
    csub = conf.add_subparsers(dest="config_command", required=True)
    show = csub.add_parser("show", help="print the effective configuration of a profile, every number included")
    add_config_args(show)

    add_evaluate_parser(sub)

    register_ops(sub, add_config_args)
    return parser


def _raise_on_sigterm() -> None:
    """SIGTERM ends the process through the normal exception path, so open MLflow
    runs end FAILED and partial outputs stay resumable instead of dying mid-write."""
    def handler(signum, frame):
        request_stop(f"signal {signum}")  # worker threads stop at their next step
        raise SystemExit(128 + signum)

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, handler)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _raise_on_sigterm()
    return report_user_errors(lambda: _dispatch(args))


def _runs_flows(args: argparse.Namespace) -> bool:
    return args.command in ("run", "report") or (args.command == "data" and args.data_command == "prep")


def _dispatch(args: argparse.Namespace) -> int:
    if _runs_flows(args):
        from quadgen.ops.prefect_server import flow_runtime

        cfg = load_profile(args, _data_prep_overrides(args))  # a bad config is refused before any server starts
        check_writable_dir(cfg.run_root(), "the run root (paths.run_root)")
        from quadgen.data.download import check_data_folder

        check_data_folder(cfg.data_dir())
        _report_to_services(cfg)  # the `services up` server when it answers, so no temporary one starts
        with flow_runtime(cfg.run_root()):
            return _dispatch_command(args)
    return _dispatch_command(args)


def _dispatch_command(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _run_flow(args)
    if args.command == "data":
        return _data(args)
    if args.command == "generate":
        return generate_command(args)
    if args.command == "config":
        return _config(args)
    if args.command == "report":
        if args.report_command == "build":
            from flows.report import report_flow

            result = report_flow(load_profile(args))
            print(Path(result.markdown).read_text())
            print(json.dumps({k: result.summary()[k] for k in ("markdown", "html", "mlflow_run_id")}, indent=2))
            return 0
        if args.report_command == "amp":
            from flows.amp_report import amp_report_flow

            result = amp_report_flow(load_profile(args), policies=args.policies)
            print(Path(result.markdown).read_text())
            print(json.dumps({k: result.summary()[k] for k in ("markdown", "html", "mlflow_run_id")}, indent=2))
            return 0
        from flows.table1 import table1_flow

        result = table1_flow(load_profile(args))
        print(Path(result.table["md"]).read_text())
        print(json.dumps(result.table, indent=2))
        return 0
    if args.command == "evaluate":
        return evaluate_command(args)
    if hasattr(args, "ops_handler"):
        return args.ops_handler(load_profile(args), args)
    raise AssertionError(args.command)


def _report_to_services(cfg) -> str | None:
    """Point this process's flow runs at the Prefect server of ``quadgen services up`` when it answers.

    Without it every command runs on a temporary Prefect server, and the
    dashboard of ``services up`` stays empty. ``$PREFECT_API_URL`` set by the
    user wins. Must run before Prefect is imported (it reads the variable then).
    """
    import os

    from quadgen.ops.services import running_prefect_api

    if os.environ.get("PREFECT_API_URL", "").strip():
        return os.environ["PREFECT_API_URL"]
    api = running_prefect_api(cfg)
    if api:
        os.environ["PREFECT_API_URL"] = api
    return api


def _print_links(cfg, result: dict, prefect_api: str | None) -> None:
    """Where to look at the run: the MLflow runs table (model-training view) and the Prefect flow run."""
    parent = result.get("mlflow_parent_run_id")
    if not parent:
        return
    from mlflow.tracking import MlflowClient

    from quadgen.ops.services import services_status
    from tasks.tracking import experiment_url

    run = MlflowClient(cfg.tracking_uri()).get_run(parent)
    (mlflow_status,) = services_status(cfg, names=["mlflow"])
    if mlflow_status.state in ("running", "external"):
        print(f"MLflow runs:  {experiment_url(mlflow_status.url, run.info.experiment_id)}", file=sys.stderr)
        print(f"MLflow run:   {experiment_url(mlflow_status.url, run.info.experiment_id, parent)}", file=sys.stderr)
    else:
        print(f"MLflow: experiment {run.info.experiment_id}, run {parent}; browse with `quadgen services up` "
              f"(or mlflow ui --backend-store-uri {cfg.tracking_uri()})", file=sys.stderr)
    flow_run_id = run.data.tags.get("prefect.flow_run_id")
    if prefect_api and flow_run_id:
        print(f"Prefect run:  {prefect_api.removesuffix('/api')}/runs/flow-run/{flow_run_id}", file=sys.stderr)


def _run_flow(args: argparse.Namespace) -> int:
    cfg = load_profile(args)
    if args.flow not in IMPLEMENTED_FLOWS:
        print(f"quadgen: flow '{args.flow}' is not implemented yet (implemented: {', '.join(IMPLEMENTED_FLOWS)})",
              file=sys.stderr)
        return 3
    prefect_api = _report_to_services(cfg)
    keep: tuple[str, ...] = ()  # the keys of the result printed (none named: all of them)
    if args.flow == "data_prep":
        from flows.data_prep import data_prep_flow

        result = data_prep_flow(cfg)
    elif args.flow == "generator":
        from flows.train_generator import train_generator_flow

        result = train_generator_flow(cfg)
    elif args.flow == "rsmt":
        from flows.train_rsmt import train_rsmt_flow

        result = train_rsmt_flow(cfg)
    elif args.flow == "amp":
        from flows.train_amp import train_amp_flow

        result = train_amp_flow(cfg)
    elif args.flow == "evaluate":
        from flows.evaluate import evaluate_flow

        result = evaluate_flow(cfg)
        keep = ("comparison", "comparison_run_id", "mlflow_parent_run_id", "seconds")
        print(Path(result.comparison["md"]).read_text())
    elif args.flow == "report":
        from flows.report import report_flow

        result = report_flow(cfg)
    elif args.flow == "paper":
        from flows.paper import paper_flow

        result = paper_flow(cfg)
        print(Path(result.report.markdown).read_text())
    summary = result.summary()
    summary = {k: summary[k] for k in keep} if keep else summary
    summary.pop("evaluation_rows", None)
    print(json.dumps(summary, indent=2, default=str))
    try:
        _print_links(cfg, summary, prefect_api)
    except Exception as exc:  # the flow succeeded; a link that cannot be looked up must not fail it
        print(f"quadgen: note: no dashboard links ({type(exc).__name__}: {exc})", file=sys.stderr)
    return 0


def _data_prep_overrides(args: argparse.Namespace) -> list[str]:
    """``data prep --robot / --data-dir`` as config overrides (none for other commands)."""
    if args.command != "data" or args.data_command != "prep":
        return []
    extra = []
    if args.robot:
        extra.append(f"data.robot={args.robot}")
    if args.data_dir:
        extra.append(f"paths.data_dir={Path(args.data_dir).resolve()}")
    return extra


def _data(args: argparse.Namespace) -> int:
    if args.data_command == "prep":
        cfg = load_profile(args, _data_prep_overrides(args))
        if args.out:
            check_replaceable_dir(Path(args.out))  # refused before any work, not after the dataset is built
        from flows.data_prep import data_prep_flow

        result = data_prep_flow(cfg, out_dir=args.out)
        print(json.dumps(result.summary(), indent=2))
        return 0
    if args.data_command == "inspect":
        from quadgen.stages.data_prep import inspect_file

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
        cfg = load_profile(args, extra)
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


def _config(args: argparse.Namespace) -> int:

    from quadgen.stages.config import generator_config, rsmt_config
    from quadgen.stages.policy import env_config, train_config

    cfg = load_profile(args)
    doc = cfg.model_dump(mode="json")
    # Component sections shown with every default filled in.
    for key, built in component_configs(cfg).items():
        section, _, name = key.partition(".")
        target = doc[section] if name else doc
        target[name or section] = _plain(built)
    doc["generator"] = generator_config(cfg).to_dict()
    doc["rsmt"] = rsmt_config(cfg).to_dict()
    # The AMP environment and PPO + AMP settings a policy trains with (before the per-gait
    # command range, curriculum start and swing time a policy job adds).
    doc["amp"]["env"] = _plain(env_config(cfg.amp))
    doc["amp"]["algorithm"] = _plain(train_config(cfg.amp, cfg.seed))
    print(yaml.safe_dump(doc, sort_keys=False), end="")
    return 0


def _plain(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    return obj


if __name__ == "__main__":
    sys.exit(main())
