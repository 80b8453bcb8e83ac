"""Issue 21's feasibility gate on every clip of the AlienGo dataset that smoke data prep builds.

Builds the dataset in-process as ``quadgen run data_prep --profile smoke`` does (retarget the 13
dog takes, add the robot's own clips, label, split, augment tripods, mirror the real tripod),
puts every segment through :func:`quadgen.data.feasibility.gate_dataset` with the default
thresholds, and writes ``feasibility_gate.csv`` (every figure) and ``feasibility_gate.md`` (the
comparison with the issue's measurements, the verdicts under wider yaw ranges, every clip):

    PYTHONPATH=. python reports/ablations/build_feasibility_gate.py reports/ablations
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import torch

from quadgen.data.dataset_build import build_dataset
from quadgen.data.feasibility import CHECKS, CommandRange, FeasibilityConfig, gate_dataset, measure_clip
from quadgen.data.feasibility.report import gate_csv, gate_markdown
from quadgen.data.formats.dog_keypoints import read_dog_keypoints
from quadgen.data.gait import clip_contacts, clip_speed
from quadgen.data.retarget import retarget_take
from quadgen.stages import data_prep
from quadgen.stages.config import load_config
from quadgen.utils.io import atomic_write_text
from quadgen.vocabulary import GAITS


def smoke_dataset():
    cfg = load_config("smoke")
    rcfg = data_prep.retarget_config(cfg)
    clips = [retarget_take(read_dog_keypoints(p), cfg.data.robot, rcfg)[0] for p in data_prep.take_files(cfg)]
    return build_dataset(clips + data_prep.load_robot_clips(cfg), data_prep.dataset_config(cfg)), cfg


def pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def tripod_groups(dataset) -> dict[str, list]:
    groups: dict[str, list] = {}
    for s in dataset.segments_for("tripod"):
        kind = "synthetic" if bool(s.clip.synthetic.any()) else "real (mirrored)"
        groups.setdefault(f"{kind}, {s.split}", []).append(s.clip)
    return dict(sorted(groups.items(), key=lambda kv: (not kv[0].startswith("synthetic, train"), kv[0])))


def group_figures(clips) -> dict[str, float]:
    """The issue's tripod figures of a group of clips: pooled over their frames, and the per-clip range."""
    ms = [measure_clip(c) for c in clips]
    cat = lambda xs: torch.cat(xs).to(torch.float64)  # noqa: E731
    one_two = [((m.feet_down >= 1) & (m.feet_down <= 2)) for m in ms]
    trunk = [((m.feet_down >= 3) & (m.trunk_margin > 0)) for m in ms]
    raw = [clip_contacts(c).sum(-1) for c in clips]
    yaw = cat([m.yaw_rate.abs() for m in ms])
    return {
        "clips": len(clips), "frames": sum(c.num_frames for c in clips),
        "one_two": float(cat(one_two).mean()), "one_two_lo": min(float(x.double().mean()) for x in one_two),
        "one_two_hi": max(float(x.double().mean()) for x in one_two),
        "one_two_raw": float(cat([(n >= 1) & (n <= 2) for n in raw]).mean()),
        "trunk": float(cat(trunk).mean()), "trunk_lo": min(float(x.double().mean()) for x in trunk),
        "trunk_hi": max(float(x.double().mean()) for x in trunk),
        "com": float(cat([((m.feet_down >= 3) & (m.com_margin > 0)) for m in ms]).mean()),
        "speed": float(cat([m.forward_speed for m in ms]).median()),
        "horizontal": float(cat([clip_speed(c) for c in clips]).median()),
        "yaw": float(yaw.median()), "body_z": float(cat([c.base_ang_vel[:, 2].abs() for c in clips]).median()),
        "yaw_fast": float((yaw > 0.5).double().mean()),
    }


def issue_comparison(groups: dict[str, dict[str, float]]) -> list[str]:
    """The issue's tripod figures against the gate's, per group of tripod clips."""
    lines = ["| tripod clips | clips / frames | 1-2 feet down (per clip; raw contacts) | trunk over the support "
             "polygon (per clip) | whole-body CoM over it | median forward speed (horizontal) | "
             "median abs yaw rate (body z) | pairs turning faster than 0.5 rad/s |", "|" + "---|" * 8]
    for name, f in groups.items():
        lines.append(
            f"| {name} | {f['clips']} / {f['frames']} | {pct(f['one_two'])} ({pct(f['one_two_lo'])}-"
            f"{pct(f['one_two_hi'])}; {pct(f['one_two_raw'])}) | {pct(f['trunk'])} ({pct(f['trunk_lo'])}-"
            f"{pct(f['trunk_hi'])}) | {pct(f['com'])} | {f['speed']:.2f} ({f['horizontal']:.2f}) m/s | "
            f"{f['yaw']:.2f} ({f['body_z']:.2f}) rad/s | {pct(f['yaw_fast'])} |")
    return lines


def yaw_sensitivity(dataset) -> list[str]:
    """Clips passed per gait with the cpu profile's yaw range and with wider ones."""
    ranges = ((0.5, "the cpu profile's amp.env.commands.yaw_rate"), (1.0, ""), (1.57, "EnvConfig's default"))
    results = {r: gate_dataset(dataset, FeasibilityConfig(commands={g: CommandRange(yaw_rate=(-r, r)) for g in GAITS}))
               for r, _ in ranges}
    header = ["yaw command range", *[f"{g} passed" for g in GAITS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r, note in ranges:
        cells = []
        for g in GAITS:
            rows = [x for x in results[r] if x.gait == g]
            cells.append(f"{sum(x.passed for x in rows)} / {len(rows)}")
        lines.append(f"| +-{r} rad/s{' (' + note + ')' if note else ''} | " + " | ".join(cells) + " |")
    return lines


def failures(results) -> str:
    counts = {c.name: sum(c.name in r.failed for r in results) for c in CHECKS}
    return ", ".join(f"{name} {n}" for name, n in counts.items() if n)


def main(out: Path) -> None:
    torch.set_num_threads(1)
    dataset, cfg = smoke_dataset()
    gate_cfg = FeasibilityConfig(lifted_foot=dataset.config.tripod_lifted_foot or "FL")
    results = gate_dataset(dataset, gate_cfg)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    groups = {name: group_figures(clips) for name, clips in tripod_groups(dataset).items()}
    t = groups["synthetic, train"]
    tripods = [r for r in results if r.gait == "tripod"]
    synthetic, real = [r for r in tripods if r.synthetic], [r for r in tripods if not r.synthetic]

    wide = FeasibilityConfig(commands={g: CommandRange(yaw_rate=(-1.57, 1.57)) for g in GAITS})
    wide_tripods = [f"`{r.clip}` ({r.split} split)" for r in gate_dataset(dataset, wide) if r.gait == "tripod" and r.passed]

    def yaw_failed(gait: str) -> str:
        rows = [r for r in results if r.gait == gait]
        return f"{sum('yaw_range' in r.failed for r in rows)} of {len(rows)}"
    intro = [
        "# The feasibility gate on the smoke AlienGo dataset (issue 21)",
        "",
        f"Built at commit {commit} by `reports/ablations/build_feasibility_gate.py` on the dataset that "
        f"`quadgen run data_prep --profile smoke` builds from `{cfg.data_dir().name}/` (content hash "
        f"`{dataset.content_hash()[:16]}`, {len(dataset.segments)} segments, {dataset.num_frames} frames at "
        f"{dataset.fps:g} fps), with the default thresholds of `quadgen.data.feasibility.FeasibilityConfig` "
        "(its module docstring says how each was chosen from these figures). Nothing was left out of the "
        "dataset: the gate only measures. Each row is one segment, an expert clip of the AMP stage's mocap arm.",
        "",
        "## The issue's tripod figures, measured again",
        "",
        "Feet down are the gait labeller's contacts (`clip_contacts`, the rule of each source) after its "
        "3-frame majority; the raw contacts' share is after the semicolon. The trunk and the whole-body "
        "centre of mass (URDF inertials) count as over the support polygon when at least three feet are down "
        "and the point is inside their hull. The speed is the forward speed in the heading frame (the one the "
        "AMP commands come from; the horizontal speed in brackets), the yaw rate the heading change of each "
        "pair of consecutive frames (the body-z angular velocity in brackets).",
        "",
        *issue_comparison(groups),
        "",
        f"On the four training clips: 1-2 feet down in {pct(t['one_two_lo'])}-{pct(t['one_two_hi'])} of the "
        f"frames per clip (issue: 70-85 %), the trunk over the support triangle in {pct(t['trunk_lo'])}-"
        f"{pct(t['trunk_hi'])} (issue: 11-27 %), a median forward speed of {t['speed']:.2f} m/s (issue: 0.05), "
        f"a median absolute yaw rate of {t['yaw']:.2f} rad/s and {pct(t['yaw_fast'])} of the pairs beyond "
        "0.5 rad/s (issue: 1.0 rad/s, 74 %). The issue's figures are reproduced to a few points; the issue does "
        "not say which contact rule, speed or yaw definition it used, and the table's brackets give the "
        f"alternatives (the horizontal speed, {t['horizontal']:.2f} m/s, is not the issue's: the clips sway more "
        "than they walk). "
        "The test split's synthetic tripods and the real tripod move faster and are better supported.",
        "",
        f"**Verdict:** no tripod clip passes ({sum(r.passed for r in tripods)} of {len(tripods)}). The checks "
        f"the synthetic tripods fail, with the number of clips: {failures(synthetic)}. The mirrored real "
        f"tripod (`{real[0].clip}`, the video-extracted arclab clip) fails {failures(real)}: stance slip "
        f"{real[0].figures['skating_worst_foot_mps']:.2f} m/s (its stance toes slide, as the robot zoo says of that "
        f"folder) and penetration {100 * real[0].figures['penetration_max_m']:.1f} cm (its trunk sits too low); "
        "it passes the tripod checks themselves (three feet down, CoM support, lifted foot, speed). The issue "
        "wants it in the AMP expert data: it first needs its ground contact fixed (e.g. IK of the stance toes "
        "onto z = 0), or thresholds of its own.",
        "",
        "## The yaw range decides most verdicts of the other gaits",
        "",
        f"Against the cpu profile's yaw commands (+-0.5 rad/s) {yaw_failed('pacing')} pacing and "
        f"{yaw_failed('trotting')} trotting clips turn faster than the command in more than half of their "
        "pairs (they are cut from turning walk takes). The issue asks for a yaw range that matches the data; "
        "with a wider one more of the same clips pass (at +-1.57 rad/s also the tripods "
        f"{', '.join(wide_tripods) or '(none)'}, which fail nothing but the yaw range at +-0.5):",
        "",
        *yaw_sensitivity(dataset),
        "",
    ]
    body = gate_markdown(results, "Verdicts (default thresholds, yaw +-0.5 rad/s)").replace("# Verdicts", "## Verdicts", 1)
    body = body.replace("\n## Clips passed", "\n### Clips passed").replace("\n## Every clip", "\n### Every clip")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "feasibility_gate.csv", gate_csv(results))
    atomic_write_text(out / "feasibility_gate.md", "\n".join(intro) + "\n" + body)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("reports/ablations"))
