"""The report builder from synthetic inputs: every table value and figure in both pages, CSVs, atomic failure."""

import csv
import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from quadgen.reports import report as R
from quadgen.reports.layout import num_text, pm_text, table1_grids
from quadgen.reports.figures import save_figure
from quadgen.reports.table1 import TABLE_GAITS, build_table1

VOID = {"meta", "img", "br", "hr", "link", "input"}


class StrictHTML(HTMLParser):
    """Fails on a closing tag that does not match the open one; collects table cells per table id."""

    def __init__(self):
        super().__init__()
        self.stack, self.errors, self.tables, self.imgs = [], [], {}, []
        self._table = self._cell = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.imgs.append(attrs)
        if tag not in VOID:
            self.stack.append(tag)
        if tag == "table":
            self._table = attrs.get("id")
            self.tables[self._table] = []
        if tag in ("td", "th"):
            self._cell = ""

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
            return
        self.stack.pop()
        if tag in ("td", "th"):
            self.tables[self._table].append(self._cell)
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


def parse_html(text):
    p = StrictHTML()
    p.feed(text)
    p.close()
    assert not p.errors and p.stack == [], (p.errors, p.stack)
    return p


def eval_rows(base, seed):
    return [{"gait": g, "length": n, "context_frames": 10, "sequences": 4, "l2_pos_last": base + 0.011 * i + 0.001 * n
             + 0.02 * seed, "l2_pos_mean": (base + 0.013 * i) / 3 + 0.01 * seed}
            for i, g in enumerate(TABLE_GAITS) for n in (10, 20)]


def small_png(path, seed):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1.5), dpi=60)
    FigureCanvasAgg(fig)
    fig.add_subplot(1, 1, 1).plot(np.random.default_rng(seed).random(10))
    return save_figure(fig, path)


@pytest.fixture
def inputs(tmp_path):
    table1 = build_table1({"rsmt": [eval_rows(0.5, s) for s in range(2)], "ours": [eval_rows(0.2, s) for s in range(2)]},
                          provenance={"ours_run": "run-ours"})
    mocap = [{"gait": g, "simulator": sim, "tracking_rmse": 0.1 + 0.01 * i + j * 0.003, "tracking_rmse_std": 0.004,
              "fall_rate": 0.05 * i, "gait_similarity": 0.8 - 0.01 * i, "energy": 1234.5 + 10 * i}
             for i, g in enumerate(("trotting", "pacing")) for j, sim in enumerate(("mujoco", "pybullet"))]
    generated = [{**r, "tracking_rmse": r["tracking_rmse"] - 0.02, "gait_similarity": r["gait_similarity"] - 0.1,
                  "energy": r["energy"] + 100.0} for r in mocap]
    figs_src = tmp_path / "src"
    figures = [(small_png(figs_src / "tracking.png", 0), "Command tracking, trotting, MuJoCo"),
               (small_png(figs_src / "a" / "gait.png", 1), "Gait phase"),
               (small_png(figs_src / "b" / "gait.png", 2), "Gait phase, generated arm")]
    manifest = {"robot": "aliengo", "fps": 50.0, "content_hash": "abc123",
                "totals": {"frames": 1700, "real": {"frames": 1500}, "synthetic": {"frames": 200}},
                "gaits": {g: {sp: {"segments": 2 + k, "frames": 400 + 100 * k + 50 * i, "seconds": (400 + 100 * k) / 50,
                                   "real": {"frames": 300 + 100 * k}, "synthetic": {"frames": 100 + 50 * i - 0}}
                              for k, sp in enumerate(("train", "test"))}
                          for i, g in enumerate(("trotting", "pacing"))}}
    provenance = {"git_commit": "0123abcd", "config_hash": "cafe42",
                  "mlflow_run_ids": {"table1": "r1", "amp_comparison": "r2"}}
    return R.ReportInputs(profile="smoke", table1=table1, amp_comparison=R.compare_arms(mocap, generated),
                          figures=figures, manifest=manifest, provenance=provenance,
                          notes=["smoke profile: 2 seeds, numbers are not the paper's | not final"])


def test_report_contains_every_table_value_and_figure(inputs, tmp_path):
    out = tmp_path / "report"
    res = R.build_report(inputs, out)
    md, _page = res.markdown.read_text(), res.html.read_text()
    assert set(res.tables) == {"table1", "amp_comparison", "manifest", "provenance"}
    for name in ("manifest", "provenance"):  # printed as they are
        for row in res.tables[name]:
            for v in row.values():
                assert R.format_value(v) in md, (name, v)
    # Table I in the paper's layout: every method's mean ± std, every gait, both blocks; the long rows in the CSV
    for block in inputs.table1["blocks"]:
        assert f"| **{block['label']}** |" in md
        for cell in block["cells"].values():
            for m in ("rsmt", "ours"):
                # a value set by construction (ours' target-corrected last frame) is printed as such, not as a number
                assert (("= target (c)" if cell[m]["by_construction"] else pm_text(cell[m])) in md), (block["key"], m)
            assert cell["ours"]["by_construction"] is (block["metric"] == "l2_pos_last")
    # The AMP table: one row per gait, arm and simulator
    for r in res.tables["amp_comparison"]:
        if r["metric"] == "fall_rate":
            for arm in ("mocap", "generated"):
                assert f"| {arm} | {r['simulator']} | – | " in md  # no seed counts given
                assert num_text(r[arm]) in md
    assert "[table1.csv](table1.csv)" in md and "[amp_comparison.csv](amp_comparison.csv)" in md
    # spot checks that the values are the inputs' ones
    t1 = {(r["block"], r["gait"]): r for r in res.tables["table1"]}
    cell = inputs.table1["blocks"][1]["cells"]["gallop"]  # the whole clip (the last frame of ours is the target)
    assert t1[("whole clip", "gallop")]["ours_mean"] == pytest.approx(cell["ours"]["mean"])
    assert pm_text(cell["ours"]) in md
    amp = {(r["gait"], r["simulator"], r["metric"]): r for r in res.tables["amp_comparison"]}
    r = amp[("pacing", "pybullet", "tracking_rmse")]
    assert r["generated_minus_mocap"] == pytest.approx(-0.02)
    assert r["point_leader"] == "generated"  # lower RMSE
    assert amp[("pacing", "pybullet", "gait_similarity")]["point_leader"] == "mocap"  # higher similarity
    assert amp[("trotting", "mujoco", "energy")]["point_leader"] == "mocap"
    man = {(r["gait"], r["split"]): r for r in res.tables["manifest"]}
    assert man[("pacing", "test")]["frames"] == 550 and man[("pacing", "test")]["synthetic_frames"] == 150
    prov = {r["key"]: r["value"] for r in res.tables["provenance"]}
    assert prov["profile"] == "smoke" and prov["mlflow_run_ids.table1"] == "r1" and prov["git_commit"] == "0123abcd"
    assert prov["table1.ours_run"] == "run-ours"  # build_table1's own provenance is kept
    assert [r["gait"] for r in res.tables["amp_comparison"]][:1] == ["trotting"]  # the arms' order
    assert "- smoke profile: 2 seeds, numbers are not the paper's | not final" in md  # caveats printed as given
    # figures: copied beside the report, every Markdown link resolves, same-named sources kept apart
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert links == list(res.figures) and len(set(links)) == 3
    for rel in links:
        assert (out / rel).is_file() and (out / rel).stat().st_size > 0
    assert [c for c in res.figures.values()] == [c for _, c in inputs.figures]
    # CSVs beside the report parse back to the same rows
    for name, rows in res.tables.items():
        with open(res.csv[name], newline="") as fh:
            back = list(csv.DictReader(fh))
        assert len(back) == len(rows) and list(back[0]) == list(rows[0])
    doc = json.loads(res.json.read_text())
    assert doc["format"] == "quadgen-report" and set(doc["tables"]) == set(res.tables)


def test_html_is_well_formed_self_contained_and_has_the_same_tables(inputs, tmp_path):
    res = R.build_report(inputs, tmp_path / "report")
    page = res.html.read_text()
    p = parse_html(page)
    assert set(p.tables) == {"table-table1_layout", "table-amp_layout", "table-manifest", "table-provenance"}
    for name in ("manifest", "provenance"):
        rows = res.tables[name]
        cols = list(rows[0])
        expected = cols + [R.format_value(r.get(c)) for r in rows for c in cols]
        assert p.tables[f"table-{name}"] == expected, name
    # the paper-layout grids hold the same cells as the Markdown
    grid = table1_grids(inputs.table1)[0]
    expected = list(grid.columns)
    for i, row in enumerate(grid.rows):
        if i in grid.sections:
            expected.append(grid.sections[i])
        expected += [c.text for c in row]
    assert p.tables["table-table1_layout"] == expected
    assert len(p.imgs) == len(res.figures)
    for img, rel in zip(p.imgs, res.figures):  # figures embedded, no external file needed
        assert img["src"].startswith("data:image/png;base64,") and img["data-source"] == rel
        import base64

        assert base64.b64decode(img["src"].split(",", 1)[1]) == (res.out_dir / rel).read_bytes()
    assert "smoke profile: 2 seeds" in page


def test_missing_figure_fails_clearly_and_keeps_the_last_report(inputs, tmp_path):
    out = tmp_path / "report"
    R.build_report(inputs, out)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    bad = R.ReportInputs(**{**inputs.__dict__, "figures": list(inputs.figures) + [(tmp_path / "nope.png", "lost")],
                            "profile": "cpu"})
    with pytest.raises(FileNotFoundError, match=r"figure 4 \('lost'\) not found at .*nope.png"):
        R.build_report(bad, out)
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith((".tmp-", ".old-"))]


def test_failure_while_writing_keeps_the_last_report(inputs, tmp_path, monkeypatch):
    out = tmp_path / "report"
    R.build_report(inputs, out)
    before = (out / "report.md").read_text()

    def boom(*args, **kwargs):
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(R, "render_html", boom)  # the HTML renderer build_report calls
    changed = R.ReportInputs(**{**inputs.__dict__, "profile": "paper"})
    with pytest.raises(RuntimeError, match="simulated"):
        R.build_report(changed, out)
    assert (out / "report.md").read_text() == before and "Profile: smoke." in before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith((".tmp-", ".old-"))]
    monkeypatch.undo()
    res = R.build_report(changed, out)  # a good build replaces it
    assert "Profile: paper." in res.markdown.read_text()


def test_bad_inputs_are_named(inputs, tmp_path):
    rows = R.compare_arms([{"gait": "trotting", "simulator": "mujoco", "fall_rate": 0.1}],
                          [{"gait": "trotting", "simulator": "mujoco", "fall_rate": 0.0}])
    assert rows[0]["metric"] == "fall_rate"
    assert R.amp_comparison_rows(rows)[0]["point_leader"] == "generated"
    with pytest.raises(ValueError, match="lacks fields \\['generated'\\]"):
        R.amp_comparison_rows([{"gait": "g", "simulator": "s", "metric": "m", "mocap": 1.0}])
    with pytest.raises(ValueError, match="'mocap' is 'high', not a number"):
        R.amp_comparison_rows([{"gait": "g", "simulator": "s", "metric": "m", "mocap": "high", "generated": 1}])
    with pytest.raises(ValueError, match="one arm only"):
        R.compare_arms([{"gait": "a", "simulator": "s", "x": 1.0}], [{"gait": "b", "simulator": "s", "x": 1.0}])
    with pytest.raises(ValueError, match="no 'gaits'"):
        R.build_report(R.ReportInputs(profile="smoke", manifest={"robot": "aliengo"}), tmp_path / "r1")
    # an unrelated folder is never replaced
    other = tmp_path / "mine"
    other.mkdir()
    (other / "keep.txt").write_text("data")
    with pytest.raises(FileExistsError, match="not a previous report"):
        R.build_report(inputs, other)
    assert (other / "keep.txt").read_text() == "data"


def test_minimal_report_and_formatting(tmp_path):
    import pandas as pd

    df = pd.DataFrame([{"gait": "trotting", "simulator": "mujoco", "metric": "survival", "mocap": 0.9,
                        "generated": 0.95, "mocap_std": 0.05, "generated_std": 0.05, "unit": "fraction"}])
    res = R.build_report(R.ReportInputs(profile="smoke", amp_comparison=df), tmp_path / "r")
    md = res.markdown.read_text()
    assert res.tables["amp_comparison"][0]["point_leader"] == "generated (within std)"
    assert "Not produced by this run." in md and "No figures." in md  # absent sections say so
    assert set(res.tables) == {"amp_comparison", "provenance"}
    parse_html(res.html.read_text())
    assert [R.format_value(v) for v in (None, float("nan"), True, 3, 0.0, 0.123456, 12345.6, 0.00012)] == \
        ["–", "–", "yes", "3", "0", "0.1235", "1.235e+04", "1.200e-04"]
    assert R.format_value(np.float32(0.5)) == "0.5"


def test_sections_become_tables_csvs_and_headings_and_table1_can_be_left_out(tmp_path):
    rows = [{"gait": "trotting", "simulator": "mujoco", "metric": "survival", "mocap": 0.9, "generated": 0.95}]
    targets = [{"gait": "trotting", "arm": "mocap", "target": "footfall similarity", "value": 0.8123, "met": True},
               {"gait": "tripod", "arm": "generated", "target": "footfall similarity", "value": 0.41, "met": False}]
    inputs = R.ReportInputs(profile="cpu", amp_comparison=rows, show_table1=False,
                            sections=[R.ReportSection("targets", "Targets per policy", "How to read it.", targets)])
    res = R.build_report(inputs, tmp_path / "amp")
    md = res.markdown.read_text()
    assert "## Targets per policy" in md and "How to read it." in md and "0.8123" in md and "0.41" in md
    assert "Table I" not in md
    with open(res.csv["targets"], newline="") as f:
        assert [r["value"] for r in csv.DictReader(f)] == ["0.8123", "0.41"]
    assert json.loads(res.json.read_text())["tables"]["targets"]["rows"][1]["met"] is False
    parse_html(res.html.read_text())
    for bad in ("provenance", "not a name", "targets"):
        sections = [R.ReportSection("targets", "T", "", targets), R.ReportSection(bad, "B", "", targets)]
        with pytest.raises(ValueError, match="section name"):
            R.build_report(R.ReportInputs(profile="cpu", amp_comparison=rows, sections=sections), tmp_path / "bad")
    with pytest.raises(ValueError, match="no rows"):
        R.build_report(R.ReportInputs(profile="cpu", sections=[R.ReportSection("empty", "E", "", [])]),
                       tmp_path / "bad")
