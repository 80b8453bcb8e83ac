"""Paper-style figures and filmstrips from a small synthetic Rollout: files written, and the data drawn."""

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.image import imread

from quadgen.metrics.rollout import Rollout
from quadgen.reports import figures as F
from quadgen.reports import filmstrip as FS
from quadgen.robots.spec import get_kinematics, get_robot

T, N, DT = 100, 2, 0.02
FALL_STEP = 70  # episode 1 falls here


def synthetic_rollout(gait: str = "trotting", phase_offsets=(0.0, 0.5, 0.5, 0.0)) -> Rollout:
    """Two episodes; commands step at t = 1 s; measured = command + a known wobble; a fixed-period gait."""
    rng = np.random.default_rng(0)
    time = np.arange(T) * DT
    command = np.zeros((T, N, 3))
    command[:, :, 0] = np.where(time < 1.0, 0.5, 1.0)[:, None]
    command[:, :, 1] = 0.1
    command[:, :, 2] = np.where(time < 1.0, 0.0, 0.4)[:, None]
    wobble = 0.05 * np.sin(2 * np.pi * 2.0 * time)[:, None]
    lin = np.zeros((T, N, 3))
    ang = np.zeros((T, N, 3))
    lin[:, :, 0] = command[:, :, 0] + wobble
    lin[:, :, 1] = command[:, :, 1] - wobble
    ang[:, :, 2] = command[:, :, 2] + 2 * wobble
    spec = get_robot("aliengo")
    joint_pos = np.tile(spec.default_joint_pos.numpy(), (T, N, 1)) + 0.1 * rng.standard_normal((T, N, 12))
    torque = 30.0 * np.sin(np.linspace(0, 8, T))[:, None, None] * np.ones((T, N, 12))
    period = 0.5
    phase = (time[:, None] / period + np.asarray(phase_offsets)[None, :]) % 1.0
    contact = np.repeat((phase < 0.6)[:, None, :], N, axis=1)
    alive = np.ones((T, N), dtype=bool)
    alive[FALL_STEP:, 1] = False
    base_pos = np.zeros((T, N, 3))
    base_pos[:, :, 0] = np.cumsum(lin[:, :, 0], axis=0) * DT
    base_pos[:, :, 2] = spec.ground_standing_height
    quat = np.zeros((T, N, 4))
    quat[..., 0] = 1.0
    return Rollout(time=time, command=command, base_pos_w=base_pos, base_quat_w=quat, base_lin_vel_b=lin,
                   base_ang_vel_b=ang, joint_pos=joint_pos, joint_vel=np.zeros((T, N, 12)), joint_torque=torque,
                   joint_target=joint_pos.copy(), foot_contact=contact, alive=alive,
                   meta={"robot": "aliengo", "gait": gait, "simulator": "mujoco", "policy_dt": DT})


@pytest.fixture(scope="module")
def rollout():
    return synthetic_rollout()


def assert_png(path, min_w=500, min_h=150):
    assert path.is_file() and path.stat().st_size > 2000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = imread(path)
    assert img.shape[1] >= min_w and img.shape[0] >= min_h
    assert img[..., :3].std() > 0.01  # not a blank canvas
    return img


def lines_by_label(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


# ----------------------------------------------------------------------------- command tracking
def test_command_tracking_draws_command_and_alive_measurement(rollout, tmp_path):
    fig = F.figure_command_tracking(rollout, episode=1)
    axes = fig.axes
    assert len(axes) == 3
    for ax, (_label, _unit, cmd_col, arr, col) in zip(axes, F.COMMAND_CHANNELS):
        lines = lines_by_label(ax)
        np.testing.assert_allclose(lines["command"].get_ydata(), rollout.command[:, 1, cmd_col])
        measured = np.asarray(lines["measured"].get_ydata(), dtype=float)
        np.testing.assert_allclose(measured[:FALL_STEP], getattr(rollout, arr)[:FALL_STEP, 1, col])
        assert np.isnan(measured[FALL_STEP:]).all()  # nothing drawn after the fall
        assert lines["fall"].get_xdata()[0] == pytest.approx(FALL_STEP * DT)
    assert "yaw rate" in axes[0].get_ylabel() and "rad/s" in axes[0].get_ylabel()
    assert "m/s" in axes[1].get_ylabel() and axes[2].get_xlabel() == "time (s)"
    # the episode that survived has no fall marker
    assert "fall" not in lines_by_label(F.figure_command_tracking(rollout, episode=0).axes[0])
    out = F.plot_command_tracking(rollout, tmp_path / "tracking.png", episode=1)
    assert out == tmp_path / "tracking.png"
    assert_png(out, min_h=500)
    assert not list(tmp_path.glob(".tmp-*"))
    with pytest.raises(IndexError, match="episode 5"):
        F.figure_command_tracking(rollout, episode=5)


# ----------------------------------------------------------------------------- gait phase
def test_stance_intervals_exact():
    contact = np.array([1, 1, 0, 0, 1, 0, 1, 1], dtype=bool)
    time = np.arange(8) * 0.1
    bars = F.stance_intervals(contact, time, 0.1)
    assert [(round(s, 9), round(d, 9)) for s, d in bars] == [(0.0, 0.2), (0.4, 0.1), (0.6, 0.2)]
    assert F.stance_intervals(np.zeros(5, bool), np.arange(5) * 0.1, 0.1) == []


def test_gait_phase_bars_follow_contacts_and_stop_at_fall(rollout, tmp_path):
    fig = F.figure_gait_phase(rollout, episode=1, seconds=1.8)
    ax = fig.axes[0]
    bars = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bars) == 4  # one broken_barh per foot
    keep = rollout.time < 1.8
    for foot, coll in enumerate(bars):
        c = rollout.foot_contact[keep, 1, foot] & rollout.alive[keep, 1]
        expected = F.stance_intervals(c, rollout.time[keep], DT)
        assert len(coll.get_paths()) == len(expected) > 0
        xs = [p.vertices[:, 0].min() for p in coll.get_paths()]
        np.testing.assert_allclose(sorted(xs), [s for s, _ in expected], atol=1e-9)
        assert max(p.vertices[:, 0].max() for p in coll.get_paths()) <= FALL_STEP * DT + 1e-9
    assert [t.get_text() for t in ax.get_yticklabels()] == ["FR", "FL", "RR", "RL"]
    assert ax.get_xlim()[1] == pytest.approx(rollout.time[keep][-1] + DT)
    assert_png(F.plot_gait_phase(rollout, tmp_path / "gait.png", episode=0, seconds=1.0), min_h=200)
    with pytest.raises(ValueError, match="no rollout step"):
        F.figure_gait_phase(rollout, start=50.0)


def test_gait_phase_grid_one_row_per_gait(tmp_path):
    by_gait = {"trotting": synthetic_rollout("trotting"), "pacing": synthetic_rollout("pacing", (0, 0.5, 0, 0.5)),
               "gallop": synthetic_rollout("gallop", (0, 0.1, 0.5, 0.6))}
    fig = F.figure_gait_phase_grid(by_gait, seconds=1.0)
    assert [ax.get_ylabel() for ax in fig.axes] == list(by_gait)
    # pacing: FR and RR in phase -> the same bars
    pace = [c for c in fig.axes[1].collections if isinstance(c, PolyCollection)]
    fr = sorted(p.vertices[:, 0].min() for p in pace[0].get_paths())
    rr = sorted(p.vertices[:, 0].min() for p in pace[2].get_paths())
    assert fr == pytest.approx(rr)
    assert_png(F.plot_gait_phase_grid(by_gait, tmp_path / "grid.png"), min_h=400)
    with pytest.raises(ValueError, match="no rollouts"):
        F.figure_gait_phase_grid({})


# ----------------------------------------------------------------------------- joint traces
def test_joint_index():
    assert F.joint_index("FR_calf") == 2 and F.joint_index("RL_hip") == 9 and F.joint_index("FL_thigh") == 4
    assert F.joint_index("RR_lower_joint", get_robot("aliengo").joint_names) == 8
    with pytest.raises(ValueError, match="unknown joint"):
        F.joint_index("XX_calf")


def test_joint_traces_angles_torques_and_limits(rollout, tmp_path):
    limit = float(get_robot("aliengo").torque_limit[2])
    fig = F.figure_joint_traces(rollout, episode=0)
    ax_q, ax_tau = fig.axes
    for name, j in (("FR_calf", 2), ("FL_calf", 5), ("RR_calf", 8), ("RL_calf", 11)):
        np.testing.assert_allclose(lines_by_label(ax_q)[name].get_ydata(), rollout.joint_pos[:, 0, j])
        np.testing.assert_allclose(lines_by_label(ax_tau)[name].get_ydata(), rollout.joint_torque[:, 0, j])
    dashed = sorted(ln.get_ydata()[0] for ln in ax_tau.get_lines() if ln.get_linestyle() == "--")
    assert dashed == pytest.approx([-limit, limit])
    assert "N m" in ax_tau.get_ylabel() and "rad" in ax_q.get_ylabel()
    fig = F.figure_joint_traces(rollout, joints=("FR_thigh",), torque_limit=10.0)
    dashed = sorted(ln.get_ydata()[0] for ln in fig.axes[1].get_lines() if ln.get_linestyle() == "--")
    assert dashed == [-10.0, 10.0]
    assert_png(F.plot_joint_traces(rollout, tmp_path / "joints.png"), min_h=400)
    no_robot = Rollout(**{**{k: getattr(rollout, k) for k in rollout.__dataclass_fields__}, "meta": {}})
    with pytest.raises(ValueError, match="robot="):
        F.figure_joint_traces(no_robot)


# ----------------------------------------------------------------------------- learning curves
def test_learning_curves_groups_and_data(tmp_path):
    import pandas as pd

    iters = [0, 10, 20, 30, 40]
    history = {"iteration": iters, "reward/tracking_lin_vel": [0.1, 0.3, 0.5, 0.6, 0.7],
               "reward/tracking_ang_vel": [0.0, 0.1, 0.2, 0.3, 0.3], "style_reward": [0.2, 0.25, 0.3, 0.4, 0.5],
               "disc_loss": [0.7, 0.6, 0.5, 0.55, 0.5], "grad_pen": [1.0, 0.5, 0.3, 0.2, 0.1],
               "value_loss": [5, 3, 2, 1, 1]}
    groups = F.group_learning_curves([k for k in history if k != "iteration"])
    assert groups == {"rewards": ["reward/tracking_lin_vel", "reward/tracking_ang_vel"],
                      "style reward": ["style_reward"], "discriminator": ["disc_loss", "grad_pen"],
                      "losses": ["value_loss"]}
    fig = F.figure_learning_curves(history)
    assert [ax.get_ylabel() for ax in fig.axes] == list(groups)
    ln = lines_by_label(fig.axes[1])["style_reward"]
    np.testing.assert_allclose(ln.get_xdata(), iters)
    np.testing.assert_allclose(ln.get_ydata(), history["style_reward"])
    # a DataFrame without an iteration column: its index is the iteration
    df = pd.DataFrame({k: v for k, v in history.items() if k != "iteration"}, index=iters)
    fig = F.figure_learning_curves(df, panels={"AMP": ["style_reward", "disc_loss"]})
    assert len(fig.axes) == 1
    np.testing.assert_allclose(lines_by_label(fig.axes[0])["disc_loss"].get_xdata(), iters)
    assert_png(F.plot_learning_curves(history, tmp_path / "curves.png"), min_h=500)
    # two iterations (a smoke run): the axis ticks whole iterations, not 0.25 steps
    fig = F.figure_learning_curves({"iteration": [0, 1], "style_reward": [0.2, 0.3]})
    fig.canvas.draw()
    ticks = [t for t in fig.axes[-1].get_xticks() if 0 <= t <= 1]
    assert ticks and all(float(t).is_integer() for t in ticks), ticks
    with pytest.raises(ValueError, match="different lengths"):
        F.figure_learning_curves({"a": [1, 2], "b": [1, 2, 3]})
    with pytest.raises(ValueError, match="not in the history"):
        F.figure_learning_curves(history, panels={"x": ["nope"]})


# ----------------------------------------------------------------------------- filmstrips
def motion(T=30):
    spec = get_robot("aliengo")
    rp = np.zeros((T, 3))
    rp[:, 0] = np.linspace(0.0, 0.8, T)
    rp[:, 2] = spec.ground_standing_height
    rq = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    jp = np.tile(spec.default_joint_pos.numpy(), (T, 1))
    jp[:, 2::3] += 0.3 * np.sin(np.linspace(0, 6, T))[:, None]
    return rp, rq, jp


def test_frame_indices():
    assert FS.frame_indices(30, 6).tolist() == [0, 6, 12, 17, 23, 29]
    assert FS.frame_indices(1, 3).tolist() == [0, 0, 0]
    with pytest.raises(ValueError):
        FS.frame_indices(0, 3)


def test_stick_filmstrip_panels_and_fk(tmp_path):
    rp, rq, jp = motion()
    res = FS.render_filmstrip(rp, rq, jp, "aliengo", tmp_path / "stick.png", num_panels=5, method="stick",
                              title="in-between", times=np.arange(30) * 0.02)
    assert (res.method, res.backend, res.path) == ("stick", None, tmp_path / "stick.png")
    assert res.frame_indices == tuple(FS.frame_indices(30, 5))
    img = assert_png(res.path, min_w=5 * 200)
    assert img.shape[1] > 3 * img.shape[0]  # a row, not a grid
    idx = list(res.frame_indices)
    fig = FS.figure_stick_filmstrip(rp[idx], rq[idx], jp[idx], "aliengo", labels=[str(i) for i in idx])
    assert len(fig.axes) == 5
    import torch

    feet = get_kinematics("aliengo").forward(torch.as_tensor(rp[idx]), torch.as_tensor(rq[idx]),
                                             torch.as_tensor(jp[idx])).foot_pos.numpy()
    for k, ax in enumerate(fig.axes):
        ends = np.concatenate([np.stack(ln.get_data_3d(), axis=1) for ln in ax.get_lines()])
        for f in range(4):  # every FK toe is the end of a drawn leg segment
            assert np.linalg.norm(ends - feet[k, f], axis=1).min() < 1e-9
    with pytest.raises(ValueError, match="joint_pos must be"):
        FS.render_filmstrip(rp, rq, jp[:, :6], "aliengo", tmp_path / "bad.png", method="stick")
    with pytest.raises(ValueError, match="method"):
        FS.render_filmstrip(rp, rq, jp, "aliengo", tmp_path / "bad.png", method="blender")


def test_auto_falls_back_to_stick_when_mujoco_cannot_render(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("MuJoCo offscreen rendering is not available: test")

    monkeypatch.setattr(FS, "render_mujoco_images", broken)
    rp, rq, jp = motion(10)
    res = FS.render_filmstrip(rp, rq, jp, "aliengo", tmp_path / "auto.png", num_panels=3)
    assert res.method == "stick" and "not available" in res.fallback_reason
    assert_png(res.path, min_w=600)
    with pytest.raises(RuntimeError, match="not available"):
        FS.render_filmstrip(rp, rq, jp, "aliengo", tmp_path / "mj.png", method="mujoco")
    assert not (tmp_path / "mj.png").exists()


def test_mujoco_worker_reports_a_bad_backend():
    rp, rq, jp = motion(1)
    with pytest.raises(RuntimeError, match="MUJOCO_GL=nonsense"):
        FS.render_mujoco_images(rp, rq, jp, "aliengo", 32, 24, backends=("nonsense",))


def test_mujoco_filmstrip_when_rendering_works(tmp_path, monkeypatch, mujoco_render_backend):
    backend = mujoco_render_backend
    if backend is None:  # outside CI only: with CI=true the fixture fails instead
        pytest.skip("no OpenGL backend for MuJoCo offscreen rendering here (tried MUJOCO_GL=egl, osmesa; "
                    "install libegl-mesa0 or libosmesa6)")
    rendered = []
    real_worker = FS._run_worker

    def spy(*args, **kwargs):  # keep the images the child process sent back
        rendered.append(real_worker(*args, **kwargs))
        return rendered[-1]

    monkeypatch.setattr(FS, "_run_worker", spy)
    rp, rq, jp = motion(20)
    res = FS.render_filmstrip(rp, rq, jp, "aliengo", tmp_path / "mj.png", num_panels=3, method="mujoco",
                              width=96, height=72)
    assert (res.method, res.backend, res.fallback_reason) == ("mujoco", backend, None)
    (images,) = rendered
    assert images.shape == (3, 72, 96, 3) and images.dtype == np.uint8
    assert images.std() > 5 and not np.array_equal(images[0], images[1])  # the calves moved
    assert_png(res.path, min_w=600)


def test_filmstrip_from_rollout_stops_at_the_fall(rollout, tmp_path):
    res = FS.filmstrip_from_rollout(rollout, tmp_path / "roll.png", episode=1, num_panels=4, method="stick")
    assert res.frame_indices[-1] == FALL_STEP - 1
    assert_png(res.path, min_w=800)


def test_speed_tracking_one_panel_per_gait_one_line_per_arm(tmp_path):
    rows = [{"gait": g, "arm": a, "seed": 0, "simulator": "mujoco", "command_vx": c, "mean_vx": c * k}
            for g in ("trotting", "gallop") for a, k in (("mocap", 0.5), ("generated", 1.0)) for c in (0.5, 1.0, 1.5)]
    rows.append({"gait": "pacing", "arm": "mocap", "seed": 0, "simulator": "pybullet", "command_vx": 1.0,
                 "mean_vx": 0.3})
    fig = F.figure_speed_tracking(rows, "mujoco", tolerance=0.15)
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == ["gallop", "trotting"]  # the vocabulary's gait order
    lines = {ln.get_label(): ln for ln in axes[1].get_lines()}
    assert list(lines["generated"].get_ydata()) == [0.5, 1.0, 1.5]
    assert list(lines["mocap"].get_ydata()) == [0.25, 0.5, 0.75]
    assert F.plot_speed_tracking(rows, tmp_path / "s.png", "pybullet").stat().st_size > 1000
    with pytest.raises(ValueError, match="no tracking rows"):
        F.figure_speed_tracking(rows, "isaac")
