"""Gait labelling: ideal footfall patterns (with noise), kinematic clips, and the real clips."""

from __future__ import annotations

from collections import Counter

import pytest
import torch

from quadgen.data.gait import (
    DATASET_GAITS,
    GaitConfig,
    IDEAL_PATTERNS,
    clip_contacts,
    clip_gait,
    dataset_gait,
    dominant_label,
    ideal_clip,
    ideal_contacts,
    label_clip,
    label_frames,
    label_windows,
    segments_from_labels,
    smooth_contacts,
)

EXPECTED = {"trot": "trot", "pace": "pace", "gallop": "gallop", "bound": "gallop", "walk": "walk",
            "tripod": "tripod", "stand": "stand"}


def _stride_hz(gait: str) -> float:
    return 2.5 if gait in ("gallop", "bound") else 2.0


@pytest.mark.parametrize("fps", [30.0, 60.0])
@pytest.mark.parametrize("gait", sorted(IDEAL_PATTERNS))
@pytest.mark.parametrize("flip", [0.0, 0.05])
def test_ideal_patterns(gait, fps, flip):
    for seed in range(3):
        g = torch.Generator().manual_seed(seed)
        c = ideal_contacts(gait, int(6 * fps), fps, _stride_hz(gait), flip_prob=flip, generator=g)
        windows = label_windows(c, fps)
        right = sum(w.label == EXPECTED[gait] for w in windows)
        assert right >= 0.9 * len(windows), (gait, fps, flip, Counter(w.label for w in windows))
        assert dominant_label(label_frames(c, fps)) == EXPECTED[gait]


def test_features_of_ideal_patterns():
    trot = label_windows(ideal_contacts("trot", 120, 60.0), 60.0)[0].scores
    assert trot["diagonal"] > 0.95 and trot["lateral"] < 0.3
    assert abs(trot["phase_FL"] - 0.5) < 0.05 and abs(trot["phase_RR"] - 0.5) < 0.05
    assert min(trot["phase_RL"], 1 - trot["phase_RL"]) < 0.05
    assert abs(trot["period_s"] - 0.5) < 0.02
    pace = label_windows(ideal_contacts("pace", 120, 60.0), 60.0)[0].scores
    assert pace["lateral"] > 0.95 and pace["diagonal"] < 0.3
    walk = label_windows(ideal_contacts("walk", 120, 60.0), 60.0)[0].scores
    assert walk["support3"] > 0.9 and walk["lateral_sequence"] == 1.0
    gallop = label_windows(ideal_contacts("gallop", 120, 60.0, 2.5), 60.0)[0].scores
    assert gallop["flight"] > 0.1
    tripod = label_windows(ideal_contacts("tripod", 120, 60.0), 60.0)[0].scores
    assert tripod["duty_FL"] == 0.0 and tripod["lifted_foot"] == 1.0


def test_windows_cover_every_frame_and_short_clips():
    fps = 30.0
    c = ideal_contacts("trot", 100, fps)
    windows = label_windows(c, fps, cfg=GaitConfig(window_s=1.0, hop_s=0.25))
    assert windows[0].start == 0 and windows[-1].end == 100
    assert all(w.end - w.start == 30 for w in windows)
    assert len(label_frames(c, fps)) == 100
    # shorter than a window but longer than min_window_s: one window over the clip
    w = label_windows(ideal_contacts("trot", 20, fps), fps)
    assert len(w) == 1 and (w[0].start, w[0].end) == (0, 20)
    # shorter than min_window_s: no window, frames unknown
    assert label_windows(ideal_contacts("trot", 5, fps), fps) == []
    assert set(label_frames(ideal_contacts("trot", 5, fps), fps)) == {"unknown"}
    with pytest.raises(ValueError):
        label_windows(torch.zeros(10, 3, dtype=torch.bool), fps)


def test_stand_needs_low_speed():
    c = ideal_contacts("stand", 90, 30.0)
    assert dominant_label(label_frames(c, 30.0, speed=0.0)) == "stand"
    assert dominant_label(label_frames(c, 30.0, speed=1.0)) != "stand"


def test_per_frame_majority_follows_a_gait_change():
    fps = 30.0
    c = torch.cat([ideal_contacts("trot", 120, fps), ideal_contacts("pace", 120, fps)])
    labels = label_frames(c, fps)
    runs = segments_from_labels(labels)
    assert labels[0] == "trot" and labels[-1] == "pace"
    change = next(s for s, _e, lab in runs if lab == "pace")
    assert abs(change - 120) <= 0.5 * fps


def test_smoothing_removes_isolated_flips():
    c = ideal_contacts("trot", 200, 60.0)
    noisy = c.clone()
    noisy[::17, 0] ^= True
    assert (smooth_contacts(noisy, 3) == c).float().mean() > 0.98


def test_dataset_gait_names():
    assert dataset_gait("trot") == "trotting" and dataset_gait("pace") == "pacing"
    assert dataset_gait("gallop") == "gallop" and dataset_gait("tripod") == "tripod"
    assert dataset_gait("walk") is None and dataset_gait("stand") is None
    assert set(DATASET_GAITS) == {"gallop", "tripod", "trotting", "pacing"}


@pytest.mark.parametrize("gait", ["trot", "pace", "gallop", "walk", "tripod", "stand"])
def test_ideal_kinematic_clips(gait):
    fast = gait == "gallop"
    clip = ideal_clip("aliengo", gait, 120, 30.0, speed=2.5 if fast else 0.8, stride_hz=2.5 if fast else 2.0)
    assert clip_gait(clip) == gait
    contacts = clip_contacts(clip)
    assert contacts.shape == (120, 4)


# ---------------------------------------------------------------- real clips
REAL_EXPECTED = {
    "amp_a1/trot0.txt": "trot", "amp_a1/trot1.txt": "trot", "amp_a1/trot2.txt": "trot",
    "amp_a1/pace0.txt": "pace", "amp_a1/pace1.txt": "pace", "amp_a1/pace2.txt": "pace",
    "amp_a1/canter0.txt": "gallop", "amp_a1/canter1.txt": "gallop", "amp_a1/canter2.txt": "gallop",
    "arclab_aliengo/limp_tripod.txt": "tripod",
    "motion_imitation_laikago/dog_trot.txt": "trot", "motion_imitation_laikago/dog_pace.txt": "pace",
}


def _read_clip():
    from quadgen.data.formats import read_clip

    return read_clip


def test_real_clips_labels(mocap_dir):
    read_clip = _read_clip()
    wrong = {}
    table = {}
    for rel, want in REAL_EXPECTED.items():
        clip = read_clip(mocap_dir / rel)
        labels = label_clip(clip)
        got = dominant_label(labels)
        table[rel] = (got, dict(Counter(labels)))
        if got != want:
            wrong[rel] = (want, got)
    print("\nreal clip labels:", table)
    assert not wrong, wrong
    # per-frame majority too: at least 80 % of the frames of each labelled clip
    for rel, (got, counts) in table.items():
        assert counts.get(got, 0) >= 0.8 * sum(counts.values()), (rel, counts)


def test_real_clips_at_30_fps(mocap_dir):
    """The dataset labels after resampling to 30 fps: the A1 clips keep their gait."""
    read_clip = _read_clip()
    from quadgen.data.resample import resample

    for rel, want in REAL_EXPECTED.items():
        if not rel.startswith("amp_a1/"):
            continue
        assert clip_gait(resample(read_clip(mocap_dir / rel), 30.0)) == want, rel


def test_tripod_rule_is_not_fitted_to_the_one_tripod_clip(mocap_dir):
    """The one real tripod clip (arclab limp_tripod) sits well inside the tripod
    rule, not on its edges; no other real clip (24 of them: A1, Laikago, AlienGo)
    gets a tripod frame; and tripods made from other real clips' own footfalls, by
    holding one foot up in a moving trot / pace, are labelled tripod for every
    foot. The rule was therefore not tuned to pass that single clip."""
    from quadgen.data.formats import read_clip

    cfg = GaitConfig()
    clip = read_clip(mocap_dir / "arclab_aliengo" / "limp_tripod.txt")
    windows = label_windows(clip_contacts(clip, cfg), clip.fps, clip.root_lin_vel_world[:, :2].norm(dim=-1), cfg)
    assert windows and all(w.label == "tripod" for w in windows)
    for w in windows:
        duties = sorted(w.scores[f"duty_{f}"] for f in ("FR", "FL", "RR", "RL"))
        # measured: lifted foot 0.0, the others 0.40-0.83 (rule: <= 0.15 and [0.2, 0.95])
        assert duties[0] <= 0.5 * cfg.tripod_off_duty
        assert duties[1] >= cfg.tripod_support_duty + 0.1 and duties[-1] <= cfg.step_max_duty - 0.1
    others = [p for folder in ("amp_a1", "motion_imitation_laikago", "arclab_aliengo")
              for p in sorted((mocap_dir / folder).glob("*.txt"))
              if "LICENSE" not in p.name and p.name != "limp_tripod.txt"]
    assert len(others) == 24
    for path in others:
        assert "tripod" not in label_clip(read_clip(path), cfg), path.name
    for rel in ("amp_a1/trot1.txt", "amp_a1/pace1.txt", "motion_imitation_laikago/runningman.txt"):
        four = read_clip(mocap_dir / rel)
        contacts = clip_contacts(four, cfg)
        speed = four.root_lin_vel_world[:, :2].norm(dim=-1)
        for foot in range(4):
            held = contacts.clone()
            held[:, foot] = False
            labels = label_frames(held, four.fps, speed, cfg)
            assert Counter(labels)["tripod"] >= 0.8 * len(labels), (rel, foot, Counter(labels))
