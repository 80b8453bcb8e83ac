"""Table I's intervals over data: the two-stage bootstrap over takes, and verdicts decided by intervals."""

import math

import numpy as np
import pytest

from quadgen.baselines.interpolation import hold_last_frame, linear_interpolation
from quadgen.data.dataset_build import build_dataset
from quadgen.data.formats import read_clip
from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, evaluate_inbetween, split_windows
from quadgen.metrics.take_bootstrap import PER_WINDOW, percentile_interval, take_counts, take_weights, weighted_metric
from quadgen.reports.table1 import TABLE_GAITS, build_table1, table1_markdown


def test_take_weights_resample_takes_once_for_every_length_then_windows_within_them():
    takes = {10: ["a"] * 6 + ["b"] * 3, 20: ["a"] * 4 + ["b"] * 2}
    w = take_weights(takes, 500, seed=3)
    assert w[10].shape == (500, 9) and w[20].shape == (500, 6)
    for n, names in takes.items():
        names = np.asarray(names)
        per_take = {t: w[n][:, names == t].sum(1) / (names == t).sum() for t in ("a", "b")}
        # stage 2 draws as many windows as the take has, once per time stage 1 drew the take: whole multiples
        assert all(np.allclose(v, np.round(v)) for v in per_take.values())
        assert np.allclose(per_take["a"] + per_take["b"], 2)  # two takes drawn per resample
        if n == 10:
            first = per_take
    # stage 1 is shared: a take drawn twice counts twice at every length
    assert all(np.allclose(first[t], per_take[t]) for t in ("a", "b"))
    assert 0 < np.mean(first["a"] == 2) < 1  # some resamples draw a twice, others not


def test_one_take_leaves_only_the_within_take_variation():
    w = take_weights({10: ["only"] * 5}, 200, seed=0)[10]
    assert np.allclose(w.sum(1), 5)
    x = {"v": [1.0, 2.0, 3.0, 4.0, 5.0], "num": [1.0, 1.0, 1.0, 1.0, 1.0], "den": [1.0, 2.0, 1.0, 2.0, 1.0]}
    means = weighted_metric(x, "v", w)
    assert means.min() >= 1.0 and means.max() <= 5.0 and means.std() > 0
    ratios = weighted_metric(x, "ratio", w, pooled=("num", "den"))
    assert np.allclose(ratios, w.sum(1) / (w @ np.asarray(x["den"])))
    assert all(math.isnan(v) for v in percentile_interval(np.array([np.nan, np.nan])))  # no finite draw


@pytest.fixture(scope="module")
def real_rows(mocap_dir):
    clips = [read_clip(p) for p in sorted((mocap_dir / "amp_a1").glob("*.txt")) if "LICENSE" not in p.name]
    ds = build_dataset(clips)
    cfg = InbetweenBenchmarkConfig(lengths=(10, 20), context_frames=10, bootstrap=0, style_accuracy=False)
    return ds, cfg, {"lerp": evaluate_inbetween(linear_interpolation, ds, cfg),
                     "hold": evaluate_inbetween(hold_last_frame, ds, cfg)}


def test_benchmark_rows_carry_each_window_and_its_take(real_rows):
    """The per-window values the bootstrap resamples are the benchmark's own: their mean is the row's value, and
    each window's take is the segment it was cut from."""
    ds, cfg, rows = real_rows
    for r in rows["lerp"]:
        if r["sequences"] == 0:
            assert PER_WINDOW not in r
            continue
        pw = r[PER_WINDOW]
        assert len(pw["take"]) == len(pw["l2_pos_mean"]) == r["sequences"]
        assert np.mean(pw["l2_pos_mean"]) == pytest.approx(r["l2_pos_mean"], rel=1e-12)
        origins = {s.origin for s in ds.segments_for(r["gait"], "test")}
        assert set(pw["take"]) <= origins
        _, _, takes = split_windows(ds, r["gait"], 10 + r["length"], "test", cfg.stride, with_takes=True)
        assert take_counts(takes) == take_counts(pw["take"])  # every window kept (fewer than max_sequences)


def test_interval_over_takes_brackets_the_real_value_and_is_shared_by_methods(real_rows):
    _, _, rows = real_rows
    r_lerp = next(r for r in rows["lerp"] if r["gait"] == "pacing" and r["length"] == 20)
    r_hold = next(r for r in rows["hold"] if r["gait"] == "pacing" and r["length"] == 20)
    assert r_lerp[PER_WINDOW]["take"] == r_hold[PER_WINDOW]["take"]  # the same windows for every method
    w = take_weights({20: r_lerp[PER_WINDOW]["take"]}, 1000, seed=0)[20]
    lo, hi = percentile_interval(weighted_metric(r_lerp[PER_WINDOW], "l2_pos_mean", w))
    assert lo < r_lerp["l2_pos_mean"] < hi
    # paired: the same draws for both methods, so the difference's interval is that of hold - lerp per draw
    diff = (weighted_metric(r_hold[PER_WINDOW], "l2_pos_mean", w) - weighted_metric(r_lerp[PER_WINDOW], "l2_pos_mean", w))
    d_lo, d_hi = percentile_interval(diff)
    assert d_lo > 0  # holding the last frame is far worse than the lerp over the whole clip on every draw


def _rows_with_windows(values_by_take: dict[str, list[float]], seed_shift: float) -> list[dict]:
    """Benchmark-like rows of one seed whose windows (per take) carry the values given (+ a per-seed shift)."""
    rows = []
    takes = [t for t, vs in values_by_take.items() for _ in vs]
    vals = [v + seed_shift for vs in values_by_take.values() for v in vs]
    for g in TABLE_GAITS:
        rows.append({"gait": g, "length": 20, "context_frames": 10, "sequences": len(vals),
                     "l2_pos_last": float(np.mean(vals)), "l2_pos_mean": float(np.mean(vals)),
                     PER_WINDOW: {"take": takes, "l2_pos_last": vals, "l2_pos_mean": vals}})
    return rows


def test_a_difference_one_take_reverses_is_within_the_interval_over_data():
    """Seeds agree (Welch's interval excludes 0) but the data do not: ours is lower on take a's windows and higher
    on take b's, so resampling takes puts 0 inside the interval: 'within interval', not a win. Where every take
    agrees, the verdict is 'better'."""
    ours_vals = {"a": [0.10, 0.11, 0.12, 0.10], "b": [0.50, 0.52]}
    rsmt_vals = {"a": [0.40, 0.41, 0.42, 0.40], "b": [0.20, 0.21]}
    rows = {"ours": [_rows_with_windows(ours_vals, 0.001 * s) for s in range(3)],
            "rsmt": [_rows_with_windows(rsmt_vals, 0.001 * s) for s in range(3)]}
    t = build_table1(rows, endpoint_corrected=(), paper_reference=False, resamples=2000)
    v = t["blocks"][1]["cells"]["pacing"]["vs"]["ours_vs_rsmt"]
    assert v["seed_interval"][1] < 0  # over seeds ours is clearly lower (the mean over windows is)
    assert v["data_interval"][0] < 0 < v["data_interval"][1] and v["outcome"] == "within interval"
    assert t["windows_per_take"]["pacing"] == {"a": {20: 4}, "b": {20: 2}}
    md = table1_markdown(t)
    assert "- pacing: a (20: 4); b (20: 2)" in md and "interval over data" in md
    agree = {"ours": [_rows_with_windows({"a": [0.1, 0.11], "b": [0.12, 0.1]}, 0.001 * s) for s in range(3)],
             "rsmt": [_rows_with_windows({"a": [0.4, 0.41], "b": [0.42, 0.4]}, 0.001 * s) for s in range(3)]}
    t2 = build_table1(agree, endpoint_corrected=(), paper_reference=False)
    v2 = t2["blocks"][1]["cells"]["pacing"]["vs"]["ours_vs_rsmt"]
    assert v2["outcome"] == "better" and v2["counted"] and v2["data_interval"][1] < 0
    cell = t2["blocks"][1]["cells"]["pacing"]["ours"]
    assert cell["data_interval"][0] <= cell["mean"] <= cell["data_interval"][1]
