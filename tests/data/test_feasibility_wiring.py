"""The feasibility gate wired into data prep and the AMP expert data: a real data-prep run (smoke profile,
four takes and the robot clips of the real data directory), its report, the verdicts kept with the dataset,
and every arm's expert clips."""

from __future__ import annotations

import csv
import json

import pytest

from quadgen.data.formats import write_amp_json
from quadgen.data.gait import ideal_clip
from quadgen.data.tripod_synthesis import synthesize_tripod
from quadgen.errors import ConfigError
from quadgen.stages import data_prep
from quadgen.stages.config import load_config
from quadgen.stages.policy import PolicyJob, arm_clips, motion_library

TAKES = "[trot, pace, run02, walk03]"
POLICY_DT = 0.02


@pytest.fixture(scope="module")
def prepared(tmp_path_factory, mocap_dir):
    cfg = load_config("smoke", [f"paths.data_dir={mocap_dir}", f"data.takes={TAKES}"])
    out = tmp_path_factory.mktemp("data_prep")
    data_prep.retarget_stage(cfg, out / "retarget", progress=lambda _: None)
    summary = data_prep.dataset_stage(cfg, out / "retarget", out / "dataset")
    return cfg, out / "dataset", summary


def test_data_prep_writes_the_gate_report_next_to_the_dataset(prepared):
    cfg, folder, summary = prepared
    dataset = data_prep.load_dataset(folder)
    rows = list(csv.DictReader((folder / "feasibility_gate.csv").open()))
    assert sorted(r["clip"] for r in rows) == sorted(s.clip.name for s in dataset.segments)  # every clip measured
    doc = json.loads((folder / "feasibility_gate.json").read_text())
    assert {r["clip"] for r in doc["clips"]} == {r["clip"] for r in rows}
    assert "| clip | gait |" in (folder / "feasibility_gate.md").read_text()
    failed = {r["clip"] for r in rows if r["passed"] == "False"}
    # the mirrored real tripod: skating and penetration repaired, the CoM check still fails (its stance feet slid)
    limp = next(r for r in rows if r["clip"].startswith("limp_tripod~mirror"))
    assert limp["failed"] == "com_support", limp
    assert float(limp["skating_worst_foot_mps"]) < 1e-6 and float(limp["penetration_max_m"]) < 1e-9
    # per gait pass counts, as the data-prep task logs them to MLflow
    for gait in dataset.gaits:
        rows_g = [r for r in rows if r["gait"] == gait]
        assert doc["metrics"][f"feasibility.{gait}.clips"] == len(rows_g)
        assert doc["metrics"][f"feasibility.{gait}.passed"] == sum(r["passed"] == "True" for r in rows_g)
    assert summary["feasibility"]["tripod.synthetic"] == "6/6"
    # the listed left-out clips are exactly those that failed, and the verdicts were saved with the dataset
    assert {c for e in doc["amp_expert"].values() for c in e["left_out"]} == failed
    assert {s.clip.name for s in dataset.segments if not dataset.feasible(s.clip.name)} == failed


def test_failed_clips_leave_every_arm_but_not_the_generator_split(prepared):
    cfg, folder, _ = prepared
    dataset = data_prep.load_dataset(folder)
    left_out = set(dataset.expert_left_out("tripod"))
    assert any(n.startswith("limp_tripod~mirror") for n in left_out)
    # Table I keeps its split: the generator still trains and tests on every segment
    assert any(c.name.startswith("limp_tripod~mirror") for c in dataset.clips("tripod", "test"))
    library, added = motion_library(dataset, PolicyJob("tripod", "mocap", 0), None, POLICY_DT, amp=cfg.amp)
    assert added == 0 and not left_out & set(library.clip_names)
    assert sorted(library.clip_names) == sorted(c.name for c in dataset.clips("tripod", "train"))
    scaled = arm_clips(dataset, PolicyJob("tripod", "timescaled", 0), None, POLICY_DT, cfg.amp)
    assert scaled and not any(c.name.split("@")[0] in left_out for c in scaled)
    assert {c.name.split("@")[0] for c in scaled} <= {c.name for c in dataset.expert_clips("tripod")}


def test_generated_clips_pass_the_same_gate(prepared, tmp_path):
    cfg, folder, _ = prepared
    dataset = data_prep.load_dataset(folder)
    walking, _ = synthesize_tripod(dataset.robot, 0.4, 0.0)
    standing = ideal_clip(dataset.robot, "stand", 60, dataset.fps, name="tripod_00001")  # four feet, no speed
    walking.name = "tripod_00000"
    for clip in (walking, standing):
        write_amp_json(clip, tmp_path / "tripod" / f"{clip.name}.json")
    kept = arm_clips(dataset, PolicyJob("tripod", "generated", 0), tmp_path, POLICY_DT, cfg.amp)
    assert [c.name for c in kept] == ["tripod_00000"]
    write_amp_json(walking, tmp_path / "only_bad" / "tripod" / "tripod_00000.json")
    (tmp_path / "only_bad" / "tripod" / "tripod_00000.json").unlink()
    write_amp_json(standing, tmp_path / "only_bad" / "tripod" / "tripod_00001.json")
    # none passes: the arm adds nothing (its policy imitates the mocap alone) and the tally says why
    tally: dict = {}
    assert arm_clips(dataset, PolicyJob("tripod", "generated", 0), tmp_path / "only_bad", POLICY_DT, cfg.amp,
                     tally) == []
    assert tally == {"candidates": 1, "passed": 0, "left_out": ["tripod_00001"]}
    library, added = motion_library(dataset, PolicyJob("tripod", "generated", 0), tmp_path / "only_bad", POLICY_DT,
                                    amp=cfg.amp, tally=tally)
    assert added == 0 and sorted(library.clip_names) == sorted(c.name for c in dataset.expert_clips("tripod"))
    assert (tally["added_candidates"], tally["added_passed"]) == (1, 0)


def test_the_yaw_range_comes_from_the_policy_commands_unless_set(mocap_dir):
    cpu = data_prep.feasibility_config(load_config("cpu", [f"paths.data_dir={mocap_dir}"]))
    profile_yaw = tuple(load_config("cpu").amp.env.commands.yaw_rate)
    assert cpu.command("tripod").yaw_rate == profile_yaw
    wide = data_prep.feasibility_config(load_config("cpu", ["amp.env.commands.yaw_rate=[-1.3, 1.3]"]))
    assert wide.command("pacing").yaw_rate == (-1.3, 1.3)
    own = data_prep.feasibility_config(load_config("cpu", ["data.feasibility.commands.tripod.yaw_rate=[-0.2, 0.2]"]))
    assert own.command("tripod").yaw_rate == (-0.2, 0.2) and own.command("gallop").yaw_rate == profile_yaw


@pytest.mark.parametrize("override, key", [
    ("data.feasibility.checks.tripod.min_support3_share=1.5", "min_support3_share"),
    ("data.feasibility.checks.canter={}", "unknown key .data.feasibility.checks.canter"),
    ("data.feasibility.smooth_s=-1", "smooth_s"),
])
def test_gate_settings_are_checked_when_the_profile_loads(override, key):
    with pytest.raises(ConfigError, match=key):
        load_config("smoke", [override])


def test_the_expert_data_keeps_the_validation_segments(tmp_path, mocap_dir):
    """The validation split tunes the generator; the AMP expert keeps those clips (less the gate's failures)."""
    cfg = load_config("smoke", [f"paths.data_dir={mocap_dir}", "data.takes=[run02, walk06, walk03, walk09]"])
    data_prep.retarget_stage(cfg, tmp_path / "retarget", progress=lambda _: None)
    data_prep.dataset_stage(cfg, tmp_path / "retarget", tmp_path / "dataset")
    dataset = data_prep.load_dataset(tmp_path / "dataset")
    val = {g: [s.clip.name for s in dataset.segments_for(g, "val") if dataset.feasible(s.clip.name)]
           for g in dataset.gaits}
    assert sum(map(len, val.values())) >= 2  # rule 5 carved validation segments of trotting and pacing
    for gait, names in val.items():
        assert set(names) <= {c.name for c in dataset.expert_clips(gait)}
        assert {c.name for c in dataset.clips(gait, "train")} <= {c.name for c in dataset.expert_clips(gait)} | set(
            dataset.expert_left_out(gait))
