"""The validation-split study of issue 23 ("motion that steps"): one run per (arm, seed).

    PYTHONPATH=. OMP_NUM_THREADS=1 nice -n 10 python reports/ablations/inbetween_validation_study.py \
        --arm ARM --seed S --data DATASET_DIR --out RUN_DIR

Trains the smoke generator with the arm's overrides on the data set at ``DATASET_DIR`` (built by
``quadgen.stages.data_prep.dataset_stage`` at the smoke profile: the split has rule 5's validation
parts), then scores it on the VALIDATION split only (windows of real frames, every length of the
profile), with and without the foot lock, beside the lerp and the ground truth of the same windows.
Writes ``RUN_DIR/<arm>-s<seed>/rows.json``. Test windows are never generated or read here.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import time
from pathlib import Path

import torch

from quadgen.baselines.interpolation import linear_interpolation
from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, evaluate_inbetween
from quadgen.stages.config import generator_profile, load_config
from quadgen.stages.data_prep import load_dataset
from quadgen.training.generator import train_generator
from quadgen.training.trained_generator import load_generator

JOINT_LIMIT = {"contacts": {"joint_limit_margin": 0.02, "joint_limit_power": 1},
               "cmoe_loss_weights": {"joint_limit": 10.0}, "sampler_loss_weights": {"joint_limit": 10.0}}
STANCE = {"cmoe_loss_weights": {"stance": 0.3}, "sampler_loss_weights": {"stance": 0.3}}
CONTACT = {"cmoe": {"contact_head": True}, "cmoe_loss_weights": {"contact": 1.0, "contact_consistency": 0.1}}


def _merge(*parts: dict) -> dict:
    out: dict = {}
    for p in parts:
        for k, v in p.items():
            out[k] = {**out.get(k, {}), **v}
    return out


#: the smoke profile as it was before the study (the paper's joint-limit term, no contact terms): every arm
#: starts from it, so the arms stay what was run after the profiles took the pick
BASELINE = {"contacts": {"speed_threshold": 0.3, "joint_limit_margin": 0.0, "joint_limit_power": 2},
            "cmoe": {"contact_head": False},
            "cmoe_loss_weights": {"joint_limit": 1.0, "stance": 0.0, "contact": 0.0, "contact_consistency": 0.0},
            "sampler_loss_weights": {"joint_limit": 1.0, "stance": 0.0}}

ARMS = {
    "baseline": BASELINE,
    "joint_limit": _merge(BASELINE, JOINT_LIMIT),
    "stance": _merge(BASELINE, STANCE),
    "contact": _merge(BASELINE, CONTACT),
    "combined": _merge(BASELINE, JOINT_LIMIT, STANCE, CONTACT),
    # a dose check of the joint-limit fix: a wider margin and a three times larger weight
    "joint_limit_strong": _merge(BASELINE, {"contacts": {"joint_limit_margin": 0.05, "joint_limit_power": 1},
                                            "cmoe_loss_weights": {"joint_limit": 30.0},
                                            "sampler_loss_weights": {"joint_limit": 30.0}}),
}


def config_hash(d: dict) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


METHODS = ("generator", "generator+foot_lock")
CSV_COLUMNS = ("arm", "seed", "method", "gait", "length", "sequences", "l2_pos_mean", "lerp_l2_pos_mean",
               "l2_vs_lerp", "style_accuracy", "gt_style_accuracy", "foot_skating", "gt_foot_skating",
               "skating_vs_gt", "joint_limit_violation_rate")


def cell_rows(doc: dict) -> list[dict]:
    """One row per (method, gait, length) with validation windows: the generator's numbers beside the
    lerp's and the ground truth's on the same windows."""
    by = {(r["method"], r["gait"], r["length"]): r for r in doc["rows"]}
    out = []
    for (method, gait, n), r in sorted(by.items()):
        if method not in METHODS or not r["sequences"]:
            continue
        lerp, gt = by[("lerp", gait, n)], by[("ground_truth", gait, n)]
        out.append({"arm": doc["arm"], "seed": doc["seed"], "method": method, "gait": gait, "length": n,
                    "sequences": r["sequences"], "l2_pos_mean": r["l2_pos_mean"],
                    "lerp_l2_pos_mean": lerp["l2_pos_mean"], "l2_vs_lerp": r["l2_pos_mean"] / lerp["l2_pos_mean"],
                    "style_accuracy": r["style_accuracy"], "gt_style_accuracy": gt["style_accuracy"],
                    "foot_skating": r["foot_skating"], "gt_foot_skating": gt["foot_skating"],
                    "skating_vs_gt": r["foot_skating"] / gt["foot_skating"],
                    "joint_limit_violation_rate": r["joint_limit_violation_rate"]})
    return out


def summary(cells: list[dict]) -> dict:
    """Means over the cells of one (arm, seed, method), and the cells below the lerp."""
    def mean(key):
        return sum(c[key] for c in cells) / len(cells)
    return {"cells": len(cells), "below_lerp": sum(c["l2_vs_lerp"] < 1.0 for c in cells),
            **{k: mean(k) for k in ("l2_vs_lerp", "style_accuracy", "gt_style_accuracy", "skating_vs_gt",
                                    "joint_limit_violation_rate")}}


def summarise(run_dir: Path, out_csv: Path) -> list[dict]:
    """Every run's cells -> ``out_csv``; returns one summary row per (arm, seed, method)."""
    import csv

    docs = [json.loads(p.read_text()) for p in sorted(run_dir.glob("*/rows.json"))]
    cells = [c for d in docs for c in cell_rows(d)]
    with out_csv.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        w.writeheader()
        for c in cells:
            w.writerow({k: (f"{v:.5g}" if isinstance(v, float) else v) for k, v in c.items()})
    rows = []
    for d in docs:
        for method in METHODS:
            mine = [c for c in cells if c["arm"] == d["arm"] and c["seed"] == d["seed"] and c["method"] == method]
            rows.append({"arm": d["arm"], "seed": d["seed"], "method": method, "config_hash": d["config_hash"],
                         "dataset_hash": d["dataset_hash"][:16], "train_s": round(d["train_seconds"]),
                         **summary(mine)})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--summarise", type=Path, default=None, help="a study's run folder: write the csv, print the summary")
    ap.add_argument("--arm", choices=sorted(ARMS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data", type=Path)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--csv", type=Path, default=Path(__file__).with_suffix(".csv"))
    args = ap.parse_args()
    if args.summarise is not None:
        for r in summarise(args.summarise, args.csv):
            print(json.dumps(r))
        return
    if args.arm is None or args.data is None or args.out is None:
        ap.error("--arm, --data and --out are needed to run an arm")
    torch.set_num_threads(1)
    run = args.out / f"{args.arm}-s{args.seed}"
    overrides = {**ARMS[args.arm], "progress": False, "threads": 1}
    gcfg = generator_profile("smoke", seed=args.seed, overrides=overrides)
    ds = load_dataset(args.data)
    prof = load_config("smoke")
    bench = InbetweenBenchmarkConfig(lengths=tuple(prof.evaluation.inbetween.lengths), split="val", bootstrap=0)
    t0 = time.perf_counter()
    path = train_generator(ds, gcfg, run / "generator")
    train_s = time.perf_counter() - t0
    gen = load_generator(path)
    lock = dataclasses.replace(prof.inference.foot_lock, enabled=True)  # the profile's lock, switched on
    rows = []
    for method, model in (("generator", gen.as_model()), ("generator+foot_lock", gen.as_model(foot_lock=lock)),
                          ("lerp", linear_interpolation), ("ground_truth", None)):
        for r in evaluate_inbetween(model, ds, bench):
            rows.append({"arm": args.arm, "seed": args.seed, "method": method, **r})
    doc = {"arm": args.arm, "seed": args.seed, "overrides": ARMS[args.arm], "config_hash": config_hash(gcfg.to_dict()),
           "dataset_hash": json.loads((args.data / "manifest.json").read_text())["content_hash"],
           "train_seconds": train_s, "rows": rows}
    (run / "rows.json").write_text(json.dumps(doc, indent=1, default=float))
    print(run / "rows.json", f"trained in {train_s:.0f} s")


if __name__ == "__main__":
    main()
