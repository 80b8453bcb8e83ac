"""Per-length in-between table of the cpu Table I run, the issue-12 targets, and the foot-lock ablation.

Reads the benchmark CSVs the Table I flow wrote into its stage folders (ours and RSMT, one per
seed; the baselines and the ground truth once) and, for the ablation, the CSVs of
``quadgen evaluate generator <dir> --profile cpu --set inference.foot_lock.enabled=<false|true>
--out <dir>`` run on the same three trained generators. Nothing here computes a metric: it only
gathers the numbers the benchmark code wrote and puts them side by side.

    python reports/ablations/build_cpu_inbetween.py RUN_ROOT/cpu FOOT_LOCK_DIR > reports/ablations/cpu_inbetween.md
"""

from __future__ import annotations

import csv
import json
import statistics
import sys
from pathlib import Path

GAITS = ("gallop", "tripod", "trotting", "pacing")
LENGTHS = (10, 20, 40)


def read_rows(path: Path) -> dict[tuple[str, int], dict[str, float]]:
    out = {}
    with path.open() as fh:
        for r in csv.DictReader(fh):
            out[(r["gait"], int(r["length"]))] = {k: float(v) if v not in ("", "nan") else float("nan")
                                                  for k, v in r.items() if k not in ("gait",)}
    return out


def seed_of(doc_path: Path) -> int:
    doc = json.loads(doc_path.read_text())
    return int(doc["config"]["pae_train"]["seed"]) // 10


def stats(values: list[float]) -> tuple[float, float]:
    vals = [v for v in values if v == v]
    if not vals:
        return float("nan"), float("nan")
    return statistics.fmean(vals), (statistics.stdev(vals) if len(vals) > 1 else 0.0)


def fmt(mean: float, std: float | None = None, digits: int = 3) -> str:
    if mean != mean:
        return "-"
    return f"{mean:.{digits}f}" if std is None else f"{mean:.{digits}f} ± {std:.{digits}f}"


def scored_cells(lerp_rows: dict[tuple[str, int], dict[str, float]]):
    """(gait, length, windows) of every cell that has test windows, in table order."""
    for g in GAITS:
        for n in LENGTHS:
            w = int(lerp_rows[(g, n)]["sequences"])
            if w:
                yield g, n, w


def provenance_lines(table1_md: Path) -> list[str]:
    """The provenance bullets (commit, config hash, MLflow run ids) of the Table I this builds on."""
    text = table1_md.read_text() if table1_md.exists() else ""
    section = text.split("## Provenance", 1)[1].split("\n## ", 1)[0] if "## Provenance" in text else ""
    return [line for line in section.splitlines() if line.startswith("- ")]


def main(stage_root: Path, foot_lock_dir: Path) -> None:
    dataset_key = next(p.name for p in (stage_root / "baselines").iterdir() if (p / "lerp.csv").exists())
    base = {m: read_rows(stage_root / "baselines" / dataset_key / f"{m}.csv") for m in ("lerp", "hold", "ground_truth")}
    ours = {seed_of(d / "generator.json"): read_rows(d / "evaluation" / "inbetween.csv")
            for d in sorted((stage_root / "generator").iterdir()) if (d / "evaluation" / "inbetween.csv").exists()}
    rsmt = {int(json.loads((d / "rsmt.json").read_text())["config"]["pae_train"]["seed"]) // 10:
            read_rows(d / "evaluation" / "inbetween.csv")
            for d in sorted((stage_root / "rsmt").iterdir()) if (d / "evaluation" / "inbetween.csv").exists()}
    print("# cpu profile: in-betweens by length, the issue-12 targets, and the foot-lock ablation\n")
    print(f"Seeds: ours {sorted(ours)}, RSMT {sorted(rsmt)}; baselines and ground truth are deterministic (1 run). "
          "Test split, real or real-derived windows only, 10 context frames, windows every 5 frames; "
          "mean ± sample std over seeds. Built by `reports/ablations/build_cpu_inbetween.py` from the "
          "benchmark CSVs of the Table I run in `reports/cpu/table1.md`, whose provenance is:\n")
    for line in provenance_lines(Path(__file__).resolve().parents[1] / "cpu" / "table1.md"):
        print(line)
    print()
    print("## Whole-clip L2 (m) per length\n")
    print("| gait | length | windows | hold | lerp | RSMT | ours | ours < lerp? |")
    print("|---|---|---|---|---|---|---|---|")
    for g, n, w in scored_cells(base["lerp"]):
        o = stats([ours[s][(g, n)]["l2_pos_mean"] for s in ours])
        r = stats([rsmt[s][(g, n)]["l2_pos_mean"] for s in rsmt])
        lerp = base["lerp"][(g, n)]["l2_pos_mean"]
        print(f"| {g} | {n} | {w} | {fmt(base['hold'][(g, n)]['l2_pos_mean'])} | {fmt(lerp)} | {fmt(*r)} | "
              f"{fmt(*o)} | {'yes' if o[0] < lerp else 'no'} |")
    print("\n## Targets (issue 12), mean over seeds and lengths\n")
    print("| gait | last-frame L2 ours / RSMT | style accuracy ours (GT) | foot skating ours / GT | "
          "joint-limit violation rate ours |")
    print("|---|---|---|---|---|")
    for g in GAITS:
        keys = [(g, n) for n in LENGTHS if base["lerp"][(g, n)]["sequences"]]

        def mean_over(table, metric, keys=keys):
            return statistics.fmean(table[k][metric] for k in keys)

        last_o = statistics.fmean(mean_over(ours[s], "l2_pos_last") for s in ours)
        last_r = statistics.fmean(mean_over(rsmt[s], "l2_pos_last") for s in rsmt)
        style = statistics.fmean(mean_over(ours[s], "style_accuracy") for s in ours)
        skate = statistics.fmean(mean_over(ours[s], "foot_skating") for s in ours)
        skate_gt = mean_over(base["ground_truth"], "foot_skating")
        limits = statistics.fmean(mean_over(ours[s], "joint_limit_violation_rate") for s in ours)
        print(f"| {g} | {last_o:.2e} / {last_r:.3f} | {style:.2f} ({mean_over(base['ground_truth'], 'style_accuracy'):.2f}) "
              f"| {skate:.2f} / {skate_gt:.2f} = {skate / skate_gt:.1f}x | {limits:.3f} |")
    runs = {}
    for d in sorted(foot_lock_dir.glob("seed*_foot_lock_*")):
        seed, flag = d.name.removeprefix("seed").split("_foot_lock_")
        runs.setdefault(flag, {})[int(seed)] = read_rows(d / "inbetween.csv")
    if {"false", "true"} <= set(runs):
        print("\n## Ablation: foot locking at inference (`inference.foot_lock.enabled`), same trained generators\n")
        print("Parameters fixed before any evaluation (contact height 3 cm as the data's contact detector, "
              "tether 0.10 m, 3 release frames); nothing was tuned on these numbers. "
              f"Seeds {sorted(runs['true'])}. Each cell: `quadgen evaluate generator <dir> --profile cpu "
              "--set inference.foot_lock.enabled=<false|true>` on the Table I run's generators, one run each "
              "(their CSVs; this command does not log to MLflow, the 'off' column equals the Table I MLflow "
              "evaluation runs above).\n")
        print("| gait | length | windows | whole-clip L2 off / on | style acc. off / on | foot skating off / on (GT) | "
              "penetration m off / on | joint-limit rate off / on |")
        print("|---|---|---|---|---|---|---|---|")
        for g, n, w in scored_cells(base["lerp"]):
            cell = {}
            for flag in ("false", "true"):
                cell[flag] = {m: stats([runs[flag][s][(g, n)][m] for s in runs[flag]])[0]
                              for m in ("l2_pos_mean", "style_accuracy", "foot_skating", "ground_penetration",
                                        "joint_limit_violation_rate")}
            a, b = cell["false"], cell["true"]
            gt = base["ground_truth"][(g, n)]["foot_skating"]
            print(f"| {g} | {n} | {w} | {a['l2_pos_mean']:.3f} / {b['l2_pos_mean']:.3f} | "
                  f"{a['style_accuracy']:.2f} / {b['style_accuracy']:.2f} | "
                  f"{a['foot_skating']:.2f} / {b['foot_skating']:.2f} ({gt:.2f}) | "
                  f"{a['ground_penetration']:.4f} / {b['ground_penetration']:.4f} | "
                  f"{a['joint_limit_violation_rate']:.3f} / {b['joint_limit_violation_rate']:.3f} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
