"""The README's main job, timed: ``quadgen run paper --profile P`` cold, then cached.

    python benchmarks/paper_flow.py [--profile smoke] [--keep DIR]

Runs the real command line twice in a fresh working directory (its own run
root, reports and MLflow store): the first run computes every stage, the
second finds them all in the stage cache. Prints both wall times and the
per-stage seconds the flow logged to its MLflow parent run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(cmd: list[str], cwd: Path) -> float:
    started = time.time()
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return time.time() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="smoke")
    parser.add_argument("--keep", default=None, help="work in this directory and keep it (default: a temp dir)")
    args = parser.parse_args()
    quadgen = [sys.executable, "-m", "quadgen.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.keep or tmp)
        work.mkdir(parents=True, exist_ok=True)
        cmd = quadgen + ["run", "paper", "--profile", args.profile]
        cold = run(cmd, work)
        cached = run(cmd, work)
        from mlflow.tracking import MlflowClient

        client = MlflowClient(f"sqlite:///{work / 'runs' / 'mlflow.db'}")
        exp = client.get_experiment_by_name(f"quadgen-paper-{args.profile}")
        parents = [r for r in client.search_runs([exp.experiment_id], order_by=["attributes.start_time ASC"],
                                                 max_results=1000) if "mlflow.parentRunId" not in r.data.tags]
        first, second = parents[0], parents[-1]
        print(f"profile: {args.profile}")
        print(f"cold wall time: {cold:.1f} s (process start to exit)")
        print(f"cached wall time: {cached:.1f} s (target <= 60 s on an idle machine)")
        for label, parent in (("cold", first), ("cached", second)):
            for key, value in sorted(parent.data.metrics.items()):
                if key.startswith("seconds."):
                    print(f"  {label} {key[8:]}: {value:.1f} s")
        print(f"report: {work / 'reports' / args.profile / 'report.md'}")


if __name__ == "__main__":
    main()
