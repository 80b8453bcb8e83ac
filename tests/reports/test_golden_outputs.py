"""Table I, the benchmark table and the AMP comparison rows printed exactly as recorded.

The fixtures in tests/fixtures/report_golden/ were re-recorded for issue 23 (cells set by construction,
verdicts from intervals, the fair arms' comparisons); first recorded at 9f54d59, before the metric
registry (quadgen.metrics.spec), the shared verdict (quadgen.metrics.verdict) and the split of
reports/report.py (issue 24, behaviour-preserving): Table I's Markdown, CSV and LaTeX with
every method, seeds, ties and spreads, the in-between benchmark's tables, and the AMP
comparison's verdicts. Any change of a number, column, label or verdict fails here; re-record
only for an intended change (``python tests/reports/test_golden_outputs.py DIR``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from quadgen.metrics.inbetween import write_tables
from quadgen.reports.report import amp_comparison_rows
from quadgen.reports.table1 import TABLE_GAITS, build_table1, table1_csv, table1_markdown, table1_tex

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "report_golden"


def rows_for(base: float, seed: int, plausibility: bool = True) -> list[dict]:
    """Benchmark rows of one seed; gallop has no 40-frame window."""
    rows = []
    for gi, g in enumerate(TABLE_GAITS):
        for n in (10, 20, 40):
            missing = g == "gallop" and n == 40
            v = base + 0.01 * gi + 0.01 * n + 0.03 * seed ** 2
            r = {"gait": g, "length": n, "context_frames": 10, "sequences": 0 if missing else 5,
                 "l2_pos_last": math.nan if missing else v, "l2_pos_mean": math.nan if missing else v / 2,
                 "root_err_last": 0.1}
            if plausibility:
                r.update({"target_reach": v / 3, "style_accuracy": 0.5 + 0.1 * gi - 0.05 * seed - base / 4,
                          "foot_skating": 0.02 * (gi + 1) + base / 10, "ground_penetration": 0.001 * gi + seed * 1e-4,
                          "joint_limit_violation_rate": 0.0 if gi == 1 else 0.01 * base,
                          "velocity_error": 0.2 - 0.01 * gi * base})
            rows.append(r)
    return rows


def tables() -> dict[str, dict]:
    return {
        "full": build_table1({"rsmt": [rows_for(0.5, s) for s in range(3)], "ours": [rows_for(0.2, s) for s in range(3)],
                              "lerp": [rows_for(0.3, 0)], "hold": [rows_for(0.9, 0)]},
                             ground_truth=rows_for(0.0, 0), provenance={"ours_run": "r1"}),
        "one_seed": build_table1({"rsmt": [rows_for(0.5, 0, False)], "ours": [rows_for(0.2, 0, False)]}, length=20),
        "tie": build_table1({"rsmt": [rows_for(0.2, 0)], "ours": [rows_for(0.2, 0)], "lerp": [rows_for(0.2, 0)]},
                            paper_reference=False),
        "spread": build_table1({"rsmt": [rows_for(0.21, s) for s in range(3)],
                                "ours": [rows_for(0.2, s) for s in range(3)]}),
    }


def amp_rows() -> list[dict]:
    rows = [{"gait": g, "simulator": sim, "metric": m, "mocap": 0.3 + i * 0.1, "generated": 0.32 + i * 0.05 - j * 0.1,
             "mocap_std": 0.01, "generated_std": 0.02 if i else None, "timescaled": 0.31, "timescaled_std": 0.0,
             "unit": "x", **({"higher_is_better": True} if m == "claims_push_survival" else {})}
            for i, g in enumerate(("trotting", "pacing")) for j, sim in enumerate(("mujoco", "pybullet"))
            for m in ("track_rmse_vx", "fall_rate", "survival_time_s", "claims_push_survival", "something_else")]
    rows += [{"gait": "gallop", "simulator": "mujoco", "metric": "fall_rate", "mocap": 0.2, "generated": 0.2},
             {"gait": "gallop", "simulator": "mujoco", "metric": "track_rmse_vx", "mocap": 0.2, "generated": 0.21,
              "mocap_std": 0.01, "generated_std": 0.01, "lerp": 0.3, "mocap_seeds": 2, "generated_seeds": 2},
             {"gait": "gallop", "simulator": "mujoco", "metric": "survival_time_s", "mocap": None, "generated": 0.2}]
    return rows


def render(out: Path) -> None:
    """Write every golden output into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    for name, t in tables().items():
        (out / f"table1_{name}.md").write_text(table1_markdown(t), encoding="utf-8")
        (out / f"table1_{name}.csv").write_text(table1_csv(t), encoding="utf-8")
        (out / f"table1_{name}.tex").write_text(table1_tex(t), encoding="utf-8")
    bench = [{**r, "foot_skating_gt": 0.01, "root_err_mean": 0.05} for r in rows_for(0.2, 1)]
    write_tables(bench, out, name="inbetween", model_name="ours")
    (out / "amp_comparison.json").write_text(json.dumps(amp_comparison_rows(amp_rows()), indent=1) + "\n",
                                             encoding="utf-8")


def test_outputs_match_the_recorded_ones(tmp_path):
    render(tmp_path)
    names = sorted(p.name for p in FIXTURES.iterdir())
    assert names == sorted(p.name for p in tmp_path.iterdir())
    verdicts = (FIXTURES / "amp_comparison.json").read_text()
    assert all(w in verdicts for w in ('"tie"', '"n/a"', "(within std)", '"generated"', '"mocap"'))
    assert "within interval" in (FIXTURES / "table1_spread.md").read_text()
    assert "= target by construction" in (FIXTURES / "table1_full.md").read_text()
    for name in names:
        assert (tmp_path / name).read_text(encoding="utf-8") == (FIXTURES / name).read_text(encoding="utf-8"), name


if __name__ == "__main__":  # re-record
    render(Path(sys.argv[1]))
