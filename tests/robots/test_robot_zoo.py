"""The robot zoo: one module per robot, a registry that the specs, the gait labeller, the data
pipeline, the config schema and the command line read.

``robot_values_before_zoo.json`` holds every :class:`RobotSpec` value, contact threshold and clip
folder as quadgen computed them before the zoo existed (base commit 571f4be, spec.py builders and
the tables of data/gait.py and data/pipeline.py); the zoo must reproduce them bit for bit.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import pkgutil
from pathlib import Path

import pybullet_data
import pytest
import torch

from quadgen import cli
from quadgen.stages.config import DataConfig
from quadgen.data import gait
from quadgen.stages import data_prep as pipeline
from quadgen.robots.spec import get_kinematics, get_robot, RobotSpec
from quadgen.robots.zoo import ROBOT_NAMES
from quadgen.robots import zoo
from quadgen.robots.spec import build_spec
from quadgen.robots.zoo.description import RobotDescription
from quadgen.vocabulary import LEG_NAMES
from tasks.stage import import_closure

BEFORE = json.loads(Path(__file__).with_name("robot_values_before_zoo.json").read_text())
#: modules of the zoo package that are not robots
NOT_ROBOTS = {"description"}
ROBOT_MODULES = sorted(m.name for m in pkgutil.iter_modules(zoo.__path__) if m.name not in NOT_ROBOTS)
CONTACT_FIELDS = {f.name for f in dataclasses.fields(gait.ContactConfig)}


def test_every_robot_module_is_registered():
    assert ROBOT_MODULES, "no robot module found in quadgen/robots/zoo"
    assert sorted(zoo.ROBOTS) == ROBOT_MODULES
    assert ROBOT_NAMES == zoo.ROBOT_NAMES and ROBOT_NAMES[0] == zoo.DEFAULT_ROBOT


@pytest.mark.parametrize("module", ROBOT_MODULES)
def test_robot_module_provides_the_required_fields(module):
    robot = importlib.import_module(f"quadgen.robots.zoo.{module}").ROBOT
    assert isinstance(robot, RobotDescription)
    assert robot.name == module and zoo.robot_description(module) is robot
    data = Path(pybullet_data.getDataPath())
    for urdf in (robot.urdf, robot.limits_urdf):
        assert urdf is None or (data / urdf).is_file(), urdf
    assert len(robot.joint_names) == 3 * len(LEG_NAMES) == len(set(robot.joint_names))
    assert len(robot.foot_links) == len(LEG_NAMES) == len(set(robot.foot_links))
    assert len(robot.default_joint_pos) == len(robot.joint_names)
    assert set(robot.limit_overrides) <= set(robot.joint_names)
    assert robot.kp > 0 and robot.kd > 0
    assert robot.clip_folders, "a robot of the zoo names the data folders of its own clips"
    for contact in (robot.contact, *(f.contact for f in robot.clip_folders if f.contact is not None)):
        assert set(contact) <= CONTACT_FIELDS
        gait.ContactConfig(**contact)  # valid values (ground mode)
    # the URDF agrees with the description (root link, limits, standing pose inside them)
    spec = build_spec(robot)
    assert isinstance(spec, RobotSpec) and spec.joint_names == robot.joint_names


def test_clip_folders_belong_to_one_robot_each():
    folders = [f.folder for r in zoo.ROBOTS.values() for f in r.clip_folders]
    assert len(folders) == len(set(folders))
    assert zoo.robot_of_folder() == {f: r for r, fs in BEFORE["clip_folders"].items() for f in fs} | {
        "motion_imitation_laikago": "laikago"
    }


def _spec_values(spec: RobotSpec) -> dict:
    values = {}
    for f in dataclasses.fields(spec):
        v = getattr(spec, f.name)
        if isinstance(v, torch.Tensor):
            v = {"dtype": str(v.dtype), "shape": list(v.shape), "values": v.tolist()}
        elif isinstance(v, Path):
            v = v.relative_to(pybullet_data.getDataPath()).as_posix()
        elif isinstance(v, tuple):
            v = list(v)
        values[f.name] = v
    values["num_joints"] = spec.num_joints
    values["ground_standing_height"] = spec.ground_standing_height
    return values


@pytest.mark.parametrize("name", ["aliengo", "a1", "laikago"])
def test_get_robot_returns_the_values_of_before_the_zoo(name):
    # exact equality: every float as it was computed before the move
    assert _spec_values(get_robot(name)) == BEFORE["specs"][name]


def test_registry_values_of_before_the_zoo():
    assert list(ROBOT_NAMES) == BEFORE["ROBOT_NAMES"] and zoo.DEFAULT_ROBOT == BEFORE["DEFAULT_ROBOT"]
    for name in ROBOT_NAMES:
        assert dataclasses.asdict(gait.contact_config_for(name)) == BEFORE["contact"][name]
    assert {s: dataclasses.asdict(c) for s, c in gait.SOURCE_CONTACT.items()} == BEFORE["source_contact"]
    assert {k: list(v) for k, v in pipeline.ROBOT_CLIP_FOLDERS.items()} == BEFORE["clip_folders"]
    assert sorted(gait.KNOWN_SOURCES) == BEFORE["known_sources"]


def test_config_and_cli_offer_the_controlled_robots():
    # before the zoo: the robots with a clip-folder entry in data/pipeline.py
    assert sorted(zoo.CONTROLLED_ROBOTS) == sorted(BEFORE["clip_folders"])
    schema = DataConfig.model_json_schema()["properties"]["robot"]
    assert schema["enum"] == list(zoo.CONTROLLED_ROBOTS) and schema["default"] == zoo.DEFAULT_ROBOT
    prep = cli.build_parser().parse_args(["data", "prep", "--robot", "a1"])
    assert prep.robot == "a1"
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["data", "prep", "--robot", "laikago"])


def test_build_spec_reads_the_description():
    a1 = zoo.robot_description("a1")
    stiff = build_spec(dataclasses.replace(a1, name="a1_stiff", kp=33.0, kd=0.7))
    assert (stiff.name, stiff.kp, stiff.kd) == ("a1_stiff", 33.0, 0.7)
    assert torch.equal(stiff.lower, get_robot("a1").lower)
    crouch = build_spec(dataclasses.replace(a1, default_joint_pos=(0.0, 1.0, -2.0) * 4))
    assert crouch.standing_height < get_robot("a1").standing_height  # a deeper crouch stands lower


def test_build_spec_rejects_a_description_the_urdf_contradicts():
    aliengo = zoo.robot_description("aliengo")
    with pytest.raises(ValueError, match="root link"):
        build_spec(dataclasses.replace(aliengo, trunk_link="chassis"))
    # the AlienGo URDF's thighs are continuous: without the zoo's thigh limits there is no limit
    with pytest.raises(ValueError, match="limit"):
        build_spec(dataclasses.replace(aliengo, limit_overrides={}))
    with pytest.raises(ValueError, match="outside the limits"):
        build_spec(dataclasses.replace(aliengo, default_joint_pos=(0.0, 5.0, -1.5) * 4))
    with pytest.raises(ValueError, match="known robots: aliengo, a1, laikago"):
        zoo.robot_description("spot")
    with pytest.raises(ValueError, match="known robots"):
        get_kinematics("spot")


def test_robot_modules_are_in_the_code_fingerprint_of_the_data_stage():
    # modules are imported by name, not discovered, so a stage's import closure covers each robot
    closure = import_closure("quadgen.stages.data_prep")
    assert {f"quadgen.robots.zoo.{m}" for m in ROBOT_MODULES} <= set(closure)
