"""Loading a profile needs no torch: the schema composes the components' light config modules.

Not true yet (issue 24 part A leaves it to after the merge of parts B and C, which are cutting the
same library files): the chain that still loads torch is printed by the test. strict: once the
profile loads without torch this test fails, and the marker must go.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CODE = """
import json, sys
from quadgen.stages.config import load_config
for profile in ("smoke", "cpu", "paper"):
    load_config(profile)
heavy = sorted(m for m in ("torch", "prefect", "mlflow", "mujoco", "pybullet") if m in sys.modules)
print(json.dumps(heavy))
"""


@functools.cache
def heavy_modules_after_loading() -> tuple[str, ...]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, cwd=REPO, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    return tuple(json.loads(proc.stdout.strip().splitlines()[-1]))


def test_the_three_profiles_load_in_a_fresh_interpreter():
    assert set(heavy_modules_after_loading()) <= {"torch", "prefect", "mlflow", "mujoco", "pybullet"}
    assert "prefect" not in heavy_modules_after_loading() and "mlflow" not in heavy_modules_after_loading()


@pytest.mark.xfail(strict=True, reason="the component configs still live beside torch code (data, models, "
                                        "training, baselines, evaluation.claims/sweep, metrics, robots/__init__)")
def test_loading_the_three_profiles_imports_no_torch():
    assert heavy_modules_after_loading() == ()
