"""Robot specs: names, limits, standing pose, base rotation, against the URDF and real clips."""

import json
import math

import pytest
import torch

from quadgen.robots.spec import get_kinematics, get_robot

from quadgen.robots.urdf import parse_urdf

from quadgen.robots.zoo import ROBOT_NAMES

from quadgen.vocabulary import LEG_NAMES
from quadgen.robots.spec import ALIENGO_THIGH_LIMITS
from quadgen.robots.urdf import parse_urdf_string
from quadgen.utils import rotations as rot

ALL = list(ROBOT_NAMES)


def test_names_and_errors():
    assert ROBOT_NAMES == ("aliengo", "a1", "laikago")
    assert get_robot().name == "aliengo"
    assert get_robot("AlienGo") is get_robot("aliengo")
    assert get_kinematics("A1") is get_kinematics("a1")
    with pytest.raises(ValueError, match="aliengo, a1, laikago"):
        get_robot("spot")
    with pytest.raises(ValueError, match="known robots"):
        get_kinematics("spot")


@pytest.mark.parametrize("name", ALL)
def test_canonical_joint_order_follows_the_tree(name):
    spec = get_robot(name)
    urdf = parse_urdf(spec.urdf_path)
    assert len(spec.joint_names) == 12 and len(spec.foot_links) == 4
    for leg, foot in enumerate(spec.foot_links):
        assert LEG_NAMES[leg] in foot
        movable = [j.name for j in urdf.chain_to(foot) if j.movable]
        assert movable == list(spec.joint_names[3 * leg: 3 * leg + 3])
        assert all(n.startswith(LEG_NAMES[leg]) for n in movable)
    # hip turns about the forward axis, thigh and calf about the lateral axis
    _, axes = get_kinematics(name).joint_axes_zero()
    assert torch.allclose(axes[0::3, 0].abs(), torch.ones(4, dtype=torch.float64))
    assert torch.allclose(axes[1::3, 1].abs(), torch.ones(4, dtype=torch.float64))
    assert torch.allclose(axes[2::3, 1].abs(), torch.ones(4, dtype=torch.float64))


@pytest.mark.parametrize("name", ALL)
def test_limits_and_default_pose(name):
    s = get_robot(name)
    for t in (s.lower, s.upper, s.torque_limit, s.velocity_limit, s.default_joint_pos):
        assert t.dtype == torch.float64 and t.shape == (12,)
        assert torch.isfinite(t).all()
    assert (s.lower < s.upper).all()
    assert ((s.default_joint_pos > s.lower) & (s.default_joint_pos < s.upper)).all()
    assert (s.torque_limit > 0).all() and (s.velocity_limit > 0).all()
    assert s.kp > 0 and s.kd > 0 and s.mass > 0 and s.foot_radius > 0


def test_aliengo_numbers():
    s = get_robot("aliengo")
    assert s.lower[1::3].tolist() == [ALIENGO_THIGH_LIMITS[0]] * 4
    assert s.upper[1::3].tolist() == [ALIENGO_THIGH_LIMITS[1]] * 4
    assert ALIENGO_THIGH_LIMITS == pytest.approx((-2 * math.pi / 3, 4 * math.pi / 3))
    assert s.upper[0] == pytest.approx(1.2217, abs=1e-4) and s.lower[0] == pytest.approx(-1.2217, abs=1e-4)
    assert (s.lower[2], s.upper[2]) == (pytest.approx(-2.775, abs=1e-3), pytest.approx(-0.646, abs=1e-3))
    assert torch.allclose(s.torque_limit, torch.full((12,), 44.4, dtype=torch.float64))
    assert s.mass == pytest.approx(20.6, abs=0.05)
    assert (s.kp, s.kd) == (40.0, 1.2)
    assert s.foot_radius == pytest.approx(0.0265)
    assert (get_robot("a1").kp, get_robot("a1").kd) == (20.0, 0.5)


def _amp_frames(path):
    return torch.tensor(json.loads(path.read_text())["Frames"], dtype=torch.float64)


def test_thigh_and_all_limits_contain_real_clips(mocap_dir):
    """Every joint angle of the public A1 and AlienGo clips (trot, pace, canter,
    turns, limp) lies inside the spec limits; AMP JSON legs are FL, FR, RL, RR."""
    perm = [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8]  # canonical index -> AMP column
    for folder, robot in (("amp_a1", "a1"), ("arclab_aliengo", "aliengo")):
        s = get_robot(robot)
        files = sorted(p for p in (mocap_dir / folder).glob("*.txt") if "LICENSE" not in p.name)
        assert files
        q = torch.cat([_amp_frames(p)[:, 7:19] for p in files])[:, perm]
        assert (q >= s.lower).all() and (q <= s.upper).all(), folder
        # and the AlienGo thigh range holds the A1's (same leg design, larger robot)
        thighs = q[:, 1::3]
        assert (thighs >= ALIENGO_THIGH_LIMITS[0]).all() and (thighs <= ALIENGO_THIGH_LIMITS[1]).all()


@pytest.mark.parametrize("name", ALL)
def test_standing_height_puts_toes_on_ground(name):
    s, k = get_robot(name), get_kinematics(name)
    ident = torch.tensor([1.0, 0, 0, 0], dtype=torch.float64)
    out = k.forward(torch.tensor([0.3, -0.2, s.standing_height], dtype=torch.float64), ident, s.default_joint_pos)
    # the lowest toe on the ground, none below it (front and rear legs stand at different angles)
    assert abs(out.foot_pos[:, 2].min()) < 1e-9 and out.foot_pos[:, 2].max() < 0.02
    assert s.ground_standing_height == pytest.approx(s.standing_height + s.foot_radius)
    assert 0.2 < s.standing_height < 0.5


@pytest.mark.parametrize("name", ALL)
def test_body_frame_is_x_forward_z_up(name):
    """With an identity body orientation every robot, Laikago included, has its
    front toes ahead, left toes on +y and toes below the trunk."""
    s, k = get_robot(name), get_kinematics(name)
    toes = k.foot_positions_base(s.default_joint_pos)
    assert (toes[:2, 0] > 0.1).all() and (toes[2:, 0] < -0.1).all()
    assert toes[0, 1] < 0 < toes[1, 1] and toes[2, 1] < 0 < toes[3, 1]
    assert (toes[:, 2] < -0.2).all()
    ident = torch.tensor([1.0, 0, 0, 0], dtype=torch.float64)
    out = k.forward(torch.zeros(3, dtype=torch.float64), ident, s.default_joint_pos)
    assert torch.allclose(out.link_quat[0], s.urdf_base_rotation)


def test_base_rotation():
    for n in ("aliengo", "a1"):
        assert get_robot(n).urdf_base_rotation.tolist() == [1.0, 0.0, 0.0, 0.0]
    q = get_robot("laikago").urdf_base_rotation
    assert torch.allclose(q, torch.full((4,), 0.5, dtype=torch.float64))
    # chassis axes in the body frame: x -> left, y -> up, z -> forward
    m = rot.to_matrix(q)
    assert torch.allclose(m, torch.tensor([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=torch.float64), atol=1e-12)


def test_laikago_clip_orientation_convention(mocap_dir):
    """motion_imitation files hold the chassis orientation; after removing the
    base rotation the body x axis points along the direction of travel and
    the toes hang below the trunk."""
    s, k = get_robot("laikago"), get_kinematics("laikago")
    f = _amp_frames(mocap_dir / "motion_imitation_laikago" / "dog_trot.txt")
    q_file = rot.xyzw_to_wxyz(f[:, 3:7])
    q_body = rot.multiply(q_file, rot.conjugate(s.urdf_base_rotation).expand_as(q_file))
    fwd = rot.rotate(q_body, torch.tensor([1.0, 0, 0], dtype=torch.float64).expand(len(f), 3))
    assert (fwd[:, 0] > 0.95).all()  # dog_trot moves along +x
    assert f[-1, 0] - f[0, 0] > 0.1
    toes_body = k.foot_positions_base(f[:, 7:19])
    assert (toes_body[..., 2] < -0.25).all()
    world = k.forward(f[:, :3], q_body, f[:, 7:19]).foot_pos
    assert (world[..., 2] > -0.01).all() and (world[..., 2].amin(-1) < 0.08).all()


def test_urdf_parser_details_and_errors(tmp_path):
    urdf = parse_urdf(get_robot("aliengo").urdf_path)
    thigh = urdf.joint("FR_upper_joint")
    assert thigh.type == "continuous" and thigh.lower is None and thigh.upper is None
    assert thigh.effort == 44.4 and thigh.velocity == 40.0 and thigh.axis == (0.0, 1.0, 0.0)
    assert urdf.joint("FR_hip_joint").origin_xyz == (0.2399, -0.051, 0.0)
    assert urdf.sphere_radius("FR_toe") == 0.0265
    assert urdf.root == "trunk"
    bad = "<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint></robot>"
    with pytest.raises(ValueError, match=r"broken\.urdf.*unknown link 'b'"):
        parse_urdf_string(bad, tmp_path / "broken.urdf")
    with pytest.raises(ValueError, match="not valid XML"):
        parse_urdf_string("<robot", "x.urdf")
    with pytest.raises(FileNotFoundError):
        parse_urdf(tmp_path / "missing.urdf")
