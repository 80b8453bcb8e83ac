"""Loading a profile needs no torch: the schema composes the components' light config modules.

Each library package keeps its config dataclasses in a torch-free ``<pkg>/config.py`` (``data``,
``models``, ``training``, ``baselines``, ``evaluation``, ``metrics``, ``sim``, ``rl``), and the packages
whose modules the schema reads (``robots``, ``models``, ``baselines``) import nothing in their
``__init__``. A fresh interpreter loads the three profiles and lists the heavy stacks it imported.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from pathlib import Path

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


def test_loading_the_three_profiles_imports_no_torch():
    assert heavy_modules_after_loading() == ()
