"""Named scenarios (harness.cases.SCENARIOS, ``auv-harness run --scenario``), the scenario
benchmark's grid (harness.studies.scenarios) and the report's analysis of its rows
(harness.paper.sea_report.table)."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.cases import NOISE_LEVELS, REDUCED_LIMITS, SCENARIOS, survey_setup
from harness.cosim.master import CoSimulation, RunSpec, scenario_spec
from harness.paper import sea_report
from harness.studies import scenarios as bench

AUV_HARNESS = Path(sys.executable).parent / "auv-harness"


def test_scenario_spec_sets_the_scenario_and_the_user_overrides_it():
    s = scenario_spec("current")
    assert s.case == 1 and s.plant == {"V_c": 0.5, "beta_c": 0.5 * math.pi} and s.sensors is None
    s = scenario_spec("current", case=2, plant={"V_c": 0.25}, method="NTSMC")
    assert (s.case, s.method, s.plant["V_c"]) == (2, "NTSMC", 0.25)
    n = scenario_spec("noise", sensors={"seed": 7})
    assert n.sensors == {**{"sigma_position": 0.2, "sigma_attitude": 0.01, "sigma_velocity": 0.03,
                            "sigma_rate": 0.005}, "seed": 7}
    assert scenario_spec("delay").sensors == {"delay": 0.2}
    with pytest.raises(ValueError, match="unknown scenario 'sea'.*current, noise, delay, survey"):
        scenario_spec("sea")
    with pytest.raises(ValueError, match="delay"):      # 0.2 s is not a multiple of h = 0.3 s
        scenario_spec("delay", h=0.3, T=3.0)


def test_noise_levels_and_reduced_limits():
    assert NOISE_LEVELS["mid"] == (0.2, 0.01, 0.03, 0.005)
    assert NOISE_LEVELS["low"] == tuple(0.5 * x for x in NOISE_LEVELS["mid"])
    assert NOISE_LEVELS["high"] == tuple(2.0 * x for x in NOISE_LEVELS["mid"])
    assert REDUCED_LIMITS["benchmark"] == pytest.approx({"X_max": 300.0, "M_max": 60.0,
                                                         "N_max": 60.0})


def test_survey_starts_on_its_path(fmus):
    """The survey's initial state is the reference's at t = 0 (position and velocity) and the
    run ends after the last waypoint: checked against the trajectory FMU's own output."""
    from auvplant.trajectories import WaypointPath
    plant, traj, T = survey_setup()
    path = WaypointPath(traj["waypoints"], traj["U_path"], traj["R_turn"])
    assert path.duration < T - 10.0 <= path.duration + 10.0
    with CoSimulation() as sim:
        res = sim.run(RunSpec(T=0.1, plant=plant, trajectory=traj))
    P, Pr = res.columns(("x", "y", "z"))[0], res.columns(("x_r", "y_r", "z_r"))[0]
    assert np.allclose(P, Pr, atol=1e-12)
    vr = res.columns(("xd_r", "yd_r", "zd_r"))[0]
    assert math.hypot(vr[0], vr[1]) == pytest.approx(plant["u0"])
    assert math.atan2(vr[1], vr[0]) == pytest.approx(plant["psi0"], abs=1e-12)


def test_cli_runs_a_named_scenario(tmp_path, fmus):
    p = subprocess.run([str(AUV_HARNESS), "run", "--scenario", "current", "--T", "3",
                        "--out", str(tmp_path)], text=True, capture_output=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("scenario current (case 1), Proposed, benchmark")
    csv = tmp_path / "current_case1_Proposed_benchmark_T3.csv"
    assert csv.is_file()
    # the current acts: the same run without it differs
    q = subprocess.run([str(AUV_HARNESS), "run", "--T", "3", "--out", str(tmp_path)], text=True,
                       capture_output=True, timeout=300)
    assert q.returncode == 0, q.stderr
    a = np.genfromtxt(csv, delimiter=",", names=True)
    b = np.genfromtxt(tmp_path / "case1_Proposed_benchmark_T3.csv", delimiter=",", names=True)
    assert np.abs(a["y"][-1] - b["y"][-1]) > 1e-3
    bad = subprocess.run([str(AUV_HARNESS), "run", "--scenario", "storm"], text=True,
                         capture_output=True, timeout=60)
    assert bad.returncode == 2 and "storm" in bad.stderr and "current" in bad.stderr


def test_benchmark_grid_is_one_factor_at_a_time():
    pts = bench.points()
    assert len(pts) == 2 * 2 * 4 * 2 * 16 == 512
    assert len({json.dumps(p, sort_keys=True) for p in pts}) == 512
    specs = [bench.spec_of(p) for p in pts if p["law"] == "extended" and p["preset"] == "benchmark"
             and p["path"] == "case2" and p["scheme"] == "jacobi"]
    base = specs[0]
    assert base.sensors is None and "V_c" not in base.plant and base.plant["N_max"] == 100.0
    assert base.controller["kinematic_law"] == 2 and base.scheme == "jacobi"
    for s in specs[1:]:       # each differs from the base in one thing
        changed = [k for k in ("plant", "sensors", "controller")
                   if getattr(s, k) != getattr(base, k)]
        assert len(changed) in (1, 2), changed     # limits change plant and controller together
        if len(changed) == 2:
            assert s.plant.get("N_max") == s.controller.get("N_max")


def test_report_table_counts_rows():
    rows = [
        {"factor": "base", "level": "", "law": "paper", "scheme": "gauss-seidel", "status": "ok",
         "final_mae": 0.1},
        {"factor": "base", "level": "", "law": "paper", "scheme": "jacobi", "status": "ok",
         "final_mae": 0.5},
        {"factor": "base", "level": "", "law": "extended", "scheme": "jacobi", "status": "lost",
         "final_mae": 3.0},
        {"factor": "delay", "level": "0.2 s", "law": "paper", "scheme": "jacobi",
         "status": "diverged"},
        {"factor": "delay", "level": "0.2 s", "law": "extended", "scheme": "jacobi",
         "status": "ok", "final_mae": 0.05},
    ]
    t = sea_report.table(rows)
    assert [(x["factor"], x["level"]) for x in t] == [("base", ""), ("delay", "0.2 s")]
    assert t[0]["paper"] == {"n": 2, "ok": 2, "converged": 1, "diverged": 0, "median_final": 0.5}
    assert t[0]["extended"] == {"n": 1, "ok": 0, "converged": 0, "diverged": 0,
                                "median_final": 3.0}
    assert t[1]["paper"]["diverged"] == 1 and t[1]["paper"]["median_final"] is None
    assert sea_report.table(rows, "gauss-seidel")[0]["paper"]["n"] == 1
