"""The field configuration (SPEC 6.4): one table (``auvctl.field.FIELD``), valid, and the
same in the controller FMU's documentation and in ``auv-harness run --field``."""
import html
import json
import re
import subprocess
import sys
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from auvctl.field import FIELD, FIELD_BASIS, VEHICLE_SPECIFIC, field_problems, field_rows
from auvctl.params import PARAMETERS

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"


def test_field_configuration_is_valid_and_minimal():
    assert FIELD and field_problems() == []
    assert not set(FIELD) & VEHICLE_SPECIFIC
    # every check can fail
    start = {v.name: v.start for v in PARAMETERS}
    bad = {"k_q": 1.0, "N_max": 50.0, "k_x": start["k_x"], "kinematic_law": 7, "T_flow": -1.0}
    problems = field_problems(bad)
    assert len(problems) == 5, problems
    for name in bad:
        assert any(f"{name}" in m for m in problems), (name, problems)


class _Tables(HTMLParser):
    """Rows of the table after the heading "Field configuration"."""

    def __init__(self):
        super().__init__()
        self.heading, self.in_h3, self.rows, self.cell = False, False, [], None

    def handle_starttag(self, tag, attrs):
        if tag == "h3":
            self.in_h3 = True
            self.heading = False
        elif self.heading and tag == "tr":
            self.rows.append([])
        elif self.heading and tag in ("td", "th"):
            self.cell = ""

    def handle_endtag(self, tag):
        if tag == "h3":
            self.in_h3 = False
        elif tag in ("td", "th") and self.cell is not None:
            self.rows[-1].append(self.cell.strip())
            self.cell = None

    def handle_data(self, data):
        if self.in_h3:
            self.heading = data.strip() == "Field configuration"
        elif self.cell is not None:
            self.cell += data


@pytest.mark.parametrize("fmi", [2, 3])
def test_controller_documentation_carries_the_field_table(fmus, fmi):
    from fmpy import read_model_description
    path = BUILD / ("fmi3" if fmi == 3 else "") / "AUVController.fmu"
    with zipfile.ZipFile(path) as z:
        doc = z.read("documentation/index.html").decode()
    parser = _Tables()
    parser.feed(doc)
    header, *rows = parser.rows
    assert header[:3] == ["parameter", "start (paper)", "field"]
    starts = {v.name: v.start for v in read_model_description(str(path)).modelVariables}
    assert [r[0] for r in rows] == [n for n, *_ in field_rows()] == [n for n in starts if n in FIELD]
    for name, start, value, *_ in rows:      # start values as the model description has them
        assert float(start) == float(starts[name]) and float(value) == float(FIELD[name])
    assert FIELD_BASIS in html.unescape(doc.replace("\n", " "))   # the HTML escapes quotes


def test_run_field_sets_the_field_configuration(fmus, tmp_path):
    """``--field`` runs what the explicit ``--set`` of every field value runs."""
    def run(*args):
        r = subprocess.run([sys.executable, "-m", "harness", "run", "--case", "1", "--T", "3",
                            "--out", str(tmp_path), *args], capture_output=True, text=True, cwd=ROOT)
        assert r.returncode in (0, 1), r.stderr
        csv = Path(re.search(r"wrote (\S+\.csv)", r.stdout).group(1))
        return csv, json.loads(csv.with_suffix(".json").read_text())
    csv_f, m_f = run("--field")
    explicit = [a for k, v in FIELD.items() for a in ("--set", f"{k}={v}")]
    csv_s, m_s = run(*explicit)
    assert "_field" in csv_f.name and "kinematic_law" not in csv_f.name
    assert m_f["tracking"] == m_s["tracking"]
    assert csv_f.read_bytes() == csv_s.read_bytes()
    # with --limits the field's values stay (the limits are added on plant and controller)
    csv_l, m_l = run("--field", "--limits", "benchmark")
    lim = ("X_max=500", "M_max=100", "N_max=100")
    csv_e, m_e = run(*explicit, *[a for x in lim for a in ("--set", x, "--set", f"plant.{x}")])
    assert csv_l.read_bytes() == csv_e.read_bytes() and m_l["tracking"] == m_e["tracking"]
    # a --set value overrides the field's own
    name = next(iter(FIELD))
    start = {v.name: v.start for v in PARAMETERS}[name]
    csv_o, m_o = run("--field", "--set", f"{name}={start}")
    assert m_o["tracking"] != m_f["tracking"]


# -- study files: field = true and the choice distribution ----------------------------------
def test_study_field_key_and_choice_distribution(fmus):
    from harness.studies.study import StudyError, _apply_draw, _draw_table, parse_study, plan_runs
    doc = {"name": "t", "cases": [1], "methods": ["Proposed"], "field": True,
           "fixed": {"kinematic_law": 1, "X_max": 500.0},
           "monte_carlo": {"samples": 1100, "seed": 3, "parameters": {
               "sensors.delay": {"dist": "choice", "values": [0.0, 0.05, 0.1]}}}}
    s = parse_study(doc, str(BUILD))
    assert {k: v for k, v in s.fixed.items() if k in FIELD} == {**FIELD, "kinematic_law": 1}
    d = s.draws["sensors.delay"]
    z = _draw_table(s)["sensors.delay"]
    drawn = [_apply_draw(d, x, None) for x in z]
    counts = {v: drawn.count(v) for v in set(drawn)}
    assert set(counts) == {0.0, 0.05, 0.1}
    assert all(abs(c - 1100 / 3) < 60 for c in counts.values()), counts    # 1/3 each, +-3.4 sigma
    assert "field" not in parse_study({**doc, "field": False}, str(BUILD)).fixed
    with pytest.raises(StudyError, match="field: true or false expected, got 'yes'"):
        parse_study({**doc, "field": "yes"}, str(BUILD))
    bad = {**doc, "monte_carlo": {"samples": 2, "parameters": {
        "sensors.delay": {"dist": "choice", "values": []}}}}
    with pytest.raises(StudyError, match=r"sensors.delay.values: \[\] must be a non-empty list"):
        parse_study(bad, str(BUILD))
    # "a+b": one draw for several parameters (absolute distributions only)
    both = {**doc, "monte_carlo": {"samples": 20, "seed": 3, "parameters": {
        "sensors.delay+meas_delay": {"dist": "choice", "values": [0.0, 0.05, 0.1]}}}}
    runs = plan_runs(parse_study(both, str(BUILD)), str(BUILD))
    assert len({r.spec.sensors["delay"] for r in runs}) == 3
    assert all(r.spec.controller["meas_delay"] == r.spec.sensors["delay"] for r in runs)
    rel = {**doc, "monte_carlo": {"samples": 2, "parameters": {
        "plant.m1+m1": {"relative": 0.2}}}}
    with pytest.raises(StudyError, match=r"plant.m1\+m1: parameters drawn together .* not relative"):
        parse_study(rel, str(BUILD))
    twice = {**doc, "monte_carlo": {"samples": 2, "parameters": {
        "sensors.delay+meas_delay": {"dist": "choice", "values": [0.0]},
        "meas_delay": {"dist": "uniform", "low": 0.0, "high": 0.1}}}}
    with pytest.raises(StudyError, match="meas_delay is also set"):
        parse_study(twice, str(BUILD))


def test_field_monte_carlo_study_files_plan_what_they_say(fmus):
    from harness.cases import NOISE_LEVELS
    from harness.studies.study import load_study, plan_runs
    for scheme, name in (("gauss-seidel", "gs"), ("jacobi", "jacobi")):
        runs = plan_runs(load_study(ROOT / "studies" / f"field_mc_{name}.toml", str(BUILD)), str(BUILD))
        assert len(runs) == 400 and {r.spec.scheme for r in runs} == {scheme}
        mid = dict(zip(("sigma_position", "sigma_attitude", "sigma_velocity", "sigma_rate"),
                       NOISE_LEVELS["mid"]))
        for r in runs:
            assert all(r.spec.controller[k] == v for k, v in FIELD.items())
            assert 0.0 <= r.spec.plant["V_c"] <= 0.5 and 0.0 <= r.spec.plant["beta_c"] < 6.2832
            assert all(0.0 <= r.spec.sensors[k] <= v for k, v in mid.items())
            assert round(r.spec.sensors["delay"] / 0.01, 9) in range(11)
            assert r.spec.controller["meas_delay"] == r.spec.sensors["delay"]   # told the delay
            assert abs(r.spec.plant["m1"] / 215.0 - 1.0) <= 0.2 + 1e-12


# -- the field targets ------------------------------------------------------------------------
def test_target_points_and_specs():
    import math
    from harness.studies import targets as tg
    pts = tg.target_points(survey_U=1.0)
    per = {t: sum(p["target"] == t for p in pts) for t in (*tg.TARGETS, "noise_free")}
    assert per == {"current": 32, "noise": 4, "noise_free": 4, "delay": 4, "limits": 4,
                   "lag": 4, "helix": 4, "survey": 2}
    cur = next(p for p in pts if p["target"] == "current" and p["k"] == 3)
    s = tg.spec_of(cur, dict(FIELD))
    assert s.plant["V_c"] == 0.5 and s.plant["beta_c"] == 0.75 * math.pi
    assert (s.controller["N_max"], s.plant["N_max"], s.controller["X_max"]) == (100.0, 100.0, 500.0)
    lim = tg.spec_of(next(p for p in pts if p["target"] == "limits"), {})
    assert (lim.controller["X_max"], lim.plant["M_max"]) == (300.0, 60.0)
    sv = tg.spec_of(next(p for p in pts if p["target"] == "survey"), {})
    assert sv.preset == "remus100" and sv.trajectory["U_path"] == 1.0 and sv.trajectory["shape"] == 4


def test_survey_speed_follows_the_limits():
    """With 10 m turns the remus100 cannot fly the survey at 1.5 m/s (worked by hand: the
    steady turn needs N = 8.21 of its 6 N.m); with 14 m turns it can."""
    from harness.studies.targets import survey_speed
    U10, tried10 = survey_speed(R_turn=10.0)
    assert tried10[0][:2] == (1.5, False) and "N" in tried10[0][2] and U10 is not None and U10 < 1.5
    assert survey_speed(R_turn=14.0)[0] == 1.5


def test_verdicts_apply_each_threshold():
    from harness.studies.targets import verdicts

    def row(target, e, **kw):
        return {"target": target, "level": "", "case": 1, "scheme": "jacobi", "status": "ok",
                "final_mae": e, "tv_X": 1.0, "tv_M": 1.0, "tv_N": 1.0, "sat_N": 0.0, **kw}
    free = row("noise_free", 0.01)
    assert verdicts([row("current", 0.09)])["current"]["jacobi"]["pass"]
    assert not verdicts([row("current", 0.11)])["current"]["jacobi"]["pass"]
    assert not verdicts([row("current", 0.05, status="lost")])["current"]["jacobi"]["pass"]
    assert verdicts([row("noise", 0.1, tv_N=2.9), free])["noise"]["jacobi"]["pass"]
    assert not verdicts([row("noise", 0.1, tv_N=3.1), free])["noise"]["jacobi"]["pass"]
    assert not verdicts([row("noise", 0.1, sat_N=0.021), free])["noise"]["jacobi"]["pass"]
    assert not verdicts([row("noise", 0.1)])["noise"]["jacobi"]["pass"]     # no noise-free run
    v = verdicts([row("survey", 0.05, line_errors={"y = 0 m": 0.1, "y = 40 m": 0.25})])
    assert not v["survey"]["jacobi"]["pass"] and v["survey"]["jacobi"]["worst"] == 0.05


def test_line_errors_of_a_lawnmower_run():
    """Lines are where the reference runs along x; each line's error is the mean over its
    second half (here 0.1 m then 0.3 m on line y = 0, 0.5 m on line y = 40)."""
    import numpy as np
    from harness.studies.targets import _line_errors
    n = 40
    xd = np.r_[np.ones(n), np.full(10, 0.999), -np.ones(n)]     # a turn: mostly along x
    yd = np.r_[np.zeros(n), np.full(10, 0.04), np.zeros(n)]
    yr = np.r_[np.zeros(n), np.linspace(0, 40, 10), np.full(n, 40.0)]
    err = np.r_[np.full(n // 2, 0.1), np.full(n // 2, 0.3), np.full(10, 9.0), np.full(n, 0.5)]
    cols = {"xd_r": xd, "yd_r": yd, "y_r": yr, "x": err, "y": yr, "z": 0 * yr,
            "x_r": 0 * yr, "z_r": 0 * yr}

    class R:
        def column(self, k):
            return cols[k]

        def columns(self, ks):
            return np.column_stack([cols[k] for k in ks])
    out = _line_errors(R())
    assert out == pytest.approx({"y = 0 m": 0.3, "y = 40 m": 0.5})


# -- robust tuning over the scenario suite ------------------------------------------------------
def test_tuning_and_holdout_sets_are_disjoint():
    from harness.studies.field_tune import holdout_set, tuning_set

    def key(p, d):
        return (p["target"], p["level"], p["case"], p["scheme"], d)
    tune = {key(*x) for x in tuning_set(2)}
    hold = {key(*x) for x in holdout_set(2)}
    assert len(tune) == len(tuning_set(2)) == 2 * 8 * 3 + 1 and not tune & hold
    assert {k[3] for k in tune} == {"gauss-seidel"} and {k[3] for k in hold} == {"gauss-seidel", "jacobi"}
    assert {k[4] for k in tune} == {0, 1, 2} and {k[4] for k in hold} == {0, 3, 4}


def test_plant_draws_are_seeded_and_within_20_percent():
    from harness.cases import PRESETS
    from harness.studies.field_tune import MASS_DAMPING, plant_draw
    assert plant_draw(0) == {}
    a, b = plant_draw(1), plant_draw(2)
    assert a == plant_draw(1) and a != b and set(a) == set(MASS_DAMPING)
    for d in (a, b):
        for n, v in d.items():
            assert abs(v / PRESETS["benchmark"][n] - 1.0) <= 0.2


def test_field_objective_by_hand():
    from harness.studies.field_tune import field_objective
    lim = {"X_max": 500.0, "M_max": 100.0, "N_max": 0.0}
    ok = {"status": "ok", "final_mae_20s": 0.05, "rmse": 1.0, "tv_X": 1500.0, "tv_M": 300.0,
          "tv_N": 7.0, "T": 150.0, "limits": lim}
    # 0.05 + 0.1 * 1.0 + 1e-3 * (1500/500 + 300/100) / 150 (N has no limit: left out)
    assert field_objective([ok]) == pytest.approx(0.15 + 1e-3 * 6.0 / 150.0, rel=1e-12)
    lost = {**ok, "status": "lost", "final_mae_20s": 3.0}
    div = {**ok, "status": "diverged", "t_reached": 75.0}
    assert field_objective([lost, div, {"status": "failed"}]) == pytest.approx((13.0 + 150.0 + 1000.0) / 3)


def test_tune_field_smoke(fmus, tmp_path):
    """A tiny budget end to end: the best J is the least candidate's, the holdout is run for
    the start and the best, and the file says so."""
    from harness.studies.field_tune import tune_field
    r = tune_field(params={"du_max": (0.05, 1.0)}, maxiter=1, popsize=1, draws=0, T=0.3,
                   fmu_dir=str(BUILD), out=tmp_path, progress=False)
    assert r["J_tuning"] == min(c["J"] for c in r["candidates"]) and r["evaluations"] == len(r["candidates"])
    assert r["controller"]["du_max"] == r["params"]["du_max"] and r["controller"]["kinematic_law"] == 2
    assert len(r["holdout_best"]) == len(r["holdout_start"]) == r["holdout_set"]
    doc = json.loads((tmp_path / "field_tuning_Proposed.json").read_text())
    assert doc["params"] == r["params"] and doc["J_holdout"] == r["J_holdout"]
    assert r["stopped"] == "maxiter or convergence" and r["runs_reused"] == 0
    # started again on the same FMUs: every run comes from the kept cache, none is rerun; a
    # time budget of 0 stops the optimiser after its first generation
    again = tune_field(params={"du_max": (0.05, 1.0)}, maxiter=3, popsize=1, draws=0, T=0.3,
                       fmu_dir=str(BUILD), out=tmp_path, progress=False, max_time=0.0)
    assert again["runs_reused"] == r["runs"] and again["stopped"] == "time budget"
    assert again["evaluations"] == r["evaluations"] and again["runs"] == 0   # maxiter 3 not reached
    assert again["candidates"] == r["candidates"]


def test_field_monte_carlo_summary_counts_against_the_threshold():
    """Counted by hand: a run converges when ok and within 0.2 m; 19 of 20 is 95 % (pass),
    18 of 20 is not; failed runs count as not converged and not in the worst error."""
    from harness.facts import GUID_COLUMNS
    from harness.studies.field_mc import summary
    g = {col: "{g}" for col in GUID_COLUMNS.values()}

    def row(scheme, case, status, err):
        return {"scheme": scheme, "case": case, "method": "Proposed", "status": status,
                "reason": "", "values": "{}", "final_mae_20s": err, **g}
    rows = ([row("gauss-seidel", 1, "ok", 0.05)] * 18 + [row("gauss-seidel", 1, "ok", 0.2),
                                                           row("gauss-seidel", 1, "lost", 1.5)]
            + [row("jacobi", 1, "ok", 0.1)] * 18 + [row("jacobi", 1, "ok", 0.21),
                                                     row("jacobi", 1, "failed", None)])
    doc = summary(rows)
    gs, ja = doc["by"]["gauss-seidel"]["1"], doc["by"]["jacobi"]["1"]
    assert (gs["converged"], gs["n"], gs["pass"], gs["worst"]) == (19, 20, True, 1.5)
    assert (ja["converged"], ja["share"], ja["pass"], ja["worst"]) == (18, 0.9, False, 0.21)
    assert ja["status"] == {"ok": 19, "failed": 1}
    assert [b["final_mae_20s"] for b in doc["not_converged"]] == [1.5, 0.21, None]
    with pytest.raises(ValueError, match="guid_controller"):
        summary(rows + [{**rows[0], "guid_controller": "{other}"}])
