"""User API of the generator: in-between clips, inputs, joint limits, data sets (tiny trained model)."""

import json
import math

import pytest
import torch

from quadgen.data.formats import read_clip
from quadgen.stages.generate import (
    clip_state,
    displaced_targets,
    generate_dataset,
    inbetween,
    joint_limit_report,
    load_generator,
)
from quadgen.metrics.inbetween import split_windows as windows_of
from quadgen.models import state as st
from quadgen.models.sampler import target_correction
from quadgen.robots.spec import get_robot
from quadgen.utils import rotations as rot


@pytest.fixture(scope="module")
def dataset(a1_dataset):
    return a1_dataset


@pytest.fixture(scope="module")
def gen(tiny_generator):
    # the session's tiny generator (tests/conftest.py), whichever module asks first
    out, _ = tiny_generator
    return load_generator(out)


def test_inbetween_from_clip_frames(gen, dataset):
    a = dataset.segments_for("trotting", "train")[0].clip
    b = dataset.segments_for("pacing", "test")[0].clip
    clips = inbetween((a, 5), (b, 20), "trotting", 12, generator=gen)
    assert len(clips) == 1
    c = clips[0]
    assert c.num_frames == 13 and c.robot == "a1" and c.fps == 30.0
    assert bool(c.synthetic.all())
    torch.testing.assert_close(c.root_pos[0], a.root_pos[5])
    torch.testing.assert_close(c.joint_pos[0], a.joint_pos[5])
    torch.testing.assert_close(rot.canonical(c.root_quat[0]), rot.canonical(a.root_quat[5]), atol=1e-9, rtol=0)
    assert c.meta["style"] == "trotting" and c.meta["n_frames"] == 12
    assert c.meta["start"] == {"kind": "clip", "clip": a.name, "source": a.source, "frame": 5}
    assert c.meta["target"]["frame"] == 20 and c.meta["generator"] == str(gen.path)
    assert {"values", "frames", "frame_rate", "clamped"} <= set(c.meta["joint_limits"])


def _ratios(gen, dataset, context: int, n: int = 10):
    err, dist = [], []
    for gait in dataset.gaits:
        w = windows_of(dataset, gait, context + n, "test", stride=2)
        if not len(w):
            continue
        ctx = w[:, :context] if context > 1 else None
        clips = inbetween(list(w[:, context - 1]), w[:, -1], gait, n, gen, context=ctx)
        last = torch.stack([c.root_pos[-1] for c in clips])
        err.append((last - w[:, -1, :3]).norm(dim=-1))
        dist.append((w[:, context - 1, :3] - w[:, -1, :3]).norm(dim=-1))
        assert all(c.num_frames == n + 1 for c in clips)
        torch.testing.assert_close(torch.stack([c.root_pos[0] for c in clips]), w[:, context - 1, :3])
    err, dist = torch.cat(err), torch.cat(dist)
    return float(err.sum() / dist.sum()), float(err.mean()), float(dist.mean())


def test_inbetween_ends_on_the_target_by_construction(gen, dataset):
    """Context of 3 frames (PAE phases) and start-frame-only (phase predictor), 10-frame transitions on
    the test split. The ratio is the last-frame root error over the start-target distance (hold-last
    scores 1). The sampler's linear target correction spreads the last frame's miss over the transition,
    so the last frame IS the target (measured ~1e-7, float32), trained or not: a check of the correction
    on both phase paths, not of learning (tests/learning/test_inbetween_learning.py has that)."""
    ratio_ctx, err_ctx, dist = _ratios(gen, dataset, 3)
    ratio_pred, err_pred, _ = _ratios(gen, dataset, 1)
    print(f"test split: last-frame root error {err_ctx:.2e} m (context) / {err_pred:.2e} m (predictor) "
          f"for a mean start-target distance of {dist:.3f} m")
    assert gen.sampler.cfg.target_correction == "linear"
    assert ratio_ctx < 1e-5 and ratio_pred < 1e-5, (ratio_ctx, ratio_pred)


def test_fused_rollout_matches_the_modules(gen, dataset):
    w = windows_of(dataset, "gallop", 13, "train", stride=3)[:16].float()
    ctx, target = w[:, :3], w[:, -1]
    phase = gen.context_phases(ctx)
    style = gen.style_indices(["gallop", None] * 8, 16)
    with torch.inference_mode():
        fused = gen._rollout(ctx, phase, target, 10, style, 0.0, None)
        ref = gen.reference_rollout(ctx, phase, target, 10, style)
        roll = gen.sampler.rollout(gen.cmoe, ctx, phase, target, 10, style=style)
    # the sampler's rollout and the generator's both apply the target correction the sampler trained with
    ref = target_correction(ref, target, gen.sampler.cfg.target_correction)
    torch.testing.assert_close(ref, roll.states, rtol=0, atol=0)
    torch.testing.assert_close(fused, ref, rtol=1e-4, atol=1e-4)


def test_input_forms(gen, dataset):
    a = dataset.segments_for("gallop", "train")[0].clip
    s = clip_state(a, 10)
    targets = torch.stack([clip_state(a, 20), clip_state(a, 22), clip_state(a, 24)])
    clips = inbetween(s, targets, ["gallop", "tripod", None], 5, gen)  # one start broadcast over 3 targets
    assert len(clips) == 3 and all(c.num_frames == 6 for c in clips)
    assert [c.meta["style"] for c in clips] == ["gallop", "tripod", None]
    clips = inbetween([(a, 12), (a, 14)], [targets[0], targets[1]], "gallop", 5, gen, context=4)
    assert [c.meta["context_frames"] for c in clips] == [4, 4]
    torch.testing.assert_close(clips[1].joint_pos[0], a.joint_pos[14])
    with pytest.raises(ValueError, match="rows for a batch"):
        inbetween(targets[:2], targets, "gallop", 5, gen)
    with pytest.raises(ValueError, match="needs the starts"):
        inbetween(s, targets[0], "gallop", 5, gen, context=3)
    with pytest.raises(ValueError, match="unknown style"):
        inbetween(s, targets[0], "moonwalk", 5, gen)
    with pytest.raises(TypeError, match="expected"):
        inbetween("start", targets[0], "gallop", 5, gen)


def test_joint_limits_are_reported_and_clamped_only_on_request(gen, dataset, monkeypatch):
    spec = get_robot("a1")
    a = dataset.segments_for("trotting", "train")[0].clip
    real = gen.generate

    def over_the_limit(*args, **kwargs):
        out = real(*args, **kwargs).clone()
        out[:, 1:3, 9 + 11] = float(spec.upper[11]) + 0.5  # RL calf past its limit in clip frames 2 and 3
        return out

    monkeypatch.setattr(gen, "generate", over_the_limit)
    c = inbetween((a, 3), (a, 15), "trotting", 6, gen)[0]
    rep = c.meta["joint_limits"]
    assert rep["frames"] == 2 and rep["values"] == 2 and not rep["clamped"]
    assert rep["max_excess_rad"] == pytest.approx(0.5, abs=1e-5)
    assert float(c.joint_pos[2, 11]) > float(spec.upper[11])
    c = inbetween((a, 3), (a, 15), "trotting", 6, gen, clamp_joint_limits=True)[0]
    assert c.meta["joint_limits"]["clamped"] and c.meta["joint_limits"]["frames"] == 2
    assert float(c.joint_pos[1:, 11].max()) <= float(spec.upper[11]) + 1e-9
    r = joint_limit_report(torch.zeros(3, 4, 12, dtype=torch.float64), spec.lower, spec.upper)
    assert float(spec.upper[2]) < 0.0  # A1 calves bend one way only: q = 0 is outside, hips/thighs are not
    assert r["frames"] == 12 and r["values"] == 48 and r["frame_rate"] == 1.0


def test_displaced_targets():
    spec = get_robot("a1")
    start = st.pack_state(torch.tensor([[1.0, 2.0, 0.3]], dtype=torch.float64),
                          rot.yaw_quaternion(torch.tensor([0.0], dtype=torch.float64)),
                          spec.default_joint_pos.unsqueeze(0))
    pose_q = rot.multiply(rot.yaw_quaternion(torch.tensor([2.0], dtype=torch.float64)),
                          rot.from_euler_xyz(torch.tensor([0.1], dtype=torch.float64), torch.tensor([0.0], dtype=torch.float64),
                                             torch.tensor([0.0], dtype=torch.float64)))
    pose = st.pack_state(torch.tensor([[5.0, -3.0, 0.28]], dtype=torch.float64), pose_q,
                         spec.default_joint_pos.unsqueeze(0) + 0.1)
    one = torch.tensor([1.5], dtype=torch.float64)
    t = displaced_targets(start, pose, one, torch.zeros(1, dtype=torch.float64), 30, 30.0)
    torch.testing.assert_close(t[0, :3], torch.tensor([2.5, 2.0, 0.28], dtype=torch.float64))
    torch.testing.assert_close(t[0, 9:], pose[0, 9:])
    h = torch.tensor([math.pi / 2], dtype=torch.float64)
    t = displaced_targets(start, pose, one, h, 30, 30.0)
    chord = 1.5 * math.sin(math.pi / 4) / (math.pi / 4)
    torch.testing.assert_close(t[0, :2], torch.tensor([1 + chord * math.cos(math.pi / 4), 2 + chord * math.sin(math.pi / 4)],
                                                      dtype=torch.float64))
    assert float(st.heading_of(t)[0]) == pytest.approx(math.pi / 2)
    # the pose's tilt relative to its own heading is kept
    torch.testing.assert_close(st.relative_state(t, t)[0, 2:9], st.relative_state(pose, pose)[0, 2:9])


def test_generate_dataset(gen, dataset, tmp_path):
    out = tmp_path / "gen"
    manifest_path = generate_dataset(gen, dataset, 2, out, n_frames=(6, 8), seed=3,
                                     velocity_ranges={"gallop": (2.0, 3.0)})
    manifest = json.loads(manifest_path.read_text())
    assert manifest["totals"]["clips"] == 8
    files = sorted(out.glob("*/*.json"))
    assert len(files) == 8
    assert manifest["gaits"]["gallop"]["velocity_range_mps"] == [2.0, 3.0]
    for g in dataset.gaits:
        e = manifest["gaits"][g]
        assert e["clips"] == 2 and 0.0 <= e["joint_limit_violation_rate"] <= 1.0
        assert e["frames"] == sum(read_clip(f).num_frames for f in files if f.parent.name == g)
    c = read_clip(files[0])
    assert c.robot == "a1" and 7 <= c.num_frames <= 9 and bool(c.synthetic.all())
    # same seed, same data set
    again = generate_dataset(gen, dataset, 2, tmp_path / "gen2", n_frames=(6, 8), seed=3,
                             velocity_ranges={"gallop": (2.0, 3.0)})
    assert json.loads(again.read_text())["gaits"] == manifest["gaits"]


def test_load_generator_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="generator.json"):
        load_generator(tmp_path)
    (tmp_path / "generator.json").write_text("{\"format\": \"other\"}")
    with pytest.raises(ValueError, match="format"):
        load_generator(tmp_path)


def test_foot_lock_at_generation_moves_only_the_legs(gen, dataset):
    """``foot_lock`` runs after the rollout: the same trunk, the same last frame, the legs of
    :func:`lock_feet` applied to the raw output, and nothing changes when it is off."""
    from quadgen.models.foot_lock import FootLockConfig, lock_feet

    w = windows_of(dataset, "trotting", 10 + 20 + 1, "test", 5)[:8]
    ctx, target = w[:, :10], w[:, -1]
    raw = gen.generate(ctx, target, 20, "trotting")
    off = gen.generate(ctx, target, 20, "trotting", foot_lock=FootLockConfig(enabled=False))
    cfg = FootLockConfig(enabled=True)
    locked = gen.generate(ctx, target, 20, "trotting", foot_lock=cfg)
    assert torch.equal(raw, off)
    assert torch.equal(locked[..., :st.JOINTS.start], raw[..., :st.JOINTS.start])
    assert torch.equal(locked[:, -1], raw[:, -1])
    assert torch.allclose(locked, lock_feet(raw, ctx[:, -1].float(), gen.robot, cfg), atol=1e-6)
