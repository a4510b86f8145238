"""Plant model (2)-(3), disturbances (45)/(47), trajectories (44)/(46), the RK4
plant stepper, and the plant and trajectory FMUs from their built files."""
import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from auvplant.disturbances import SCENARIOS
from auvplant.interface import CASE_INITIAL_STATES, PLANT_INPUTS
from auvplant.plant import Plant
from auvplant.trajectories import SHAPES, helix_46, spiral_44
from auvmodel.vehicle import PRESETS, VehicleParams, coefficients
from auvplant.dynamics import derivatives
from fmu_helpers import run_job

P = VehicleParams()


def rhs(p, state, X, M, N, tau_d):
    """(2)-(3) for the state vector, controls and disturbance (what RK4 integrates)."""
    _, _, _, theta, psi, u, v, w, q, r = state
    du, dv, dw, dq, dr = tau_d
    return derivatives(coefficients(p), theta, psi, u, v, w, q, r, X + du, dv, dw, M + dq, N + dr)


def unforced(u, v, w, q, r, theta):
    """Body accelerations of (3) with no force: the model drift f0, all five rows."""
    return rhs(P, (0, 0, 0, theta, 0, u, v, w, q, r), 0, 0, 0, (0,) * 5)[5:]


def test_drift_hand_values():
    # at rest, pitched 30 deg: only the restoring moment, q' = -W_GML sin(theta) / m4
    assert unforced(0, 0, 0, 0, 0, math.pi / 6) == pytest.approx((0, 0, 0, -36.26 * 0.5 / 80, 0))
    # pure surge u = 2: u' = -d1 u / m1
    assert unforced(2, 0, 0, 0, 0, 0)[0] == pytest.approx(-70 * 2 / 215)
    # u = 2, r = 0.1: sway v' = -m1/m2 u r; yaw r' = -d5 r / m5 (m1 - m2 term needs v)
    f = unforced(2, 0, 0, 0, 0.1, 0)
    assert f[1] == pytest.approx(-215 / 265 * 0.2) and f[4] == pytest.approx(-50 * 0.1 / 80)
    # u = 1, w = 0.5: Munk moment -(m1 - m3) u w / m4 = +50 * 0.5 / 80
    assert unforced(1, 0, 0.5, 0, 0, 0)[3] == pytest.approx(50 * 0.5 / 80)
    # u = 1, v = 0.5: (m1 - m2) u v / m5 = -50 * 0.5 / 80; heave m1 u q / m3
    assert unforced(1, 0.5, 0, 0.2, 0, 0)[4] == pytest.approx(-50 * 0.5 / 80)
    assert unforced(1, 0.5, 0, 0.2, 0, 0)[2] == pytest.approx(215 * 0.2 / 265)


def test_derivatives_inputs_enter_as_eq3():
    s = (0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    d = rhs(P, s, 215.0, 80.0, 160.0, (0, 265.0, 530.0, 0, 0))
    assert d[5:] == pytest.approx((1.0, 1.0, 2.0, 1.0, 2.0))
    # kinematics (2): heading 90 deg, surge 1 m/s moves along +y; pitched up climbs (z' < 0)
    d = rhs(P, (0, 0, 0, 0.3, math.pi / 2, 1.0, 0, 0, 0, 0.2), 0, 0, 0, (0,) * 5)
    assert d[:5] == pytest.approx((0.0, math.cos(0.3), -math.sin(0.3), 0.0, 0.2 / math.cos(0.3)))


@pytest.mark.parametrize("traj", [spiral_44, helix_46])
@pytest.mark.parametrize("t", [0.0, 37.0, 99.5])
def test_trajectory_derivatives_are_analytic(traj, t):
    dt = 1e-5
    plus, minus, mid = np.array(traj(t + dt)), np.array(traj(t - dt)), np.array(traj(t))
    np.testing.assert_allclose((plus[:6] - minus[:6]) / (2 * dt), mid[3:9], atol=1e-8)


def test_trajectory_values():
    assert spiral_44(0.0)[:3] == (0.0, 40.0, 0.0)
    assert helix_46(10.0)[:3] == pytest.approx((40 * math.cos(0.5), 40 * math.sin(0.5), -4.0))
    assert SHAPES[2](0.0)[3:6] == (-0.0, 2.0, -0.2) and SHAPES[1] is spiral_44


def disturbance(scenario, t):
    """``tau_d`` of ``scenario`` at ``t``: the formula of the segment containing ``t``."""
    sc = SCENARIOS[scenario]
    return sc.value(t, sc.segment(t))


def test_disturbance_scenarios():
    assert disturbance(1, 49.99) == (0.0,) * 5
    assert disturbance(1, 50.0) == pytest.approx((10, 0, 0, 6 * math.cos(35), 5 * math.sin(10)))
    assert disturbance(1, 100.0)[0] == 10.0 and disturbance(1, 100.01)[0] == 0.0   # on 50 <= t <= 100
    assert disturbance(2, 0.0) == pytest.approx((10, 0, 0, 8, 7))
    assert disturbance(2, 50.0)[0] == pytest.approx(10 + 5 * math.cos(65) + 3 * math.sin(15))
    assert disturbance(2, 100.0)[3] == pytest.approx(6 + 3 * math.sin(80) - 5 * math.sin(30))
    assert disturbance(0, 70.0) == (0.0,) * 5
    for sc in SCENARIOS.values():
        assert all(v[1] == v[2] == 0.0 for v in (sc.value(t, sc.segment(t)) for t in (1, 60, 120)))


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_disturbance_after_a_step_equals_the_scenario_value(scenario):
    """Plant.disturbance() reuses the value the last RK4 stage evaluated at t + h;
    it must be the scenario's value at the new time, also across the switches."""
    rng = np.random.default_rng(scenario)
    sc = SCENARIOS[scenario]
    reused = 0
    for t0 in (0.0, 49.97, 49.999999999, 99.99, 100.0, 123.4):
        plant = Plant(P, CASE_INITIAL_STATES[1], scenario, int(rng.integers(1, 4)), t0)
        for _ in range(8):
            plant.step(*rng.normal(0, 20, 3), float(rng.choice([0.01, 0.037, 0.05])),
                       tuple(rng.normal(0, 1, 5)))
            reused += plant._last_value[0] == plant.t
            assert plant.disturbance() == sc.value(plant.t, sc.segment(plant.t))
    assert reused > 20


def feedback(p, state):
    """A stabilising state feedback held over each step (keeps |theta| small)."""
    _, _, _, theta, _, u, _, _, q, r = state
    return (p.m1 * 2.0 * (1.5 - u) + p.d1 * 1.5, -p.m4 * (4.0 * theta + 3.0 * q), -p.m5 * 2.0 * r)


def scipy_zoh(vehicle, x0, scenario, t0, h, n):
    """Tight-tolerance (DOP853, rtol 1e-12) solution with the same held inputs,
    each step integrated piecewise between switching instants."""
    sc = SCENARIOS[scenario]
    y = np.array(x0, float)
    for k in range(n):
        a0, b0 = t0 + k * h, t0 + (k + 1) * h
        tau = feedback(vehicle, y)
        cuts = [a0] + [c for c in sc.breakpoints if a0 < c < b0] + [b0]
        for a, b in zip(cuts[:-1], cuts[1:]):
            seg = sc.segment(0.5 * (a + b))
            y = solve_ivp(lambda t, s: rhs(vehicle, s, *tau, sc.value(t, seg)), (a, b), y,
                          method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    return y


def rk4_run(vehicle, x0, scenario, t0, h, n, n_sub=1):
    plant = Plant(vehicle, x0, scenario, n_sub, t0=t0)
    for _ in range(n):
        plant.step(*feedback(vehicle, plant.state), h)
    return np.array(plant.state), plant


@pytest.mark.parametrize("preset", ["benchmark", "remus100"])
@pytest.mark.parametrize("scenario,h", [(1, 0.01), (2, 0.01), (2, 0.03)])
def test_rk4_plant_accuracy_against_scipy(preset, scenario, h):
    """RK4 with the disturbance evaluated inside the step and the step split at
    the switches (h = 0.03 puts t = 50 s off the grid), against DOP853."""
    vehicle = PRESETS[preset]
    x0 = CASE_INITIAL_STATES[2]
    n = int(round(10.0 / h))
    got, plant = rk4_run(vehicle, x0, scenario, 45.0, h, n)
    want = scipy_zoh(vehicle, x0, scenario, 45.0, h, n)
    err = np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want)))
    assert err < 1e-7, err
    assert plant.t == pytest.approx(45.0 + n * h)
    # a real motion, not a trivial one
    assert np.max(np.abs(want[:3] - np.array(x0[:3]))) > 2.0


def test_rk4_substeps_converge_at_fourth_order():
    x0 = CASE_INITIAL_STATES[1]
    want = scipy_zoh(P, x0, 2, 0.0, 0.1, 50)
    errs = [np.max(np.abs(rk4_run(P, x0, 2, 0.0, 0.1, 50, n_sub)[0] - want)) for n_sub in (1, 2)]
    assert errs[0] / errs[1] == pytest.approx(16.0, rel=0.3)


def test_plant_and_trajectory_fmus_validate(fmus):
    assert validate_fmu(str(fmus["AUVPlant"])) == []
    assert validate_fmu(str(fmus["ReferenceTrajectory"])) == []


def test_plant_fmu_matches_library(fmus):
    rng = np.random.default_rng(5)
    x0 = CASE_INITIAL_STATES[2]
    params = {"scenario": 2, "n_substeps": 2, **{n + "0": v for n, v in zip("x y z theta psi u v w q r".split(), x0)}}
    steps = [[float(a) for a in rng.normal(0, [200, 30, 30, 2, 1, 1, 2, 2])] for _ in range(200)]
    names = [v.name for v in PLANT_INPUTS]
    res = run_job(op="run", fmu=str(fmus["AUVPlant"]), params=params, inputs=names, steps=steps,
                  h=0.01, t0=45.0)
    assert res["status"] == ["ok"] * 200
    plant = Plant(P, x0, 2, 2, t0=45.0)
    want = []
    for u in steps:
        plant.step(u[0], u[1], u[2], 0.01, u[3:])
        want.append(list(plant.state) + [a + b for a, b in zip(plant.disturbance(), u[3:])]
                    + list(u[:3]))      # no actuator limit or lag: the command is applied
    np.testing.assert_allclose(res["outputs"], want, rtol=1e-12, atol=1e-12)
    assert res["init_outputs"][:10] == list(x0)
    # in initialization mode: tau_d(t0) plus the external inputs already set
    assert res["init_outputs"][10:15] == pytest.approx(
        [a + b for a, b in zip(disturbance(2, 45.0), steps[0][3:])])
    assert res["init_outputs"][15:] == steps[0][:3]     # the applied force at t0


def test_plant_fmu_error_paths(fmus):
    names = [v.name for v in PLANT_INPUTS]
    steps = [[100.0, 0, 0, 0, 0, 0, 0, 0]] * 5
    steps[2] = [100.0, math.nan, 0, 0, 0, 0, 0, 0]
    res = run_job(op="run", fmu=str(fmus["AUVPlant"]), params={}, inputs=names, steps=steps, h=0.01)
    assert res["status"][2].count("discard") == 1 and res["status"][3] == "ok"
    assert any("M = nan" in m for s, _, m in res["messages"] if s == "error")
    assert res["outputs"][2] == res["outputs"][1]
    for params, fragment in (({"theta0": 2.0}, "theta0 = 2.0 must satisfy |theta0| < pi/2"),
                             ({"scenario": 5}, "scenario = 5 is not one of"),
                             ({"n_substeps": 0}, "n_substeps = 0 must lie in 1..1000"),
                             ({"n_substeps": 2**31 - 1}, "n_substeps = 2147483647 must lie in 1..1000"),
                             ({"d3": -1.0}, "d3 = -1.0 must be >= 0")):
        res = run_job(op="run", fmu=str(fmus["AUVPlant"]), params=params, inputs=names,
                      steps=steps[:1], h=0.01)
        assert res["init_error"] and fragment in " ".join(m for _, _, m in res["messages"]), params


def test_plant_fmu_state_round_trip(fmus):
    names = [v.name for v in PLANT_INPUTS]
    steps = [[200.0 * math.sin(0.1 * k), 10.0, -5.0, 0, 0, 0, 0, 0] for k in range(80)]
    res = run_job(op="state", fmu=str(fmus["AUVPlant"]), params={"scenario": 1}, inputs=names,
                  steps=steps, h=1.0, k=45)     # h = 1 s: crosses the switch at t = 50 s
    assert res["rerun"] == res["full"]
    assert res["restored"] == res["full"][45:] and res["deserialized"] == res["full"][45:]


@pytest.mark.parametrize("shape,fun", [(1, spiral_44), (2, helix_46)])
def test_trajectory_fmu_matches_library(fmus, shape, fun):
    res = run_job(op="run", fmu=str(fmus["ReferenceTrajectory"]), params={"shape": shape},
                  inputs=[], steps=[[]] * 20, h=0.5, t0=3.0)
    assert res["init_outputs"] == list(fun(3.0))
    for k, out in enumerate(res["outputs"]):
        assert out == list(fun(3.0 + 0.5 * (k + 1)))
    bad = run_job(op="run", fmu=str(fmus["ReferenceTrajectory"]), params={"shape": 7},
                  inputs=[], steps=[[]], h=0.5)
    assert "shape = 7 is not one of 1=spiral_44, 2=helix_46" in " ".join(m for _, _, m in bad["messages"])
