"""The feasibility gate (quadgen.data.feasibility) on clips of exactly known motion, and on the real dataset."""

from __future__ import annotations

import csv
import math

import mujoco
import pytest
import torch
from scipy.spatial import ConvexHull, Delaunay

from quadgen.data.clip import MotionClip
from quadgen.data.dataset_build import build_dataset
from quadgen.data.feasibility.com import center_of_mass
from quadgen.data.feasibility.config import CommandRange, FeasibilityConfig, GaitChecks
from quadgen.data.feasibility.gate import gate_clip, gate_dataset
from quadgen.data.feasibility.measures import measure_clip
from quadgen.data.feasibility.report import gate_metrics, write_gate_report
from quadgen.data.feasibility.support import support_margin
from quadgen.data.feasibility.support import segment_distance
from quadgen.data.formats.dog_keypoints import read_dog_keypoints
from quadgen.data.retarget import retarget_take
from quadgen.errors import ConfigError
from quadgen.robots.ik import solve_leg_ik
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.robots.mujoco_model import build_mujoco_model, set_state
from quadgen.stages import data_prep
from quadgen.stages.config import load_config
from quadgen.utils import rotations as rot

ROBOT = "aliengo"
FPS = 30.0
FR, FL, RR, RL = range(4)
T64 = torch.float64


def robot_clip(toes_base: torch.Tensor, yaw_rate: float = 0.0, name: str = "synthetic") -> MotionClip:
    """A level AlienGo clip whose toes sit at ``toes_base`` (T, 4, 3) in the trunk frame (IK), turning at
    ``yaw_rate`` about the trunk origin, which stays over the world origin; the lowest toe sphere rests on z = 0."""
    T = toes_base.shape[0]
    spec = get_robot(ROBOT)
    q, residual = solve_leg_ik(ROBOT, toes_base, initial=spec.default_joint_pos.expand(T, 12))
    assert float(residual.max()) < 1e-4, "IK could not reach the test's toe targets"
    height = float(-toes_base[..., 2].min()) + spec.foot_radius
    root = torch.tensor([0.0, 0.0, height], dtype=T64).expand(T, 3)
    yaw = yaw_rate * torch.arange(T, dtype=T64) / FPS
    return MotionClip(name=name, robot=ROBOT, fps=FPS, root_pos=root, root_quat=rot.yaw_quaternion(yaw), joint_pos=q)


def standing_toes(T: int = 45) -> torch.Tensor:
    """(T, 4, 3) trunk-frame toes of the default pose, all at the height of the lowest."""
    toes = get_kinematics(ROBOT).foot_positions_base(get_robot(ROBOT).default_joint_pos).clone()
    toes[:, 2] = toes[:, 2].min()
    return toes.expand(T, 4, 3).clone()


def tripod_toes(shift_xy: tuple[float, float], T: int = 45) -> torch.Tensor:
    """FL 10 cm up, the three support toes moved by ``shift_xy`` in the trunk frame."""
    toes = standing_toes(T)
    toes[:, [FR, RR, RL], 0] += shift_xy[0]
    toes[:, [FR, RR, RL], 1] += shift_xy[1]
    toes[:, FL, 2] += 0.10
    return toes


#: the tripod checks without the speed check: these clips stand still on purpose
STANDING_TRIPOD = FeasibilityConfig(checks={**FeasibilityConfig().checks, "tripod": GaitChecks(
    min_support3_share=0.3, max_lifted_contact_share=0.05, min_com_inside_share=0.3)})


# ------------------------------------------------------------------ geometry
def test_support_margin_square_segment_point_and_none():
    square = torch.tensor([[1.0, -1.0], [1.0, 1.0], [-1.0, -1.0], [-1.0, 1.0]], dtype=T64)
    points = torch.tensor([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0], [0.0, 0.0], [0.0, 2.0], [5.0, 5.0]], dtype=T64)
    down = torch.tensor([[1, 1, 1, 1], [1, 1, 1, 1], [1, 1, 1, 1], [1, 0, 0, 1], [1, 0, 0, 0], [0, 0, 0, 0]],
                        dtype=torch.bool)
    margin = support_margin(points, square.expand(6, 4, 2), down)
    assert margin[0] == pytest.approx(1.0)  # the centre of a 2 x 2 square
    assert margin[1] == pytest.approx(0.5)
    assert margin[2] == pytest.approx(-2.0)  # outside: the distance to the nearest edge
    assert margin[3] == pytest.approx(0.0, abs=1e-12)  # on the diagonal FR-RL: two feet, a segment
    assert margin[4] == pytest.approx(-math.hypot(1.0, 3.0))  # one foot: the distance to it
    assert math.isnan(margin[5])  # no foot down


def test_support_margin_triangle_of_three_feet():
    feet = torch.tensor([[0.0, 0.0], [9.0, 9.0], [4.0, 0.0], [0.0, 4.0]], dtype=T64)  # FL (far away) is up
    down = torch.tensor([True, False, True, True])
    inside = support_margin(torch.tensor([1.0, 1.0], dtype=T64), feet, down)
    outside = support_margin(torch.tensor([3.0, 3.0], dtype=T64), feet, down)
    assert inside == pytest.approx(1.0)  # the legs' edges are 1 away, the hypotenuse 2 / sqrt(2)
    assert outside == pytest.approx(-math.sqrt(2.0))  # past the hypotenuse x + y = 4


def test_support_margin_matches_scipy_hulls():
    """Random feet and contact sets against scipy's convex hulls (Qhull): inside, and the distance to the boundary."""
    g = torch.Generator().manual_seed(5)
    n = 400
    feet = torch.rand(n, 4, 2, generator=g, dtype=T64)
    points = torch.rand(n, 2, generator=g, dtype=T64) * 1.4 - 0.2
    down = torch.rand(n, 4, generator=g) < 0.8
    margin = support_margin(points, feet, down)
    checked = 0
    for i in range(n):  # the reference, one hull at a time
        vertices = feet[i][down[i]].numpy()
        if len(vertices) < 3:
            continue
        hull = ConvexHull(vertices)
        edges = [(vertices[a], vertices[b]) for a, b in hull.simplices]
        distance = min(float(segment_distance(points[i], torch.as_tensor(a), torch.as_tensor(b))) for a, b in edges)
        inside = Delaunay(vertices).find_simplex(points[i].numpy()) >= 0
        assert float(margin[i]) == pytest.approx(distance if inside else -distance, abs=1e-12)
        checked += 1
    assert checked > 200


@pytest.mark.parametrize("robot", ["aliengo", "a1", "laikago"])
def test_center_of_mass_matches_mujoco(robot):
    model = build_mujoco_model(robot, ground=False)
    data = mujoco.MjData(model)
    g = torch.Generator().manual_seed(3)
    q = get_robot(robot).default_joint_pos + 0.3 * torch.randn(12, generator=g, dtype=T64)
    pos = torch.tensor([0.1, -0.2, 0.5], dtype=T64)
    quat = rot.normalize(torch.randn(4, generator=g, dtype=T64))
    set_state(model, data, pos.numpy(), quat.numpy(), q.numpy())
    ours = center_of_mass(get_kinematics(robot), pos, quat, q)
    assert torch.allclose(ours, torch.as_tensor(data.subtree_com[0]), atol=1e-9)


# ------------------------------------------------------------------ gate verdicts
def test_robot_standing_on_four_feet_passes():
    result = gate_clip(robot_clip(standing_toes()), "trotting")
    f = result.figures
    assert result.passed, result.failed
    assert {"yaw_range", "skating", "penetration", "joint_limits"} <= set(result.checked)
    assert f["feet_down_4_share"] == 1.0 and f["com_inside_share"] == 1.0
    assert f["com_margin_median_m"] > 0.05
    assert f["yaw_outside_share"] == 0.0 and f["skating_worst_foot_mps"] < 1e-6
    assert f["penetration_max_m"] < 1e-12 and f["joint_limit_share"] == 0.0


def test_foot_lifted_with_the_trunk_outside_the_support_triangle_fails_the_com_check():
    # the triangle FR-RR-RL has its long edge FR-RL under the trunk: moving the toes 6 cm to the
    # right leaves the trunk outside it, moving them forward and left puts it well inside
    outside = gate_clip(robot_clip(tripod_toes((0.0, -0.06))), "tripod", STANDING_TRIPOD)
    inside = gate_clip(robot_clip(tripod_toes((0.08, 0.04))), "tripod", STANDING_TRIPOD)
    for result in (outside, inside):
        assert result.figures["feet_down_3_share"] == 1.0
        assert result.figures["lifted_contact_share"] == 0.0
    assert outside.figures["com_inside_share"] == 0.0 and outside.figures["com_margin_median_m"] < 0
    assert outside.failed == ["com_support"]
    assert inside.figures["com_inside_share"] == 1.0 and inside.passed, inside.failed


def test_clip_turning_at_2_rad_s_fails_the_yaw_check():
    command = {"trotting": CommandRange(yaw_rate=(-0.5, 0.5))}
    cfg = FeasibilityConfig(commands=command)
    fast = gate_clip(robot_clip(standing_toes(), yaw_rate=2.0), "trotting", cfg)
    slow = gate_clip(robot_clip(standing_toes(), yaw_rate=0.3), "trotting", cfg)
    assert fast.figures["yaw_rate_abs_median"] == pytest.approx(2.0)
    assert fast.figures["yaw_outside_share"] == 1.0
    assert "yaw_range" in fast.failed
    assert slow.figures["yaw_outside_share"] == 0.0 and "yaw_range" not in slow.failed


def test_a_skating_foot_is_caught():
    toes = standing_toes(21)
    toes[:, FR, 0] += 0.4 * (torch.arange(21, dtype=T64) - 10) / FPS  # FR slides 27 cm forward at 0.4 m/s
    result = gate_clip(robot_clip(toes), "pacing")
    m = measure_clip(robot_clip(toes))
    assert bool(m.contact[:, FR].all())  # still on the ground: below the contact rule's 0.8 m/s
    assert result.figures["skating_worst_foot_mps"] == pytest.approx(0.4, rel=1e-6)
    assert result.failed == ["skating"]


def test_penetration_and_joint_limits_before_any_clamp():
    clip = robot_clip(standing_toes())
    sunk = clip.replace(root_pos=clip.root_pos - torch.tensor([0.0, 0.0, 0.05], dtype=T64))
    q = clip.joint_pos.clone()
    q[10:20, 2] = get_robot(ROBOT).lower[2] - 0.1  # FR calf 0.1 rad past its limit for 10 frames
    bent = clip.replace(joint_pos=q)
    sunk_result, bent_result = gate_clip(sunk, "gallop"), gate_clip(bent, "gallop")
    assert sunk_result.figures["penetration_max_m"] == pytest.approx(0.05, abs=1e-9)
    assert "penetration" in sunk_result.failed
    assert bent_result.figures["joint_limit_share"] == pytest.approx(10 / 45)
    assert bent_result.figures["joint_excess_max_rad"] == pytest.approx(0.1, abs=1e-5)
    assert "joint_limits" in bent_result.failed


def test_speed_range_check_runs_only_with_a_command_range():
    clip = robot_clip(standing_toes())
    assert "speed_range" not in gate_clip(clip, "gallop").checked
    cfg = FeasibilityConfig(commands={"gallop": CommandRange(lin_vel_x=(1.0, 3.0))},
                            checks={**FeasibilityConfig().checks, "gallop": GaitChecks(max_speed_outside_share=0.2)})
    result = gate_clip(clip, "gallop", cfg)
    assert result.figures["speed_outside_share"] == 1.0 and "speed_range" in result.failed


# ------------------------------------------------------------------ config and report
def test_config_values_are_checked_against_their_ranges():
    with pytest.raises(ConfigError, match=r"feasibility\.checks\.tripod\.min_support3_share"):
        FeasibilityConfig.from_mapping({"checks": {"tripod": {"min_support3_share": 1.5}}})
    with pytest.raises(ConfigError, match="unknown gait"):
        FeasibilityConfig.from_mapping({"checks": {"canter": {}}})
    with pytest.raises(ConfigError, match="lower end"):
        FeasibilityConfig.from_mapping({"commands": {"tripod": {"yaw_rate": [0.5, -0.5]}}})
    cfg = FeasibilityConfig.from_mapping({"checks": {"tripod": {"min_support3_share": 0.6}}})
    assert cfg.checks["tripod"].min_support3_share == 0.6
    assert cfg.checks["tripod"].max_lifted_contact_share == FeasibilityConfig().checks["tripod"].max_lifted_contact_share


def test_report_lists_every_clip_with_its_failed_checks(tmp_path):
    results = [gate_clip(robot_clip(standing_toes(), name="stand"), "trotting"),
               gate_clip(robot_clip(standing_toes(), yaw_rate=2.0, name="spin"), "trotting")]
    csv_path, md_path = write_gate_report(results, tmp_path)
    rows = list(csv.DictReader(csv_path.open()))
    assert [r["clip"] for r in rows] == ["stand", "spin"]
    assert rows[0]["passed"] == "True" and "yaw_range" in rows[1]["failed"].split(";")
    assert float(rows[1]["yaw_rate_abs_median"]) == pytest.approx(2.0)
    text = md_path.read_text()
    assert "| spin | trotting |" in text and "yaw_range" in text
    metrics = gate_metrics(results)
    assert metrics["feasibility.trotting.clips"] == 2 and metrics["feasibility.trotting.passed"] == 1
    assert metrics["feasibility.trotting.failed.yaw_range"] == 1
    assert metrics["feasibility.trotting.passed_frames_share"] == pytest.approx(0.5)


# ------------------------------------------------------------------ the real data
@pytest.fixture(scope="module")
def aliengo_dataset(mocap_dir):
    """The AlienGo dataset that data prep builds on the smoke profile, built in-process."""
    cfg = load_config("smoke", [f"paths.data_dir={mocap_dir}"])
    rcfg = data_prep.retarget_config(cfg)
    clips = [retarget_take(read_dog_keypoints(p), cfg.data.robot, rcfg)[0] for p in data_prep.take_files(cfg)]
    return build_dataset(clips + data_prep.load_robot_clips(cfg), data_prep.dataset_config(cfg))


#: the checks that say whether a clip is a tripod gait at all (the others hold for every gait)
TRIPOD_CHECKS = {"support3", "lifted_foot", "com_support", "speed"}


def test_synthetic_tripods_pass_the_gate(aliengo_dataset):
    """Issue 21: the synthetic tripods walk a three-legged wave gait of their own
    (quadgen.data.tripod_synthesis), so every one passes every check of the gate, the tripod
    checks (three feet down, centre of mass over the support triangle, FL up, speed) included.
    The clips they replaced (trot and walk timing with FL deleted) failed a tripod check each."""
    results = gate_dataset(aliengo_dataset)
    synthetic = [r for r in results if r.gait == "tripod" and r.synthetic]
    assert len([r for r in synthetic if r.split == "train"]) >= 4
    assert all(r.passed for r in synthetic), [(r.clip, r.failed) for r in synthetic if not r.passed]
    assert all(TRIPOD_CHECKS <= set(r.checked) for r in synthetic)
    frames = sum(r.frames for r in synthetic)
    support3 = sum(r.figures["support3_share"] * r.frames for r in synthetic) / frames
    assert support3 >= FeasibilityConfig().checks["tripod"].min_support3_share
    # and the gate is not one that passes everything: some real clips fail it
    assert any(not r.passed for r in results if not r.synthetic)
    for gait in ("gallop", "trotting", "pacing"):
        assert any(r.passed for r in results if r.gait == gait and not r.synthetic), gait


def test_a_one_frame_clip_is_gated_on_what_it_has():
    result = gate_clip(robot_clip(standing_toes(1)), "trotting")
    assert result.passed
    assert "yaw_range" not in result.checked and "skating" not in result.checked  # no pair of frames
    assert math.isnan(result.figures["yaw_outside_share"])
