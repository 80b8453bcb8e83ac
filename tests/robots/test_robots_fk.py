"""Torch FK against real MuJoCo and PyBullet, plus batching, dtypes and gradients."""


import mujoco
import numpy as np
import pybullet as pb
import pytest
import torch

from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.robots import mujoco_model as mjm
from quadgen.robots.pybullet_body import load_robot
from quadgen.utils import rotations as rot

N_POSES = 60
TOL = 1e-5


def random_poses(name, n, seed=0, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    s = get_robot(name)
    q = s.lower + (s.upper - s.lower) * torch.rand(n, 12, generator=g, dtype=torch.float64)
    p = torch.randn(n, 3, generator=g, dtype=torch.float64)
    r = rot.normalize(torch.randn(n, 4, generator=g, dtype=torch.float64))
    return p.to(dtype), r.to(dtype), q.to(dtype)


def _same_rotation(a, b):
    return np.minimum(np.abs(a - b).max(-1), np.abs(a + b).max(-1))


@pytest.mark.parametrize("name", ["aliengo", "a1", "laikago"])
def test_fk_matches_mujoco(name):
    model = mjm.build_mujoco_model(name)
    data = mujoco.MjData(model)
    jm = mjm.MujocoJointMap.from_model(model)
    p, r, q = random_poses(name, N_POSES, seed=1)
    out = get_kinematics(name).forward(p, r, q)
    pos_err = quat_err = foot_err = 0.0
    for i in range(N_POSES):
        mjm.set_state(model, data, p[i], r[i], q[i])
        pos_err = max(pos_err, np.abs(mjm.link_positions(model, data) - out.link_pos[i].numpy()).max())
        foot_err = max(foot_err, np.abs(mjm.foot_positions(model, data) - out.foot_pos[i].numpy()).max())
        quat_err = max(quat_err, _same_rotation(data.xquat[jm.link_body_ids], out.link_quat[i].numpy()).max())
    assert foot_err < TOL and pos_err < TOL and quat_err < 1e-6, (foot_err, pos_err, quat_err)


@pytest.mark.parametrize("name", ["aliengo", "a1", "laikago"])
def test_fk_matches_pybullet(name):
    cid = pb.connect(pb.DIRECT)
    try:
        robot = load_robot(cid, name)
        p, r, q = random_poses(name, N_POSES, seed=2)
        out = get_kinematics(name).forward(p, r, q)
        pos_err = foot_err = 0.0
        for i in range(N_POSES):
            robot.set_state(p[i], r[i], q[i])
            pos_err = max(pos_err, np.abs(robot.link_positions() - out.link_pos[i].numpy()).max())
            foot_err = max(foot_err, np.abs(robot.foot_positions() - out.foot_pos[i].numpy()).max())
            assert np.allclose(robot.joint_positions(), q[i].numpy())
            tp, tq = robot.trunk_pose()
            assert np.abs(tp - p[i].numpy()).max() < TOL
            assert _same_rotation(tq, out.link_quat[i, 0].numpy()) < 1e-6
        assert foot_err < TOL and pos_err < TOL, (foot_err, pos_err)
    finally:
        pb.disconnect(cid)


def test_pybullet_base_is_inertial_frame_and_we_convert():
    """The raw PyBullet base position is the trunk COM, about 9 mm from the link origin."""
    cid = pb.connect(pb.DIRECT)
    try:
        robot = load_robot(cid, "aliengo", fixed_base=True)
        robot.set_state([0.0, 0.0, 0.5], [1.0, 0, 0, 0], get_robot("aliengo").default_joint_pos)
        raw, _ = pb.getBasePositionAndOrientation(robot.body_id, physicsClientId=cid)
        assert np.linalg.norm(np.array(raw) - [0, 0, 0.5]) > 5e-3
        assert np.abs(robot.trunk_pose()[0] - [0, 0, 0.5]).max() < 1e-9
        assert len(robot.joint_indices) == 12 and len(set(robot.joint_indices)) == 12
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("name", ["aliengo", "a1"])
def test_mujoco_model_structure(name):
    spec = get_robot(name)
    model = mjm.build_mujoco_model(name)
    jm = mjm.MujocoJointMap.from_model(model)
    assert model.nq == 19 and model.nv == 18 and jm.root_qpos_adr == 0
    assert model.jnt_type[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")] == mujoco.mjtJoint.mjJNT_FREE
    for i, jn in enumerate(spec.joint_names):  # spec limits on every hinge, thigh included
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, jn)
        assert model.jnt_limited[j]
        assert np.allclose(model.jnt_range[j], [spec.lower[i], spec.upper[i]])
    for b in jm.foot_body_ids:  # toes stay bodies (fusestatic false)
        assert model.body(b).name in spec.foot_links
    # visual meshes never collide; collision toe spheres do, with the URDF radius
    mesh = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    assert mesh.any() and (model.geom_contype[mesh] == 0).all() and (model.geom_conaffinity[mesh] == 0).all()
    toe_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in jm.foot_body_ids and model.geom_contype[g]]
    assert len(toe_geoms) == 4 and np.allclose(model.geom_size[toe_geoms, 0], spec.foot_radius)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground") >= 0
    bare = mjm.build_mujoco_model(name, ground=False)
    assert mujoco.mj_name2id(bare, mujoco.mjtObj.mjOBJ_GEOM, "ground") < 0 and bare.nlight == 0
    # the installed URDF is untouched
    assert "<mujoco>" not in spec.urdf_path.read_text()


def test_mujoco_standing_pose_touches_ground():
    """Spheres resting on the plane at ground_standing_height: contact, ~no penetration."""
    spec = get_robot("aliengo")
    model = mjm.build_mujoco_model("aliengo")
    data = mujoco.MjData(model)
    mjm.set_state(model, data, [0, 0, spec.ground_standing_height], [1.0, 0, 0, 0], spec.default_joint_pos)
    toes_z = mjm.foot_positions(model, data)[:, 2]
    # thighs 0.8 in front, 1.0 behind: the front legs reach lowest and rest on the plane, the rear toes ~1 cm up
    assert np.allclose(toes_z[:2], spec.foot_radius, atol=1e-9) and (toes_z[2:] > spec.foot_radius + 0.005).all()
    mjm.set_state(model, data, [0, 0, spec.ground_standing_height - 0.002], [1.0, 0, 0, 0], spec.default_joint_pos)
    assert data.ncon == 2


def test_batching_dtypes_and_base_frame():
    k = get_kinematics("aliengo")
    p, r, q = random_poses("aliengo", 24, seed=3)
    ref = k.forward(p, r, q)
    out = k.forward(p.reshape(2, 3, 4, 3), r.reshape(2, 3, 4, 4), q.reshape(2, 3, 4, 12))
    assert out.link_pos.shape == (2, 3, 4, k.num_links, 3) and out.foot_pos.shape == (2, 3, 4, 4, 3)
    assert out.link_quat.shape == (2, 3, 4, k.num_links, 4)
    assert torch.allclose(out.link_pos.reshape(24, -1, 3), ref.link_pos)
    # broadcasting one root pose over many joint vectors
    one = k.forward(p[0], r[0], q)
    assert torch.allclose(one.foot_pos[5], k.forward(p[0], r[0], q[5]).foot_pos)
    f32 = k.forward(p.float(), r.float(), q.float())
    assert f32.link_pos.dtype == torch.float32
    assert (f32.link_pos.double() - ref.link_pos).abs().max() < 1e-5
    # base-frame toes = world toes with the root removed
    base = k.foot_positions_base(q)
    world = rot.rotate(r[:, None, :].expand(-1, 4, -1), base) + p[:, None, :]
    assert torch.allclose(world, ref.foot_pos, atol=1e-12)
    assert [k.link_names[i] for i in k.foot_indices] == list(get_robot("aliengo").foot_links)
    with pytest.raises(ValueError):
        k.forward(p, r, q[:, :11])


@pytest.mark.parametrize("name", ["aliengo", "laikago"])
def test_fk_gradcheck(name):
    k = get_kinematics(name)
    p, r, q = random_poses(name, 2, seed=4)
    inputs = (p.requires_grad_(), r.requires_grad_(), q.requires_grad_())
    fn = lambda a, b, c: tuple(k.forward(a, b, c)[:2])  # noqa: E731
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=1e-6)


def test_batched_fk_equals_one_pose_at_a_time():
    """The batch gives each pose what FK of that pose alone gives (the speed,
    batched vs looped, is a figure of benchmarks/unit_timings.py)."""
    k = get_kinematics("aliengo")
    p, r, q = random_poses("aliengo", 4096, seed=5, dtype=torch.float32)
    out = k.forward(p, r, q)
    for i in (0, 1, 2047, 4095):
        one = k.forward(p[i], r[i], q[i])
        torch.testing.assert_close(one.foot_pos, out.foot_pos[i], rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(one.link_pos, out.link_pos[i], rtol=1e-5, atol=1e-6)
