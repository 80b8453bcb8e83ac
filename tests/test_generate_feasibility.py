"""`generate dataset` runs every generated clip through the data's feasibility gate and says how many passed."""

import json

from quadgen.data.feasibility.config import FeasibilityConfig
from quadgen.data.feasibility.gate import gate_clip, gate_dataset
from quadgen.data.formats import read_clip
from quadgen.stages.generate import generate_dataset, load_generator


def test_generated_clips_are_gated_with_the_datasets_thresholds(tiny_generator, a1_dataset, tmp_path):
    gen = load_generator(tiny_generator[0])
    cfg = FeasibilityConfig()
    a1_dataset.set_feasibility(gate_dataset(a1_dataset, cfg), cfg.to_mapping())
    try:
        manifest = json.loads(generate_dataset(gen, a1_dataset, 3, tmp_path / "gen", n_frames=(6, 8), seed=5).read_text())
    finally:
        a1_dataset.report.pop("feasibility")  # the session's dataset fixture stays as it was
    for gait, entry in manifest["gaits"].items():
        gate = entry["feasibility"]
        assert gate["clips"] == entry["clips"] == 3
        # the counts are the gate's verdicts on the files written, checked again here clip by clip
        results = [gate_clip(read_clip(f), gait, cfg) for f in sorted((tmp_path / "gen" / gait).glob("*.json"))]
        assert gate["passed"] == sum(r.passed for r in results)
        assert sorted(gate["failed"]) == sorted(r.clip for r in results if not r.passed)
