"""RSMT baseline: keypoint-velocity PAE input, profiles with our budget, tiny training, loading, inference."""

import json
import math
from pathlib import Path

import pytest
import torch

from quadgen.stages.config import TRAINING_PROFILES, generator_profile, rsmt_profile
from quadgen.baselines import rsmt as R
from quadgen.baselines.rsmt_keypoints import keypoint_velocity_source
from quadgen.data.dataset_build import build_dataset
from quadgen.data.formats import read_clip
from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, evaluate_inbetween, split_windows
from quadgen.models import state as st
from quadgen.models.pae import PeriodicAutoencoder
from quadgen.robots.spec import get_kinematics
from quadgen.training import generator as G
from quadgen.training.sequences import PAEWindows, SegmentFrames
from quadgen.training.trainer import CheckpointError
from quadgen.utils import rotations as rot


def a1_dataset(mocap_dir: Path):
    clips = [read_clip(p) for p in sorted((mocap_dir / "amp_a1").glob("*.txt")) if "LICENSE" not in p.name]
    return build_dataset(clips)


@pytest.fixture(scope="module")
def dataset(mocap_dir):
    return a1_dataset(mocap_dir)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, dataset):
    out = tmp_path_factory.mktemp("rsmt_tiny")
    records: list = []
    path = R.train_rsmt(dataset, rsmt_profile("tiny"), out, on_metrics=lambda s, r: records.append((s, r)))
    return out, path, records


# ----------------------------------------------------------------------------- PAE input
def test_keypoint_velocity_is_root_frame_link_velocity(dataset):
    kin = get_kinematics("a1")
    L = kin.num_links
    seg = max(dataset.segments_for("trotting", "train"), key=lambda s: s.num_frames).clip
    states = st.pack_state(seg.root_pos, seg.root_quat, seg.joint_pos)[:40]
    T = states.shape[0]
    assert T >= 20
    dt = 1.0 / dataset.fps
    kv = R.keypoint_velocity(states, kin, dt)
    assert kv.shape == (T, 3 * L)
    # the trunk is the root: its keypoint never moves in the root frame
    assert torch.all(kv[:, 0:3] == 0)
    # foot channels = central differences of the toes in the body frame
    feet = kin.foot_positions_base(states[:, st.JOINTS])  # (T, 4, 3)
    fr = kin.link_names.index(kin.foot_links[0])
    expect = (feet[2:, 0] - feet[:-2, 0]) / (2 * dt)
    torch.testing.assert_close(kv[1:-1, 3 * fr:3 * fr + 3], expect, rtol=1e-6, atol=1e-9)
    # root motion alone (translation + yaw) gives zero velocities: the root frame
    moved = states.clone()
    moved[:, st.JOINTS] = states[0, st.JOINTS]
    moved[:, 0] += torch.linspace(0, 2, T, dtype=moved.dtype)
    q = rot.yaw_quaternion(torch.linspace(0, 1.5, T, dtype=moved.dtype))
    moved[:, st.ROOT_ROT6D] = rot.quat_to_6d(q)
    assert torch.allclose(R.keypoint_velocity(moved, kin, dt), torch.zeros(T, 3 * L, dtype=moved.dtype), atol=1e-12)


def test_pae_input_shape_is_keypoint_channels(dataset):
    cfg = R.rsmt_for_robot(rsmt_profile("tiny"), "a1").resolved(dataset.fps)
    kin = get_kinematics("a1")
    assert cfg.pae.input_channels == 3 * kin.num_links == 66
    assert cfg.pae.phase_channels == 10 and cfg.cmoe.phase_dim == 20 and cfg.sampler.phase_channels == 10
    f = SegmentFrames(dataset, "train")
    kv = R.frames_keypoint_velocity(f, kin)
    assert kv.shape == (f.num_frames, 66)
    win = PAEWindows(keypoint_velocity_source(f, kv), cfg.pae.window).batch(torch.Generator().manual_seed(0), 8)["windows"]
    assert win.shape == (8, 66, 61)
    pae = PeriodicAutoencoder(cfg.pae)
    pae.input_norm.fit(kv)
    out = pae(win)
    assert out.reconstruction.shape == (8, 66, 61) and out.latent.shape == (8, 10, 61)
    assert pae.phase_manifold(win).phase.shape == (8, 20)
    with pytest.raises(ValueError, match="channels"):
        R.rsmt_for_robot(rsmt_profile("tiny", overrides={"pae": {"input_channels": 12}}), "a1")


def test_profiles_have_our_budget_and_rsmt_recipe():
    for name in TRAINING_PROFILES:
        r, g = rsmt_profile(name), generator_profile(name)
        for net in R.NETWORKS:
            rt, gt = getattr(r, f"{net}_train"), getattr(g, f"{net}_train")
            assert (rt.steps, rt.batch_size, rt.lr, rt.schedule, rt.seed) == (gt.steps, gt.batch_size, gt.lr, gt.schedule, gt.seed)
        assert r.budget() == {n: {"steps": getattr(g, f"{n}_train").steps,
                                  "batch_size": getattr(g, f"{n}_train").batch_size} for n in R.NETWORKS}
        assert r.pae.phase_channels == 10 and tuple(r.sampler.style_names) == ()
        assert "joint_limit" not in r.cmoe_loss_weights and "joint_limit" not in r.sampler_loss_weights
        assert r.cmoe_loss_weights == {"pos": 1.0, "rot": 1.0, "kl": 0.001, "foot": 0.1}
        assert R.RSMTConfig.from_dict(r.to_dict()).to_dict() == r.to_dict()
    for name in TRAINING_PROFILES:  # RSMT trains the transition range ours trains (issue 23)
        s, gs = rsmt_profile(name).sequences, generator_profile(name).sequences
        assert (s.context_frames, s.transition_min, s.transition_max) == \
            (gs.context_frames, gs.transition_min, gs.transition_max), name
    # a generator override of the budget follows into RSMT's profile
    r = rsmt_profile("smoke", generator_overrides={"cmoe_train": {"steps": 7}}, overrides={"sampler_train": {"batch_size": 8}})
    assert r.cmoe_train.steps == 7 and r.sampler_train.batch_size == 8
    with pytest.raises(ValueError, match="unknown RSMT profile"):
        rsmt_profile("huge")


# ----------------------------------------------------------------------------- training
def test_train_tiny_rsmt_losses_finite_no_joint_limit(trained):
    out, path, records = trained
    doc = json.loads(path.read_text())
    assert doc["format"] == R.RSMT_FORMAT and doc["robot"] == "a1" and set(doc["networks"]) == set(R.NETWORKS)
    assert doc["pae_input"]["channels"] == 66 and doc["phase_channels"] == 10 and doc["style_conditioning"] is None
    assert doc["budget"] == rsmt_profile("tiny").budget()
    for net in R.NETWORKS:
        hist = G.model_info(out / net / "model.pt")["loss_history"]
        losses = torch.tensor([l for _, l in hist])
        assert len(hist) >= 5 and bool(torch.isfinite(losses).all()), net
    keys = {k for _, rec in records for k in rec}
    assert {"cmoe/pos", "cmoe/rot", "cmoe/kl", "cmoe/foot"} <= keys
    assert {"sampler/pos", "sampler/rot", "sampler/last_frame_pos", "sampler/last_frame_rot", "sampler/phase",
            "sampler/amplitude", "sampler/frequency", "sampler/foot"} <= keys
    assert not any("joint_limit" in k or k.endswith("/ori") or k.endswith("/root_pos") for k in keys)
    assert all(torch.isfinite(torch.tensor(v)) for _, rec in records for v in rec.values())


def test_finished_rsmt_is_not_retrained_and_changed_config_refused(trained, dataset):
    out, _, _ = trained
    mtimes = {n: (out / n / "model.pt").stat().st_mtime_ns for n in R.NETWORKS}
    records: list = []
    R.train_rsmt(dataset, rsmt_profile("tiny"), out, on_metrics=lambda s, r: records.append(s))
    assert records == [] and mtimes == {n: (out / n / "model.pt").stat().st_mtime_ns for n in R.NETWORKS}
    with pytest.raises(CheckpointError, match="different"):
        R.train_rsmt_cmoe(dataset, rsmt_profile("tiny", overrides={"cmoe_loss_weights": {"kl": 0.01}}), out)


# ----------------------------------------------------------------------------- inference
def test_load_as_model_generates_from_context(trained, dataset):
    out, _, _ = trained
    model = R.load_rsmt(out)
    assert model.sampler.num_styles == 0 and model.context_frames == 3
    w = split_windows(dataset, "pacing", 3 + 7, "test", stride=5)[:5].float()
    fn = model.as_model()
    pred = fn(w[:, :3], w[:, -1], 7, "pacing")
    assert pred.shape == (w.shape[0], 7, 21) and bool(torch.isfinite(pred).all())
    # the gait is ignored (no style input); the fused rollout is the sampler's own rollout
    torch.testing.assert_close(fn(w[:, :3], w[:, -1], 7, "gallop"), pred)
    model.fast = False
    torch.testing.assert_close(model.generate(w[:, :3], w[:, -1], 7), pred, rtol=1e-4, atol=1e-5)
    # the phase comes from the PAE on the context frames only
    ph = model.context_phases(w[:, :3])
    assert ph.shape == (w.shape[0], 3, 20)
    with pytest.raises(ValueError, match="context"):
        model.generate(w[:, :1], w[:, -1], 7)
    rows = evaluate_inbetween(fn, dataset, InbetweenBenchmarkConfig(lengths=(7,), context_frames=3, max_sequences=8,
                                                                    include_synthetic=True))  # A1: synthetic tripods
    assert len(rows) == 4 and all(r["sequences"] > 0 and math.isfinite(r["l2_pos_last"]) for r in rows)


def test_rsmt_with_the_target_correction_ends_on_the_target_on_both_rollout_paths(trained, dataset):
    """Table I's rsmt_corrected arm: with ``sampler.target_correction: linear`` RSMT's last frame is the target, on
    the fused fast path as on the sampler's own rollout (the fused loop is the raw rollout; the correction is applied
    after it, as ``Sampler.rollout`` applies it in training); with ``none`` (RSMT's own) it is not."""
    out, _, _ = trained
    model = R.load_rsmt(out)
    w = split_windows(dataset, "pacing", 3 + 7, "test", stride=5)[:5].float()
    raw = model.generate(w[:, :3], w[:, -1], 7)
    assert float((raw[:, -1] - w[:, -1]).abs().max()) > 1e-3  # the trained raw rollout misses the target
    model.sampler.cfg.target_correction = "linear"
    fast = model.generate(w[:, :3], w[:, -1], 7)
    torch.testing.assert_close(fast[:, -1], w[:, -1], rtol=0, atol=1e-5)
    model.fast = False
    torch.testing.assert_close(model.generate(w[:, :3], w[:, -1], 7), fast, rtol=1e-4, atol=1e-5)
