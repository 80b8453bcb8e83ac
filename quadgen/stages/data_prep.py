"""Data prep as plain functions: what the data-prep flow's tasks call.

1. :func:`retarget_stage` retargets the raw dog takes to the robot, writes the
   clips, the per-take quality table and the comparison of our A1 retarget
   with the public A1 clips cut from the same take frames;
2. :func:`dataset_stage` gathers the retargeted takes and the robot's own
   clips, labels gaits, splits, augments tripod, runs every segment through the
   feasibility gate (:mod:`quadgen.data.feasibility`, thresholds of
   :func:`feasibility_config`; the verdicts are kept in the dataset, and the AMP
   stage leaves failed clips out of every arm's expert data while the
   generator's split keeps them), and writes the dataset with
   ``manifest.json``, the gate's report (``feasibility_gate.csv``/``.md``/``.json``),
   the gait-label table and one gait diagram per gait.

Both write into a directory they are given (the caller makes it atomic) and
return a small JSON summary.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from quadgen.data.augment import TripodAugmentConfig
from quadgen.data.dataset import DatasetConfig, GaitDataset
from quadgen.data.dataset_build import build_dataset
from quadgen.data.feasibility.config import FeasibilityConfig
from quadgen.data.feasibility.gate import gate_dataset
from quadgen.data.feasibility.report import gate_metrics, write_gate_report
from quadgen.data.feasibility.report import summary_rows
from quadgen.data.formats import BINARY_SUFFIX, read_binary, read_clip, write_binary
from quadgen.data.formats.dog_keypoints import NUM_COLUMNS, iter_dog_takes, read_dog_keypoints
from quadgen.data.gait import GaitConfig, clip_contacts, clip_gait, dataset_gait, label_frames
from quadgen.data.gait_diagram import plot_gait_diagrams
from quadgen.data.retarget import PUBLIC_A1_SEGMENTS, RetargetConfig, compare_with_reference, retarget_take
from quadgen.data.split import SplitConfig
from quadgen.robots.zoo import CONTROLLED_ROBOTS, clip_folders
from quadgen.sim.config import EnvConfig
from quadgen.utils.io import atomic_write_json, atomic_write_text
from quadgen.utils.schema import build_component
from quadgen.utils.safe_files import regular_file_problem
from quadgen.vocabulary import GAITS, LABEL_COLUMNS

if TYPE_CHECKING:  # the profile schema composes the data configs; annotations only, no import cycle
    from quadgen.stages.config import QuadgenConfig

#: Robot clips of the data directory usable for each robot quadgen trains for (folder names, from the robot zoo).
ROBOT_CLIP_FOLDERS = {name: clip_folders(name) for name in CONTROLLED_ROBOTS}


def retarget_config(cfg: QuadgenConfig) -> RetargetConfig:
    return build_component(RetargetConfig, cfg.data.retarget, "data.retarget")


def dataset_config(cfg: QuadgenConfig) -> DatasetConfig:
    base = build_component(DatasetConfig, cfg.data.dataset, "data.dataset")
    return DatasetConfig(
        fps=cfg.data.fps,
        gaits=base.gaits,
        min_segment_s=base.min_segment_s,
        gait=build_component(GaitConfig, cfg.data.gait, "data.gait"),
        split=build_component(SplitConfig, cfg.data.split, "data.split"),
        augment=build_component(TripodAugmentConfig, cfg.data.augment, "data.augment"),
        augment_splits=base.augment_splits,
        tripod_lifted_foot=base.tripod_lifted_foot,
        contact_fix=base.contact_fix,
        split_context_labels=base.split_context_labels,
        expert_real_test_gaits=base.expert_real_test_gaits,
    )


def feasibility_config(cfg: QuadgenConfig) -> FeasibilityConfig:
    """The gate's thresholds: ``data.feasibility``, each gait's yaw-rate command from ``amp.env.commands.yaw_rate``
    (the range the policies are trained on; EnvConfig's default when the profile sets none) unless the section
    gives it, and the lifted foot of ``data.dataset.tripod_lifted_foot`` unless given."""
    values = cfg.data.feasibility.model_dump(mode="json")
    commands = {g: dict(v) for g, v in dict(values.get("commands") or {}).items()}
    for gait in GAITS:
        given = cfg.amp.for_gait(gait).env.model_dump(mode="json").get("commands", {}).get("yaw_rate")
        yaw = list(given) if given is not None else list(EnvConfig().commands.yaw_rate)
        commands.setdefault(gait, {}).setdefault("yaw_rate", yaw)
    values["commands"] = commands
    if cfg.data.dataset.tripod_lifted_foot is not None:
        values.setdefault("lifted_foot", cfg.data.dataset.tripod_lifted_foot)
    return FeasibilityConfig.from_mapping(values, "data.feasibility")


# ------------------------------------------------------------------ inputs
def take_files(cfg: QuadgenConfig) -> list[Path]:
    paths = iter_dog_takes(cfg.data_dir())
    if cfg.data.takes:
        wanted = set(cfg.data.takes)
        by_name = {p.name.removeprefix("dog_").removesuffix("_joint_pos.txt"): p for p in paths}
        missing = sorted(wanted - set(by_name))
        if missing:
            raise FileNotFoundError(
                f"{cfg.data_dir()}: takes {missing} listed in data.takes not found (have {sorted(by_name)})"
            )
        paths = [by_name[n] for n in sorted(wanted)]
    if not paths:
        raise FileNotFoundError(f"{cfg.data_dir()}: no dog keypoint takes (ai4animation_dog_keypoints/dog_*_joint_pos.txt)")
    return paths


def robot_clip_files(cfg: QuadgenConfig) -> list[Path]:
    if not cfg.data.use_robot_clips:
        return []
    files: list[Path] = []
    for folder in ROBOT_CLIP_FOLDERS[cfg.data.robot]:
        root = cfg.data_dir() / folder
        files += sorted(p for p in root.glob("*.txt") if not p.name.upper().startswith("LICENSE"))
    return files


def fingerprint(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for p in sorted(paths):
        h.update(p.name.encode())
        h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()[:16]


# ------------------------------------------------------------------ stages
def retarget_stage(cfg: QuadgenConfig, out: Path, progress: Callable[[str], None] = print) -> dict[str, Any]:
    rcfg = retarget_config(cfg)
    robot = cfg.data.robot
    (out / "clips").mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    takes = {}
    paths = take_files(cfg)
    started = time.perf_counter()
    frames_done = 0
    for i, path in enumerate(paths, 1):
        take = read_dog_keypoints(path)
        takes[take.name] = take
        clip, quality = retarget_take(take, robot, rcfg)
        write_binary(clip, out / "clips" / f"{take.name}{BINARY_SUFFIX}")
        rows.append({"take": take.name} | {k: v for k, v in quality.items() if _is_scalar(v)})
        frames_done += clip.num_frames
        elapsed = time.perf_counter() - started
        rate = frames_done / max(elapsed, 1e-9)
        eta = elapsed / i * (len(paths) - i)
        progress(f"retarget [{i}/{len(paths)}] {take.name}: {clip.num_frames} frames, {rate:,.0f} frames/s, ETA {eta:.0f} s")
    atomic_write_json(out / "quality.json", rows)
    atomic_write_text(out / "quality.csv", _csv(rows))
    atomic_write_text(out / "quality.md", markdown_table(rows, QUALITY_COLUMNS))
    comparison = compare_public_a1(cfg, takes, rcfg)
    atomic_write_json(out / "a1_comparison.json", comparison)
    atomic_write_text(out / "a1_comparison.md", markdown_table(comparison, A1_COLUMNS))
    return {
        "robot": robot,
        "takes": len(rows),
        "frames": frames_done,
        "retarget_frames_per_s": round(frames_done / max(time.perf_counter() - started, 1e-9), 1),
        "joint_limit_violations": int(sum(r.get("joint_limit_violations", 0) for r in rows)),
    }


def compare_public_a1(cfg: QuadgenConfig, takes: dict[str, Any], rcfg: RetargetConfig) -> list[dict[str, Any]]:
    """Retarget the takes behind the public A1 clips to the A1 and compare joint angles."""
    rows = []
    a1_clips: dict[str, Any] = {}
    for ref_name, (take_name, start, stop) in PUBLIC_A1_SEGMENTS.items():
        ref_path = cfg.data_dir() / "amp_a1" / f"{ref_name}.txt"
        if take_name not in takes or not ref_path.exists():
            continue
        if take_name not in a1_clips:
            a1_clips[take_name] = retarget_take(takes[take_name], "a1", rcfg)[0]
        result = compare_with_reference(a1_clips[take_name], read_clip(ref_path), (start, stop))
        rows.append({"clip": ref_name, "take": take_name, "frames": f"{start}-{stop}"}
                    | {k: v for k, v in result.items() if isinstance(v, float)})
    return rows


def load_robot_clips(cfg: QuadgenConfig) -> list:
    return [read_clip(p, robot=cfg.data.robot) for p in robot_clip_files(cfg)]


def dataset_stage(cfg: QuadgenConfig, retarget_dir: Path, out: Path) -> dict[str, Any]:
    clips = [read_binary(p) for p in sorted((retarget_dir / "clips").glob(f"*{BINARY_SUFFIX}"))]
    clips += load_robot_clips(cfg)
    dcfg = dataset_config(cfg)
    fcfg = feasibility_config(cfg)
    dataset = build_dataset(clips, dcfg)
    gate = gate_dataset(dataset, fcfg)
    dataset.set_feasibility(gate, fcfg.to_mapping())
    dataset.save(out / "dataset")
    write_gate_report(gate, out, "feasibility_gate", title=f"Feasibility gate of the {cfg.data.robot} dataset")
    atomic_write_json(out / "feasibility_gate.json", feasibility_document(gate, fcfg, dataset))
    manifest = dataset.manifest()
    atomic_write_json(out / "manifest.json", manifest)
    atomic_write_text(out / "manifest.md", markdown_table(manifest_rows(manifest), MANIFEST_COLUMNS))
    labels = gait_label_rows(clips, dcfg)
    atomic_write_json(out / "gait_labels.json", labels)
    atomic_write_text(out / "gait_labels.md", markdown_table(labels, list(labels[0]) if labels else []))
    figures = plot_gait_diagrams(dataset, out / "figures")
    return {
        "robot": cfg.data.robot,
        "clips": len(clips),
        "segments": len(dataset.segments),
        "frames": dataset.num_frames,
        "content_hash": manifest["content_hash"],
        "feasibility": {r["gait"] + "." + r["kind"]: f"{r['passed']}/{r['clips']}" for r in summary_rows(gate)},
        "figures": sorted(str(p.relative_to(out)) for p in figures.values()),
    }


def feasibility_document(gate: list, fcfg: FeasibilityConfig, dataset: GaitDataset) -> dict[str, Any]:
    """``feasibility_gate.json``: the settings, the summary per gait, every clip's row, and per gait the
    expert clips of the AMP stage and the clips left out (the generator's split keeps them all)."""
    return {
        "config": fcfg.to_mapping(),
        "summary": summary_rows(gate),
        "metrics": gate_metrics(gate),
        "clips": [{k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in r.row().items()}
                  for r in gate],  # an undefined figure (no pair of frames, no stance) as null
        "amp_expert": {g: {"clips": [c.name for c in dataset.expert_clips(g)], "left_out": dataset.expert_left_out(g)}
                       for g in dataset.gaits},
    }


def load_dataset(dataset_stage_dir: str | Path) -> GaitDataset:
    return GaitDataset.load(Path(dataset_stage_dir) / "dataset")


# ------------------------------------------------------------------ tables
QUALITY_COLUMNS = [
    "take", "frames", "seconds", "mean_speed_mps", "toe_error_mean_m", "toe_error_max_m",
    "joint_limit_violations", "slip_speed_mps", "slip_distance_m", "penetration_max_m",
    "penetration_frames_fraction",
]
A1_COLUMNS = ["clip", "take", "frames", "joint_mae_rad", "joint_mae_offset_removed_rad",
              "joint_correlation_mean", "root_height_mae_m", "orientation_error_mean_rad"]
MANIFEST_COLUMNS = ["gait", "split", "source", "kind", "frames", "seconds"]


def gait_label_rows(clips: list, dcfg: DatasetConfig) -> list[dict[str, Any]]:
    """Per clip: the fraction of frames given each raw gait label."""
    rows = []
    for clip in clips:
        labels = label_frames(clip_contacts(clip, dcfg.gait), clip.fps, clip.root_lin_vel_world[:, :2].norm(dim=-1),
                              dcfg.gait)
        counts: dict[str, int] = {}
        for lab in labels:
            counts[lab] = counts.get(lab, 0) + 1
        dominant = max(counts, key=counts.get) if counts else ""
        row = {"clip": clip.name, "source": clip.source, "frames": clip.num_frames, "dominant": dominant}
        for lab in LABEL_COLUMNS:
            row[lab] = round(counts.get(lab, 0) / max(len(labels), 1), 3)
        rows.append(row)
    return rows


def manifest_rows(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """Flatten the manifest into (gait, split, source, kind) rows for tables."""
    rows = []
    for gait, entry in manifest.get("gaits", {}).items():
        for split in ("train", "test"):
            for kind in ("real", "synthetic"):
                for source, numbers in entry.get(split, {}).get(kind, {}).get("by_source", {}).items():
                    rows.append({"gait": gait, "split": split, "source": source, "kind": kind,
                                 "frames": numbers.get("frames"), "seconds": numbers.get("seconds")})
    return rows


def manifest_metrics(manifest: dict[str, Any]) -> dict[str, float]:
    out = {}
    for gait, entry in manifest.get("gaits", {}).items():
        for split in ("train", "test"):
            part = entry.get(split, {})
            out[f"{gait}.{split}.frames"] = float(part.get("frames", 0))
            out[f"{gait}.{split}.seconds"] = float(part.get("seconds", 0))
            out[f"{gait}.{split}.synthetic_frames"] = float(part.get("synthetic", {}).get("frames", 0))
    return out


def quality_metrics(rows: list[dict[str, Any]]) -> dict[str, float]:
    out: dict[str, float] = {}
    for row in rows:
        for key in ("toe_error_mean_m", "toe_error_max_m", "joint_limit_violations", "slip_speed_mps",
                    "penetration_max_m"):
            if isinstance(row.get(key), (int, float)):
                out[f"retarget.{row['take']}.{key}"] = float(row[key])
    return out


def markdown_table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    if not rows:
        return "(empty)\n"
    columns = [c for c in columns if any(c in r for r in rows)]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |")
    return "\n".join(lines) + "\n"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (int, float, str, bool)) or v is None


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    fields = list(dict.fromkeys(k for r in rows for k in r))
    writer = csv.DictWriter(buf, fieldnames=fields)
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


# ------------------------------------------------------------------ inspect
def inspect_file(path: Path, robot: str | None = None) -> dict[str, Any]:
    """Summary and gait label of one clip file (any readable format).

    Robot clips (AMP JSON, motion_imitation JSON, ``.qclip.npz``) get the gait
    label; a raw AI4Animation dog keypoint take (81 comma-separated numbers a
    line) gets the take's summary, since its gait exists only once retargeted
    (``quadgen data prep``)."""
    if looks_like_keypoint_take(path):
        take = read_dog_keypoints(path)
        pelvis = take.positions[:, 0]
        speed = (pelvis[1:, :2] - pelvis[:-1, :2]).norm(dim=-1) * take.fps if take.num_frames > 1 else pelvis[:1, 0] * 0
        return {"name": take.name, "format": "AI4Animation dog keypoints (raw, not retargeted)",
                "keypoints": int(take.positions.shape[1]), "fps": take.fps, "frames": take.num_frames,
                "seconds": round(take.duration, 4), "mean_pelvis_speed_mps": round(float(speed.mean()), 4),
                "mean_pelvis_height_m": round(float(pelvis[:, 2].mean()), 4), "source": take.source,
                "licence": take.licence, "gait": "(label after retargeting: quadgen data prep)"}
    clip = read_clip(path, robot=robot)
    info = clip.summary()
    label = clip_gait(clip)
    info["gait"] = label
    info["dataset_gait"] = dataset_gait(label) or "(not one of the four)"
    return info


def looks_like_keypoint_take(path: Path) -> bool:
    """Whether ``path`` starts like a raw dog keypoint take: a first line of 81 comma-separated numbers."""
    if regular_file_problem(path) is not None:
        return False  # a FIFO or device would block or never end here; read_clip names the problem
    try:
        with open(path, "rb") as fh:
            first = fh.readline(1 << 16)
    except OSError:
        return False  # read_clip names the problem
    fields = first.split(b",")
    if len(fields) != NUM_COLUMNS:
        return False
    try:
        [float(f) for f in fields]
    except ValueError:
        return False
    return True
