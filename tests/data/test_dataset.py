"""Split, augmentation, dataset windows, manifest, save/load and gait diagrams."""

from __future__ import annotations

import json
import random

import pytest
import torch

from quadgen.data.augment import TripodAugmentConfig
from quadgen.data.clip import MotionClip
from quadgen.data.dataset import DatasetConfig, GaitDataset
from quadgen.data.dataset_build import build_dataset
from quadgen.data.gait import DATASET_GAITS, clip_contacts, ideal_clip
from quadgen.data.gait_diagram import plot_gait_diagram, plot_gait_diagrams
from quadgen.data.split import (
    TEST,
    TRAIN,
    VAL,
    LabelledRange,
    SplitConfig,
    min_train_test_gap,
    plan_split,
    split_range,
    split_range_with_validation,
)


# ------------------------------------------------------------------- split
def _ranges() -> list[LabelledRange]:
    out = [LabelledRange("long_trot", 0, 600, "trot"), LabelledRange("long_trot", 600, 900, "pace"),
           LabelledRange("long_trot", 900, 960, "trot")]
    out += [LabelledRange(f"short{i}", 0, 40 + 7 * i, lab) for i, lab in enumerate(["gallop"] * 5 + ["tripod"])]
    return out


def test_split_rule_long_segment():
    cfg = SplitConfig(test_fraction=0.15, window_frames=61)
    train_end, test_start = split_range(600, cfg)
    assert 600 - test_start == 90 and test_start - train_end == 61
    assert split_range(2 * 61 + 60, cfg) is None  # too short to cut


def test_split_deterministic_no_overlap_every_gait_tested():
    cfg = SplitConfig(test_fraction=0.15, window_frames=61)
    ranges = _ranges()
    parts = plan_split(ranges, cfg)
    shuffled = ranges[:]
    random.Random(3).shuffle(shuffled)
    assert plan_split(shuffled, cfg) == parts
    gap = min_train_test_gap(parts)
    assert gap is not None and gap >= cfg.guard
    # no frame in two parts
    for origin in {p.origin for p in parts}:
        mask = torch.zeros(1000, dtype=torch.int64)
        for p in parts:
            if p.origin == origin:
                mask[p.start:p.end] += 1
        assert int(mask.max()) <= 1
    for label in {r.label for r in ranges}:
        assert any(p.split == TEST for p in parts if p.label == label), label
    # gallop has five short segments: some stay in train
    assert any(p.split == TRAIN for p in parts if p.label == "gallop")
    # a short segment is never cut
    for p in parts:
        if p.origin.startswith("short"):
            assert p.start == 0


def test_validation_zero_is_the_two_way_split():
    ranges = _ranges()
    two_way = plan_split(ranges, SplitConfig(test_fraction=0.15, window_frames=61))
    assert plan_split(ranges, SplitConfig(test_fraction=0.15, window_frames=61, validation_fraction=0.0)) == two_way
    assert {p.split for p in two_way} == {TRAIN, TEST}


def test_validation_split_is_carved_from_training_with_guards():
    cfg = SplitConfig(test_fraction=0.15, window_frames=61, validation_fraction=0.15)
    # a long segment: train | G | val | G | test, with the test tail exactly as in the two-way split
    train_end, val_start, val_end, test_start = split_range_with_validation(600, cfg)
    assert (train_end, val_start, val_end, test_start) == (298, 359, 449, 510)  # 90 val, 90 test, two 61-frame guards
    assert split_range(600, cfg)[1] == test_start
    assert split_range_with_validation(3 * 61 + 2 * 61 - 1, cfg) is None  # too short for three parts
    ranges = _ranges()
    parts = plan_split(ranges, cfg)
    two_way = plan_split(ranges, SplitConfig(test_fraction=0.15, window_frames=61))
    # the test split does not move; validation frames only ever come out of the two-way train side
    assert [p for p in parts if p.split == TEST] == [p for p in two_way if p.split == TEST]
    def frames(ps, split):
        return {(p.origin, f) for p in ps if p.split == split for f in range(p.start, p.end)}

    val, train3 = frames(parts, VAL), frames(parts, TRAIN)
    assert val and not val & frames(two_way, TEST) and not val & train3
    assert train3 < frames(two_way, TRAIN)  # training only loses frames (to validation and its guard)
    for held_out in (TEST, VAL):
        gap = min_train_test_gap(parts, held_out)
        assert gap is not None and gap >= cfg.guard, held_out


@pytest.mark.parametrize("bad", [{"validation_fraction": -0.1}, {"validation_fraction": 0.9},
                                 {"test_fraction": 0.0}, {"test_fraction": 1.5}])
def test_split_fractions_are_range_checked(bad):
    with pytest.raises(ValueError, match="split\\."):
        SplitConfig(**bad)


# ------------------------------------------------------------ augmentation
@pytest.fixture(scope="module")
def trot_clip() -> MotionClip:
    return ideal_clip("aliengo", "trot", 150, 30.0, name="ideal_trot", source="synthetic/ideal_trot")


# ----------------------------------------------------------------- dataset
@pytest.fixture(scope="module")
def dataset() -> GaitDataset:
    clips = [
        ideal_clip("aliengo", "trot", 300, 30.0, name="trot_a", source="synthetic_a/trot_a"),
        ideal_clip("aliengo", "pace", 240, 30.0, name="pace_a", source="synthetic_a/pace_a"),
        ideal_clip("aliengo", "gallop", 240, 30.0, speed=2.5, stride_hz=2.5, name="gallop_a", source="synthetic_b/gallop_a"),
        ideal_clip("aliengo", "tripod", 90, 30.0, name="tripod_a", source="synthetic_b/tripod_a"),
        ideal_clip("aliengo", "walk", 200, 30.0, name="walk_a", source="synthetic_b/walk_a"),
        ideal_clip("aliengo", "stand", 60, 30.0, name="stand_a", source="synthetic_b/stand_a"),
    ]
    cfg = DatasetConfig(split=SplitConfig(window_frames=31))
    return build_dataset(clips, cfg)


def test_dataset_gaits_and_splits(dataset):
    for g in DATASET_GAITS:
        assert dataset.segments_for(g, TEST), g
        assert dataset.segments_for(g, TRAIN), g
    for s in dataset.segments:
        assert s.clip.fps == 30.0 and s.clip.robot == "aliengo"
    syn = [s for s in dataset.segments if s.synthetic_frames]
    assert syn and all(s.gait == "tripod" for s in syn)
    assert all(bool(s.clip.synthetic.all()) for s in syn)
    # no time overlap between the splits of one origin, guard respected
    by_origin: dict[str, dict[str, torch.Tensor]] = {}
    for s in dataset.segments:
        m = by_origin.setdefault(s.origin, {TRAIN: torch.zeros(400, dtype=torch.bool), TEST: torch.zeros(400, dtype=torch.bool)})
        m[s.split][s.start:s.end] = True
    guard = dataset.config.split.guard
    for origin, m in by_origin.items():
        tr, te = m[TRAIN].nonzero().view(-1), m[TEST].nonzero().view(-1)
        if len(tr) and len(te):
            assert int((tr[:, None] - te[None, :]).abs().min()) > guard, origin


def test_dataset_is_deterministic(dataset):
    clips = [ideal_clip("aliengo", "trot", 300, 30.0, name="trot_a", source="synthetic_a/trot_a"),
             ideal_clip("aliengo", "pace", 240, 30.0, name="pace_a", source="synthetic_a/pace_a"),
             ideal_clip("aliengo", "gallop", 240, 30.0, speed=2.5, stride_hz=2.5, name="gallop_a", source="synthetic_b/gallop_a"),
             ideal_clip("aliengo", "tripod", 90, 30.0, name="tripod_a", source="synthetic_b/tripod_a"),
             ideal_clip("aliengo", "walk", 200, 30.0, name="walk_a", source="synthetic_b/walk_a"),
             ideal_clip("aliengo", "stand", 60, 30.0, name="stand_a", source="synthetic_b/stand_a")]
    again = build_dataset(clips[::-1], DatasetConfig(split=SplitConfig(window_frames=31)))
    assert again.content_hash() == dataset.content_hash()


def test_windows_shapes(dataset):
    L, stride = 31, 4
    w = dataset.windows("trotting", TRAIN, L, stride)
    segs = [s for s in dataset.segments_for("trotting", TRAIN) if s.num_frames >= L]
    n = sum((s.num_frames - L) // stride + 1 for s in segs)
    assert n > 0
    assert w["root_pos"].shape == (n, L, 3) and w["root_quat"].shape == (n, L, 4)
    assert w["joint_pos"].shape == (n, L, 12) and w["joint_vel"].shape == (n, L, 12)
    assert w["synthetic"].shape == (n, L)
    for key in ("gait", "segment", "source", "start"):
        assert w[key].shape == (n,) and w[key].dtype == torch.long
    assert set(w["gait"].tolist()) == {dataset.gaits.index("trotting")}
    # window k of a segment is frames [start, start + L) of it
    i = 1
    seg = dataset.segments[int(w["segment"][i])]
    st = int(w["start"][i])
    assert torch.equal(w["joint_pos"][i], seg.clip.joint_pos[st:st + L])
    assert torch.equal(w["joint_vel"][i], seg.clip.joint_vel[st:st + L])
    everything = dataset.windows(None, TRAIN, L, stride)
    assert set(everything["gait"].tolist()) == set(range(4))
    empty = dataset.windows("gallop", TEST, 10_000, 1)
    assert empty["joint_pos"].shape == (0, 10_000, 12)


def test_manifest_adds_up(dataset):
    m = dataset.manifest()
    json.dumps(m, allow_nan=False)
    total = syn_total = 0
    for g in DATASET_GAITS:
        for sp in (TRAIN, TEST):
            e = m["gaits"][g][sp]
            assert e["frames"] == e["real"]["frames"] + e["synthetic"]["frames"]
            assert e["real"]["frames"] == sum(v["frames"] for v in e["real"]["by_source"].values())
            assert e["synthetic"]["frames"] == sum(v["frames"] for v in e["synthetic"]["by_source"].values())
            assert e["seconds"] == pytest.approx(e["frames"] / dataset.fps, abs=1e-5)
            total += e["frames"]
            syn_total += e["synthetic"]["frames"]
        sp = m["gaits"][g]["speed"]
        assert sp["forward_mps"]["min"] <= sp["forward_mps"]["median"] <= sp["forward_mps"]["max"]
    assert total == dataset.num_frames == m["totals"]["frames"]
    assert syn_total == sum(int(s.clip.synthetic.sum()) for s in dataset.segments) == m["totals"]["synthetic"]["frames"]
    assert m["gaits"]["tripod"]["train"]["synthetic"]["frames"] > 0
    assert m["gaits"]["gallop"]["speed"]["forward_mps"]["median"] == pytest.approx(2.5, abs=0.1)
    assert m["robot"] == "aliengo" and m["fps"] == 30.0 and len(m["content_hash"]) == 64
    assert set(m["sources"]) == {"synthetic_a", "synthetic_b", "synthetic"}  # synthetic/tripod_wave


def test_save_load_roundtrip(dataset, tmp_path):
    out = dataset.save(tmp_path / "ds")
    assert (out / "index.json").exists() and (out / "manifest.json").exists()
    assert json.loads((out / "manifest.json").read_text()) == json.loads(json.dumps(dataset.manifest()))
    back = GaitDataset.load(out)
    assert back.content_hash() == dataset.content_hash()
    assert len(back.segments) == len(dataset.segments)
    assert back.manifest() == dataset.manifest()
    a, b = dataset.windows("tripod", TRAIN, 31, 5), back.windows("tripod", TRAIN, 31, 5)
    assert all(torch.equal(a[k], b[k]) for k in a)
    # saving again replaces the folder as a whole
    dataset.save(out)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def test_augmentation_switch():
    clips = [ideal_clip("aliengo", "trot", 200, 30.0, name="t"), ideal_clip("aliengo", "walk", 200, 30.0, name="w")]
    on = build_dataset(clips, DatasetConfig(split=SplitConfig(window_frames=31)))
    off = build_dataset(clips, DatasetConfig(split=SplitConfig(window_frames=31),
                                             augment=TripodAugmentConfig(enabled=False)))
    assert on.segments_for("tripod") and not off.segments_for("tripod")
    assert all(s.synthetic_frames == 0 for s in off.segments)


def test_gait_diagram(tmp_path, trot_clip, dataset):
    path = plot_gait_diagram(trot_clip, clip_contacts(trot_clip), tmp_path / "trot.png", title="trot")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    figs = plot_gait_diagrams(dataset, tmp_path / "figs")
    assert set(figs) == set(DATASET_GAITS) and all(p.exists() for p in figs.values())


def test_real_a1_dataset(mocap_dir):
    from quadgen.data.formats import read_clip

    clips = [read_clip(p) for p in sorted((mocap_dir / "amp_a1").glob("*.txt")) if not p.name.startswith("LICENSE")]
    ds = build_dataset(clips)
    m = ds.manifest()
    for g in DATASET_GAITS:
        assert m["gaits"][g]["test"]["frames"] > 0, g
        assert m["gaits"][g]["train"]["frames"] > 0, g
    assert m["gaits"]["trotting"]["train"]["real"]["by_source"].keys() == {"amp_a1"}
    assert m["gaits"]["tripod"]["train"]["real"]["frames"] == 0  # A1 has no real tripod
    assert ds.report["clips"]["trot1"]["dominant"] == "trot"
    assert ds.report["clips"]["canter2"]["dominant"] == "gallop"
