"""The tripod's AMP expert data is a gait a robot can perform (issue 21): it passes the feasibility gate.

Learning tier, because it guards what the tripod policies learn from: the dataset that data prep
builds from the real data directory (every take, the robot clips, the repaired and mirrored real
tripod, the synthetic wave-gait tripods), gated as the cpu profile's data prep gates it. Fails if
a change to the synthesis, the contact repair, the labeller or the gate makes the tripod expert
data fail the gate, shrink, or lose its speed range.
"""

from __future__ import annotations

import pytest

from quadgen.data.dataset_build import build_dataset
from quadgen.data.feasibility.gate import gate_clip, gate_dataset
from quadgen.data.formats.dog_keypoints import read_dog_keypoints
from quadgen.data.retarget import retarget_take
from quadgen.data.tripod_synthesis import synthesize_tripod
from quadgen.stages import data_prep
from quadgen.stages.config import load_config
from quadgen.stages.policy import PolicyJob, motion_library

pytestmark = pytest.mark.learning


@pytest.fixture(scope="module")
def gated(mocap_dir):
    cfg = load_config("cpu", [f"paths.data_dir={mocap_dir}"])
    rcfg = data_prep.retarget_config(cfg)
    clips = [retarget_take(read_dog_keypoints(p), cfg.data.robot, rcfg)[0] for p in data_prep.take_files(cfg)]
    dataset = build_dataset(clips + data_prep.load_robot_clips(cfg), data_prep.dataset_config(cfg))
    gate_cfg = data_prep.feasibility_config(cfg)
    results = gate_dataset(dataset, gate_cfg)
    dataset.set_feasibility(results, gate_cfg.to_mapping())
    return cfg, dataset, gate_cfg, {r.clip: r for r in results}


def test_every_tripod_expert_clip_passes_the_gate(gated):
    cfg, dataset, _, results = gated
    expert = dataset.expert_clips("tripod")
    assert all(results[c.name].passed for c in expert), [(c.name, results[c.name].failed) for c in expert]
    # enough of it, over the speeds the tripod is commanded: >= 4 clips, >= 10 s, 0.25-0.55 m/s
    assert len(expert) >= 4 and sum(c.duration for c in expert) >= 10.0
    speeds = [results[c.name].figures["forward_speed_median_mps"] for c in expert]
    assert min(speeds) <= 0.3 and max(speeds) >= 0.5, speeds
    # the AMP stage's mocap arm imitates exactly these clips
    library, _ = motion_library(dataset, PolicyJob("tripod", "mocap", 0), None, 0.02, amp=cfg.amp)
    assert sorted(library.clip_names) == sorted(c.name for c in expert)


def test_the_repaired_real_tripod_keeps_its_feet_on_the_ground(gated):
    """The mirrored real tripod after the ground-contact repair: no stance slip, no penetration, FL up,
    three feet down as often as before. Its whole-body centre of mass is over the support triangle too
    rarely (its stance feet slid with the trunk), so the gate leaves it out; this test fails if the
    repair stops fixing what it fixes, and says when the clip joins the expert data."""
    _, dataset, _, results = gated
    real = [r for name, r in results.items() if name.startswith("limp_tripod~mirror")]
    assert len(real) == 1
    r = real[0]
    assert not {"skating", "penetration", "lifted_foot", "support3", "speed", "joint_limits"} & set(r.failed), r.failed
    in_expert = any(c.name == r.clip for c in dataset.expert_clips("tripod"))
    assert in_expert == r.passed


@pytest.mark.parametrize("speed", [0.25, 0.35, 0.45, 0.55, 0.65])
@pytest.mark.parametrize("yaw_rate", [-0.3, 0.0, 0.3])
def test_the_wave_gait_passes_across_the_command_range(gated, speed, yaw_rate):
    """Not just the configured clips: the synthesis passes the gate over the tripod's command range and a
    little beyond (0.25-0.65 m/s, yaw +-0.3 rad/s; below 0.2 m/s the gate's minimum speed fails it)."""
    cfg, dataset, gate_cfg, _ = gated
    clip, _ = synthesize_tripod(dataset.robot, speed, yaw_rate, cfg.data.augment)
    result = gate_clip(clip, "tripod", gate_cfg)
    assert result.passed, (speed, yaw_rate, result.failed, result.figures)
