"""Feasibility before the run: the steady force and moments a path needs
(:func:`auvmodel.vehicle.steady_need`, :func:`auvctl.kinematic.path_need`), checked against
the plant itself (a steady circle and a crabbing straight line in a current stay steady
under the computed effort), the harness function and the CLI ``auv-harness feasibility``."""
import math

import numpy as np
import pytest

from auvctl.kinematic import path_need
from auvmodel.vehicle import PRESETS, REALISTIC_LIMITS, coefficients, current_earth, steady_need
from auvplant.dynamics import derivatives
from auvplant.current import OceanCurrent
from auvplant.plant import Plant
from harness.cli import main
from harness.studies.extensions import feasibility


def _circle(R, omega, z_rate=0.0):
    """A horizontal circle (or a helix descending at ``z_rate``) at speed R omega."""
    def ref(t):
        s, c = math.sin(omega * t), math.cos(omega * t)
        return (R * c, R * s, z_rate * t, -R * omega * s, R * omega * c, z_rate,
                -R * omega ** 2 * c, -R * omega ** 2 * s, 0.0)
    return ref


def _line(U):
    return lambda t: (U * t, 0.0, 0.0, U, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_steady_circle_holds_under_the_computed_effort(preset):
    """On a circle (constant U, r, theta = 0) the computed X and N with the settled sway
    make the plant's derivatives zero, and the plant driven by them stays on that state."""
    p = PRESETS[preset]
    c = coefficients(p)
    R, omega = 40.0, 0.04
    need = path_need(c, _circle(R, omega), [0.0, 1.0, 2.0, 3.0])
    U, r, v = need["U"][1], need["r"][1], need["v"][1]
    assert U == pytest.approx(R * omega) and r == pytest.approx(omega)
    X, M, N = need["X"][1], need["M"][1], need["N"][1]
    assert M == pytest.approx(0.0, abs=1e-12) and need["w"][1] == 0.0
    d = derivatives(c, 0.0, 0.0, U, v, 0.0, 0.0, r, X, 0.0, 0.0, M, N)
    np.testing.assert_allclose(d[5:], 0.0, atol=1e-12)
    plant = Plant(p, (0.0, 0.0, 0.0, 0.0, 0.0, U, v, 0.0, 0.0, r))
    for _ in range(2000):
        plant.step(X, M, N, 0.01)
    np.testing.assert_allclose(plant.state[5:], (U, v, 0.0, 0.0, r), atol=1e-9)
    assert plant.state[4] == pytest.approx(20.0 * r, rel=1e-9)     # psi' = r


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_helix_need_is_the_effort_of_the_settled_motion(preset):
    """On a descending helix (constant U, theta, rates) the need zeroes the surge, pitch
    and yaw derivatives at the settled sway and heave."""
    p = PRESETS[preset]
    c = coefficients(p)
    need = path_need(c, _circle(40.0, 0.05, 0.2), [0.0, 0.5, 1.0])
    U, th, q, r, v, w = (need[k][1] for k in ("U", "theta", "q", "r", "v", "w"))
    assert th == pytest.approx(-math.atan2(0.2, 2.0)) and q == pytest.approx(0.0, abs=1e-12)
    d = derivatives(c, th, 0.0, U, v, w, q, r, need["X"][1], 0.0, 0.0, need["M"][1], need["N"][1])
    np.testing.assert_allclose(d[5:], 0.0, atol=1e-10)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_crabbing_in_a_cross_current_keeps_the_ground_track(preset):
    """A straight line at 2 m/s with a 0.5 m/s cross current: the vehicle heads into the
    current along the relative velocity, needs X = d1 |P_r' - v_c| and no moment, and the
    plant in that current, given that X, moves along the line at the path's ground speed."""
    p = PRESETS[preset]
    c = coefficients(p)
    current = (0.5, 0.5 * math.pi, 0.0)
    vc = current_earth(*current)
    need = path_need(c, _line(2.0), [0.0, 1.0, 2.0], vc)
    U_r = math.hypot(2.0, 0.5)
    assert need["U"][1] == pytest.approx(U_r)
    assert need["X"][1] == pytest.approx(p.d1 * U_r) and need["N"][1] == 0.0
    psi = math.atan2(-0.5, 2.0)           # heading along the relative velocity
    ground = (2.0 * math.cos(psi), -2.0 * math.sin(psi))      # R^T (2, 0, 0), body frame
    plant = Plant(p, (0.0, 0.0, 0.0, 0.0, psi, *ground, 0.0, 0.0, 0.0),
                  current=OceanCurrent(*current))
    for _ in range(3000):
        plant.step(need["X"][1], 0.0, 0.0, 0.01)
    x, y = plant.state[:2]
    assert x == pytest.approx(60.0, abs=1e-8) and y == pytest.approx(0.0, abs=1e-8)
    # without the current the same effort sends it off the line
    free = Plant(p, (0.0, 0.0, 0.0, 0.0, psi, *ground, 0.0, 0.0, 0.0))
    for _ in range(3000):
        free.step(need["X"][1], 0.0, 0.0, 0.01)
    assert abs(free.state[1]) > 1.0


def test_steady_need_formula_by_hand():
    c = coefficients(PRESETS["benchmark"])
    X, M, N, v, w = steady_need(c, 2.0, 0.1, 0.02, 0.05, 0.1, 0.001, -0.002)
    # benchmark: m1 = 215, m2 = m3 = 265, m4 = m5 = 80, d1 = 70, d2 = d3 = 100, d4 = d5 = 50
    assert v == pytest.approx(-215 * 2.0 * 0.05 / 100)
    assert w == pytest.approx(215 * 2.0 * 0.02 / 100)
    assert X == pytest.approx(215 * 0.1 + 70 * 2.0 - 265 * v * 0.05 + 265 * w * 0.02)
    assert M == pytest.approx(80 * 0.001 + 50 * 0.02 + (215 - 265) * 2.0 * w
                              + 36.26 * math.sin(0.1))
    assert N == pytest.approx(80 * -0.002 + 50 * 0.05 - (215 - 265) * 2.0 * v)


def test_harness_feasibility_uses_the_model_and_the_limits():
    f = feasibility("benchmark", 2)
    need = path_need(coefficients(PRESETS["benchmark"]), _circle(40.0, 0.05, -0.2),
                     list(np.linspace(0.0, 150.0, 3001)))
    # the helix of case 2 (46) is this circle with z = -2 - 0.2 t: same angles and needs
    assert f["path_N"] == pytest.approx(max(abs(x) for x in need["N"]), rel=1e-12)
    assert f["feasible"] and f["exceeded"] == []
    assert f["N_max"] == REALISTIC_LIMITS["benchmark"]["N_max"]
    tight = feasibility("benchmark", 2, limits={"X_max": 500.0, "M_max": 100.0, "N_max": 30.0})
    assert tight["exceeded"] == ["N"] and not tight["feasible"]
    free = feasibility("benchmark", 2, limits={"X_max": 0.0, "M_max": 0.0, "N_max": 0.0})
    assert free["feasible"]                                      # 0 = no limit
    # a head current raises the surge need, a following one lowers it
    head = feasibility("benchmark", None, ref=_line(2.0), T=10.0, current=(0.5, math.pi, 0.0))
    tail = feasibility("benchmark", None, ref=_line(2.0), T=10.0, current=(0.5, 0.0, 0.0))
    assert head["need_X"] == pytest.approx(70.0 * 2.5)
    assert tail["need_X"] == pytest.approx(70.0 * 1.5)
    with pytest.raises(ValueError, match="give a case or a reference"):
        feasibility("benchmark")


def _cli(capsys, *argv):
    rc = main(["feasibility", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_feasible_and_not(capsys):
    rc, out, err = _cli(capsys, "--preset", "benchmark", "--case", "2")
    assert rc == 0 and "feasible: the steady need stays below every limit" in out and not err
    assert "N       19.12     36.06       100 N.m ok" in out
    rc, out, _ = _cli(capsys, "--preset", "benchmark", "--case", "2", "--current", "0.5,0,0",
                      "--limits", "500,100,30")
    assert rc == 1 and "not feasible: N needs" in out and "N_max = 30" in out
    assert "current V_c = 0.5 m/s" in out
    rc, out, _ = _cli(capsys, "--preset", "remus100", "--case", "1")
    assert rc == 1 and "M needs" in out and "N needs" in out


def test_cli_scenario_and_path_forms(capsys):
    """The survey's steady turn on its arcs, worked by hand from (3): r = U / R_turn, the
    settled sway v = -(m1/d2) U r, N = d5 r - (m1 - m2) U v; the clothoids' m5 r' adds a
    little. remus100 at 1.5 m/s with 10 m turns needs more than its 6 N.m."""
    from auvmodel.vehicle import PRESETS
    p = PRESETS["remus100"]
    U, R = 1.5, 10.0
    r = U / R
    arc = abs(p.d5 * r - (p.m1 - p.m2) * U * (-(p.m1 / p.d2) * U * r))
    rc, out, _ = _cli(capsys, "--preset", "remus100", "--scenario", "survey")
    assert rc == 1 and out.startswith("preset remus100, scenario survey")
    need = float(next(ln for ln in out.splitlines() if ln.startswith("N ")).split()[2])
    assert arc <= need <= 1.1 * arc and need > 6.0
    rc, out, _ = _cli(capsys, "--preset", "remus100", "--scenario", "survey", "--path",
                      "R_turn=14", "--path", "U_path=1.0")
    need = float(next(ln for ln in out.splitlines() if ln.startswith("N ")).split()[2])
    assert need < arc                       # slower and wider: a smaller steady moment
    rc, out, _ = _cli(capsys, "--shape", "3", "--path", "R_path=20", "--path", "U_path=2",
                      "--path", "vz_path=0", "--limits", "500,100,100")
    assert rc == 0 and "shape 3, R_path=20 U_path=2 vz_path=0" in out
    rc, out, _ = _cli(capsys, "--scenario", "current")
    assert "current V_c = 0.5 m/s, beta_c = 1.5708 rad" in out


@pytest.mark.parametrize("argv, fragment", [
    (["--current", "0.5,x,0"], "--current: beta_c = 'x' is not a number"),
    (["--current=-1,0,0"], "--current: V_c = -1.0 must be >= 0"),
    (["--current", "0.5,0,2"], "alpha_c = 2.0 must satisfy |alpha_c| <= pi/2"),
    (["--limits", "1,2"], "--limits expects X_max,M_max,N_max, got '1,2'"),
    (["--limits=-1,2,3"], "X_max = -1.0 must be >= 0"),
    (["--shape", "9"], "invalid choice: 9"),
    (["--shape", "4", "--path", "R_turn=30"], "R_turn <= 14.1218 m fits there"),
    (["--shape", "3", "--path", "R_path"], "--path expects NAME=VALUE"),
    (["--scenario", "storm"], "invalid choice: 'storm'"),
    (["--T", "0"], "--T 0.0 must be a finite length > 0"),
    (["--case", "3"], "invalid choice"),
])
def test_cli_bad_input_is_one_line(capsys, argv, fragment):
    rc, out, err = _cli(capsys, *argv)
    assert rc == 2 and not out
    assert err.count("\n") == 1 and fragment in err, err
