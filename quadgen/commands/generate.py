"""``quadgen generate`` (one in-between clip, a generated data set) and ``quadgen evaluate`` (generator, policies).

Each handler imports the torch-backed library it runs inside itself, so that ``quadgen --help`` starts fast.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from quadgen.commands.args import UsageError, add_config_args, load_profile, seed_arg
from quadgen.stages.config import build_component
from quadgen.vocabulary import GAITS, OURS, SIMULATORS


def add_generate_parser(sub) -> None:
    """``quadgen generate`` (one clip) and ``quadgen generate dataset``, into the ``quadgen`` subparsers."""
    gen = sub.add_parser("generate", help="generate in-between motions with a trained generator")
    add_config_args(gen)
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


def add_evaluate_parser(sub) -> None:
    """``quadgen evaluate generator | policy``, into the ``quadgen`` subparsers."""
    ev = sub.add_parser("evaluate", help="evaluate trained models")
    esub = ev.add_subparsers(dest="evaluate_command", required=True)
    eg = esub.add_parser("generator", help="the in-between benchmark on the held-out test split")
    eg.add_argument("which", nargs="?", default="latest", help="generator dir, MLflow run id or 'latest'")
    eg.add_argument("--dataset", default="latest", help="dataset stage dir or 'latest'")
    eg.add_argument("--out", default=None, help="directory for inbetween.csv/.md (default: <generator>/evaluation)")
    add_config_args(eg)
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
    add_config_args(ep)


def clip_frame(cfg, text: str):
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


def check_generate_args(args: argparse.Namespace, cfg, generator) -> str | None:
    """Refuse impossible ``generate`` arguments before any work; returns the style in the generator's spelling."""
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


def generate_command(args: argparse.Namespace) -> int:
    from quadgen.stages import generate as gen
    from quadgen.stages.locate import resolve_output  # MLflow: only for the commands that resolve outputs

    cfg = load_profile(args)
    gdir = resolve_output(cfg, args.generator, "generator", "generator.json")
    generator = gen.load_generator(gdir)
    if args.generate_command == "dataset":
        from quadgen.stages.data_prep import load_dataset

        ddir = resolve_output(cfg, args.dataset, "dataset", "manifest.json")
        out = gen.generate_dataset(generator, load_dataset(ddir), args.per_gait, args.dataset_out,
                                   seed=args.dataset_seed)
        print(f"wrote {out}")
        return 0
    if not (args.start and args.target and args.out):
        raise UsageError("quadgen generate needs --from CLIP:FRAME, --to CLIP:FRAME and --out FILE.json")
    style = check_generate_args(args, cfg, generator)
    from quadgen.data.formats import write_amp_json

    start_clip, start_frame = clip_frame(cfg, args.start)
    target_clip, target_frame = clip_frame(cfg, args.target)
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


def evaluate_command(args: argparse.Namespace) -> int:
    if args.evaluate_command == "policy":
        return evaluate_policies(args)
    from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, evaluate_inbetween, write_tables
    from quadgen.stages.data_prep import load_dataset
    from quadgen.stages.generate import load_generator
    from quadgen.stages.locate import resolve_output  # MLflow: only for the commands that resolve outputs

    cfg = load_profile(args)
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


def evaluate_policies(args: argparse.Namespace) -> int:
    from quadgen.stages.data_prep import load_dataset
    from quadgen.stages.evaluation import evaluate_trained_policy
    from quadgen.stages.locate import completed_outputs, resolve_output  # MLflow, as the other handlers
    from quadgen.stages.policy import POLICY_DOC, read_policy_doc

    cfg = load_profile(args)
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
