"""Table I from hand-made evaluation rows: seed statistics, ratios, paper reference, writers."""

import csv
import math
import re
import statistics

import pytest

from quadgen.reports.table1 import PAPER_LABEL, TABLE_GAITS, build_table1, write_table1

GAITS = TABLE_GAITS
LENGTHS = (10, 20)


def rows_for(base: float, seed: int, *, context: int = 10, sequences: int = 5, gallop_20_missing: bool = True):
    """Rows like evaluate_inbetween's: value = base + 0.01 * gait index + 0.1 * length/10 + 0.03 * seed^2."""
    rows = []
    for gi, g in enumerate(GAITS):
        for n in LENGTHS:
            missing = gallop_20_missing and g == "gallop" and n == 20
            v = base + 0.01 * gi + 0.01 * n + 0.03 * seed**2
            rows.append({"gait": g, "length": n, "context_frames": context, "sequences": 0 if missing else sequences,
                         "l2_pos_last": float("nan") if missing else v, "l2_pos_mean": float("nan") if missing else v / 2,
                         "root_err_last": 0.0})
    return rows


def value(base, gi, n, seed):
    return base + 0.01 * gi + 0.01 * n + 0.03 * seed**2


@pytest.fixture
def rows():
    return {"rsmt": [rows_for(0.5, s) for s in range(3)], "ours": [rows_for(0.2, s) for s in range(3)]}


def test_means_stds_ratio_exact(rows):
    # endpoint_corrected=(): these hand-made rows are not corrected, so every cell is a measured one
    t = build_table1(rows, provenance={"rsmt_run": "abc123", "ours_run": "def_456"}, endpoint_corrected=())
    last, whole = t["blocks"]
    assert (last["metric"], whole["metric"]) == ("l2_pos_last", "l2_pos_mean")
    assert t["lengths"] == [10, 20] and t["context_frames"] == [10]
    for gi, g in enumerate(GAITS):
        lengths = [10] if g == "gallop" else [10, 20]
        cell = last["cells"][g]
        assert cell["lengths"] == lengths
        for m, base in (("rsmt", 0.5), ("ours", 0.2)):
            per_seed = [statistics.fmean(value(base, gi, n, s) for n in lengths) for s in range(3)]
            assert cell[m]["values"] == pytest.approx(per_seed, rel=1e-12)
            assert cell[m]["mean"] == pytest.approx(statistics.fmean(per_seed), rel=1e-12)
            assert cell[m]["std"] == pytest.approx(statistics.stdev(per_seed), rel=1e-12)
            assert cell[m]["n_seeds"] == 3
            assert whole["cells"][g][m]["mean"] == pytest.approx(statistics.fmean(per_seed) / 2, rel=1e-12)
        assert cell["ratio_ours_over_rsmt"] == pytest.approx(cell["ours"]["mean"] / cell["rsmt"]["mean"], rel=1e-12)
        # ours is lower by 0.3 while each std is ~0.04: Welch's interval over seeds excludes 0
        v = cell["vs"]["ours_vs_rsmt"]
        assert cell["ours_better"] == "better" and cell["ours_lower"] is True and v["counted"] is True
        assert v["seed_interval"][1] < 0 and v["data_interval"] is None  # no per-window values here
    # one transition length
    t10 = build_table1(rows, length=10, endpoint_corrected=())
    c = t10["blocks"][0]["cells"]["tripod"]
    assert c["rsmt"]["values"] == pytest.approx([value(0.5, 1, 10, s) for s in range(3)], rel=1e-12)
    assert c["lengths"] == [10] and t10["length_text"] == "10 frames"


def _paper_table1_from_tex(mocap_dir) -> dict:
    """Table I read from the paper's own LaTeX source (not from quadgen's copy):
    the first RSMT / Our Method row pair is the last frame, the second the whole clip."""
    tex = mocap_dir.parent / "paper" / "in_between_motion_quadruped.tex"
    if not tex.exists():
        pytest.fail(f"the paper source is not at {tex} (shared/paper beside shared/mocap)")
    text = tex.read_text()
    body = text[text.index("Table: comparison table of rsmt"):]
    body = body[:body.index("\\end{tabular}")]
    header = re.search(r"Quadruped Gait\s*&([^\\]*)\\\\", body).group(1)
    gaits = [g.strip().lower() for g in header.split("&")]
    numbers = {}
    for method, key in (("RSMT", "rsmt"), ("Our Method", "ours")):
        found = re.findall(re.escape(method) + r"\s*&(.*?)\\\\", body)
        assert len(found) == 2, (method, found)
        for block, line in zip(("last_frame", "whole_clip"), found):
            values = [float(re.search(r"[0-9.]+", cell).group(0)) for cell in line.split("&")]
            numbers.setdefault(block, {})[key] = dict(zip(gaits, values))
    return numbers


def test_paper_numbers_present_labelled_and_compared(rows, mocap_dir):
    paper = _paper_table1_from_tex(mocap_dir)
    assert set(paper["last_frame"]["rsmt"]) == set(GAITS)
    t = build_table1(rows, endpoint_corrected=())
    assert t["paper_reference"]["label"] == PAPER_LABEL == "paper (reference, not measured here)"
    for b in t["blocks"]:
        for g in GAITS:
            p = b["cells"][g]["paper"]
            assert p["rsmt"] == paper[b["key"]]["rsmt"][g] and p["ours"] == paper[b["key"]]["ours"][g], (b["key"], g)
            assert p["ratio_ours_over_rsmt"] == pytest.approx(p["ours"] / p["rsmt"], rel=1e-12)
            # our fake rows have ours lower everywhere; so has the paper, so they agree
            assert b["cells"][g]["agrees_with_paper"] is (paper[b["key"]]["ours"][g] < paper[b["key"]]["rsmt"][g])
    # with ours' last frame set by construction, its direction is not compared with the paper's
    corrected = build_table1(rows)
    assert all(c["agrees_with_paper"] is None for c in corrected["blocks"][0]["cells"].values())
    assert all(c["agrees_with_paper"] is not None for c in corrected["blocks"][1]["cells"].values())
    none = build_table1(rows, paper_reference=False)
    assert none["paper_reference"] is None and none["blocks"][0]["cells"]["gallop"]["paper"] is None


def test_honest_verdicts():
    # ours worse with one seed: no interval, a point estimate, not counted -- but its direction is still the paper's
    worse = build_table1({"rsmt": [rows_for(0.2, 0)], "ours": [rows_for(0.5, 0)]}, endpoint_corrected=())
    cell = worse["blocks"][0]["cells"]["trotting"]
    assert cell["ours_better"] == "worse (point estimate, no interval)" and cell["agrees_with_paper"] is False
    assert cell["vs"]["ours_vs_rsmt"]["counted"] is False and cell["rsmt"]["std"] is None
    assert worse["tally"]["ours_vs_rsmt"] == {"worse (point estimate)": 2 * len(GAITS)}
    # a 0.01 difference under a seed spread of ~0.05: Welch's interval holds 0
    close = build_table1({"rsmt": [rows_for(0.21, s) for s in range(3)], "ours": [rows_for(0.2, s) for s in range(3)]},
                         endpoint_corrected=())
    v = close["blocks"][0]["cells"]["pacing"]["vs"]["ours_vs_rsmt"]
    assert v["outcome"] == "within interval" and v["seed_interval"][0] < 0 < v["seed_interval"][1]
    assert v["counted"] is False and v["lower"] is True


def test_cells_set_by_construction_are_printed_as_such_and_never_counted(rows, tmp_path):
    """Ours (endpoint-corrected) and the lerp end on the target: their last frame, target reach and speed error
    are printed '= target by construction', give no ratio, no win and no paper agreement; the arm without the
    correction and RSMT are measured there, and every cell of the whole clip is measured."""
    def plaus(base_rows, reach):
        return [dict(r, target_reach=reach, velocity_error=reach / 2, foot_skating=0.3 + reach) for r in base_rows]

    table_rows = {"rsmt": [plaus(r, 0.1) for r in rows["rsmt"]], "ours": [plaus(r, 0.0) for r in rows["ours"]],
                  "ours_uncorrected": [plaus(r, 0.05) for r in rows["ours"]],
                  "lerp": [plaus(rows_for(0.25, 0), 0.0)], "hold": [plaus(rows_for(0.9, 0), 1.0)]}
    t = build_table1(table_rows)
    assert t["endpoint_corrected"] == ["ours"]
    for block in t["blocks"][:1] + [b for b in t["plausibility"] if b["metric"] in ("target_reach", "velocity_error")]:
        for cell in block["cells"].values():
            assert cell["ours"]["by_construction"] and cell["lerp"]["by_construction"], block["metric"]
            assert not cell["ours_uncorrected"]["by_construction"] and not cell["rsmt"]["by_construction"]
            assert cell["ratio_ours_over_rsmt"] is None and cell["agrees_with_paper"] is None
            assert cell["vs"]["ours_vs_rsmt"]["outcome"] == "by construction" and cell["ours_beats_lerp"] is None
            assert cell["vs"]["ours_uncorrected_vs_rsmt"]["outcome"] != "by construction"
    skating = {b["metric"]: b for b in t["plausibility"]}["foot_skating"]["cells"]["pacing"]
    assert not skating["ours"]["by_construction"] and skating["vs"]["ours_vs_rsmt"]["outcome"] == "better"
    assert skating["vs"]["ours_uncorrected_vs_lerp"]["outcome"] == "worse"  # 0.35 vs the lerp's 0.30: a loss shown
    by_construction = sum(c["vs"]["ours_vs_rsmt"]["outcome"] == "by construction"
                          for b in t["blocks"] + t["plausibility"] for c in b["cells"].values())
    assert t["tally"]["ours_vs_rsmt"]["by construction"] == by_construction == 3 * len(GAITS)
    md = write_table1(t, tmp_path)["md"].read_text()
    assert "= target by construction" in md and "by construction (not counted)" in md
    assert "ours, no target correction vs linear interpolation" in md and "Verdicts counted" in md
    last_ours = next(line for line in md.splitlines() if line.startswith("| last frame, ours |"))
    assert "0.0" not in last_ours and last_ours.count("= target by construction") == len(GAITS)


def test_protocol_mismatch_is_refused_or_reported(rows):
    bad = dict(rows, ours=[rows_for(0.2, s, context=1) for s in range(3)])
    with pytest.raises(ValueError, match="context frames differ"):
        build_table1(bad)
    fewer = dict(rows, ours=[rows_for(0.2, s, sequences=4) for s in range(3)])
    t = build_table1(fewer, strict=False)
    assert any("test sequences" in w for w in t["warnings"])
    with pytest.raises(ValueError, match="no evaluation rows"):
        build_table1({"rsmt": rows["rsmt"]})


def test_writers(rows, tmp_path):
    t = build_table1(rows, provenance={"rsmt_run": "run_a", "ours_run": "run_b", "git": "1234abc"},
                     endpoint_corrected=())
    paths = write_table1(t, tmp_path)
    assert {p.name for p in paths.values()} == {"table1.md", "table1.csv", "table1.tex"}
    md = paths["md"].read_text()
    assert PAPER_LABEL in md and "run_a" in md and "ours vs RSMT" in md and "0.727" in md
    assert "±" in md and "## Provenance" in md
    with open(paths["csv"]) as fh:
        recs = list(csv.DictReader(fh))
    assert len(recs) == 2 * len(GAITS)
    r = next(x for x in recs if x["block"] == "last frame" and x["gait"] == "tripod")
    cell = t["blocks"][0]["cells"]["tripod"]
    assert float(r["rsmt_mean"]) == cell["rsmt"]["mean"] and float(r["ours_std"]) == cell["ours"]["std"]
    assert float(r["paper_reference_not_measured_rsmt"]) == 0.471 and r["lengths"] == "10 20"
    tex = paths["tex"].read_text()
    assert r"\begin{tabular}" in tex and r"\end{table}" in tex and r"run\_a" in tex
    # rows: header, "measured here", 2 blocks x (RSMT, ours, ratio, ours vs RSMT), paper label, 2 blocks x (RSMT, ours)
    assert tex.count(r"\\") == 1 + 1 + 2 * 4 + 1 + 2 * 2 and "paper (reference, not measured here)" in tex
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    assert all(not math.isnan(c["rsmt"]["mean"]) for b in t["blocks"] for c in b["cells"].values())


def test_baselines_and_plausibility_rows(rows, tmp_path):
    """Lerp / hold rows sit beside RSMT and ours; 'ours better than lerp?' follows each metric's direction."""
    def with_extra(base_rows, style):
        return [dict(r, style_accuracy=style, foot_skating=0.3) for r in base_rows]

    table_rows = {"rsmt": [with_extra(r, 0.5) for r in rows["rsmt"]], "ours": [with_extra(r, 0.9) for r in rows["ours"]],
                  "lerp": [with_extra(rows_for(0.25, 0), 0.95)], "hold": [with_extra(rows_for(0.9, 0), 0.1)]}
    gt = with_extra(rows_for(0.0, 0), 1.0)
    t = build_table1(table_rows, ground_truth=gt, endpoint_corrected=())
    assert list(t["methods"]) == ["hold", "lerp", "rsmt", "ours"]
    cell = t["blocks"][0]["cells"]["trotting"]
    # ours' mean over seeds 0-2 (0.2 + x + 0.05) equals lerp's seed-0 value (0.25 + x): a tie, not a win
    assert cell["ours"]["mean"] == pytest.approx(cell["lerp"]["mean"], abs=1e-12)
    assert cell["vs"]["ours_vs_lerp"]["outcome"] == "by construction"  # the lerp's last frame is the target
    whole = t["blocks"][1]["cells"]["trotting"]
    assert whole["ours_beats_lerp"] is None and whole["ours_vs_lerp"] == "tie"
    hold = t["blocks"][0]["cells"]["trotting"]["hold"]["mean"]
    assert hold > cell["ours"]["mean"]
    style = {b["key"]: b for b in t["plausibility"]}["style_accuracy"]["cells"]["trotting"]
    # 0.9 < 0.95 and higher is better for style; the lerp is one deterministic value, ours 3 equal seeds
    assert style["ours_beats_lerp"] is False and style["ours_vs_lerp"] == "worse"
    assert style["ground_truth"] == pytest.approx(1.0)
    paths = write_table1(t, tmp_path)
    md = paths["md"].read_text()
    assert "linear interpolation" in md and "hold last frame" in md and "ours vs linear interpolation" in md
    recs = list(csv.DictReader(paths["csv"].open()))
    assert {"lerp_mean", "hold_mean", "ground_truth", "ours_beats_lerp"} <= set(recs[0])
    assert {r["metric"] for r in recs} == {"l2_pos_last", "l2_pos_mean", "style_accuracy", "foot_skating"}


def test_style_accuracy_verdicts_prefer_the_higher_value(rows):
    table_rows = {"rsmt": [[dict(r, style_accuracy=0.6) for r in seed] for seed in rows["rsmt"]],
                  "ours": [[dict(r, style_accuracy=0.2) for r in seed] for seed in rows["ours"]]}
    t = build_table1(table_rows)
    style = {b["key"]: b for b in t["plausibility"]}["style_accuracy"]["cells"]["pacing"]
    assert style["ours_lower"] is False and style["ours_better"] == "worse"
