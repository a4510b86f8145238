"""The controller's measurement filter, delay predictor and boundary layer (SPEC 6.1:
``measurement_filter = 2``, ``meas_delay``, ``phi_layer``).

Each function against an independent computation (the plant's own equations, closed
forms worked by hand, the variance of a first-order filter of white noise), the
controller in a pure-Python loop with the plant and the sensors (the predictor's estimate
against the true state, under both stepping orders), and the FMU: its variables, its
refusals, its equality with the library and its state.
"""
import math

import numpy as np
import pytest

from auvctl.controller import Controller
from auvctl.laws import ntsmc
from auvctl.navigation import (delay_steps, low_pass, model_rates, observer_gains, observer_step,
                               predict)
from auvctl.params import INPUT_NAMES, SELECTORS, ControllerParams
from auvmodel.vehicle import VehicleParams, coefficients
from auvplant.current import OceanCurrent
from auvplant.dynamics import derivatives, derivatives_in_current
from auvplant.plant import Actuator
from auvplant.interface import CASE_INITIAL_STATES
from auvplant.plant import Plant
from auvplant.trajectories import SHAPES
from auvsensors.interface import SensorParams
from auvsensors.sensors import Sensor
from fmu_helpers import run_job

C = coefficients(VehicleParams())
P = VehicleParams()
H = 0.01


# --------------------------------------------------------------------------------------
# the functions
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("x", [(1.0, -2.0, 3.0, 0.2, -0.7, 1.5, 0.3, -0.2, 0.05, -0.1),
                               (0.0, 0.0, 10.0, -0.4, 2.9, 0.1, -0.5, 0.4, -0.2, 0.3)])
def test_model_rates_are_the_plants_equations(x):
    """The controller's model (2)-(3) equals the plant's right-hand side with the same
    vehicle, the force plus M times the disturbance estimate on the actuated channels."""
    force, D = (120.0, -8.0, 5.0), (0.03, -0.02, 0.01)
    got = model_rates(C, x, force, D)
    want = derivatives(C, x[3], x[4], *x[5:], force[0] + P.m1 * D[0], 0.0, 0.0,
                       force[1] + P.m4 * D[1], force[2] + P.m5 * D[2])
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("x", [(1.0, -2.0, 3.0, 0.2, -0.7, 1.5, 0.3, -0.2, 0.05, -0.1),
                               (0.0, 0.0, 10.0, -0.4, 2.9, 0.1, -0.5, 0.4, -0.2, 0.3)])
def test_model_rates_in_a_current_are_the_plants_relative_velocity_equations(x):
    """With the current estimate ``c_hat`` the model's kinematics and its sway and heave
    rows equal the plant's relative-velocity equations in that current
    (``derivatives_in_current``); its actuated rows stay f0 of the ground velocity plus the
    disturbance estimate, so they equal the plant's with D the acceleration the current
    adds there (the disturbance the observers estimate)."""
    force, vc = (120.0, -8.0, 5.0), (0.3, -0.2, 0.1)
    want = derivatives_in_current((C, vc), x[3], x[4], *x[5:], force[0], 0.0, 0.0,
                                  force[1], force[2])
    no_D = model_rates(C, x, force, (0.0,) * 3, vc)
    np.testing.assert_allclose([no_D[i] for i in (0, 1, 2, 3, 4, 6, 7)],
                               [want[i] for i in (0, 1, 2, 3, 4, 6, 7)], rtol=1e-13, atol=1e-15)
    D = (want[5] - no_D[5], want[8] - no_D[8], want[9] - no_D[9])
    np.testing.assert_allclose(model_rates(C, x, force, D, vc), want, rtol=1e-13, atol=1e-15)
    # without a current estimate the sway row is that of the ground velocity: off by the current
    assert abs(model_rates(C, x, force, D)[6] - want[6]) > 1e-3


def test_observer_gains_are_the_zoh_of_the_correction():
    g = observer_gains(0.5, 0.1, 1.0, 2.0, 0.01)
    assert g[:3] == (1 - math.exp(-0.005),) * 3
    assert g[3:5] == (1 - math.exp(-0.001),) * 2
    assert g[5:8] == (1 - math.exp(-0.01),) * 3
    assert g[8:] == (1 - math.exp(-0.02),) * 2
    assert g[0] == pytest.approx(0.004987520807317687, rel=1e-15)   # 1 - e^-0.005 by hand


def test_observer_error_decays_geometrically_on_a_vehicle_at_rest():
    """At rest (no velocity, no force, no restoring moment at theta = 0) the model does not
    move, so each channel's error is multiplied by 1 - G per step: e_n = (1 - G)^n e_0."""
    y = (2.0, -1.0, 0.5, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0)
    x = (0.0,) * 10
    g = observer_gains(0.5, 0.1, 1.0, 1.0, H)
    for n in range(1, 401):
        x = observer_step(C, x, y, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), g, H)
    for i in (0, 1, 2, 4):
        assert y[i] - x[i] == pytest.approx((1 - g[i]) ** 400 * y[i], rel=1e-9)
    # the yaw innovation is wrapped: a measurement 2 pi away is the same heading
    x2 = observer_step(C, (0.0,) * 10, (0.0,) * 4 + (0.3 + 2 * math.pi,) + (0.0,) * 5,
                       (0.0,) * 3, (0.0,) * 3, g, H)
    assert x2[4] == pytest.approx(g[4] * 0.3, rel=1e-12)


def test_observer_passes_white_noise_as_a_first_order_filter():
    """A static channel with white measurement noise: the estimate is the first-order
    filter x+ = (1 - G) x + G n, whose stationary variance is G / (2 - G) sigma^2."""
    rng = np.random.default_rng(3)
    sigma, n = 0.2, 60000
    g = observer_gains(1.0, 1.0, 1.0, 1.0, H)
    x = (0.0,) * 10
    xs = []
    for k in range(n):
        y = (sigma * rng.standard_normal(),) + (0.0,) * 9
        x = observer_step(C, x, y, (0.0,) * 3, (0.0,) * 3, g, H)
        xs.append(x[0])
    var = np.var(xs[2000:])
    assert var == pytest.approx(g[0] / (2 - g[0]) * sigma ** 2, rel=0.1)
    assert var < 0.01 * sigma ** 2       # 0.5 % of the measurement's variance at L h = 0.01


def test_predict_is_exact_on_the_linear_surge_system():
    """Straight and level (theta = psi = 0, v = w = q = r = 0, W_GML sin 0 = 0) the model is
    linear in u: u' = (X - d1 u)/m1 + D_u, x' = u. Forward Euler of it has the closed form
    u_n = a^n u_0 + (1 - a^n) u_inf, a = 1 - h d1/m1, u_inf = (X + m1 D_u)/d1, and
    x_n = x_0 + h sum_{j<n} u_j."""
    X, Du, u0, n = 100.0, 0.02, 0.5, 20
    x0 = (1.0, 2.0, 3.0, 0.0, 0.0, u0, 0.0, 0.0, 0.0, 0.0)
    out = predict(C, x0, [(X, 0.0, 0.0)] * n, (Du, 0.0, 0.0), H)
    a = 1 - H * P.d1 / P.m1
    u_inf = (X + P.m1 * Du) / P.d1
    u = [a ** j * u0 + (1 - a ** j) * u_inf for j in range(n + 1)]
    assert out[5] == pytest.approx(u[n], rel=1e-12)
    assert out[0] == pytest.approx(1.0 + H * sum(u[:n]), rel=1e-12)
    assert out[1:5] == (2.0, 3.0, 0.0, 0.0) and out[6:] == (0.0,) * 4
    # and close to the continuous solution: u(t) = u_inf + (u0 - u_inf) exp(-d1 t/m1)
    t = n * H
    assert out[5] == pytest.approx(u_inf + (u0 - u_inf) * math.exp(-P.d1 * t / P.m1), abs=1e-4)
    assert predict(C, x0, [], (Du, 0.0, 0.0), H) == x0


def test_low_pass_and_delay_steps():
    a = math.exp(-0.01 / 0.1)
    assert low_pass((1.0, 0.0, -2.0), (0.0, 4.0, -2.0), a) == (a, 4.0 * (1 - a), -2.0)
    assert delay_steps(0.2, 0.01) == 20 and delay_steps(0.0, 0.01) == 0
    with pytest.raises(ValueError, match=r"meas_delay = 0\.015 s is not a whole number"):
        delay_steps(0.015, 0.01)


# --------------------------------------------------------------------------------------
# the boundary layer of the terminal powers
# --------------------------------------------------------------------------------------
_NT = dict(k_v=(0.5,) * 3, p=5 / 7, k1=(5.0,) * 3, k2=(3.0,) * 3, q=5 / 7, M=(215.0, 80.0, 80.0))


def _law(v_e, phi, D=(0.0,) * 3):
    return ntsmc((v_e,) * 3, (0.0,) * 3, (0.1, -0.2, 0.3), (0.01, 0.02, -0.03), D,
                 _NT["k_v"], _NT["p"], _NT["k1"], _NT["k2"], _NT["q"], _NT["M"], phi)


def test_boundary_layer_is_the_linear_law_worked_by_hand_inside():
    """Inside both layers s = c v_e, c = 1 + k_v phi^(p-1), and the law is
    tau = M (-(k1 + k2 phi^(q-1)) (c / c') v_e + v_ref' - D - f0), c' = 1 + k_v p phi^(p-1)."""
    phi, v_e = 0.05, 0.004      # |s| = 3.36 v_e < phi
    s, tau = _law(v_e, phi, D=(0.01, 0.0, -0.02))
    c = 1 + 0.5 * phi ** (5 / 7 - 1)
    kappa = c / (1 + 0.5 * (5 / 7) * phi ** (5 / 7 - 1))
    for i, (M, rd, f, D) in enumerate(zip(_NT["M"], (0.1, -0.2, 0.3), (0.01, 0.02, -0.03),
                                          (0.01, 0.0, -0.02))):
        assert s[i] == pytest.approx(c * v_e, rel=1e-13)
        assert tau[i] == pytest.approx(
            M * (-(5.0 + 3.0 * phi ** (5 / 7 - 1)) * kappa * v_e + rd - D - f), rel=1e-12)


@pytest.mark.parametrize("edge", ["v_e", "s"])
def test_boundary_layer_law_is_continuous_at_its_edges(edge):
    phi = 0.05
    # |v_e| = phi is the surface's edge; |s| = phi the reaching term's (inside |v_e| < phi)
    x = phi if edge == "v_e" else phi / (1 + 0.5 * phi ** (5 / 7 - 1))
    lo, hi = _law(x * (1 - 1e-9), phi), _law(x * (1 + 1e-9), phi)
    np.testing.assert_allclose(lo[1], hi[1], rtol=1e-6)
    np.testing.assert_allclose(lo[0], hi[0], rtol=1e-6)


def test_boundary_layer_is_lipschitz_where_the_paper_law_is_not():
    """The paper's law has an infinite slope in v_e at 0: its reaching term goes as
    |v_e|^(p q + 1 - p) = |v_e|^0.796, whose difference quotient grows as x^-0.204 (6.55x
    from 1e-4 to 1e-8; the linear k1 term adds a constant); with the layer the slope is the
    linear law's."""
    def slope(phi, x):
        return (_law(2 * x, phi)[1][2] - _law(x, phi)[1][2]) / x
    paper = [abs(slope(0.0, x)) for x in (1e-4, 1e-6, 1e-8)]
    assert paper[0] < paper[1] < paper[2] and 5.0 < paper[2] / paper[0] < 6.55
    layer = [abs(slope(0.05, x)) for x in (1e-4, 1e-6, 1e-8)]
    assert max(layer) == pytest.approx(min(layer), rel=1e-6)
    c = 1 + 0.5 * 0.05 ** (5 / 7 - 1)
    kappa = c / (1 + 0.5 * (5 / 7) * 0.05 ** (5 / 7 - 1))
    assert layer[0] == pytest.approx(80.0 * (5.0 + 3.0 * 0.05 ** (5 / 7 - 1)) * kappa, rel=1e-9)


def test_boundary_layer_changes_nothing_outside():
    for v_e in (0.06, -0.3, 1.7):
        assert _law(v_e, 0.05) == _law(v_e, 0.0)


# --------------------------------------------------------------------------------------
# the controller in a pure-Python loop: plant, sensors (delay), controller
# --------------------------------------------------------------------------------------
EXT = {"kinematic_law": 2, "saturation_handling": 2, "observer_force": 2,
       "X_max": 500.0, "M_max": 100.0, "N_max": 100.0}


def _loop(ctl, sensors, scheme="gauss-seidel", T=20.0, case=1):
    """Errors (4) of the controller's outputs and of the true state at each step."""
    c = Controller(ControllerParams(**{**EXT, **ctl}))
    plant = Plant(P, CASE_INITIAL_STATES[case], case, 1)
    s = Sensor(SensorParams(**sensors))
    ref = SHAPES[case]
    x, applied, prev = plant.state, (0.0, 0.0, 0.0), None
    got, true = [], []
    for k in range(int(round(T / H))):
        t = k * H
        out = c.step(s.step(x, t, H), ref(t), H, applied)
        # the errors (4) of the true state at t_k, from the paper's law (same formula)
        true_e = Controller(ControllerParams())._kinematics(x, ref(t), None)[1]
        got.append(out[12:17])
        true.append(true_e)
        cmd = (out.X, out.M, out.N)
        plant.step(*(cmd if scheme == "gauss-seidel" or prev is None else prev), H)
        x, applied, prev = plant.state, plant.actuator.mean, cmd
    return np.array(got), np.array(true)


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_predictor_sees_the_current_state_through_a_known_delay(scheme):
    """With a 0.2 s measurement delay the predicted estimate's errors (4) follow the true
    state's (within 2 cm in position and 2 mrad in angle after the first second, 1 cm over
    the last 5 s, as the observer forgets its start from the stale x(t0)), while the
    delayed measurement alone is 0.2 s of motion away (tens of cm); under Jacobi too,
    because the forces come from the plant's applied-force outputs."""
    got, true = _loop({"measurement_filter": 2, "meas_delay": 0.2}, {"delay": 0.2}, scheme,
                      T=12.0)
    late = slice(100, None)
    assert np.max(np.abs(got[late, :3] - true[late, :3])) < 0.02
    assert np.max(np.abs(got[-500:, :3] - true[-500:, :3])) < 0.01
    assert np.max(np.abs(got[late, 3:] - true[late, 3:])) < 2e-3
    raw, true2 = _loop({"measurement_filter": 2}, {"delay": 0.2}, scheme, T=4.0)  # no predictor
    assert np.max(np.abs(raw[late, :3] - true2[late, :3])) > 0.1


def test_filter_without_noise_or_delay_tracks_the_state():
    """Without noise the estimate stays within 2 cm of the state in the errors (4) during
    case 1's turn-in (forward Euler of the model against the plant's RK4, and the body-frame
    errors multiply an attitude error by the 7 m distance), which it starts at 0."""
    got, true = _loop({"measurement_filter": 2}, {}, T=10.0)
    assert np.max(np.abs(got[1:, :3] - true[1:, :3])) < 0.02
    assert np.max(np.abs(got[1:10, :3] - true[1:10, :3])) < 1e-2


def test_filter_attenuates_mid_noise_in_the_errors():
    mid = dict(sigma_position=0.2, sigma_attitude=0.01, sigma_velocity=0.03, sigma_rate=0.005,
               seed=1)
    got, true = _loop({"measurement_filter": 2}, mid, T=10.0)
    raw, true2 = _loop({}, mid, T=10.0)
    err_f = np.std(got[300:, 1] - true[300:, 1])
    err_r = np.std(raw[300:, 1] - true2[300:, 1])
    assert err_r == pytest.approx(0.2, rel=0.15)     # the raw cross-track error has the noise
    assert err_f < 0.25 * err_r


CURRENT_FIELD = {**EXT, "flow_estimate": 2, "measurement_filter": 2, "L_position": 0.5,
                 "L_attitude": 1.0}


def test_current_estimate_reads_the_measurement_not_the_filters_estimate():
    """The current estimate is advanced on the measurement itself, so the measurement filter
    does not change it: fed the same measurements, the controller with and without the filter
    estimates the same current, bit for bit (the filter's model takes that estimate; fed
    back, the filter would pull the sway it reads towards its own model's)."""
    plant = Plant(P, CASE_INITIAL_STATES[1], 1, 1, current=OceanCurrent(0.5, 1.0))
    with_f = Controller(ControllerParams(**CURRENT_FIELD))
    without = Controller(ControllerParams(**{**CURRENT_FIELD, "measurement_filter": 1}))
    for k in range(500):
        m, ref = plant.state, SHAPES[1](k * H)
        with_f.step(m, ref, H)
        out = without.step(m, ref, H)
        plant.step(out.X, out.M, out.N, H)
    assert with_f.state.c_hat == without.state.c_hat
    assert with_f.state.x_hat != list(plant.state)
    assert math.hypot(*with_f.state.c_hat[:2]) > 0.01


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_filter_in_a_current_tracks_the_state(scheme):
    """In a 0.5 m/s current, with the current estimate (``flow_estimate = 2``), the filter's
    estimate stays with the true state once the current is estimated: within 5 cm in
    position and 20 mrad in attitude over the last 10 s of 60 s (without the current in the
    filter's model, and fed its own estimate, the estimator saw 71 % of the current and the
    position estimate was up to 1.5 m off: 833a446, case 1, current from the north)."""
    c = Controller(ControllerParams(**CURRENT_FIELD))
    plant = Plant(P, CASE_INITIAL_STATES[1], 1, 1, actuator=Actuator((500.0, 100.0, 100.0)),
                  current=OceanCurrent(0.5, 0.0))
    applied, prev, err = (0.0,) * 3, None, []
    for k in range(6000):
        x = plant.state
        out = c.step(x, SHAPES[1](k * H), H, applied)
        if k >= 5000:          # the estimate of t_k, committed with the step
            err.append(np.subtract(c.state.x_hat, x))
        cmd = (out.X, out.M, out.N)
        plant.step(*(cmd if scheme == "gauss-seidel" or prev is None else prev), H)
        applied, prev = plant.actuator.mean, cmd
    err = np.abs(err)
    assert err[:, :3].max() < 0.05 and err[:, 3:5].max() < 0.02


def test_filter_state_and_evaluate_agree_at_the_first_step():
    c = Controller(ControllerParams(**EXT, measurement_filter=2, meas_delay=0.05))
    m, r = CASE_INITIAL_STATES[2], SHAPES[2](0.0)
    assert c.evaluate(m, r) == c.step(m, r, H)
    assert len(c.state.forces) == 6 and c.state.x_hat == list(m)


# --------------------------------------------------------------------------------------
# the FMU
# --------------------------------------------------------------------------------------
NEW = (("L_position", "0.1", "1/s"), ("L_attitude", "0.1", "1/s"), ("L_velocity", "1.0", "1/s"),
       ("L_rate", "0.6", "1/s"), ("T_Delta", "0.1", "s"), ("meas_delay", "0.0", "s"),
       ("phi_layer", "0.0", None))


def test_new_variables_in_the_model_description(fmus):
    from fmpy import read_model_description
    md = read_model_description(str(fmus["AUVController"]))
    var = {v.name: v for v in md.modelVariables}
    v = var["measurement_filter"]
    assert (v.type, v.start, int(v.min), int(v.max)) == ("Integer", "1", 1, 2)
    assert [x for x, _, _ in SELECTORS["measurement_filter"]] == [1, 2]
    for name, start, unit in NEW:
        v = var[name]
        assert (v.type, v.variability, v.start, float(v.min)) == ("Real", "tunable", start, 0.0)
        assert (v.declaredType.unit if v.declaredType else v.unit) == unit, name
    params = [v.name for v in md.modelVariables if v.causality == "parameter"]
    assert params[-8:] == ["measurement_filter"] + [n for n, _, _ in NEW]


def _steps(n):
    rng = np.random.default_rng(5)
    x = np.array(CASE_INITIAL_STATES[1], float)
    out = []
    for k in range(n):
        meas = x + rng.normal(0.0, [0.2] * 3 + [0.01] * 2 + [0.03] * 3 + [0.005] * 2)
        out.append(list(meas) + list(SHAPES[1](k * H)) + [40.0, -3.0, 2.0])
    return out


@pytest.mark.parametrize("params", [
    {"method": 4, "kinematic_law": 2, "observer_force": 2, "measurement_filter": 2,
     "meas_delay": 0.05, "phi_layer": 0.05},
    {"method": 3, "measurement_filter": 2, "meas_delay": 0.03, "phi_layer": 0.02},
    {"method": 4, "measurement_filter": 2, "sto_discretization": 1}])
def test_fmu_matches_the_library_and_keeps_its_state(fmus, params):
    steps = _steps(100)
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params=params,
                  inputs=list(INPUT_NAMES), steps=steps, h=H)
    ctl = Controller(ControllerParams(**params))
    lib = [list(ctl.step(s[:10], s[10:19], H, s[19:])) for s in steps]
    assert res["status"] == ["ok"] * len(steps)
    np.testing.assert_array_equal(np.array(res["outputs"]), np.array(lib))
    st = run_job(op="state", fmu=str(fmus["AUVController"]), params=params,
                 inputs=list(INPUT_NAMES), steps=steps, h=H, k=60)
    assert st["restored"] == st["full"][60:] and st["deserialized"] == st["full"][60:]


@pytest.mark.parametrize("params,fragment", [
    ({"measurement_filter": 3}, "measurement_filter = 3 is not one of 1=none, 2=observer"),
    ({"L_position": 0.0}, "L_position = 0.0 must be > 0"),
    ({"T_Delta": -1.0}, "T_Delta = -1.0 must be > 0"),
    ({"meas_delay": -0.1}, "meas_delay = -0.1 must be >= 0"),
    ({"phi_layer": -0.01}, "phi_layer = -0.01 must be >= 0")])
def test_invalid_parameter_fails_initialization_naming_it(fmus, params, fragment):
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params=params,
                  inputs=list(INPUT_NAMES), steps=_steps(3), h=H)
    assert res["init_error"] is not None
    assert fragment in " ".join(m for _, _, m in res["messages"])


def test_delay_not_a_multiple_of_the_step_is_discarded_naming_it(fmus):
    res = run_job(op="run", fmu=str(fmus["AUVController"]),
                  params={"measurement_filter": 2, "meas_delay": 0.015},
                  inputs=list(INPUT_NAMES), steps=_steps(3), h=H)
    assert "discard" in res["status"][0]
    assert any("meas_delay = 0.015 s is not a whole number" in m for _, _, m in res["messages"])


def test_own_command_in_the_predictor_is_wrong_under_jacobi():
    """The Jacobi pitfall: with observer_force = 1 the force buffer holds the controller's own
    tau_{k-1}, which a Jacobi master applies a step later. Under Gauss-Seidel that is the
    applied force (the same estimate bit for bit as observer_force = 2); under Jacobi the
    prediction error grows (measured: 0.66 -> 6.1 mrad in angle, 1.8 -> 4.9 cm)."""
    ctl = {"measurement_filter": 2, "meas_delay": 0.2}
    err = {}
    for of in (1, 2):
        for scheme in ("gauss-seidel", "jacobi"):
            got, true = _loop({**ctl, "observer_force": of}, {"delay": 0.2}, scheme, T=12.0)
            err[of, scheme] = (got[100:] - true[100:])
    np.testing.assert_array_equal(err[1, "gauss-seidel"], err[2, "gauss-seidel"])
    ang = {k: np.max(np.abs(v[:, 3:])) for k, v in err.items()}
    assert ang[1, "jacobi"] > 5 * ang[2, "jacobi"] and ang[2, "jacobi"] < 1e-3
