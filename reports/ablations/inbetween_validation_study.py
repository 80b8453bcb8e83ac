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


ARMS = {
    "baseline": {},
    "joint_limit": JOINT_LIMIT,
    "stance": STANCE,
    "contact": CONTACT,
    "combined": _merge(JOINT_LIMIT, STANCE, CONTACT),
    "joint_limit+stance": _merge(JOINT_LIMIT, STANCE),
}


def config_hash(d: dict) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--arm", choices=sorted(ARMS), required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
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
