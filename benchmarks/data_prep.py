"""Data prep benchmark: retargeting throughput and the whole flow's wall time, cold and cached.

    python benchmarks/data_prep.py [--robot aliengo] [--takes run04 walk09]

Runs the real data-prep flow (Prefect, MLflow) twice into a fresh run root:
the first run computes everything (cold), the second is served from the stage
cache. Retargeting throughput is measured apart, on every take, after a
warm-up take, so it excludes file reading and orchestration.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from quadgen.stages.config import load_config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="aliengo", choices=("aliengo", "a1"))
    parser.add_argument("--takes", nargs="*", default=[])
    args = parser.parse_args()

    from quadgen.stages import data_prep as pipeline
    from quadgen.data.formats.dog_keypoints import read_dog_keypoints
    from quadgen.data.retarget import retarget_take

    with tempfile.TemporaryDirectory() as tmp:
        overrides = [f"paths.run_root={tmp}", f"data.robot={args.robot}"]
        if args.takes:
            overrides.append(f"data.takes=[{', '.join(args.takes)}]")
        cfg = load_config("smoke", overrides=overrides)

        takes = [read_dog_keypoints(p) for p in pipeline.take_files(cfg)]
        rcfg = pipeline.retarget_config(cfg)
        retarget_take(takes[0], args.robot, rcfg)  # warm-up
        frames = sum(t.positions.shape[0] for t in takes)
        started = time.perf_counter()
        for take in takes:
            retarget_take(take, args.robot, rcfg)
        retarget_s = time.perf_counter() - started

        from flows.data_prep import data_prep_flow

        started = time.perf_counter()
        data_prep_flow(cfg)
        cold_s = time.perf_counter() - started
        started = time.perf_counter()
        data_prep_flow(cfg)
        cached_s = time.perf_counter() - started

    print(f"robot: {args.robot}, takes: {len(takes)}, frames (60 fps): {frames}")
    print(f"retarget throughput: {frames / retarget_s:,.0f} frames/s ({retarget_s:.2f} s)")
    print(f"data prep flow, cold:   {cold_s:.1f} s")
    print(f"data prep flow, cached: {cached_s:.1f} s")
    print(f"ratio cold/cached: {cold_s / cached_s:.1f}")


if __name__ == "__main__":
    main()
