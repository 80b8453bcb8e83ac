"""The ``quadgen`` command line.

Every flow is ``quadgen run <flow> --profile P``; the data commands are under
``quadgen data``. Errors in user input (config, data files) print one clear
message and exit with status 2; nothing half-written is left behind.

Each command imports the flows and the torch-backed library it runs inside
its handler: the orchestration stack (Prefect, MLflow, torch) takes seconds
to import, which ``quadgen --help`` and ``quadgen config show`` never need.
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

from quadgen.config import build_component, component_configs, load_config
from quadgen.errors import QuadgenError, report_user_errors
from quadgen.locate import completed_outputs, resolve_output
from quadgen.ops.cli import register as register_ops
from quadgen.robots.zoo import CONTROLLED_ROBOTS
from quadgen.utils.interrupt import request_stop
from quadgen.utils.safe_files import check_replaceable_dir, check_writable_dir
from quadgen.utils.schema import MAX_SEED
from quadgen.vocabulary import GAITS, OURS, SIMULATORS

FLOWS = ("data_prep", "generator", "rsmt", "amp", "evaluate", "report", "paper")
IMPLEMENTED_FLOWS = FLOWS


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


def _add_config_args(p: argparse.ArgumentParser, default_profile: str = "smoke") -> None:
    p.add_argument("--profile", default=default_profile, help="smoke | cpu | paper (default %(default)s)")
    p.add_argument("--config", default=None, help="a YAML profile file instead of a named profile")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config value, e.g. --set data.fps=60 (repeatable)")


def _load(args: argparse.Namespace, extra: list[str] | None = None):
    if args.config is not None and Path(args.config).is_dir():
        raise UsageError(f"--config {args.config}: is a directory, expected a YAML profile file")
    try:
        return load_config(args.profile, overrides=list(args.overrides) + (extra or []), path=args.config)
    except yaml.YAMLError as exc:  # a --set value YAML cannot (safely) load, e.g. a !!python tag
        problem = str(exc).splitlines()[0]
        raise UsageError(f"--set: a value is not plain YAML ({problem})") from None


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="quadgen", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a flow")
    run.add_argument("flow", choices=FLOWS)
    _add_config_args(run)

    data = sub.add_parser("data", help="motion data commands")
    dsub = data.add_subparsers(dest="data_command", required=True)
    prep = dsub.add_parser("prep", help="retarget, label, split and write the gait dataset")
    _add_config_args(prep)
    prep.add_argument("--robot", choices=CONTROLLED_ROBOTS, default=None)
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

    gen = sub.add_parser("generate", help="generate in-between motions with a trained generator")
    _add_config_args(gen)
    gen.add_argument("--generator", default="latest", help="generator dir, generator.json, MLflow run id or 'latest'")
    gen.add_argument("--from", dest="start", help="start state CLIP:FRAME (a clip file; relative paths may be under "
                                                 "the data dir; a negative FRAME counts from the end, -1 the last)")
    gen.add_argument("--to", dest="target", help="target state CLIP:FRAME (a negative FRAME counts from the end)")
    gen.add_argument("--style", default=None, help=f"{' | '.join(GAITS)} (default: unspecified)")
    gen.add_argument("--frames", type=int, default=40)
    gen.add_argument("--context", type=int, default=0, help="context frames of the start clip before FRAME (0: phase predictor)")
    gen.add_argument("--seed", type=seed_arg, default=0)
    gen.add_argument("--out", help="output AMP JSON file")
    gsub = gen.add_subparsers(dest="generate_command")
    gds = gsub.add_parser("dataset", help="many in-between clips per gait (the AMP stage's generated data)")
    gds.add_argument("--per-gait", type=int, required=True)
    gds.add_argument("--out", dest="dataset_out", required=True)
    gds.add_argument("--dataset", default="latest", help="dataset stage dir or 'latest'")
    gds.add_argument("--seed", dest="dataset_seed", type=seed_arg, default=0)

    rep = sub.add_parser("report", help="regenerate the paper's tables")
    rsub = rep.add_subparsers(dest="report_command", required=True)
    t1 = rsub.add_parser("table1", help="Table I: ours vs RSMT retrained, per gait, over seeds")
    _add_config_args(t1)
    rb = rsub.add_parser("build", help="the whole report: Table I, AMP comparison in both simulators, figures "
                                       "(reports/<profile>/report.md and .html)")
    _add_config_args(rb)
    ra = rsub.add_parser("amp", help="the AMP experiment alone: mocap vs generated vs time-scaled control in both "
                                     "simulators, targets, per-command tables (reports/<profile>/amp/)")
    ra.add_argument("--policies", choices=("train", "latest"), default="train",
                    help="train: the profile's policies (trained when missing, else cached); latest: the newest "
                         "finished policy of every gait, arm and seed, whatever code trained it")
    _add_config_args(ra)

    conf = sub.add_parser("config", help="configuration commands")
    csub = conf.add_subparsers(dest="config_command", required=True)
    show = csub.add_parser("show", help="print the effective configuration of a profile, every number included")
    _add_config_args(show)

    ev = sub.add_parser("evaluate", help="evaluate trained models")
    esub = ev.add_subparsers(dest="evaluate_command", required=True)
    eg = esub.add_parser("generator", help="the in-between benchmark on the held-out test split")
    eg.add_argument("which", nargs="?", default="latest", help="generator dir, MLflow run id or 'latest'")
    eg.add_argument("--dataset", default="latest", help="dataset stage dir or 'latest'")
    eg.add_argument("--out", default=None, help="directory for inbetween.csv/.md (default: <generator>/evaluation)")
    _add_config_args(eg)
    ep = esub.add_parser("policy", help="AMP policies in MuJoCo and/or PyBullet over a command sweep")
    ep.add_argument("which", nargs="?", default="latest",
                    help="policy dir, its policy.json or exported policy.pt/.onnx, an MLflow run id, or 'latest' "
                         "(the newest policy of every gait, arm and seed)")
    ep.add_argument("--sim", choices=(*SIMULATORS, "both"), default="both")
    ep.add_argument("--dataset", default="latest", help="dataset stage dir or 'latest' (the gait reference)")
    ep.add_argument("--out", default=None, help="output directory (default: <policy>/evaluation-<sim>)")
    ep.add_argument("--command", dest="fixed_command", default=None, metavar="VX,VY,YAW",
                    help="hold this one command instead of the sweep (m/s, m/s, rad/s), e.g. 0.5,0,0")
    ep.add_argument("--seconds", type=float, default=None, help="episode length with --command (default: the sweep's)")
    ep.add_argument("--episodes", type=int, default=None, help="robots with --command (default: the sweep's)")
    _add_config_args(ep)

    register_ops(sub, _add_config_args)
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

        cfg = _load(args, _data_prep_overrides(args))  # a bad config is refused before any server starts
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
        return _generate(args)
    if args.command == "config":
        return _config(args)
    if args.command == "report":
        if args.report_command == "build":
            from flows.report import report_flow

            result = report_flow(_load(args))
            print(Path(result["markdown"]).read_text())
            print(json.dumps({k: result[k] for k in ("markdown", "html", "mlflow_run_id")}, indent=2))
            return 0
        if args.report_command == "amp":
            from flows.amp_report import amp_report_flow

            result = amp_report_flow(_load(args), policies=args.policies)
            print(Path(result["markdown"]).read_text())
            print(json.dumps({k: result[k] for k in ("markdown", "html", "mlflow_run_id")}, indent=2))
            return 0
        from flows.table1 import table1_flow

        result = table1_flow(_load(args))
        print(Path(result["table"]["md"]).read_text())
        print(json.dumps(result["table"], indent=2))
        return 0
    if args.command == "evaluate":
        return _evaluate(args)
    if hasattr(args, "ops_handler"):
        return args.ops_handler(_load(args), args)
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
    cfg = _load(args)
    if args.flow not in IMPLEMENTED_FLOWS:
        print(f"quadgen: flow '{args.flow}' is not implemented yet (implemented: {', '.join(IMPLEMENTED_FLOWS)})",
              file=sys.stderr)
        return 3
    prefect_api = _report_to_services(cfg)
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
        result = {k: result[k] for k in ("comparison", "comparison_run_id", "mlflow_parent_run_id", "seconds")}
        print(Path(result["comparison"]["md"]).read_text())
    elif args.flow == "report":
        from flows.report import report_flow

        result = report_flow(cfg)
    elif args.flow == "paper":
        from flows.paper import paper_flow

        result = paper_flow(cfg)
        print(Path(result["report"]["markdown"]).read_text())
    result.pop("evaluation_rows", None)
    print(json.dumps(result, indent=2, default=str))
    try:
        _print_links(cfg, result, prefect_api)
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
        cfg = _load(args, _data_prep_overrides(args))
        if args.out:
            check_replaceable_dir(Path(args.out))  # refused before any work, not after the dataset is built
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


def _config(args: argparse.Namespace) -> int:

    from quadgen.config import generator_config, rsmt_config
    from quadgen.rl.policy_stage import env_config, train_config

    cfg = _load(args)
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


def _clip_frame(cfg, text: str):
    from quadgen.data.formats import read_clip

    if not text or ":" not in text:
        raise UsageError(f"'{text}': expected CLIP:FRAME, e.g. amp_a1/trot0.txt:10")
    name, frame_text = text.rsplit(":", 1)
    path = Path(name)
    if not path.exists() and (cfg.data_dir() / name).exists():
        path = cfg.data_dir() / name
    clip = read_clip(path)
    try:
        frame = int(frame_text)
    except ValueError:
        raise UsageError(f"'{text}': frame '{frame_text}' is not an integer") from None
    if not -clip.num_frames <= frame < clip.num_frames:
        raise UsageError(f"'{text}': frame {frame} outside the clip's {clip.num_frames} frames")
    return clip, frame % clip.num_frames


def _check_generate_args(args: argparse.Namespace, cfg, generator) -> str | None:
    """Refuse impossible ``generate`` arguments before any work; returns the style in the generator's spelling."""
    import os

    limit = cfg.generate.max_frames
    if not 1 <= args.frames <= limit:
        raise UsageError(f"--frames {args.frames}: must be in [1, {limit}] (the bound is generate.max_frames)")
    if args.context < 0:
        raise UsageError(f"--context {args.context}: must be >= 1 context frames, or 0 for the phase predictor")
    style = None
    if args.style is not None:
        known = {g.lower(): g for g in generator.gaits}
        style = known.get(args.style.strip().lower())
        if style is None:
            raise UsageError(f"--style {args.style!r}: unknown gait; this generator knows {', '.join(generator.gaits)}")
    out = Path(args.out)
    if out.is_dir():
        raise UsageError(f"--out {args.out}: is a directory, expected a file name such as motion.json")
    parent = next((p for p in [out.parent, *out.parent.parents] if p.exists()), Path("."))
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"--out {args.out}: directory {parent} is not writable")
    return style


def _generate(args: argparse.Namespace) -> int:
    from quadgen import generate as gen

    cfg = _load(args)
    gdir = resolve_output(cfg, args.generator, "generator", "generator.json")
    generator = gen.load_generator(gdir)
    if args.generate_command == "dataset":
        from quadgen.data.pipeline import load_dataset

        ddir = resolve_output(cfg, args.dataset, "dataset", "manifest.json")
        out = gen.generate_dataset(generator, load_dataset(ddir), args.per_gait, args.dataset_out,
                                   seed=args.dataset_seed)
        print(f"wrote {out}")
        return 0
    if not (args.start and args.target and args.out):
        raise UsageError("quadgen generate needs --from CLIP:FRAME, --to CLIP:FRAME and --out FILE.json")
    style = _check_generate_args(args, cfg, generator)
    from quadgen.data.formats import write_amp_json

    start_clip, start_frame = _clip_frame(cfg, args.start)
    target_clip, target_frame = _clip_frame(cfg, args.target)
    if start_clip.robot != generator.robot or target_clip.robot != generator.robot:
        raise UsageError(f"the generator is for the {generator.robot}; the clips are {start_clip.robot} / {target_clip.robot}")
    context = None
    if args.context:
        if start_frame + 1 < args.context:
            raise UsageError(f"--context {args.context} needs at least that many frames up to the start frame")
        context = args.context
    if start_clip.fps != generator.fps:
        from quadgen.data.resample import resample

        ratio = generator.fps / start_clip.fps
        start_clip, start_frame = resample(start_clip, generator.fps), int(round(start_frame * ratio))
    if target_clip.fps != generator.fps:
        from quadgen.data.resample import resample

        ratio = generator.fps / target_clip.fps
        target_clip, target_frame = resample(target_clip, generator.fps), int(round(target_frame * ratio))
    start_frame = min(start_frame, start_clip.num_frames - 1)
    target_frame = min(target_frame, target_clip.num_frames - 1)
    progress = gen.ProgressLine(f"generate {args.frames} frames", cfg.generate.progress_every_s,
                                say=lambda m: print(m, file=sys.stderr, flush=True))
    clips = gen.inbetween((start_clip, start_frame), (target_clip, target_frame), style, args.frames,
                          generator=generator, context=context, seed=args.seed, progress=progress)
    try:
        write_amp_json(clips[0], args.out)
    except OSError as exc:
        raise UsageError(f"--out {args.out}: cannot be written ({exc.strerror or exc})") from None
    info = clips[0].meta.get("joint_limits", {})
    print(f"wrote {args.out}: {clips[0].num_frames} frames at {clips[0].fps:g} fps, style {style or 'unspecified'}, "
          f"joint-limit violations {info.get('violations', info)}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    if args.evaluate_command == "policy":
        return _evaluate_policy(args)
    from quadgen.data.pipeline import load_dataset
    from quadgen.generate import load_generator
    from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, evaluate_inbetween, write_tables

    cfg = _load(args)
    gdir = resolve_output(cfg, args.which, "generator", "generator.json")
    ddir = resolve_output(cfg, args.dataset, "dataset", "manifest.json")
    bcfg = build_component(InbetweenBenchmarkConfig, cfg.evaluation.inbetween, "evaluation.inbetween")
    rows = evaluate_inbetween(load_generator(gdir).as_model(foot_lock=cfg.inference.foot_lock), load_dataset(ddir), bcfg)
    out = Path(args.out) if args.out else gdir / "evaluation"
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = write_tables(rows, out, name="inbetween", model_name=OURS)
    print(md_path.read_text())
    print(f"wrote {csv_path} and {md_path}")
    return 0


def _evaluate_policy(args: argparse.Namespace) -> int:
    from quadgen.data.pipeline import load_dataset
    from quadgen.evaluation.stage import evaluate_trained_policy
    from quadgen.rl.policy_stage import POLICY_DOC, read_policy_doc

    cfg = _load(args)
    policy_file = None
    if args.which == "latest":
        newest: dict[tuple, Path] = {}
        for d in completed_outputs(cfg, "amp", POLICY_DOC):  # newest first
            doc = read_policy_doc(d)
            newest.setdefault((doc["gait"], doc["arm"], doc["seed"]), d)
        if not newest:
            raise UsageError(f"no trained policy under {cfg.run_root()}: run 'quadgen run amp' first")
        policy_dirs = list(newest.values())
    else:
        which = Path(args.which)
        if which.is_file() and which.suffix in (".pt", ".onnx"):
            policy_file = which
        if which.is_file() and which.suffix in (".pt", ".onnx") and which.parent.name == "export":
            which = which.parent.parent  # an exported policy file: its policy directory holds the env config
        policy_dirs = [resolve_output(cfg, str(which), "amp", POLICY_DOC)]
    dataset = load_dataset(resolve_output(cfg, args.dataset, "dataset", "manifest.json"))
    sims = SIMULATORS if args.sim == "both" else (args.sim,)
    command = None
    if args.fixed_command:
        try:
            command = tuple(float(x) for x in args.fixed_command.split(","))
        except ValueError:
            command = ()
        if len(command) != 3:
            raise UsageError(f"--command {args.fixed_command!r}: expected three numbers VX,VY,YAW, e.g. 0.5,0,0")
    rows = []
    for pdir in policy_dirs:
        for sim in sims:
            out = Path(args.out) / f"{pdir.name}-{sim}" if args.out else pdir / f"evaluation-{sim}"
            r = evaluate_trained_policy(cfg, pdir, sim, dataset, out, fixed_command=command, seconds=args.seconds,
                                        episodes=args.episodes, policy_file=policy_file)
            m = {k: (float("nan") if v is None else v) for k, v in r["metrics"].items()}
            rows.append(f"| {r['gait']} | {r['arm']} | {r['seed']} | {sim} | {m['track_rmse_vx']:.3f} | "
                        f"{m['track_rmse_yaw_rate']:.3f} | {m['survival_time_s']:.2f} | {m['fall_rate']:.2f} | "
                        f"{m.get('footfall_similarity', float('nan')):.3f} | {out} |")
    print("| gait | arm | seed | simulator | vx RMSE | yaw-rate RMSE | survival s | fall rate | footfall similarity | "
          "output |\n|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
