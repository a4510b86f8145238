"""The report a reader can trust: REPORT.md and its figures against the runs' data.

One ``--quick`` paper run (T = 12 s, so case 2's BSMC run diverges inside it and the
four case-2 runs differ in length) is made in this process with every figure's
content recorded as it is saved: its axes limits, the end markers of diverged runs,
its legend and its texts. The tests read REPORT.md, metrics.json and those records
and fail on statements a figure or the data contradict. Smaller tests drive the
report and figure functions with hand-made runs.
"""
import contextlib
import io
import json
import math
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from harness.paper import figures, report as rep, study_report  # noqa: E402
from harness.cosim.master import COLUMNS, RunResult, RunSpec  # noqa: E402

T_QUICK = 12.0


# -- recording what each saved figure shows ------------------------------------------------
def _record(fig):
    axes = []
    for ax in fig.axes:
        xl, yl = ax.get_xlim(), ax.get_ylim()
        xs = []
        for ln in ax.get_lines():
            if ln.get_marker() == "X" and len(ln.get_xdata()) and ln.get_transform() == ax.transData:
                xs += list(zip(map(float, ln.get_xdata()), map(float, ln.get_ydata())))
        axes.append({"xlim": xl, "ylim": yl, "X": xs, "is3d": hasattr(ax, "get_zlim"),
                     "texts": [t.get_text() for t in ax.texts], "title": ax.get_title()})
    legends = [t.get_text() for lg in fig.legends + [a.get_legend() for a in fig.axes if a.get_legend()]
               for t in lg.get_texts()]
    return {"axes": axes, "legend": legends, "suptitle": fig._suptitle.get_text() if fig._suptitle else ""}


@pytest.fixture(scope="module")
def paper_run(fmus, tmp_path_factory):
    """``(folder, REPORT.md text, metrics.json, {figure name: record})`` of a quick paper run
    (its printed output in ``<folder>_log.txt`` next to it)."""
    from harness.cli import main
    out = tmp_path_factory.mktemp("paper")
    seen = {}
    original = Figure.savefig

    def savefig(self, fname, *a, **kw):
        seen[str(fname).replace(str(out) + "/", "")] = _record(self)
        return original(self, fname, *a, **kw)
    mp = pytest.MonkeyPatch()
    mp.setattr(Figure, "savefig", savefig)
    log = io.StringIO()
    try:       # the command line (``auv-harness paper``) in this process; its stderr kept
        with contextlib.redirect_stderr(log), contextlib.redirect_stdout(log):
            rc = main(["--fmus", str(fmus["AUVController"].parent), "paper", "--quick", "--T",
                       str(T_QUICK), "--jobs", "2", "--out", str(out)])
    finally:
        mp.undo()
    (out.parent / f"{out.name}_log.txt").write_text(f"exit status {rc}\n{log.getvalue()}")
    assert rc == 0, log.getvalue()[-3000:]
    path = out / "REPORT.md"
    return out, path.read_text(), json.loads((out / "metrics.json").read_text()), seen


def _section(text, title):
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert m, f"no section {title!r}"
    return m.group(1)


CLAIMS = "Paper claims against this run (benchmark vehicle, Gauss-Seidel)"


def _page(out, key):
    """The text of a page REPORT.md links (:data:`harness.paper.report.PAGES`)."""
    return (out / rep.PAGES[key][0]).read_text()


def _pages(out):
    """``{path: text}`` of REPORT.md and every page it links."""
    return {p: (out / p).read_text() for p in ["REPORT.md"] + [v[0] for v in rep.PAGES.values()]
            if (out / p).exists()}


def _paper_text():
    """The paper's text (the seed the project reproduces), found above the repository."""
    from pathlib import Path
    for d in Path(__file__).resolve().parents:
        p = d / "shared" / "seeds" / "000_2df304f2c2c9fc18.txt"
        if p.is_file():
            return p.read_text(encoding="utf-8")
    return None


def _claims(text):
    rows = []
    for ln in _section(text, CLAIMS).splitlines():
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0].isdigit():
            rows.append(cells)
    return rows


# -- the report -------------------------------------------------------------------------
def test_summary_is_short_and_its_counts_are_the_tables(paper_run):
    _, text, _, _ = paper_run
    head = text.split("## Summary", 1)[0]
    assert text.index("## Summary") < text.index("## Paper claims")      # the summary opens it
    summary = [ln for ln in _section(text, "Summary").splitlines() if ln.strip()]
    assert 4 <= len(summary) <= 8 and all(ln.startswith("- ") for ln in summary), summary
    assert all(len(ln) <= 420 for ln in summary), max(summary, key=len)      # short bullets
    rows = _claims(text)
    verdicts = [r[4] for r in rows]
    m = re.search(r"Claims: (\d+) of (\d+) reproduced", summary[0])
    assert m and int(m.group(1)) == verdicts.count("reproduced") and int(m.group(2)) == len(rows)
    assert set(verdicts) <= set(rep.VERDICTS)
    assert "Beyond the paper" in " ".join(summary) and len(head.splitlines()) < 6
    beyond = _page(paper_run[0], "extensions")
    from harness.paper import extensions_report as ext
    doc = ext.load()
    if doc is None:
        assert "No benchmark result file" in beyond
    else:     # the counts of the section are those of the committed result file
        ok, n = ext._count(ext._pick(doc["rows"], preset="benchmark", limits="none",
                                     law="extensions", master="gauss-seidel"))
        assert f"| benchmark | none | extensions | {ok}/{n} |" in beyond


def test_extensions_section_counts_and_lists_every_run():
    from harness.paper import extensions_report as ext
    rows = [dict(preset=p, case=c, limits=li, law=law, method=m, master=ma,
                 status="ok" if (m == "Proposed" or law == "paper") else "diverged",
                 reason="" if m == "Proposed" else "pitch reached the singularity", rmse=0.1,
                 final_mae=0.01, peak_X=1.0, peak_M=2.0, peak_N=3.0)
            for p in ("benchmark", "remus100") for c in (1, 2) for li in ("none", "realistic")
            for law in ("paper", "extensions") for m in ext.ORDER for ma in ext.MASTERS]
    doc = {"rows": rows, "command": "python -m harness.studies.extensions", "commit": "abc",
           "date": "today", "wall_time_s": 1.0, "extensions": {"kinematic_law": 2},
           "limits": {"benchmark": {"X_max": 500.0, "M_max": 100.0, "N_max": 100.0}},
           "limit_sources": {"benchmark": "assumed"}, "feasibility": []}
    sec = "\n".join(ext.section(doc))
    assert "| benchmark | none | paper | 8/8 | 8/8 | 8/8 |" in sec
    assert "| remus100 | realistic | extensions | 2/8 | 2/8 | 2/8 |" in sec
    app = ext.appendix(doc)
    assert sum(ln.count("| diverged |") for ln in app) == 72     # 2 x 2 x 2 x 3 methods x 3 masters
    assert "24/24 runs track with the paper's law, 6/24 with all extensions on" in \
        ext.summary_line(doc)
    # the verdict names the methods that track in every case and master, per preset
    assert ("benchmark under its realistic limits: Proposed track in every case and master; "
            "remus100 under its realistic limits: Proposed track") in ext.summary_line(doc)
    # the cost line gives the RMSE ranges of the rows
    assert "case 1: paper RMSE 0.1-0.1 m, last 20 s 0.01-0.01 m (4 of 4 methods track)" in sec


def test_monte_carlo_lines_rank_the_failing_draws_by_their_need():
    from harness.paper import extensions_report as ext
    values = json.dumps({"plant.m1": 258.0, "plant.m2": 223.0})
    doc = {"samples": 200, "draws_m1_above_m2": 25,
           "need_N": {"2": {"min": 9.0, "median": 36.0, "max": 70.0,
                            "sorted_desc": [70.0, 65.0, 60.0]}},
           "not_ok": [{"method": "Proposed", "case": 2, "status": "lost", "values": values,
                       "need_N": 65.0},
                      {"method": "NTSMC", "case": 2, "status": "lost", "values": values,
                       "need_N": 70.0},
                      {"method": "Proposed", "case": 2, "status": "lost", "values": values,
                       "need_N": 25.4}]}
    text = " ".join(ext._mc_need_lines(doc))
    assert "of 9-70 N.m (median 36) against N_max = 100 N.m" in text
    assert "65 N.m (lost; the 2nd largest need; m1/m2 = 1.16)" in text
    assert "25 N.m (lost; not among the 10 largest; m1/m2 = 1.16)" in text
    assert "70 N.m" not in text.split("Proposed's runs")[1]     # NTSMC's run is not Proposed's
    assert "25 of the 200 draws have m1 > m2" in text


def test_claims_table_cells_are_short_and_notes_numbered(paper_run):
    _, text, _, _ = paper_run
    rows = _claims(text)
    assert len(rows) >= 10
    for r in rows:
        assert all(len(c) <= 160 for c in r), r
        assert r[3].endswith(f"[{r[0]}]")
    notes = re.findall(r"^(\d+)\. ", _section(text, CLAIMS), re.M)
    assert [int(n) for n in notes] == list(range(1, len(rows) + 1))


def test_total_variation_is_compared_over_one_duration(paper_run):
    _, text, doc, _ = paper_run
    runs = doc["runs"]["benchmark"]
    for r in _claims(text):
        if "TV(" not in r[3]:
            continue
        case = int(re.match(r"Case (\d)", r[1]).group(1))
        reach = [runs[f"case{case}_{m}"]["t_reached"] for m in rep.ORDER]
        if r[4] == "not comparable":
            continue
        m = re.search(r"over 0-([\d.]+) s", r[3])
        assert m, r
        assert float(m.group(1)) <= min(reach) + 1e-6, (r, reach)   # never beyond the shortest run
    # at T = 12 s case 2's BSMC stops early: its window is shorter than the run
    c2 = next(r for r in _claims(text) if r[1].startswith("Case 2") and "smoothest control" in r[1])
    assert float(re.search(r"over 0-([\d.]+) s", c2[3]).group(1)) < T_QUICK - 1
    # the metrics appendix gives each run's duration next to its totals
    assert "| until [s] |" in _page(paper_run[0], "metrics")


def test_no_percentile_from_fewer_than_20_draws(paper_run):
    out, _, _, _ = paper_run
    text = "\n".join(_pages(out).values())
    for block in re.split(r"\n(?=\S)", text):
        if "95th pct" not in block:
            continue
        draws = re.search(r"(\d+) draws", block)
        assert draws and int(draws.group(1)) >= study_report.MIN_DRAWS_PERCENTILE, block[:300]
    mc = _page(out, "mc")
    assert "min-max" in mc and "95th pct" not in mc        # the quick run has 2 draws


def test_no_negative_zero_and_units_right(paper_run):
    out, _, _, _ = paper_run
    text = "\n".join(_pages(out).values())
    assert not re.search(r"(?<![\w.\-])-0(?![\d.])", text), re.search(r".{40}(?<![\w.\-])-0(?![\d.]).{40}", text)
    assert "rad/s per metre" not in text
    assert re.search(r"v_p = [\d.]+ m/s", text)
    assert "the NTSMC gains" not in text
    gain_map = next(ln for ln in text.splitlines() if ln.startswith("- `case2_gain_map`"))
    assert "of Proposed" in gain_map and "NTSMC" not in gain_map.split("):")[0]
    # a run with a large RMSE that "tracks" says what tracking means: its final error
    assert "| final 20 s MAE [m] |" in _page(out, "limits")
    # the search that produced the gains is named with its budget
    tuned = _page(out, "tuned")
    assert re.search(r"\d+ candidates per method", tuned) and "maxiter=" in tuned


def test_report_statements_about_figures_hold(paper_run):
    out, text, doc, seen = paper_run
    # the mechanism table's runs are all drawn in its figure
    sec = _page(out, "case2").split("\n\nAt t = 0")[0]
    table = [ln.split("|")[1].strip() for ln in sec.splitlines()
             if ln.startswith("| ") and not ln.startswith("| run ") and "---" not in ln]
    assert "all of them are drawn in [figures/studies/case2_mechanism.png]" in sec
    legend = " ".join(seen["figures/studies/case2_mechanism.png"]["legend"])
    assert len(table) == 6 and all(name in legend for name in table), (table, legend)
    # every X of a diverged run sits inside its axes (the sensitivity plots draw it in a strip
    # above the axes, which the report says); every diverged main run has its X
    for name, rec in seen.items():
        if "sensitivity_" in name:
            continue
        for ax in rec["axes"]:
            if ax["is3d"]:
                continue
            for x, y in ax["X"]:
                assert ax["xlim"][0] <= x <= ax["xlim"][1] and ax["ylim"][0] <= y <= ax["ylim"][1], \
                    (name, x, y, ax["xlim"], ax["ylim"])
    diverged = [k for k, m in doc["runs"]["benchmark"].items() if m["status"] != "ok"]
    assert diverged, "the quick run should have a diverged run (case 2 BSMC at T = 12 s)"
    assert any(ax["X"] for ax in seen["figures/case2_control_inputs.png"]["axes"])
    # what a control figure leaves off its shared scale is said with its peak and time
    for name in ("figures/fig08_case1_control.png", "figures/case2_control_inputs.png"):
        clips = [t for ax in seen[name]["axes"] for t in ax["texts"] if t.startswith("off scale")]
        assert all(re.match(r"off scale: peak \S+ N(\.m)? at [\d.]+ s$", t) for t in clips), clips
        assert "min-max band" in " ".join(seen[name]["legend"])      # the band has a legend entry
    # the figure list of the report names only figures that were written
    listed = re.findall(r"\]\(\.\./figures/([\w./]+\.png)\)", _page(out, "figures"))
    assert "fig09_case2_disturbance.png" in listed
    for name in listed:
        assert (out / "figures" / name).exists(), name


def test_eso_convergence_time_is_never_stated_without_its_criterion(paper_run):
    _, text, _, _ = paper_run
    # the rows of the convergence-time claim: "ESO median ..." when estimates converged, else
    # "ESO: 0 of n converged" (the quick run ends before the switches at 50 s and 100 s)
    rows = [r for r in _claims(text) if re.search(r"\bESO( median|: \d+ of \d+ converged)", r[3])]
    assert len(rows) == 2, [r[3] for r in _claims(text)]         # one per case
    for r in rows:
        note = re.search(rf"^{r[0]}\. (.*)$", text, re.M).group(1)
        assert "pointwise criterion" in note.lower() and "sliding-window" in note


def test_report_is_read_in_five_minutes_and_every_link_resolves(paper_run):
    out, text, _, _ = paper_run
    assert len(text.splitlines()) <= 250, len(text.splitlines())
    pages = _pages(out)
    assert set(rep.PAGES[k][0] for k in ("case2", "residual", "observers", "limits", "tuned", "mc",
                                         "extensions", "sea", "field", "metrics", "sensitivity", "sto",
                                         "figures")) <= set(pages)
    linked = set()
    for path, page in pages.items():
        for target in re.findall(r"\]\(([^)\s]+)\)", page):
            if "://" in target:
                continue
            full = (out / path).parent / target.split("#")[0]
            assert full.resolve().exists(), (path, target)
            linked.add(str(full.resolve().relative_to(out.resolve())))
        if path != "REPORT.md":
            assert "[Back to the report](../REPORT.md)" in page, path
    # every page is reached from REPORT.md
    assert {v[0] for v in rep.PAGES.values()} <= linked | {"REPORT.md"}, linked


def test_claims_quote_the_paper(paper_run):
    _, text, _, _ = paper_run
    paper = _paper_text()
    if paper is None:
        pytest.skip("the paper's text (shared/seeds/000_2df304f2c2c9fc18.txt) is not above this checkout")
    norm = lambda x: re.sub(r"\s+", " ", x)                              # noqa: E731
    paper = norm(paper)
    for r in _claims(text):
        quotes = re.findall(r'"([^"]+)"', r[1])
        assert quotes, r                                           # every claim is in the paper's words
        for q in quotes:
            assert norm(q) in paper, (r[0], q)


def test_outcomes_that_depend_on_the_stepping_order_say_so(paper_run):
    out, text, doc, _ = paper_run
    jac = doc["studies"]["jacobi"]
    gs = doc["runs"]["benchmark"]
    from harness.metrics import outcome
    differ = [k for k in gs if outcome(gs[k]) != outcome(jac[k]["jacobi"])]
    sec = _section(text, "The stepping order decides case 2")
    for k in differ:
        case, method = k.split("_", 1)
        assert f"{case.replace('case', 'case ')} {method} (" in sec, (k, sec)
    # the summary names the stepping order wherever a case's outcome depends on it
    for ln in _section(text, "Summary").splitlines():
        m = re.match(r"- \*\*Case (\d)\*\*", ln)
        if m and any(k.startswith(f"case{m.group(1)}_") for k in differ):
            assert "Gauss-Seidel" in ln and "Jacobi" in ln, ln


def test_still_diverging_says_under_which_limits():
    from harness.studies.tune import LIMITS
    facts = {"tuned": {"remus100": {"evaluations": "80-160", "budget": "de",
                                    "still_diverge": "still diverging: Proposed case 1"}}}
    md = "\n".join(rep._findings_md({}, {}, facts, {"tuned": ["x"]}, {}, None))
    lim = LIMITS["remus100"]
    assert (f"remus100 (X_max {lim['X_max']:g} N, M_max = N_max {lim['M_max']:g} N.m): 80-160 "
            "candidates per method, with the searched gains still diverging: Proposed case 1") in md


# -- the pieces, with hand-made runs ----------------------------------------------------------
def test_fmt_never_writes_negative_zero():
    # -k_psi sin(psi_e) with psi_e = 0 is -0.0, which "g" formatting writes as "-0"
    assert f"{-3.0 * math.sin(0.0):.3g}" == "-0"
    assert rep.fmt(-3.0 * math.sin(0.0), 3) == "0" and study_report._f(-0.0) == "0"
    assert rep.fmt(-0.0001, 3) == "-0.0001" and study_report._f(-2.5) == "-2.5" and rep.fmt(None) == "n/c"


def _m(rmse, t_reached=150.0, tv=1.0, status="ok"):
    return {"status": status, "message": "stopped", "t_reached": t_reached,
            "tracking": {"rmse": rmse, "mae": rmse / 2, "final_mae_20s": 0.1, "t_first_1m": 1.0},
            "control": {f"tv_{n}": tv * t_reached for n in "XMN"}}


def test_smoothness_and_reduction_claims_compare_like_with_like():
    runs = {(2, "Proposed"): _m(0.5), (2, "NTSMC"): _m(0.6),
            (2, "BDSC_ESO"): _m(0.7, tv=5.0), (2, "BSMC"): _m(3.0, t_reached=9.2, tv=50.0, status="diverged")}
    rows = rep.claims(runs)
    smooth = next(r for r in rows if "smoothest" in r[0])
    assert smooth[3] == "not comparable"         # BSMC's total covers 9.2 s, the others' 150 s
    common = {2: {"t": 9.1, "Proposed": [1, 1, 1], "NTSMC": [2, 2, 2], "BDSC_ESO": [5, 5, 5],
                  "BSMC": [40, 40, 40]}}
    smooth = next(r for r in rep.claims(runs, common) if "smoothest" in r[0])
    assert smooth[3] == "reproduced" and "over 0-9.1 s" in smooth[2] and "BSMC at 9.2 s" in smooth[4]
    # case 2's words are "the smoothest": Proposed against each other method, NTSMC included
    common[2]["NTSMC"] = [0.5, 2, 2]
    smooth = next(r for r in rep.claims(runs, common) if "smoothest" in r[0])
    assert smooth[3] == "partly" and "TV(4)/min TV(1,2,3)" in smooth[2]
    red = next(r for r in rows if "30.6" in r[0])
    assert "BSMC" not in red[2] and "left out: case 2 BSMC (stopped at 9.2 s)" in red[4]


def _run(method, T=30.0, h=0.05, stop=None, spike=0.0):
    t = np.arange(0, T if stop is None else stop, h)
    data = np.zeros((len(t), len(COLUMNS)))
    col = {c: i for i, c in enumerate(COLUMNS)}
    data[:, 0] = t
    data[:, col["x"]] = 0.1
    for ch in ("du", "dq", "dr"):
        data[:, col["tau_" + ch]] = 5.0
        data[:, col["tau_" + ch + "_hat"]] = 5.0 + np.sin(t)
    for n in ("X", "M", "N"):
        data[:, col[n]] = 100 * np.sin(t) + 30 * (-1) ** np.arange(len(t))
    data[0, col["X"]] = spike
    if stop is not None:                                 # a diverging run grows before it stops
        data[:, col["X"]] += np.exp(t)
    for c in "uqr":
        data[:, col[c + "_d"]] = np.sin(t) + 0.1 * (-1) ** np.arange(len(t))
        data[:, col[c + "_df"]] = np.sin(t - 0.1)
    return RunResult(RunSpec(case=2, method=method, T=T, h=h), data, "ok" if stop is None else "diverged")


@pytest.fixture
def capture(monkeypatch):
    monkeypatch.setattr(figures, "_save", lambda fig, path: fig)
    yield
    import matplotlib.pyplot as plt
    plt.close("all")


def test_control_figure_small_multiples_markers_inside_and_clip_notes(capture):
    runs = {"BSMC": _run("BSMC", stop=12.0), "BDSC_ESO": _run("BDSC_ESO", spike=4e4),
            "NTSMC": _run("NTSMC"), "Proposed": _run("Proposed")}
    fig = figures.control_inputs(runs, "unused.png")
    rec = _record(fig)
    titles = [a["title"] for a in rec["axes"] if a["title"]]
    assert len(titles) == 4 and titles[0].startswith("Method 1 (BSMC)")      # one column per method
    xs = [(x, y, a) for a in rec["axes"] for x, y in a["X"]]
    assert xs
    for x, y, a in xs:
        assert a["xlim"][0] <= x <= a["xlim"][1] and a["ylim"][0] <= y <= a["ylim"][1]
    clips = [t for a in rec["axes"] for t in a["texts"] if t.startswith("off scale")]
    assert "off scale: peak 4e+04 N at 0.00 s" in rec["axes"][1]["texts"], clips
    # the 40 kN spike at t = 0 does not flatten the rest: the X row spans about +-130 N
    x_panel = rec["axes"][1]
    assert x_panel["ylim"][1] - x_panel["ylim"][0] < 1000
    assert all(a["ylim"] == x_panel["ylim"] for a in rec["axes"][:4])       # one scale per row
    # no note smaller than 8 pt
    assert min(t.get_fontsize() for a in fig.axes for t in a.texts) >= 8
    assert "Method 1 (BSMC) (diverged at t = 12.0 s)" in rec["legend"]


def test_a_lone_diverged_run_fills_its_time_axis(capture):
    short = _run("Proposed", stop=1.4, h=0.01)
    for draw in (figures.control_inputs, figures.disturbance_estimates):
        fig = draw({"Proposed": short}, "unused.png")
        widest = max(a.get_xlim()[1] for a in fig.axes)
        assert widest < 2.0, (draw.__name__, widest)


def test_disturbance_zoom_says_which_run_it_lacks(capture):
    runs = {"BDSC_ESO": _run("BDSC_ESO", T=150.0, h=0.1), "Proposed": _run("Proposed", T=150.0, h=0.1, stop=62.0)}
    rec = _record(figures.disturbance_estimates(runs, "unused.png"))
    zoom100 = [a for a in rec["axes"] if a["title"] == "zoom: switch at 100 s"][0]
    assert any("not shown: Method 4 stopped at 62.0 s" in t for t in zoom100["texts"])
    assert not zoom100["X"]                   # the X of a run that stopped earlier is not here
    for a in rec["axes"]:
        for x, y in a["X"]:
            assert a["xlim"][0] <= x <= a["xlim"][1] and a["ylim"][0] <= y <= a["ylim"][1]


def test_sto_comparison_one_panel_per_discretisation(capture):
    rec = _record(figures.sto_comparison({"explicit": _run("Proposed", T=150.0, h=0.1),
                                          "implicit": _run("Proposed", T=150.0, h=0.1)}, "unused.png"))
    titles = [a["title"] for a in rec["axes"] if a["title"]]
    assert any("STO explicit" in t for t in titles) and any("STO implicit" in t for t in titles)


def test_filter_figure_legends_name_their_row(capture):
    fig = figures.filter_performance(_run("Proposed"), "unused.png")
    rows = [[t.get_text() for t in a.get_legend().get_texts()] for a in fig.axes]
    assert any(t.startswith("u_d (filter input)") for t in rows[0]) and "q_df (filter output)" in rows[1]
    assert "r_d (filter input)" in rows[2] and not any("v_d" in t for r in rows for t in r)
    assert any("min-max band" in t for t in rows[3])            # e_f,u chatters: drawn as a band


def test_mechanism_figure_draws_every_run_and_marks_diverged_ones_inside(tmp_path, monkeypatch):
    seen = {}
    original = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, f, *a, **k: (seen.setdefault("r", _record(self)),
                                                                     original(self, f, *a, **k)))
    series = {"paper setting": _run("Proposed", T=150.0, h=0.1, stop=61.8),
              "no disturbance": _run("Proposed", T=150.0, h=0.1, stop=56.6),
              "heading along the path": _run("Proposed", T=150.0, h=0.1)}
    study_report._plot_case2(series, tmp_path / "m.png")
    rec = seen["r"]
    assert all(any(t.startswith(n) for t in rec["legend"]) for n in series)
    assert sum(len(a["X"]) for a in rec["axes"]) == 2 * 4        # two diverged runs, four panels
    for a in rec["axes"]:
        for x, y in a["X"]:
            assert a["xlim"][0] <= x <= a["xlim"][1] and a["ylim"][0] <= y <= a["ylim"][1]


def test_monte_carlo_summary_and_figure_below_20_draws(tmp_path, monkeypatch):
    from harness.studies import figures as study_figures
    rows = [{"case": 1, "method": "Proposed", "preset": "benchmark", "sample": s, "status": "ok",
             "rmse": 0.9 + 0.01 * s, "final_mae_20s": 0.3} for s in range(4)]
    md = "\n".join(study_report._mc_summary(rows, "t"))
    assert "95th pct" not in md and "min-max" in md and "0.9-0.93" in md
    many = [dict(r, sample=s) for s in range(20) for r in rows[:1]]
    assert "95th pct" in "\n".join(study_report._mc_summary(many, "t"))
    seen = {}
    original = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, f, *a, **k: (seen.setdefault("r", self),
                                                                     original(self, f, *a, **k)))
    study_figures.distributions(rows, tmp_path / "d.png")
    fig = seen["r"]
    assert "each draw a point" in fig._suptitle.get_text()
    pts = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "o"]
    assert sum(len(ln.get_xdata()) for ln in pts) == 4           # the four draws, no box


def test_position_error_figure_zooms_on_the_start_and_shows_the_norm(capture):
    runs = {"NTSMC": _run("NTSMC", T=30.0, h=0.05), "Proposed": _run("Proposed", T=30.0, h=0.05)}
    fig = figures.position_errors(runs, "unused.png")
    axes = np.array(fig.axes).reshape(4, 2)
    assert axes[0, 1].get_xlim() == (0.0, figures.ERROR_ZOOM)          # where the claims are decided
    assert axes[3, 0].get_yscale() == "log" and "abs(e)" in axes[3, 0].get_ylabel()
    one_m = [ln for ln in axes[3, 1].get_lines() if list(ln.get_ydata()) == [1.0, 1.0]]
    assert one_m                                                      # the 1 m line of the claims


def test_trajectory_figure_has_a_top_view_of_the_start_and_fits_the_reference(capture):
    runs = {"NTSMC": _run("NTSMC", T=30.0, h=0.05), "Proposed": _run("Proposed", T=30.0, h=0.05)}
    fig = figures.trajectories_3d(runs, "unused.png")
    top = [a for a in fig.axes if not hasattr(a, "get_zlim")]
    assert len(top) == 1 and f"first {figures.PATH_ZOOM:g} s" in top[0].get_title()
    assert "coincide at this scale" in fig.axes[0].get_title()          # said, not hidden


def test_monte_carlo_points_use_the_outcome_markers_and_the_lost_line(tmp_path, monkeypatch):
    from harness.studies import figures as study_figures
    rows = [{"case": 1, "method": "Proposed", "preset": "benchmark", "sample": s,
             "status": "ok" if s < 3 else "lost", "rmse": 0.9 + s, "final_mae_20s": 0.3 + s}
            for s in range(4)]
    seen = {}
    monkeypatch.setattr(Figure, "savefig", lambda self, f, *a, **k: seen.setdefault("r", self))
    study_figures.distributions(rows, tmp_path / "d.png")
    fig = seen["r"]
    pts = [ln for ln in fig.axes[1].get_lines() if ln.get_marker() == "o"]
    hollow = [ln for ln in pts if ln.get_markerfacecolor() == "none"]
    assert len(pts) == 4 and len(hollow) == 1 and hollow[0].get_ydata()[0] == 3.3   # the lost draw
    assert any(list(ln.get_ydata()) == [1.0, 1.0] for ln in fig.axes[1].get_lines())
    legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert any(t.startswith("converged") for t in legend) and any(t.startswith("lost") for t in legend)


def test_sensitivity_curves_say_when_lines_coincide_and_draw_the_slope(tmp_path, monkeypatch):
    from harness.studies import figures as study_figures
    rows = [{"case": 1, "method": m, "preset": "benchmark", "status": "ok", "values": json.dumps({"d": d}),
             "final_mae_20s": 30.0 / d * (1.2 if (m == "BSMC" and d == 1000) else 1.0)}
            for m in ("BSMC", "Proposed") for d in (100, 300, 1000)]
    seen = {}
    monkeypatch.setattr(Figure, "savefig", lambda self, f, *a, **k: seen.setdefault("r", self))
    study_figures.sensitivity_curves(rows, "d", tmp_path / "s.png", "final_mae_20s", slope=-1)
    from matplotlib.legend import Legend
    fig = seen["r"]
    assert any("coincide within 5 % except at 1000" in t.get_text() for a in fig.axes for t in a.texts)
    legend = [t.get_text() for a in fig.axes for lg in a.get_children() if isinstance(lg, Legend)
              for t in lg.get_texts()]
    assert "1/x reference" in legend and "converged" in legend
    assert all(t.strip() for t in legend)                                  # no empty entry


# -- the whole command (this test was tests/test_harness.py's own paper run at T = 3 s) ----
def test_paper_command_writes_everything(paper_run):
    out, report, doc, _ = paper_run
    log = (out.parent / f"{out.name}_log.txt").read_text()
    assert log.startswith("exit status 0") and f"wrote {out / 'REPORT.md'}" in log
    for section in ("## Paper claims against this run", "## Summary", "## Beyond the paper",
                    "## Why case 2 diverges", "## The stepping order decides case 2"):
        assert section in report
    pages = {p.name: p.read_text() for p in (out / "report").glob("*.md")}
    assert "## Sensitivity to the constant o" in pages["appendix_sensitivity.md"]
    assert "## Sensitivity to the communication step h" in pages["appendix_sensitivity.md"]
    assert "explicit against implicit" in pages["appendix_sto.md"]
    assert set(doc["runs"]) == {"benchmark", "remus100"} and len(doc["runs"]["benchmark"]) == 8
    assert "rmse" in doc["runs"]["remus100"]["case2_Proposed"]["tracking"]
    assert (out / "metrics.md").read_text().count("| Proposed |") >= 4
    figs = {f.name for f in (out / "figures").glob("*.png")}
    assert {f"fig{n:02d}_case{1 if n < 9 else 2}_{k}.png" for n, k in
            ((3, "disturbance"), (5, "trajectory3d"), (7, "metrics"), (9, "disturbance"),
             (13, "metrics"))} <= figs
    assert len(figs) == 30
    assert len(list((out / "runs").glob("*.csv"))) == 18
    # no silent stretch after the runs' progress bar: a line per stage and per study
    assert re.search(r"paper: \d+ runs in \d+ s; drawing the figures of the runs", log), log[-3000:]
    for stage in ("studies: 15 single runs",
                  "studies: case2_gain_map", "studies: case1_residual",
                  "drawing the study figures and writing the report"):
        assert stage in log, log[-3000:]


# -- the field configuration against its targets (studies/field_targets.json) ----------------
def _field_doc():
    from harness.paper import field_report
    doc = field_report.load()
    assert doc is not None, f"no {field_report.TARGETS_FILE}"
    return doc


def _feasible(rows):
    """Each helix level's feasibility, by the rule the targets use."""
    from harness.studies import targets
    return {r["level"]: targets._helix_feasible(r["level"])["feasible"] for r in rows
            if r["target"] == "helix"}


def _recomputed_targets(rows, feasible):
    """The verdicts written again here, straight from the rows and the thresholds of
    harness.studies.targets: ``{(target, scheme): (pass, {criterion: worst}, runs)}``."""
    from harness.studies.targets import SAT_SHARE, TARGETS, TV_RATIO
    free = {(r["case"], r["scheme"]): r for r in rows if r["target"] == "noise_free"}
    out = {}
    for (t, scheme) in {(r["target"], r["scheme"]) for r in rows if r["target"] in TARGETS}:
        thr = TARGETS[t][0]
        ok, worst, n = True, {}, 0
        for r in rows:
            if r["target"] != t or r["scheme"] != scheme:
                continue
            n += 1
            if t == "helix" and not feasible[r["level"]]:
                ok = ok and any("rate" in m for m in r["messages"])
                continue
            if t == "survey" and r.get("line_errors"):
                e = max(r["line_errors"].values())
                ok = ok and r["status"] != "failed"
            else:
                e = r.get("final_mae")
                ok = ok and r["status"] == "ok"
            ok = ok and e is not None and e <= thr
            worst["error"] = max(worst.get("error", -1.0), e if e is not None else math.inf)
            if t == "noise":
                f = free[(r["case"], scheme)]
                tv = max(r[f"tv_{c}"] / f[f"tv_{c}"] for c in "XMN")
                ok = ok and r["sat_N"] < SAT_SHARE and tv <= TV_RATIO
                worst["sat_N"] = max(worst.get("sat_N", -1.0), r["sat_N"])
                worst["tv_ratio"] = max(worst.get("tv_ratio", -1.0), tv)
        out[(t, scheme)] = (ok, worst, n)
    return out


def _rounded(values):
    """``values`` as the report may print them: to 2 or 3 significant digits."""
    out = set()
    for v in values:
        if v is None or not math.isfinite(float(v)):
            continue
        out |= {float(f"{float(v):.2g}"), float(f"{float(v):.3g}")}
    return out


_NUM = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _field_allowed(doc, again):
    """Every number the field section and page may print, computed here from the file."""
    from auvmodel.vehicle import REALISTIC_LIMITS
    from harness.studies.targets import HELICES, SAT_SHARE, TARGETS, TV_RATIO
    rows = doc["rows"]
    free = {(r["case"], r["scheme"]): r for r in rows if r["target"] == "noise_free"}
    vals = [len(rows), 100 * SAT_SHARE, TV_RATIO, *REALISTIC_LIMITS["benchmark"].values()]
    for r in rows:
        vals += [r["case"], r.get("final_mae"), r.get("rmse"), r.get("t_reached")]
        vals += [100 * r["sat_N"]] if r.get("sat_N") is not None else []
        vals += list((r.get("line_errors") or {}).values())
        vals += [float(x) for x in _NUM.findall(r["level"])]
        if r["target"] == "noise":
            vals += [r[f"tv_{c}"] / free[(r["case"], r["scheme"])][f"tv_{c}"] for c in "XMN"]
    for R, U in HELICES.values():
        vals += [R, U]
    for (t, scheme), (ok, worst, n) in again.items():
        thr = TARGETS[t][0]
        vals += [thr, n, n // 2]
        for c, w in worst.items():
            th = {"sat_N": SAT_SHARE, "tv_ratio": TV_RATIO}.get(c, thr)
            vals += [w, w - th, w / th, 100 * (w - th), 100 * w]
    schemes = {r["scheme"] for r in rows}
    vals += [sum(again[(t, s)][0] for t, s2 in again if s2 == s) for s in schemes]
    vals += [len({t for t, _ in again}), sum(1 for r in rows if r["status"] != "ok")]
    vals += list(range(0, len(rows) + 1))          # counts of runs ("0 of 16", "1 of 2 runs lost")
    vals += _field_mc_allowed()
    return _rounded(vals)


def _field_mc_allowed():
    """The numbers of the Monte Carlo sentence: the summary file's counts and rule, and the
    draws its study file describes (the relative spread, the current's and delay's ranges)."""
    from harness.studies.study import tomllib
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    path = root / "studies" / "field_mc.json"
    if not path.is_file():
        return []
    mc = json.loads(path.read_text(encoding="utf-8"))
    vals = [mc["threshold_m"], 100 * mc["share"]]
    for cases in mc["by"].values():
        for case, c in cases.items():
            vals += [int(case), c["converged"], c["n"], 100 * c["share"]]
    with open(root / "studies" / "field_mc_gs.toml", "rb") as f:
        draws = tomllib.load(f)["monte_carlo"]["parameters"]
    vals += [100 * draws["plant.m1"]["relative"], draws["plant.V_c"]["high"],
             max(draws["sensors.delay+meas_delay"]["values"])]
    return vals



def test_field_verdicts_are_recomputed_from_the_rows_and_thresholds():
    """The analysis against this file's own recomputation and against the verdicts the
    targets command wrote (harness.studies.targets.verdicts)."""
    from harness.paper.analysis import field_targets
    doc = _field_doc()
    feasible = _feasible(doc["rows"])
    got = field_targets(doc["rows"], feasible)
    again = _recomputed_targets(doc["rows"], feasible)
    assert {(t, s) for t, v in got.items() for s in v["by_scheme"]} == set(again)
    for (t, s), (ok, worst, n) in again.items():
        v = got[t]["by_scheme"][s]
        assert v["pass"] == ok == doc["verdicts"][t][s]["pass"], (t, s)
        assert v["runs"] == n
        crit = {c["criterion"]: c for c in v["criteria"]}
        for name, w in worst.items():
            assert math.isclose(crit[name]["worst"], w, rel_tol=1e-12), (t, s, name)
        if t not in ("survey", "helix"):            # the file's worst is the final-window error
            assert math.isclose(crit["error"]["worst"], doc["verdicts"][t][s]["worst"], rel_tol=1e-12)
        h = v["headline"]
        if not ok:        # a miss names a failed criterion and by how much it misses
            assert not h["pass"]
            if h["ratio"] is not None:
                assert math.isclose(h["excess"], h["worst"] - h["threshold"], rel_tol=1e-12)
                assert h["worst"] > h["threshold"] or (h.get("strict") and h["worst"] == h["threshold"])
        else:
            assert h["criterion"] == "error" and h["worst"] <= h["threshold"]
        assert got[t]["master_dependent"] == (len({again[(t, x)][0] for x in ("gauss-seidel", "jacobi")
                                                   if (t, x) in again}) > 1)


def test_field_analysis_on_hand_made_rows():
    from harness.paper import field_report
    from harness.paper.analysis import field_targets
    from harness.studies.targets import TARGETS, TV_RATIO

    def row(target, level, case, scheme, status="ok", e=0.05, **kw):
        return {**dict(target=target, level=level, case=case, scheme=scheme, status=status,
                       final_mae=e, rmse=1.0, sat_N=0.0, tv_X=1.0, tv_M=1.0, tv_N=1.0, messages=[]), **kw}
    thr = TARGETS["current"][0]
    rows = [row("current", "k0", 1, "gauss-seidel"), row("current", "k0", 1, "jacobi", e=3 * thr),
            row("noise_free", "", 1, "gauss-seidel"),
            row("noise", "mid", 1, "gauss-seidel", tv_M=2 * TV_RATIO),
            row("delay", "0.2 s", 1, "gauss-seidel", status="diverged", e=None),
            row("helix", "R20_U2", 1, "gauss-seidel", status="lost", e=5.0),
            row("helix", "R40_U3", 1, "gauss-seidel", status="lost", e=5.0,
                messages=["controller warning: the path asks r_d above the rate bound"]),
            row("helix", "R20_U2", 1, "jacobi", status="lost", e=5.0)]
    got = field_targets(rows, {"R20_U2": False, "R40_U3": False})
    assert got["current"]["by_scheme"]["gauss-seidel"]["pass"]
    miss = got["current"]["by_scheme"]["jacobi"]
    assert not miss["pass"] and miss["headline"]["criterion"] == "error"
    assert math.isclose(miss["headline"]["excess"], 2 * thr) and math.isclose(miss["headline"]["ratio"], 3.0)
    assert got["current"]["master_dependent"]
    noise = got["noise"]["by_scheme"]["gauss-seidel"]
    assert not noise["pass"] and noise["headline"]["criterion"] == "tv_ratio"
    assert math.isclose(noise["headline"]["worst"], 2 * TV_RATIO)
    delay = got["delay"]["by_scheme"]["gauss-seidel"]          # no error to compare: the outcome
    assert not delay["pass"] and delay["headline"]["worst"] is None
    # an infeasible helix passes when the log names the rate, whatever its error
    helix = got["helix"]["by_scheme"]["gauss-seidel"]
    assert not helix["pass"] and [c["criterion"] for c in helix["criteria"]] == ["log"]
    assert helix["headline"]["worst"] == 1 and helix["headline"]["of"] == 2     # R20 is silent
    assert field_targets(rows, {"R20_U2": True, "R40_U3": False})["helix"]["by_scheme"]["gauss-seidel"][
        "headline"]["worst"] == 5.0
    # the rendering says which verdict depends on the stepping order, and when the file was
    # made with another configuration than FIELD
    from auvctl.field import FIELD
    other = {**FIELD, "T_q": 2 * FIELD.get("T_q", 0.1)}
    doc = {"rows": [r for r in rows if r["target"] != "helix"], "controller": other, "method": "Proposed"}
    text = "\n".join(field_report.beyond(doc, "[page](x.md)"))
    assert "Verdicts that depend on the stepping order: `current` (Gauss-Seidel pass, Jacobi miss)" in text
    assert "measured with another configuration" in text and "`T_q`" in text
    assert "**miss**: 0.3 m (case 1, k0), 0.2 m over 0.1 m (3x)" in text
    said = field_report.summary_part(doc)
    assert "measured with another configuration" in said
    assert "(misses current under Jacobi only, noise, delay)" in said, said


def _field_block(text):
    sec = _section(text, "Beyond the paper")
    start = sec.index("**The field configuration at sea**")
    return sec[start:sec.index("\n", sec.index("the field targets page", start))]


def test_field_section_is_the_files(paper_run):
    """Every number of the field section of REPORT.md is the file's (recomputed here), every
    verdict is recomputed, FIELD and FIELD_BASIS are today's, the page it links exists."""
    from auvctl.field import FIELD, FIELD_BASIS
    from auvmodel.vehicle import REALISTIC_LIMITS
    from harness.studies.targets import SAT_SHARE, TARGETS, TV_RATIO
    out, text, _, _ = paper_run
    doc = _field_doc()
    again = _recomputed_targets(doc["rows"], _feasible(doc["rows"]))
    block = _field_block(text)
    assert f'"{FIELD_BASIS}"' in block                                  # the basis, verbatim
    for name, value in FIELD.items():
        assert re.search(rf"`{name} = {value:g}`", block), name
    assert len(re.findall(r"`\w+ = [-\d.e]+`", block.split("FIELD_BASIS")[0])) == len(FIELD)
    lim = REALISTIC_LIMITS["benchmark"]
    passes = {s: sum(ok for (t, s2), (ok, _, _) in again.items() if s2 == s) for s in ("gauss-seidel", "jacobi")}
    n = len({t for t, _ in again})
    its, targets = ("its ", "targets") if n == len(TARGETS) else ("", "measured targets")
    assert (f"{len(doc['rows'])} runs of Proposed, benchmark vehicle under {lim['X_max']:g} N / "
            f"{lim['N_max']:g} N.m) it meets {passes['gauss-seidel']} of {its}{n} {targets} under "
            f"Gauss-Seidel, {passes['jacobi']} of {n} under Jacobi") in block
    rows = [ln for ln in block.splitlines() if ln.startswith("| `")]
    assert [re.match(r"\| `(\w+)`", ln).group(1) for ln in rows] == [t for t in TARGETS if any(
        (t, s) in again for s in passes)]
    for ln in rows:
        t = re.match(r"\| `(\w+)`: ", ln).group(1)
        cells = [c.strip() for c in ln.strip().strip("|").split(" | ")]
        assert cells[0] == f"`{t}`: {doc['targets'][t]}"        # what it asks, in the file's words
        for scheme, cell in zip(("gauss-seidel", "jacobi"), cells[1:]):
            ok, worst, _ = again[(t, scheme)]
            assert cell.startswith("pass" if ok else "**miss**"), (t, scheme, cell)
            first = float(_NUM.findall(cell)[0])
            if ok:
                assert first in _rounded([worst["error"]]), (t, scheme, cell)
            else:          # the number a miss opens with is a failed criterion's worst run
                thr = {"sat_N": SAT_SHARE, "tv_ratio": TV_RATIO}
                failed = [w for c, w in worst.items() if w > thr.get(c, TARGETS[t][0])]
                counts = list(range(0, len(doc["rows"]) + 1))
                assert first in _rounded(failed + [100 * w for w in failed] + counts), cell
    # every number of the section is the file's, once the quoted basis, the targets' own words
    # and FIELD's values (checked above) are taken out
    rest = block.replace(FIELD_BASIS, "")
    for t in TARGETS:
        rest = rest.replace(doc["targets"].get(t, "\0"), "")
    spec_refs = "SP" "EC" r" \d+(\.\d+)*"      # the specification's section numbers
    rest = re.sub(r"`\w+ = [-\d.e]+`|" + spec_refs + r"|\[[^]]*\]\([^)]*\)|`[\w./-]+\.(toml|json)`",
                  "", rest)
    allowed = _field_allowed(doc, again)
    bad = [x for x in _NUM.findall(rest) if float(x) not in allowed]
    assert not bad, (bad, rest)
    # the summary counts the same passes
    summary = _section(text, "Summary")
    assert (f"meets {passes['gauss-seidel']} of {its}{n} {targets} at sea under Gauss-Seidel, "
            f"{passes['jacobi']} of {n}") in summary
    missed = [t for t in TARGETS if any((t, s) in again and not again[(t, s)][0] for s in passes)]
    named = re.search(r"targets at sea under [^(;]*\(misses ([^)]*)\)", summary)
    said = named.group(1).split(", ") if named else []
    assert [m.split(" under ")[0] for m in said] == missed, summary
    for m in said:          # a miss under one stepping order only says which
        t = m.split(" under ")[0]
        assert m.endswith(" only") == (len({again[(t, s)][0] for s in passes if (t, s) in again}) > 1), m
    # the section links the page, and the page is there
    link = re.search(r"\[the field targets page\]\(([^)]+)\)", block).group(1)
    assert link == rep.PAGES["field"][0] and (out / link).is_file()


def test_field_page_is_the_files_and_FIELD(paper_run):
    """The linked page: the configuration table is FIELD against the start values, every
    run of the file is a line with the file's numbers, every criterion line agrees with the
    recomputed worst runs."""
    from auvctl.field import FIELD, FIELD_BASIS
    from auvctl.params import PARAMETERS
    from harness.studies.targets import TARGETS
    out, _, _, _ = paper_run
    page = _page(out, "field")
    doc = _field_doc()
    rows = doc["rows"]
    again = _recomputed_targets(rows, _feasible(rows))
    start = {v.name: v for v in PARAMETERS}
    table = [[c.strip() for c in ln.strip().strip("|").split(" | ")]
             for ln in _section(page, "The field configuration").splitlines() if ln.startswith("| `")]
    assert [c[0].strip("`") for c in table] == [v.name for v in PARAMETERS if v.name in FIELD]
    for name, paper, field, unit, _ in table:
        name = name.strip("`")
        assert float(paper) == float(start[name].start) and float(field.split()[0]) == float(FIELD[name])
        assert unit == (start[name].unit or "-")
    assert f'"{FIELD_BASIS}"' in page
    same = doc["controller"] == FIELD
    assert ("The file's configuration is today's `FIELD`." in page) == same
    assert ("measured with another configuration" in page) == (not same)
    # every run, in the file's order, with its numbers
    free = {(r["case"], r["scheme"]): r for r in rows if r["target"] == "noise_free"}
    lines = [ln for ln in _section(page, "Every run").splitlines() if ln.startswith("| `")]
    assert len(lines) == len(rows)
    for ln, r in zip(lines, rows):
        c = [x.strip() for x in ln.strip().strip("|").split(" | ")]
        assert c[0] == f"`{r['target']}`" and c[2] == str(r["case"]) and c[4] == r["status"], (ln, r)
        assert float(c[5]) in _rounded([r["final_mae"]]) and float(c[6]) in _rounded([r["rmse"]])
        assert float(c[7].rstrip(" %")) in _rounded([100 * r["sat_N"]])
        if r["target"] == "noise":
            f = free[(r["case"], r["scheme"])]
            assert [float(x) for x in c[8].split(" / ")] == [float(f"{r[f'tv_{k}'] / f[f'tv_{k}']:.3g}")
                                                             for k in "XMN"]
        if r.get("line_errors"):
            assert float(c[9]) in _rounded([max(r["line_errors"].values())])
    # the criteria: the error line's worst is the recomputed one, 'met' says whether it passes
    crit = [[x.strip() for x in ln.strip().strip("|").split(" | ")]
            for ln in _section(page, "The targets, criterion by criterion").splitlines()
            if ln.startswith("| `") and ("error" in ln)]
    seen = set()
    for c in crit:
        t, scheme = c[0].strip("`"), {"Gauss-Seidel": "gauss-seidel", "Jacobi": "jacobi"}[c[1]]
        w = again[(t, scheme)][1]["error"]
        assert float(c[3].split()[0]) in _rounded([w]), c
        assert (c[5] == "yes") == (w <= TARGETS[t][0]), c
        seen.add((t, scheme))
    assert seen == {k for k, v in again.items() if "error" in v[1]}
    allowed = _field_allowed(doc, again)
    for title in ("The targets, criterion by criterion", "The worst runs of the misses"):
        if f"## {title}" in page:
            bad = [x for x in _NUM.findall(_section(page, title)) if float(x) not in allowed]
            assert not bad, (title, bad)
    # the helices' needs are the feasibility the targets use
    from harness.studies import targets
    if "## The helices' feasibility" in page:
        need = [ln for ln in _section(page, "The helices' feasibility").splitlines() if ln.startswith("| R")]
        levels = list(dict.fromkeys(r["level"] for r in rows if r["target"] == "helix"))
        assert len(need) == len(levels)
        for ln, lv in zip(need, levels):
            f = targets._helix_feasible(lv)
            c = [x.strip() for x in ln.strip().strip("|").split(" | ")]
            assert [float(x) for x in c[1:4]] == [float(f"{f[k]:.3g}") for k in ("need_X", "need_M", "need_N")]
            assert c[5].startswith("yes" if f["feasible"] else "no")


def test_field_monte_carlo_sentence_is_the_files(tmp_path):
    """The report's Monte Carlo sentence carries the counts of the summary file
    (harness.studies.field_mc), each verdict by the 95 % rule, and says when there is none."""
    from harness.paper.field_report import _mc_note
    assert "has no committed result" in _mc_note(tmp_path / "absent.json")
    doc = {"threshold_m": 0.2, "share": 0.95, "by": {
        "gauss-seidel": {"1": {"n": 200, "converged": 199, "share": 0.995, "pass": True},
                         "2": {"n": 200, "converged": 180, "share": 0.9, "pass": False}},
        "jacobi": {"1": {"n": 200, "converged": 190, "share": 0.95, "pass": True}}}}
    (tmp_path / "mc.json").write_text(json.dumps(doc))
    s = _mc_note(tmp_path / "mc.json")
    assert "Gauss-Seidel case 1 199 of 200 (99.5 %, pass)" in s
    assert "Gauss-Seidel case 2 180 of 200 (90 %, **miss**)" in s
    assert "Jacobi case 1 190 of 200 (95 %, pass)" in s and "within 0.2 m" in s
