"""Retargeting throughput (frames/s) of the dog keypoint takes, and the quality table.

    python benchmarks/retarget.py                      # aliengo and a1, all 13 takes
    python benchmarks/retarget.py --robot aliengo --table
    python benchmarks/retarget.py --compare            # also the A1 vs public A1 clips numbers

Reading the files is not timed (it is the reader's cost, measured separately
as "read"); the timed part is :func:`quadgen.data.retarget.retarget_take`
over every take, after one warm-up take, best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import torch

from quadgen.data.formats.dog_keypoints import iter_dog_takes, read_dog_keypoints
from quadgen.data.retarget import PUBLIC_A1_SEGMENTS, RetargetConfig, compare_with_reference, retarget_take


def _default_data_dir() -> Path:
    env = os.environ.get("QUADGEN_DATA_DIR")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "mocap"


COLUMNS = [
    ("take", "take", "{}"),
    ("frames", "frames", "{}"),
    ("seconds", "s", "{:.1f}"),
    ("mean_speed_mps", "speed m/s", "{:.2f}"),
    ("toe_error_mean_m", "toe err mean mm", "{:.2f}"),
    ("toe_error_max_m", "toe err max mm", "{:.1f}"),
    ("toe_error_over_1cm_fraction", "err>1cm", "{:.4f}"),
    ("toe_error_mean_upright_m", "err upright mm", "{:.2f}"),
    ("joint_limit_violations", "limit viol", "{}"),
    ("slip_speed_mps", "slip m/s", "{:.4f}"),
    ("slip_distance_m", "slip dist m", "{:.3f}"),
    ("penetration_max_m", "pen max mm", "{:.2f}"),
    ("penetration_frames_fraction", "pen frames", "{:.3f}"),
    ("contact_fraction", "contact", "{:.2f}"),
    ("upright_fraction", "upright", "{:.2f}"),
    ("heading_turn_rad", "turn/pi", "{:+.3f}"),
]
MM = {"toe_error_mean_m", "toe_error_max_m", "toe_error_mean_upright_m", "penetration_max_m"}


def print_table(rows: list[dict]) -> None:
    header = "| " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    print(header)
    print("|" + "|".join("---" for _ in COLUMNS) + "|")
    for q in rows:
        cells = []
        for key, _, fmt in COLUMNS:
            v = q[key]
            if key in MM:
                v = v * 1000.0
            if key == "heading_turn_rad":
                v = v / math.pi
            cells.append(fmt.format(v))
        print("| " + " | ".join(cells) + " |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", type=Path, default=_default_data_dir())
    ap.add_argument("--robot", action="append", help="robot(s) to retarget to (default: aliengo and a1)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--table", action="store_true", help="print the per-take quality table")
    ap.add_argument("--no-pin", action="store_true", help="switch contact pinning off")
    ap.add_argument("--compare", action="store_true", help="compare A1 retargets with the public A1 clips")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch intra-op threads (default 1: the tensors are small, threading costs more "
                         "than it gains; 0 = torch's default)")
    args = ap.parse_args(argv)
    if args.threads > 0:
        torch.set_num_threads(args.threads)

    paths = iter_dog_takes(args.data_dir)
    if not paths:
        print(f"no takes under {args.data_dir}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    takes = [read_dog_keypoints(p) for p in paths]
    t_read = time.perf_counter() - t0
    frames = sum(t.num_frames for t in takes)
    print(f"read {len(takes)} takes, {frames} frames ({frames / 60:.1f} s of motion) in {t_read:.2f} s "
          f"({frames / t_read:.0f} frames/s); torch threads {torch.get_num_threads()}")

    config = RetargetConfig(pin_contacts=not args.no_pin)
    for robot in args.robot or ["aliengo", "a1"]:
        retarget_take(takes[0].slice(0, 100), robot, config)  # warm-up (caches, kernels)
        best = float("inf")
        results = []
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            results = [retarget_take(t, robot, config) for t in takes]
            best = min(best, time.perf_counter() - t0)
        print(f"{robot}: {frames} frames in {best:.2f} s -> {frames / best:.0f} frames/s "
              f"(best of {args.repeat})")
        if args.table:
            print_table([q for _, q in results])
            print()

    if args.compare:
        from quadgen.data.formats import read_clip

        by_name = {t.name: t for t in takes}
        for label, cfg in (("default", RetargetConfig()), ("public_a1_like", RetargetConfig.public_a1_like())):
            full: dict[str, object] = {}
            rows = []
            print(f"A1 vs public A1 clips, config {label}")
            print("| clip | take frames | joint MAE rad | offset-removed rad | corr | root h bias m | orient. err rad |")
            print("|---|---|---|---|---|---|---|")
            for ref, (take, a, b) in PUBLIC_A1_SEGMENTS.items():
                if take not in full:
                    full[take] = retarget_take(by_name[take], "a1", cfg)[0]
                c = compare_with_reference(full[take], read_clip(args.data_dir / "amp_a1" / f"{ref}.txt"), (a, b))
                rows.append(c)
                print(f"| {ref} | {take} {a}-{b} | {c['joint_mae_rad']:.3f} | {c['joint_mae_offset_removed_rad']:.3f} | "
                      f"{c['joint_correlation_mean']:.2f} | {c['root_height_bias_m']:+.3f} | {c['orientation_error_mean_rad']:.3f} |")
            print(f"mean joint MAE {statistics.mean(r['joint_mae_rad'] for r in rows):.3f} rad, "
                  f"max {max(r['joint_mae_rad'] for r in rows):.3f}")
            per_joint = {j: statistics.mean(r["joint_mae_per_joint_rad"][j] for r in rows)
                         for j in rows[0]["joint_mae_per_joint_rad"]}
            print("per joint MAE (mean over clips): " + ", ".join(f"{k} {v:.3f}" for k, v in per_joint.items()))
            print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
