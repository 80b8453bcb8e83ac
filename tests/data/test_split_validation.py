"""Rule 5 of the split: every gait gets validation windows, out of its training side, never near test.

On the smoke profile's own data set (the dog takes retargeted to the AlienGo plus the AlienGo clips,
built from the data directory) and on small labelled ranges where the answer is known.
"""

from dataclasses import replace
from pathlib import Path

import pytest

from quadgen.data.split import TEST, TRAIN, VAL, LabelledRange, SplitConfig, min_train_test_gap, plan_split
from quadgen.metrics.inbetween import split_windows


def _build(mocap_dir: Path, out: Path, sets: list[str]):
    from quadgen.stages.config import load_config
    from quadgen.stages.data_prep import dataset_config, dataset_stage, load_dataset, retarget_stage

    cfg = load_config("smoke", overrides=[f"paths.data_dir={mocap_dir}", *sets])
    if not (out / "retarget").exists():
        retarget_stage(cfg, out / "retarget", progress=lambda _: None)
    dataset_stage(cfg, out / "retarget", out / sets[0].replace("=", "_") if sets else out / "dataset")
    ds = load_dataset(out / sets[0].replace("=", "_") if sets else out / "dataset")
    return ds, cfg, dataset_config(cfg).split


@pytest.fixture(scope="module")
def smoke_datasets(mocap_dir: Path, tmp_path_factory):
    """The smoke data set as the profile sets it (rule 5 on) and with rule 5 off."""
    out = tmp_path_factory.mktemp("split_validation")
    with_val = _build(mocap_dir, out, [])
    without = _build(mocap_dir, out, ["data.split.validation_window_frames=0"])
    return with_val, without


def _frames(ds, split):
    return {(s.origin, f) for s in ds.segments if s.split == split and not s.synthetic_frames
            for f in range(s.start, s.end)}


def test_every_gait_with_data_has_validation_windows_at_every_length(smoke_datasets):
    (ds, cfg, split_cfg), (ds0, _cfg0, _split0) = smoke_datasets
    C = cfg.evaluation.inbetween.context_frames
    lengths = cfg.evaluation.inbetween.lengths
    assert split_cfg.validation_window_frames >= C + max(lengths)
    checked = 0
    for gait in ds.gaits:
        real_train = [s for s in ds0.segments_for(gait, TRAIN) if not s.synthetic_frames]
        has_data = any(s.clip.num_frames >= split_cfg.validation_window_frames + split_cfg.validation_min_train_frames
                       + split_cfg.validation_guard_frames for s in real_train) or \
            sum(s.clip.num_frames >= split_cfg.validation_window_frames for s in real_train) >= 2
        if not has_data:  # tripod: its one real take is the test split's
            assert not split_windows(ds, gait, C + max(lengths), VAL).shape[0]
            continue
        for n in lengths:
            assert split_windows(ds, gait, C + n, VAL).shape[0] > 0, (gait, n)
        # training keeps a part of at least validation_min_train_frames of the gait's real data
        assert max(s.clip.num_frames for s in ds.segments_for(gait, TRAIN) if not s.synthetic_frames) >= \
            split_cfg.validation_min_train_frames, gait
        checked += 1
    assert checked >= 3  # gallop, trotting and pacing have validation windows


def test_validation_never_overlaps_test_and_test_does_not_move(smoke_datasets):
    (ds, _cfg, split_cfg), (ds0, _c, _s) = smoke_datasets
    val, test, train = _frames(ds, VAL), _frames(ds, TEST), _frames(ds, TRAIN)
    assert val and not val & test and not val & train
    assert test == _frames(ds0, TEST)  # rule 5 leaves the test split as it was
    assert train | val <= _frames(ds0, TRAIN)  # validation comes out of the training side only
    # no validation window overlaps a test window: the nearest test frame of the same origin is beyond
    # the test guard from every validation frame (windows lie inside segments)
    for origin, f in val:
        near = [g for o, g in test if o == origin]
        assert all(abs(f - g) > split_cfg.guard for g in near), (origin, f)


def _take(origin, start, end, label):
    return LabelledRange(origin, start, end, label)


def test_a_gait_with_one_take_gets_validation_from_its_head():
    cfg = SplitConfig(test_fraction=0.15, window_frames=20, validation_window_frames=50,
                      validation_guard_frames=10, validation_min_train_frames=30)
    ranges = [_take("a", 0, 200, "gallop")]  # one long take: train head | guard | test tail (rule 1)
    parts = plan_split(ranges, cfg)
    before = plan_split(ranges, replace(cfg, validation_window_frames=0))
    assert [(p.start, p.end, p.split) for p in before] == [(0, 150, TRAIN), (170, 200, TEST)]
    assert [p for p in parts if p.split == TEST] == [p for p in before if p.split == TEST]
    # validation: the last 50 training frames, after a 10-frame guard; the head keeps 90 >= 30 frames
    assert [(p.start, p.end, p.split) for p in parts] == [(0, 90, TRAIN), (100, 150, VAL), (170, 200, TEST)]
    assert min_train_test_gap(parts, VAL) == 10 and min_train_test_gap(parts, TEST) >= cfg.guard


def test_a_take_too_short_to_cut_moves_whole_only_when_training_keeps_data():
    cfg = SplitConfig(test_fraction=0.15, window_frames=61, validation_window_frames=50,
                      validation_guard_frames=10, validation_min_train_frames=30)
    test_take = _take("t", 0, 65, "trot")  # holds a 61-frame window: rule 3 sends it to test
    two = [test_take, _take("a", 0, 60, "trot"), _take("c", 0, 40, "trot")]
    base = plan_split(two, replace(cfg, validation_window_frames=0))
    assert {p.origin for p in base if p.split == TEST} == {"t"}  # assumption of this test: 't' is the test take
    parts = plan_split(two, cfg)
    assert [(p.origin, p.split) for p in parts if p.split == VAL] == [("a", VAL)]  # 60 < 50 + 10 + 30: whole
    one = [test_take, _take("a", 0, 60, "trot")]
    # the only train take cannot be cut and nothing would be left to train on: no validation
    assert not [p for p in plan_split(one, cfg) if p.split == VAL]


@pytest.mark.parametrize("bad", [{"validation_window_frames": -1}, {"validation_gait_fraction": 1.0},
                                 {"validation_guard_frames": -5}, {"validation_min_train_frames": 0}])
def test_rule5_settings_are_range_checked(bad):
    with pytest.raises(ValueError, match="split\\.validation"):
        SplitConfig(**bad)
