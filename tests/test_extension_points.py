"""docs/ARCHITECTURE.md "To add X, touch Y": each row's edits alone add the thing.

In a temporary copy of quadgen/, tasks/, flows/ and configs/, a test edits only the files its row names,
then a fresh interpreter on that copy imports the package and finds the new gait, robot or reward term
where the rest of the code reads it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "ARCHITECTURE.md"


@pytest.fixture
def copy(tmp_path) -> Path:
    for name in ("quadgen", "tasks", "flows", "configs"):
        shutil.copytree(REPO / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def run_in(root: Path, code: str) -> dict:
    """Run ``code`` (it prints one JSON line) with ``root`` first on the path."""
    env = {**os.environ, "PYTHONPATH": str(root), "OMP_NUM_THREADS": "1"}
    env.pop("QUADGEN_CONFIG_DIR", None)
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env,
                          cwd=root, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{path}: {old!r} found {text.count(old)} times"
    path.write_text(text.replace(old, new))


def row(name: str) -> str:
    (line,) = [line for line in DOC.read_text().splitlines() if line.startswith(f"| {name} |")]
    return line


def named_files(line: str) -> set[str]:
    return {m for m in re.findall(r"`((?:quadgen|configs)/[\w/<>.*]+)`", line.split(" | ")[1])}


def test_a_gait_is_its_vocabulary_names_and_its_label_rule(copy):
    assert {"quadgen/vocabulary.py", "quadgen/data/gait.py"} <= named_files(row("a gait"))
    vocabulary = copy / "quadgen" / "vocabulary.py"
    edit(vocabulary, '("gallop", "tripod", "trotting", "pacing")', '("gallop", "tripod", "trotting", "pacing", "bounding")')
    edit(vocabulary, '("stand", "tripod", "trot", "pace", "walk", "gallop", "unknown")',
         '("stand", "tripod", "trot", "pace", "walk", "bound", "gallop", "unknown")')
    edit(vocabulary, '"pace": "pacing"}', '"pace": "pacing", "bound": "bounding"}')
    edit(vocabulary, '("trot", "pace", "gallop", "tripod", "walk", "stand")',
         '("trot", "pace", "gallop", "tripod", "walk", "stand", "bound")')
    # the rule: both girdles in phase with a flight phase (IDEAL_PATTERNS has "bound" already)
    edit(copy / "quadgen" / "data" / "gait.py", '    assign("walk", ',
         '    assign("bound", (feats["girdle"] >= cfg.pair_agreement) & (feats["flight"] >= cfg.flight_min))\n'
         '    assign("walk", ')
    out = run_in(copy, """
        import json, torch
        from quadgen.data.gait import dataset_gait, ideal_contacts, label_frames
        from quadgen.stages.config import load_config
        from quadgen.vocabulary import GAIT_LABELS, LABEL_COLUMNS
        cfg = load_config("smoke", ["amp.gaits=[bounding, trotting]", "report.filmstrip_gaits=[bounding]"])
        contacts = ideal_contacts("bound", 150, 30.0, stride_hz=2.5)
        labels = label_frames(contacts, 30.0, speed=torch.full((150,), 1.5))
        print(json.dumps({"gaits": cfg.amp.gaits, "style": dataset_gait("bound"),
                          "bound_share": labels.count("bound") / len(labels),
                          "label_table": sorted(LABEL_COLUMNS) == sorted(set(GAIT_LABELS) - {"unknown"})}))
    """)
    assert out["gaits"] == ["bounding", "trotting"] and out["style"] == "bounding" and out["label_table"]
    assert out["bound_share"] > 0.5, out


def test_a_robot_is_one_zoo_module_and_its_name_in_the_zoo(copy):
    assert {"quadgen/robots/zoo/<robot>.py", "quadgen/robots/zoo/__init__.py"} <= named_files(row("a robot"))
    zoo = copy / "quadgen" / "robots" / "zoo"
    text = (zoo / "a1.py").read_text()
    text = text.replace('name="a1",', 'name="a1twin",').replace('clip_folders=(ClipFolder("amp_a1"),),', "clip_folders=(),")
    (zoo / "a1twin.py").write_text(text)
    edit(zoo / "__init__.py", "from quadgen.robots.zoo import a1, aliengo, laikago",
         "from quadgen.robots.zoo import a1, a1twin, aliengo, laikago")
    edit(zoo / "__init__.py", "for m in (aliengo, a1, laikago)}", "for m in (aliengo, a1, laikago, a1twin)}")
    out = run_in(copy, """
        import json
        from quadgen.robots.spec import get_robot
        from quadgen.robots.zoo import CONTROLLED_ROBOTS
        from quadgen.stages.config import load_config
        twin, a1 = get_robot("a1twin"), get_robot("a1")
        cfg = load_config("smoke", ["data.robot=a1twin"])
        print(json.dumps({"controlled": list(CONTROLLED_ROBOTS), "robot": cfg.data.robot,
                          "joints": list(twin.joint_names) == list(a1.joint_names),
                          "limits": twin.lower.tolist() == a1.lower.tolist()}))
    """)
    assert "a1twin" in out["controlled"] and out["robot"] == "a1twin" and out["joints"] and out["limits"]


def test_a_reward_term_is_one_registered_function_and_a_scale_in_a_profile(copy):
    assert {"quadgen/sim/rewards.py", "configs/*.yaml"} <= named_files(row("a reward term"))
    rewards = copy / "quadgen" / "sim" / "rewards.py"
    rewards.write_text(rewards.read_text() + textwrap.dedent('''

        @_register(REGULARIZATION_TERMS)
        def trunk_height(env) -> Tensor:
            """Height of the trunk (m): a probe term added by tests/test_extension_points.py."""
            return env.last_state.base_pos_w[:, 2]
        '''))
    # a profile file that gives the term a scale (the smoke profile's other sections stay the defaults)
    (copy / "configs" / "probe.yaml").write_text("amp:\n  env:\n    rewards:\n      regularization_terms:\n"
                                                 "        trunk_height: -0.5\n")
    out = run_in(copy, """
        import json
        from quadgen.sim.rewards import REGULARIZATION_TERMS, RewardManager
        from quadgen.stages.config import load_config
        from quadgen.stages.policy import env_config
        cfg = load_config("smoke", path="configs/probe.yaml")
        env = env_config(cfg.amp)
        manager = RewardManager(env.rewards, 0.02)
        print(json.dumps({"registered": "trunk_height" in REGULARIZATION_TERMS,
                          "scale": env.rewards.regularization_terms.get("trunk_height"),
                          "active": any("trunk_height" in repr(term) for term in manager.regularization)}))
    """)
    assert out == {"registered": True, "scale": -0.5, "active": True}
