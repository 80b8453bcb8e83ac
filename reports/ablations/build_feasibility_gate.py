"""Issue 21's feasibility gate on every clip of the AlienGo dataset that smoke data prep builds.

Builds the dataset in-process as ``quadgen run data_prep --profile smoke`` does (retarget the 13
dog takes, add the robot's own clips, repair the video-extracted clips' ground contact, label,
split, add the synthetic wave-gait tripods, mirror the real tripod), puts every segment through
:func:`quadgen.data.feasibility.gate_dataset` with the cpu profile's gate (``data.feasibility``,
yaw commands +-0.5 rad/s from ``amp.env``: where the policies train), and writes
``feasibility_gate.csv`` (every figure) and ``feasibility_gate.md`` (the issue's tripod figures
before and now, what each AMP arm keeps, the verdicts under wider yaw ranges, every clip):

    PYTHONPATH=. python reports/ablations/build_feasibility_gate.py reports/ablations
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import torch

from quadgen.data.dataset_build import build_dataset
from quadgen.data.controls import time_scaled_clips
from quadgen.data.feasibility.config import CommandRange, FeasibilityConfig
from quadgen.data.feasibility.gate import CHECKS, gate_clips, gate_dataset
from quadgen.data.feasibility.measures import measure_clip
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


def yaw_sensitivity(dataset, gate_cfg: FeasibilityConfig) -> list[str]:
    """Clips passed per gait with the cpu profile's yaw range and with wider ones."""
    ranges = ((0.5, "the cpu profile's amp.env.commands.yaw_rate"), (1.0, ""), (1.57, "EnvConfig's default"))
    results = {r: gate_dataset(dataset, FeasibilityConfig(
        checks=gate_cfg.checks, lifted_foot=gate_cfg.lifted_foot, smooth_s=gate_cfg.smooth_s,
        commands={g: CommandRange(yaw_rate=(-r, r)) for g in GAITS})) for r, _ in ranges}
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


def arm_rows(dataset, gate_cfg: FeasibilityConfig, factors) -> list[str]:
    """Per gait, what the gate leaves each AMP arm: the mocap arm's expert clips (the training clips, plus the
    real test clips of ``expert_real_test_gaits``) and the time-scaled arm's scaled copies of them."""
    header = ["gait", "mocap arm: candidate clips", "passed", "expert seconds", "left out",
              "time-scaled arm: scaled clips", "passed"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    test_gaits = dataset.config.expert_real_test_gaits
    for g in dataset.gaits:
        candidates = [s for s in dataset.segments_for(g) if s.split == "train"
                      or (s.split == "test" and g in test_gaits and s.synthetic_frames == 0)]
        expert = dataset.expert_clips(g)
        scaled = time_scaled_clips(expert, factors, min_duration_s=0.04)
        kept, _ = gate_clips(scaled, g, gate_cfg)
        left = dataset.expert_left_out(g)
        left_cands = [s.clip.name for s in candidates if s.clip.name in left]
        lines.append(f"| {g} | {len(candidates)} | {len(expert)} | {sum(c.duration for c in expert):.1f} | "
                     f"{', '.join(f'`{n}`' for n in left_cands) or '-'} | {len(scaled)} | {len(kept)} |")
    return lines


#: the issue's figures and the last session's gate on the old synthetic tripods (trot/walk timing, FL deleted)
BEFORE = ("| synthetic (trot/walk with FL deleted, before issue 21's rebuild), train | 4 / 169 | 75 % (65 %-83 %; 75 %) | "
          "21 % (15 %-27 %) | 21 % | 0.06 (0.30) m/s | 1.12 (1.00) rad/s | 76 % |")


def main(out: Path) -> None:
    torch.set_num_threads(1)
    dataset, cfg = smoke_dataset()
    cpu = load_config("cpu")
    gate_cfg = data_prep.feasibility_config(cpu)
    results = gate_dataset(dataset, gate_cfg)
    dataset.set_feasibility(results, gate_cfg.to_mapping())
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    groups = {name: group_figures(clips) for name, clips in tripod_groups(dataset).items()}
    tripods = [r for r in results if r.gait == "tripod"]
    synthetic, real = [r for r in tripods if r.synthetic], [r for r in tripods if not r.synthetic]
    fix = next(e for e in dataset.report.get("contact_fix", []) if e["clip"].startswith("limp_tripod"))
    real_row = real[0]

    def yaw_failed(gait: str) -> str:
        rows = [r for r in results if r.gait == gait]
        return f"{sum('yaw_range' in r.failed for r in rows)} of {len(rows)}"
    comparison = issue_comparison(groups)
    intro = [
        "# The feasibility gate on the smoke AlienGo dataset (issue 21)",
        "",
        f"Built at commit {commit} by `reports/ablations/build_feasibility_gate.py` on the dataset that "
        f"`quadgen run data_prep --profile smoke` builds from `{cfg.data_dir().name}/` (content hash "
        f"`{dataset.content_hash()[:16]}`, {len(dataset.segments)} segments, {dataset.num_frames} frames at "
        f"{dataset.fps:g} fps; the data section is the same in every profile), gated as the cpu profile's data "
        f"prep gates it (`data.feasibility`, yaw commands +-{gate_cfg.command('tripod').yaw_rate[1]:g} rad/s from "
        "`amp.env.commands.yaw_rate`; `quadgen/data/feasibility/config.py` says how each threshold was chosen). "
        "Data prep writes the same report beside the dataset (`feasibility_gate.csv/.md/.json`) and logs it "
        "to its MLflow run. A clip that fails is left out of the AMP expert data of every arm; the generator's "
        "split (Table I) keeps every segment.",
        "",
        "## The tripod expert data: before and after the rebuild",
        "",
        "Feet down are the gait labeller's contacts (`clip_contacts`, the rule of each source) after its "
        "3-frame majority; the raw contacts' share is after the semicolon. The trunk and the whole-body "
        "centre of mass (URDF inertials) count as over the support polygon when at least three feet are down "
        "and the point is inside their hull. The speed is the forward speed in the heading frame (the one the "
        "AMP commands come from; the horizontal speed in brackets), the yaw rate the heading change of each "
        "pair of consecutive frames (the body-z angular velocity in brackets). The first row is the last "
        "session's measurement of the synthetic tripods this rebuild replaced (commit 61b09dd).",
        "",
        comparison[0], comparison[1], BEFORE, *comparison[2:],
        "",
        f"**Synthetic tripods** (`quadgen/data/tripod_synthesis.py`: a three-legged wave gait, duty factor "
        f"{dataset.config.augment.duty_factor:g}, trunk swayed over the support triangle): "
        f"{sum(r.passed for r in synthetic)} of {len(synthetic)} pass every check "
        f"(train {sum(r.passed for r in synthetic if r.split == 'train')} of "
        f"{sum(r.split == 'train' for r in synthetic)}, test {sum(r.passed for r in synthetic if r.split == 'test')} of "
        f"{sum(r.split == 'test' for r in synthetic)}); three feet down in "
        f"{pct(min(r.figures['support3_share'] for r in synthetic))}-{pct(max(r.figures['support3_share'] for r in synthetic))} "
        "of the frames, the whole-body centre of mass inside the triangle in every one of them, FL never down, "
        f"forward speeds {min(r.figures['forward_speed_median_mps'] for r in synthetic):.2f}-"
        f"{max(r.figures['forward_speed_median_mps'] for r in synthetic):.2f} m/s, yaw rates within +-0.15 rad/s, "
        "no slip, no penetration, no joint past its limit.",
        "",
        f"**The mirrored real tripod** (`{real_row.clip}`, video-extracted): the ground-contact repair "
        "(`quadgen/data/contact_fix.py`, `data.dataset.contact_fix`) raised its root by "
        f"{100 * fix['root_lift_m']:.1f} cm, locked its stance toes on z = 0 (stance slip "
        f"{fix['stance_slip_mean_before_mps']:.2f} m/s mean before; worst foot now "
        f"{real_row.figures['skating_worst_foot_mps']:.2g} m/s), penetration {100 * fix['penetration_max_before_m']:.1f} cm "
        f"-> {100 * real_row.figures['penetration_max_m']:.1g} cm, and lifted the held paw "
        f"{100 * sum(fix['held_feet_raised_m'].values()):.1f} cm clear. It now fails "
        f"{', '.join(real_row.failed) or 'nothing'}: the whole-body centre of mass is inside the support triangle in "
        f"{pct(real_row.figures['com_inside_share'])} of the frames (33 % before the repair, threshold "
        f"{pct(gate_cfg.checks['tripod'].min_com_inside_share)}). Its stance feet slid along with the trunk (0.65 m/s, "
        "stance runs up to 0.8 s); locked in place, the trunk travels 0.2-0.5 m past them. The gate therefore "
        "leaves it out of the AMP expert data, which is the synthetic tripods only. (Measured, not adopted: "
        "also swaying the trunk toward the stance feet's centroid, capped at 0.2 m with a 1-frame Gaussian, "
        "makes it pass; that moves a real clip's trunk 18 cm off its path, a decision for the lead.)",
        "",
        "## What each AMP arm keeps",
        "",
        "The mocap arm imitates a gait's expert clips: its training clips plus, for the gaits of "
        f"`data.dataset.expert_real_test_gaits` ({', '.join(dataset.config.expert_real_test_gaits)}), its real test "
        "clips, less those the gate failed. The time-scaled arm adds those clips replayed at the cpu profile's "
        f"`amp.timescale_factors` ({', '.join(f'{f:g}' for f in cpu.amp.timescale_factors)}), each gated again "
        "(scaling changes speed and yaw rate). The generated arm's clips are gated by `generate dataset` (its "
        "manifest's `feasibility` per gait) and again by the AMP stage; no generator was trained for this "
        "report, so it has no generated figures.",
        "",
        *arm_rows(dataset, gate_cfg, cpu.amp.timescale_factors),
        "",
        "## The yaw range decides most verdicts of the other gaits",
        "",
        f"Against the cpu profile's yaw commands (+-0.5 rad/s) {yaw_failed('pacing')} pacing and "
        f"{yaw_failed('trotting')} trotting clips turn faster than the command in more than half of their "
        "pairs (they are cut from turning walk takes). With a wider range more of the same clips pass:",
        "",
        *yaw_sensitivity(dataset, gate_cfg),
        "",
    ]
    body = gate_markdown(results, "Verdicts (the cpu profile's gate, yaw +-0.5 rad/s)").replace("# Verdicts", "## Verdicts", 1)
    body = body.replace("\n## Clips passed", "\n### Clips passed").replace("\n## Every clip", "\n### Every clip")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "feasibility_gate.csv", gate_csv(results))
    atomic_write_text(out / "feasibility_gate.md", "\n".join(intro) + "\n" + body)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("reports/ablations"))
