"""The report's tables in the paper's layout: Table I as methods x gaits in two blocks, the AMP
comparison as gait x arm x simulator, MLflow run ids as links."""

from __future__ import annotations

import uuid

import pytest

from quadgen.stages.evaluation import comparison_rows
from quadgen.reports import report as R
from quadgen.reports.layout import AMP_MAIN_METRICS, amp_grid, run_url, table1_grids
from quadgen.reports.table1 import TABLE_GAITS, build_table1

UI = "http://127.0.0.1:5000"


def _rows(base, seed, lengths=(10, 20, 40)):
    return [{"gait": g, "length": n, "context_frames": 10, "sequences": 12 - n // 10 - i,
             "l2_pos_last": base + 0.01 * i + 0.001 * n + 0.02 * seed, "l2_pos_mean": base / 2 + 0.01 * i + 0.01 * seed,
             "foot_skating": 0.3 + base + 0.1 * seed}
            for i, g in enumerate(TABLE_GAITS) for n in lengths]


def _run_id():
    return uuid.uuid4().hex


@pytest.fixture
def table():
    runs = {m: [_run_id() for _ in range(n)] for m, n in (("ours", 2), ("rsmt", 2), ("lerp", 1), ("hold", 1))}
    provenance = {f"mlflow_evaluation_runs_{m}": ids for m, ids in runs.items()}
    provenance["mlflow_evaluation_run_ground_truth"] = _run_id()
    t = build_table1({"hold": [_rows(0.9, 0)], "lerp": [_rows(0.3, 0)], "rsmt": [_rows(0.5, s) for s in range(2)],
                      "ours": [_rows(0.2, s) for s in range(2)]}, provenance=provenance,
                     ground_truth=_rows(0.0, 0))
    return t, runs


def test_table1_is_methods_by_gaits_in_two_blocks_with_seeds_windows_and_links(table):
    t, runs = table
    grid = table1_grids(t, UI)[0]
    assert grid.columns == ("method", "seeds", *TABLE_GAITS, "MLflow runs")
    starts = sorted(grid.sections)
    assert [grid.sections[i] for i in starts] == ["last frame", "whole clip"]
    block_rows = grid.rows[starts[0]:starts[1]]
    assert [r[0].text for r in block_rows[:4]] == ["hold last frame", "linear interpolation", "RSMT", "ours"]
    by_method = {r[0].text: r for r in block_rows}
    # seeds and spread: two seeds give mean ± std, one seed says it has no spread
    assert by_method["ours"][1].text == "2" and by_method["linear interpolation"][1].text == "1"
    # the last frame of ours (target-corrected) and of the lerp is the target by construction: printed as such,
    # never bold, no ratio; RSMT, the lowest measured value, is the bold one
    assert [c.text for c in by_method["ours"][2:6]] == ["= target (c)"] * 4
    assert not any(c.bold for c in by_method["ours"][2:6]) and all(c.bold for c in by_method["RSMT"][2:6])
    assert [c.text for c in by_method["ours / RSMT"][2:6]] == ["–"] * 4
    assert [c.text for c in by_method["ours better than lerp?"][2:6]] == ["c"] * 4
    whole = {r[0].text: r for r in grid.rows[starts[1]:]}
    ours_cell = t["blocks"][1]["cells"]["gallop"]["ours"]
    assert whole["ours"][2].text == f"{ours_cell['mean']:.3f} ± {ours_cell['std']:.3f}"
    # the lowest value of each gait is bold (ours, base 0.2), the others not
    assert all(c.bold for c in whole["ours"][2:6]) and not any(c.bold for c in whole["RSMT"][2:6])
    # every number's runs, as links to the MLflow UI
    ratio = t["blocks"][1]["cells"]["gallop"]["ratio_ours_over_rsmt"]
    # two seeds each, apart by more than the seed spread (Welch's interval excludes 0; no per-window data here)
    assert whole["ours / RSMT"][2].text == f"{ratio:.2f} yes"
    assert [h for _, h in by_method["ours"][-1].links] == [f"{UI}/#/runs/{r}" for r in runs["ours"]]
    assert by_method["ground truth"][0].italic
    assert {"RSMT, paper", "ours, paper", "ours / RSMT", "ours better than lerp?"} <= set(by_method)
    windows = grid.rows[-1]
    assert windows[0].text == "test windows 10/20/40"
    assert [c.text for c in windows[2:6]] == [f"{11 - i}/{10 - i}/{8 - i}" for i in range(4)]
    # where every method ties, nothing is bold
    tied = build_table1({m: [[dict(r, l2_pos_last=0.0) for r in _rows(0.1, 0)]] for m in ("lerp", "rsmt", "ours")})
    tied_rows = table1_grids(tied)[0].rows
    assert not any(c.bold for r in tied_rows[:3] for c in r)
    plaus = table1_grids(t, UI)[1]
    assert list(plaus.sections.values()) == ["foot skating, m/s"]


def test_table1_fits_a_page(table):
    """Every line of the Markdown table at most ~130 characters of text (a page at 9 pt)."""
    t, _ = table
    grid = table1_grids(t, None)[0]
    widths = [max(len(grid.columns[j]), *(len(r[j].text) + sum(len(x) + 1 for x, _ in r[j].links)
                                            for r in grid.rows)) for j in range(len(grid.columns))]
    assert sum(widths) + 3 * len(widths) <= 130, widths


def _results():
    out = []
    for gi, gait in enumerate(("trotting", "pacing")):
        for arm, better in (("mocap", 0.0), ("generated", 0.05)):
            for seed in (0, 1):
                for sim in ("mujoco", "pybullet"):
                    metrics = {"track_rmse_vx": 0.5 - better + 0.01 * seed + 0.1 * gi, "fall_rate": 0.2 - better,
                               "survival_time_s": 10.0 + 10 * better + seed, "footfall_similarity": 0.7,
                               "torque_mean_abs": 4.0}
                    out.append({"gait": gait, "arm": arm, "seed": seed, "simulator": sim, "metrics": metrics,
                                "mlflow_run_id": _run_id()})
    return out


def test_amp_comparison_is_gait_by_arm_by_simulator_with_main_metrics_and_links():
    results = _results()
    rows = R.amp_comparison_rows(comparison_rows(results))
    grid = amp_grid(rows, results, UI)
    shown = [h for m, h in AMP_MAIN_METRICS if m in {"track_rmse_vx", "fall_rate", "survival_time_s",
                                                     "footfall_similarity"}]
    assert grid.columns == ("arm", "simulator", "seeds", *shown, "MLflow runs")
    assert list(grid.sections.values()) == ["trotting", "pacing"]
    assert [(r[0].text, r[1].text) for r in grid.rows[:4]] == [
        ("mocap", "mujoco"), ("mocap", "pybullet"), ("generated", "mujoco"), ("generated", "pybullet")]
    assert len(grid.rows) == 2 * 2 * 2
    gen = grid.rows[2]
    assert gen[2].text == "2"
    vx = [r for r in rows if (r["gait"], r["simulator"], r["metric"]) == ("trotting", "mujoco", "track_rmse_vx")][0]
    assert gen[3].text == f"{vx['generated']:.3f} ± {vx['generated_std']:.3f}"
    assert gen[3].bold and not grid.rows[0][3].bold  # lower vx RMSE: the generated arm
    assert gen[5].bold  # survival: higher is better
    similarity = shown.index("footfall similarity") + 3
    assert not any(r[similarity].bold for r in grid.rows)  # every arm ties: nothing bold
    expected = sorted((e["seed"], e["mlflow_run_id"]) for e in results
                      if (e["gait"], e["arm"], e["simulator"]) == ("trotting", "generated", "mujoco"))
    assert gen[-1].links == tuple((f"s{s}", f"{UI}/#/runs/{rid}") for s, rid in expected)


def test_report_pages_link_run_ids(table, tmp_path):
    t, runs = table
    results = _results()
    inputs = R.ReportInputs(profile="smoke", table1=t, amp_comparison=comparison_rows(results),
                            provenance={"mlflow_parent_run": runs["ours"][0]}, mlflow_ui_url=UI,
                            amp_evaluations=results)
    res = R.build_report(inputs, tmp_path / "report")
    md, page = res.markdown.read_text(), res.html.read_text()
    rid = runs["ours"][0]
    assert f"[{rid}]({UI}/#/runs/{rid})" in md  # provenance
    assert f"[{rid[:8]}]({UI}/#/runs/{rid})" in md  # Table I
    assert f'<a href="{UI}/#/runs/{rid}">{rid}</a>' in page
    assert f"[s0]({UI}/#/runs/{results[0]['mlflow_run_id']})" in md
    assert run_url(UI, "not-a-run-id") is None and run_url(None, rid) is None
