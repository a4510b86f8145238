"""The controller's extensions beyond the paper (SPEC 6.1): ``kinematic_law = 2``
(sideslip-compensated, bounded), ``saturation_handling = 2`` (anti-windup) and
``observer_force = 2`` (the applied force ``X_applied, M_applied, N_applied``).

Unit tests against independent formulations, FMU-level tests of every new
parameter and input, and short closed loops through the real FMUs under both
stepping orders.
"""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from auvctl.controller import Controller
from auvctl.kinematic import (SOFT_CLIP_KNEE, feasible_rate_bounds, flow_angles, kinematic_law,
                              kinematic_law_bounded, position_feedback, reference_angles, soft_clip,
                              steady_flow_angles)
from auvctl.laws import (anti_windup_advance, anti_windup_constants, anti_windup_inputs, ntsmc,
                         saturate)
from auvctl.observers import (eso_advance, sto_correct_implicit, sto_implicit_constants,
                              sto_predict)
from auvctl.params import INPUT_NAMES, SELECTORS, ControllerParams
from fmu_helpers import run_job
from harness.cosim.master import CTL_NAMES, REF_NAMES, STATE_NAMES, TRUE_NAMES, CoSimulation, RunSpec

GAINS = (0.6, 0.5, 0.45, 5.0, 3.0, 1.0)
#: (u_d_max, du_max, q_max, r_max, Delta_los, L_los); L_los = 1 m is the paper's cross-track slope
BOUNDS = (4.0, 0.2, 0.5, 0.5, 1.0, 1.0)

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
angle = st.floats(min_value=-1.5, max_value=1.5)


# --------------------------------------------------------------------------------------
# kinematic_law = 2
# --------------------------------------------------------------------------------------
@given(x=st.floats(allow_nan=False, allow_infinity=False),
       b=st.floats(min_value=1e-3, max_value=1e3))
def test_soft_clip_is_bounded_odd_and_the_identity_below_its_knee(x, b):
    y = soft_clip(x, b)
    assert abs(y) <= b
    assert soft_clip(-x, b) == -y
    if abs(x) <= SOFT_CLIP_KNEE * b:
        assert y == x
    else:   # beyond the knee: between the knee and the bound, on the side of x
        assert SOFT_CLIP_KNEE * b <= abs(y) <= b and math.copysign(1.0, y) == math.copysign(1.0, x)


@given(x1=st.floats(-50, 50), x2=st.floats(-50, 50))
def test_soft_clip_is_monotone(x1, x2):
    lo, hi = sorted((x1, x2))
    assert soft_clip(lo, 2.0) <= soft_clip(hi, 2.0)


def test_soft_clip_is_smooth_at_the_knee():
    b, a = 2.0, SOFT_CLIP_KNEE * 2.0
    d = 1e-5    # one-sided slopes and curvatures meet at the knee (C2)
    left = (soft_clip(a, b) - soft_clip(a - d, b)) / d
    right = (soft_clip(a + d, b) - soft_clip(a, b)) / d
    assert left == pytest.approx(1.0, abs=1e-9) and right == pytest.approx(1.0, abs=1e-4)
    curv_right = (soft_clip(a + 2 * d, b) - 2 * soft_clip(a + d, b) + soft_clip(a, b)) / d ** 2
    assert abs(curv_right) < 1e-2


@given(e=st.tuples(finite, finite, finite), delta=st.floats(0.1, 10.0))
def test_position_feedback_is_the_bounded_gradient_of_the_pseudo_huber_function(e, delta):
    g = position_feedback(*e, delta)
    assert math.hypot(*g) < delta * (1 + 1e-12)
    # the gradient of Phi(e) = Delta^2 (sqrt(1 + |e|^2/Delta^2) - 1), by central differences
    phi = lambda p: delta ** 2 * (math.sqrt(1.0 + sum(c * c for c in p) / delta ** 2) - 1.0)
    if max(abs(c) for c in e) < 1e3:
        for i in range(3):
            step = 1e-6 * max(1.0, abs(e[i]))
            hi, lo = list(e), list(e)
            hi[i] += step
            lo[i] -= step
            assert g[i] == pytest.approx((phi(hi) - phi(lo)) / (2 * step), rel=1e-4, abs=1e-6)


@settings(max_examples=300)
@given(pos=st.tuples(finite, finite, finite), att=st.tuples(angle, st.floats(-10, 10)),
       vel=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5), st.floats(-2, 2),
                     st.floats(-2, 2)),
       ref=st.tuples(finite, finite, finite, st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5),
                     st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
       beta=st.floats(-1.6, 1.6),
       bounds=st.tuples(st.floats(0.1, 10), st.floats(0.05, 2), st.floats(0.05, 5),
                        st.floats(0.05, 5), st.floats(0.1, 10), st.floats(0.1, 10)),
       literal=st.booleans())
def test_bounded_law_respects_its_bounds_for_any_input(pos, att, vel, ref, beta, bounds, literal):
    meas = (*pos, *att, *vel)
    (u_d, q_d, r_d), errors = kinematic_law_bounded(GAINS, bounds, literal, meas, ref,
                                                    (beta, flow_angles(meas)[1]))
    assert abs(u_d) <= bounds[0] and abs(q_d) <= bounds[2] and abs(r_d) <= bounds[3]
    assert errors == kinematic_law(GAINS, literal, meas, ref)[1]     # errors (4) unchanged
    # the catch-up: u_d departs from the feed-forward of (7) (the paper's u_d with k_x = k_y = 0)
    # by at most du_max, while u_d_max does not bind
    (u_ff, _, _), _ = kinematic_law((0.0, 0.0) + GAINS[2:], literal, meas, ref)
    wide = (1e9,) + bounds[1:]
    (u_w, _, _), _ = kinematic_law_bounded(GAINS, wide, literal, meas, ref, (beta, 0.0))
    assert abs(u_w - u_ff) <= bounds[1] * (1 + 1e-12) + 1e-9 * abs(u_ff)


def _rotation(theta, psi):
    """Body-to-earth rotation of (2) for roll 0 (z down, pitch nose-up), written out."""
    ct, st_, cp, sp = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    return np.array([[cp * ct, -sp, cp * st_], [sp * ct, cp, sp * st_], [-st_, 0.0, ct]])


@pytest.mark.parametrize("theta,psi,u,v,w", [(0.0, 0.7, 1.5, 0.3, 0.0), (0.0, -2.0, 2.0, -0.4, 0.0),
                                             (0.3, 0.0, 1.5, 0.0, 0.2), (-0.2, 0.0, 1.0, 0.0, -0.15)])
def test_compensated_law_is_at_rest_when_the_velocity_follows_the_reference(theta, psi, u, v, w):
    """On the reference, with the earth-frame velocity of the body (from (2), independent of the
    law) equal to the reference velocity, the compensated law asks for no turn and no pitch
    rate; the paper's law (7) asks to turn the body axis onto the reference (the crab)."""
    velocity = _rotation(theta, psi) @ np.array([u, v, w])
    meas = (3.0, -2.0, 5.0, theta, psi, u, v, w, 0.0, 0.0)
    ref = (3.0, -2.0, 5.0, *velocity, 0.0, 0.0, 0.0)
    (u_d, q_d, r_d), _ = kinematic_law_bounded(GAINS, BOUNDS, False, meas, ref, flow_angles(meas))
    assert abs(q_d) < 1e-12 and abs(r_d) < 1e-12
    assert u_d == pytest.approx(u, abs=1e-12)   # the feed-forward of (7) keeps the surge
    (_, q_p, r_p), _ = kinematic_law(GAINS, False, meas, ref)
    assert abs(q_p) + abs(r_p) > 0.1


def test_bounded_law_equals_the_paper_law_without_errors_and_sideslip():
    meas = (0.0, 40.0, 0.0, 0.05, 0.1, 2.0, 0.0, 0.0, 0.0, 0.0)
    ref = (0.0, 40.0, 0.0, 2.0 * math.cos(0.1), 2.0 * math.sin(0.1), -0.1, 0.0, 0.0, 0.0)
    bounded, _ = kinematic_law_bounded(GAINS, BOUNDS, False, meas, ref, flow_angles(meas))
    paper, _ = kinematic_law(GAINS, False, meas, ref)
    assert bounded == pytest.approx(paper, abs=1e-15) and paper[0] > 1.9


def test_large_initial_error_gives_a_bounded_command_where_the_paper_law_does_not():
    """Case 2's initial state: (7) asks for r_d = -6.95 rad/s (SPEC 6.1)."""
    meas = (45.0, 5.0, 0.0, 0.0, 0.0, 0.5, 0.2, 0.2, 0.0, 0.0)
    ref = (40.0, 0.0, -2.0, 0.0, 2.0, -0.2, -0.1, 0.0, 0.0)
    (_, _, r_p), _ = kinematic_law(GAINS, False, meas, ref)
    assert r_p == pytest.approx(-6.95, abs=0.01)
    v_d, _ = kinematic_law_bounded(GAINS, BOUNDS, False, meas, ref, flow_angles(meas))
    assert all(abs(a) <= b for a, b in zip(v_d, (BOUNDS[0], BOUNDS[2], BOUNDS[3])))


def test_flow_angle_estimate_follows_the_measured_sideslip_through_the_low_pass():
    """Straight reference along x at 2 m/s, the vehicle on it with heading 0; the measured
    sway steps from 0 to 0.3 m/s after the first step. The steady sideslip of the reference
    is 0, so the estimate is the low-pass of the measured one, f_k = beta_1 (1 - e^(k-1)),
    e = exp(-h/T_flow) (exact ZOH, the measurement held), read back from r_d = -k_psi
    sin(psi_e + f_k) (no position error, no reference turn)."""
    T_flow, h = 3.0, 0.01
    ctl = Controller(ControllerParams(method=4, kinematic_law=2, T_flow=T_flow))
    beta_1 = math.atan2(0.3, 2.0)
    e = math.exp(-h / T_flow)
    for k in range(400):
        t = k * h
        v = 0.0 if k == 0 else 0.3
        meas = (2.0 * t, 0.0, 0.0, 0.0, 0.0, 2.0, v, 0.0, 0.0, 0.0)
        ref = (2.0 * t, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        out = ctl.step(meas, ref, h)
        f_k = 0.0 if k == 0 else beta_1 * (1.0 - e ** (k - 1))
        assert out.r_d == pytest.approx(-3.0 * math.sin(f_k), abs=1e-12), k


@pytest.mark.parametrize("preset", ["benchmark", "remus100"])
@pytest.mark.parametrize("q_r,r_r", [(0.0, 0.05), (0.04, -0.1), (-0.03, 0.2)])
def test_steady_flow_angles_are_where_the_sway_and_heave_of_the_plant_settle(preset, q_r, r_r):
    """Against the plant's own equations (3) (auvplant.dynamics.derivatives), integrated with the
    surge, pitch and yaw rates held by the forces that hold them: the sideslip and attack angle
    the sway and heave settle at."""
    from auvmodel.vehicle import PRESETS, coefficients
    from auvplant.dynamics import derivatives
    p = PRESETS[preset]
    c = coefficients(p)
    u, theta_r = 1.8, 0.1
    y = np.array([0.0, 0.0, 0.0, 0.0, 0.0, u, 0.0, 0.0, q_r, r_r])
    h = 0.01
    for _ in range(int(60.0 / h)):   # 60 s >> the sway and heave time constants m2/d2, m3/d3
        v, w = y[6], y[7]
        # forces that keep u, q, r constant: X, M, N cancel their accelerations of (3)
        d = np.array(derivatives(c, 0.0, 0.0, u, v, w, q_r, r_r, 0.0, 0.0, 0.0, 0.0, 0.0))
        X, M, N = -d[5] * p.m1, -d[8] * p.m4, -d[9] * p.m5
        f = lambda yy: np.array(derivatives(c, 0.0, 0.0, u, yy[6], yy[7], q_r, r_r, X, 0.0, 0.0,
                                            M, N))
        k1 = f(y); k2 = f(y + h / 2 * k1); k3 = f(y + h / 2 * k2); k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[5], y[8], y[9] = u, q_r, r_r
    beta, alpha = math.atan2(y[6], u), math.atan2(y[7], u)
    # the reference whose rates are these: theta_r' = q_r, psi_r' = r_r / cos(theta_r)
    got = steady_flow_angles(p.m1 / p.d2, p.m1 / p.d3, theta_r, q_r, r_r / math.cos(theta_r))
    assert got == pytest.approx((beta, alpha), abs=1e-6)


#: Absolute slack of the bound checks for subnormal limits (see below): 2**-1074 (the
#: subnormal spacing) times 10**4, far above the rounding of a few products by coefficients
#: of at most 1e3, far below any physical force.
SUBNORMAL_SLACK = 1e4 * 5e-324


@example(u=0.0, margin=0.125, limits=(0.0, 0.0, 2.2250738585e-313))   # once red on a fresh clone
@given(u=st.floats(0.0, 5.0), margin=st.floats(0.05, 1.0),
       limits=st.tuples(st.floats(0.0, 1e3), st.floats(0.0, 500.0), st.floats(0.0, 500.0)))
def test_feasible_rate_bounds_keep_the_steady_moment_of_the_bound_within_the_margin(u, margin,
                                                                                      limits):
    """The yaw (pitch) moment that holds the turn r = r_max (pitch rate q = q_max) at speed u,
    from the plant's equations (3) with the sway (heave) of the settled turn in either
    direction (its sign decides whether the Munk moment adds to the damping or not), is at most
    margin * N_max (M_max), with equality for the worse direction where the bound binds; no
    bound above the fixed ones."""
    from auvmodel.vehicle import PRESETS
    p = PRESETS["benchmark"]
    c_q = (p.d4, abs(p.m3 - p.m1) * p.m1 / p.d3)
    c_r = (p.d5, abs(p.m2 - p.m1) * p.m1 / p.d2)
    q_max, r_max = feasible_rate_bounds(c_q, c_r, limits, margin, u, 0.5, 0.5)
    assert 0.0 <= q_max <= 0.5 and 0.0 <= r_max <= 0.5
    N = max(abs(p.d5 * r_max - (p.m1 - p.m2) * u * s * p.m1 * u * r_max / p.d2) for s in (1, -1))
    M = max(abs(p.d4 * q_max - (p.m1 - p.m3) * u * s * p.m1 * u * q_max / p.d3) for s in (1, -1))
    for moment, lim, bound in ((N, limits[2], r_max), (M, limits[1], q_max)):
        if lim > 0.0:
            # below the smallest normal double (a limit of 1e-313 N.m, say) floats keep
            # an absolute spacing of 4.9e-324, not a relative one: the recomputed moment
            # then holds the bound to a few of those spacings times the coefficients
            assert moment <= margin * lim * (1 + 1e-9) + SUBNORMAL_SLACK
            if bound < 0.5:
                assert moment == pytest.approx(margin * lim, rel=1e-9, abs=SUBNORMAL_SLACK)
        else:
            assert bound == 0.5


# --------------------------------------------------------------------------------------
# saturation_handling = 2
# --------------------------------------------------------------------------------------
def test_anti_windup_advance_is_the_exact_solution_of_the_auxiliary_system():
    """Against a fine Runge-Kutta integration of xi' = -k xi + delta/M with delta held."""
    k, h, M = 2.0, 0.05, (215.0, 80.0, 80.0)
    xi0, tau, tau_sat = (0.3, -0.2, 0.1), (900.0, -300.0, 20.0), (500.0, -100.0, 20.0)
    exact = anti_windup_advance(xi0, tau, tau_sat, M, anti_windup_constants(k, h))
    for i in range(3):
        f = lambda x: -k * x + (tau_sat[i] - tau[i]) / M[i]
        x, n = xi0[i], 1000
        dt = h / n
        for _ in range(n):
            k1 = f(x); k2 = f(x + dt / 2 * k1); k3 = f(x + dt / 2 * k2); k4 = f(x + dt * k3)
            x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert exact[i] == pytest.approx(x, rel=1e-10, abs=1e-14)


def _saturated_loop(anti_windup, n=4000, h=0.01):
    """One channel (surge) with the Proposed law (33), the plant m1 u' = -d1 u + sat(X)
    and a reference speed the limit cannot reach for 20 s (X_max / d1 = 1 m/s < 3 m/s),
    then a reachable one (0.5 m/s). Returns the series of u, xi and the command."""
    M, d1, X_max, k_xi = (215.0, 80.0, 80.0), 70.0, 70.0, 2.0
    limits = (X_max, 0.0, 0.0)
    c = anti_windup_constants(k_xi, h)
    u, xi = 0.0, (0.0, 0.0, 0.0)
    out = []
    for k in range(n):
        v_ref = (3.0 if k * h < 20.0 else 0.5, 0.0, 0.0)
        nu, f = (u, 0.0, 0.0), (-d1 * u / M[0], 0.0, 0.0)
        nu_l, f_l = anti_windup_inputs(nu, f, xi, k_xi) if anti_windup else (nu, f)
        _, tau = ntsmc(nu_l, v_ref, (0.0, 0.0, 0.0), f_l, (0.0, 0.0, 0.0), (0.5,) * 3, 5 / 7,
                       (5.0,) * 3, (3.0,) * 3, 5 / 7, M)
        tau_sat = saturate(tau, limits)
        if anti_windup:
            xi = anti_windup_advance(xi, tau, tau_sat, M, c)
        u += h * (-d1 * u + tau_sat[0]) / M[0]     # explicit Euler of the plant, small h
        out.append((u, xi[0], tau[0], tau_sat[0]))
    return np.array(out)


def test_anti_windup_state_stays_bounded_under_sustained_saturation_and_then_decays():
    s = _saturated_loop(True)
    u, xi, tau = s[:, 0], s[:, 1], s[:, 2]
    # during the 20 s of saturation xi settles (no wind-up) at the velocity error it
    # takes over: the compensated error v_e - xi is about 0
    assert np.all(np.isfinite(xi)) and np.max(np.abs(xi)) < 3.0
    assert abs(xi[1999] - xi[1499]) < 0.02
    assert abs(xi[1999] - (u[1999] - 3.0)) < 0.01
    # the command settles too (to M (k_xi |xi| - f0)), far below clipping's
    assert abs(tau[1999] - tau[1899]) < 5.0
    clip = _saturated_loop(False)
    assert abs(clip[1999, 2]) > 3.0 * abs(tau[1999])
    # after the reference becomes reachable: xi decays and the speed is tracked
    assert abs(xi[-1]) < 1e-3 and u[-1] == pytest.approx(0.5, abs=1e-3)


# --------------------------------------------------------------------------------------
# observer_force = 2
# --------------------------------------------------------------------------------------
def _delayed_observer_rms(use_applied, observer):
    """Three channels nu' = tau_applied / M + Delta (f0 = 0, Delta constant), the plant
    applying the command of the previous step (a Jacobi master); the command is a
    square wave. The observer's prediction over [t_{k-1}, t_k] uses either the
    command computed at t_{k-1} (observer_force = 1) or the force applied over that
    interval (= tau_{k-2}, observer_force = 2). RMS disturbance error over the last half."""
    h, n, M = 0.01, 4000, (215.0, 80.0, 80.0)
    delta = (10.0 / 215.0, 6.0 / 80.0, -5.0 / 80.0)
    l1, l2 = (1.5,) * 3, (5.0,) * 3
    consts = sto_implicit_constants(h, l1, l2)
    nu = [0.0, 0.0, 0.0]
    nu_hat, D, z1, z2 = list(nu), [0.0] * 3, list(nu), [0.0] * 3
    cmd_prev, applied_prev = (0.0,) * 3, (0.0,) * 3
    f0 = (0.0, 0.0, 0.0)
    errs = []
    for k in range(n):
        cmd = tuple((200.0 if (k // 50) % 2 else -200.0) * m / 215.0 for m in M)
        if k > 0:   # the correction at t_k, over [t_{k-1}, t_k]
            force = applied_prev if use_applied else cmd_prev
            if observer == "sto":
                pred = sto_predict(nu_hat, f0, force, M, D, h)
                nu_hat, D = sto_correct_implicit(pred, nu, D, consts)
            else:
                z1, z2 = eso_advance(z1, z2, nu_prev, f0, force, M, h, (2.0, 2.5, 2.0),
                                     (20.0, 12.0, 12.0))
        est = D if observer == "sto" else z2
        errs.append([e - d for e, d in zip(est, delta)])
        applied = cmd_prev                      # Jacobi: the plant applies tau_{k-1} over [t_k, t_k+1]
        nu_prev = list(nu)
        nu = [nu[i] + h * (applied[i] / M[i] + delta[i]) for i in range(3)]
        cmd_prev, applied_prev = cmd, applied
    e = np.array(errs[n // 2:])
    return np.sqrt(np.mean(e ** 2, axis=0)) * np.array(M)      # in N, N.m


@pytest.mark.parametrize("observer", ["sto", "eso"])
def test_applied_force_observer_converges_under_a_one_step_delay(observer):
    own = _delayed_observer_rms(False, observer)
    applied = _delayed_observer_rms(True, observer)
    assert np.all(applied < 0.5), applied          # converges: < 0.5 N (N.m) RMS
    assert np.all(own > 10.0 * applied), (own, applied)


SEQ_H = 0.01


def _wandering_inputs(n, seed):
    rng = np.random.default_rng(seed)
    meas = np.array([-5.0, 45.0, 3.0, 0.0, 0.2, 1.0, 0.1, 0.05, 0.0, 0.0])
    rows = []
    for k in range(n):
        meas = meas + rng.normal(0, [.02, .02, .01, .003, .01, .01, .005, .005, .01, .01])
        t = k * SEQ_H
        ref = (40 * math.sin(0.05 * t), 40 * math.cos(0.05 * t), 10 * math.sin(0.1 * t),
               2 * math.cos(0.05 * t), -2 * math.sin(0.05 * t), math.cos(0.1 * t),
               -0.1 * math.sin(0.05 * t), -0.1 * math.cos(0.05 * t), -0.1 * math.sin(0.1 * t))
        rows.append(([float(a) for a in meas], ref))
    return rows


@pytest.mark.parametrize("method", [1, 2, 3, 4])
@pytest.mark.parametrize("sto", [1, 2])
@pytest.mark.parametrize("extra", [{}, {"kinematic_law": 2, "saturation_handling": 2,
                                        "X_max": 300.0, "M_max": 50.0, "N_max": 50.0}])
def test_applied_force_of_the_own_previous_command_reproduces_mode_1_bit_for_bit(method, sto,
                                                                                 extra):
    """Under Gauss-Seidel without an actuator model the plant applies tau_{k-1} over
    [t_{k-1}, t_k]: the restructured update (prediction made at step k) must then give
    exactly the outputs of observer_force = 1."""
    rows = _wandering_inputs(300, method + 10 * sto)
    common = {"method": method, "sto_discretization": sto, **extra}
    own = Controller(ControllerParams(**common))
    app = Controller(ControllerParams(**common, observer_force=2))
    prev = (0.0, 0.0, 0.0)
    for meas, ref in rows:
        a = own.step(meas, ref, SEQ_H)
        b = app.step(meas, ref, SEQ_H, prev)
        assert tuple(b) == tuple(a)
        prev = tuple(b[:3])


def test_applied_force_is_what_the_observer_reads():
    """A different applied force changes the estimate by exactly h lambda-terms of that
    force: with observer_force = 2 the BDSC-ESO's z2 at step 1 is that of (A3) advanced with
    X_applied, not with the command."""
    rows = _wandering_inputs(2, 5)
    ctl = Controller(ControllerParams(method=2, observer_force=2))
    first = ctl.step(*rows[0], SEQ_H)
    applied = (first.X + 100.0, first.M - 20.0, first.N + 5.0)
    second = ctl.step(*rows[1], SEQ_H, applied)
    meas0 = rows[0][0]
    nu0 = (meas0[5], meas0[8], meas0[9])
    from auvmodel.vehicle import coefficients, drift
    p = ctl.params
    f0 = drift(coefficients(p.vehicle), meas0[5], meas0[6], meas0[7], meas0[8], meas0[9],
               math.sin(meas0[3]))
    M = (p.m1, p.m4, p.m5)
    z1, z2 = eso_advance(nu0, (0.0,) * 3, nu0, f0, applied, M, SEQ_H, (2.0, 2.5, 2.0),
                         (20.0, 12.0, 12.0))
    assert (second.tau_du_hat, second.tau_dq_hat, second.tau_dr_hat) == tuple(
        m * z for m, z in zip(M, z2))


# --------------------------------------------------------------------------------------
# The FMU: parameters, inputs, validation
# --------------------------------------------------------------------------------------
def test_new_variables_in_the_model_description(fmus):
    from fmpy import read_model_description
    md = read_model_description(str(fmus["AUVController"]))
    var = {v.name: v for v in md.modelVariables}
    for name in ("kinematic_law", "saturation_handling", "observer_force"):
        v = var[name]
        values = [value for value, _, _ in SELECTORS[name]]
        assert (v.type, v.causality, v.start, int(v.min), int(v.max)) == (
            "Integer", "parameter", "1", min(values), max(values)), name
    for name, start, unit in (("u_d_max", "4.0", "m/s"), ("q_d_max", "0.5", "rad/s"),
                              ("r_d_max", "0.5", "rad/s"), ("Delta_los", "1.0", "m"),
                              ("du_max", "0.2", "m/s"), ("L_los", "2.0", "m"),
                              ("T_flow", "5.0", "s"), ("rate_margin", "0.5", None),
                              ("k_xi", "20.0", "1/s")):
        v = var[name]
        assert (v.type, v.causality, v.variability, v.start, v.declaredType.unit
                if v.declaredType else v.unit) == ("Real", "parameter", "tunable", start, unit)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert inputs[-3:] == ["X_applied", "M_applied", "N_applied"] == list(INPUT_NAMES[-3:])
    assert all(var[n].start == "0.0" for n in inputs[-3:])


def _job_steps(n, applied=None):
    rows = _wandering_inputs(n, 3)
    return [list(m) + list(r) + list(applied or (0.0, 0.0, 0.0)) for m, r in rows]


@pytest.mark.parametrize("params,fragment", [
    ({"kinematic_law": 3}, "kinematic_law = 3 is not one of 1=paper, 2=compensated"),
    ({"saturation_handling": 0}, "saturation_handling = 0 is not one of 1=clip, 2=anti_windup"),
    ({"observer_force": 7}, "observer_force = 7 is not one of 1=command, 2=applied"),
    ({"u_d_max": -1.0}, "u_d_max = -1.0 must be > 0"),
    ({"q_d_max": 0.0}, "q_d_max = 0.0 must be > 0"),
    ({"r_d_max": -0.5}, "r_d_max = -0.5 must be > 0"),
    ({"Delta_los": 0.0}, "Delta_los = 0.0 must be > 0"),
    ({"T_flow": -2.0}, "T_flow = -2.0 must be > 0"),
    ({"du_max": 0.0}, "du_max = 0.0 must be > 0"),
    ({"L_los": -1.0}, "L_los = -1.0 must be > 0"),
    ({"rate_margin": 0.0}, "rate_margin = 0.0 must be > 0"),
    ({"k_xi": 0.0}, "k_xi = 0.0 must be > 0"),
])
def test_invalid_extension_parameter_fails_initialization_with_message(fmus, params, fragment):
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params=params,
                  inputs=list(INPUT_NAMES), steps=_job_steps(3), h=0.01)
    assert res["init_error"] is not None and "fmi2ExitInitializationMode" in res["init_error"]
    log = " ".join(m for _, _, m in res["messages"])
    assert fragment in log, log


def test_non_finite_applied_force_gives_discard_naming_it(fmus):
    steps = _job_steps(12)
    steps[8][INPUT_NAMES.index("M_applied")] = math.nan
    res = run_job(op="run", fmu=str(fmus["AUVController"]),
                  params={"method": 4, "observer_force": 2}, inputs=list(INPUT_NAMES),
                  steps=steps, h=0.01)
    assert "discard" in res["status"][8] and res["status"][9:] == ["ok"] * 3
    errors = [m for s, _, m in res["messages"] if s == "error"]
    assert any("input M_applied = nan" in m for m in errors), errors


@pytest.mark.parametrize("params", [{"method": 4, "kinematic_law": 2, "observer_force": 2},
                                    {"method": 2, "saturation_handling": 2, "X_max": 200.0,
                                     "M_max": 30.0, "N_max": 30.0, "observer_force": 2}])
def test_fmu_matches_the_library_with_the_extensions(fmus, params):
    steps = _job_steps(200, applied=(50.0, -3.0, 2.0))
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params=params,
                  inputs=list(INPUT_NAMES), steps=steps, h=0.01)
    ctl = Controller(ControllerParams(**params))
    lib = [list(ctl.step(s[:10], s[10:19], 0.01, s[19:])) for s in steps]
    assert res["status"] == ["ok"] * len(steps)
    np.testing.assert_array_equal(np.array(res["outputs"]), np.array(lib))


# --------------------------------------------------------------------------------------
# Closed loops through the real FMUs, both stepping orders
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim(fmus):
    with CoSimulation(fmus["AUVController"].parent) as s:
        yield s


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_closed_loop_bounded_law_keeps_case_2_commands_bounded(sim, scheme):
    spec = RunSpec(case=2, method="Proposed", T=60.0, scheme=scheme,
                   controller={"kinematic_law": 2})
    res = sim.run(spec)
    assert res.status == "ok", res.message
    for name, bound in (("u_d", 4.0), ("q_d", 0.5), ("r_d", 0.5)):
        assert np.max(np.abs(res.column(name))) <= bound
    # the catch-up speed is bounded by du_max = 0.2 m/s above the path speed (2.01 m/s)
    assert np.max(res.column("u_d")) <= np.hypot(2.0, 0.2) + 0.2
    err = np.sqrt(sum((res.column(a) - res.column(a + "_r")) ** 2 for a in "xyz"))
    assert err[-1] < 0.5 < err[0]
    paper = sim.run(RunSpec(case=2, method="Proposed", T=1.0, scheme=scheme))
    assert abs(paper.column("r_d")[0]) > 6.0


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_closed_loop_anti_windup_respects_the_limits_and_differs_from_clipping(sim, scheme):
    limits = {"kinematic_law": 2, "X_max": 500.0, "M_max": 100.0, "N_max": 100.0}
    clip = sim.run(RunSpec(case=1, method="Proposed", T=10.0, scheme=scheme, controller=limits))
    aw = sim.run(RunSpec(case=1, method="Proposed", T=10.0, scheme=scheme,
                         controller={**limits, "saturation_handling": 2}))
    assert clip.status == aw.status == "ok", (clip.message, aw.message)
    for name, lim in (("X", 500.0), ("M", 100.0), ("N", 100.0)):
        assert np.max(np.abs(aw.column(name))) <= lim
    # the rate commands stay within what the limits sustain at the measured speed
    p = ControllerParams()
    c_q = (p.d4, abs(p.m3 - p.m1) * p.m1 / p.d3)
    c_r = (p.d5, abs(p.m2 - p.m1) * p.m1 / p.d2)
    for run in (clip, aw):
        bounds = np.array([feasible_rate_bounds(c_q, c_r, (500.0, 100.0, 100.0), 0.5, u, 0.5, 0.5)
                           for u in run.column("u")])
        assert np.all(np.abs(run.column("q_d")) <= bounds[:, 0])
        assert np.all(np.abs(run.column("r_d")) <= bounds[:, 1])
        assert np.min(bounds[:, 1]) < 0.2      # the bound binds at cruise speed
    # the sliding variables are those of the compensated error: not those of clipping
    assert np.max(np.abs(aw.column("s_u") - clip.column("s_u"))) > 1e-3
    # without limits the anti-windup is inert: the same run bit for bit
    free = sim.run(RunSpec(case=1, method="Proposed", T=2.0, scheme=scheme,
                           controller={"kinematic_law": 2}))
    free_aw = sim.run(RunSpec(case=1, method="Proposed", T=2.0, scheme=scheme,
                              controller={"kinematic_law": 2, "saturation_handling": 2}))
    np.testing.assert_array_equal(free.data, free_aw.data)


def _loop_with_applied(sim, params, case, T, scheme, observer_force):
    """The harness's loop (SPEC 4, co-simulation masters) by name, with the controller's
    X_applied, M_applied, N_applied fed with the force the plant was given over the
    step that just ended (Gauss-Seidel: tau_{k-1}; Jacobi: tau_{k-2})."""
    spec = RunSpec(case=case, method="Proposed", T=T, scheme=scheme,
                   controller={**params, "observer_force": observer_force})
    p_ctl, p_plant, p_traj = sim.parameters(spec)
    ctl, plant, traj = sim.ctl, sim.plant, sim.traj
    for s in (ctl, plant, traj):
        s.reset()
    ctl.setup(0.0, p_ctl)
    plant.setup(0.0, p_plant)
    traj.setup(0.0, p_traj)
    meas = dict(zip(STATE_NAMES, plant.get(list(STATE_NAMES))))
    ref = dict(zip(REF_NAMES, traj.get(list(REF_NAMES))))
    ctl.set({**meas, **ref})
    tau0 = ctl.get(["X", "M", "N"])
    plant.set(dict(zip("XMN", tau0)))
    for s in (traj, plant, ctl):
        s.initialize()
    h, n = spec.h, spec.steps
    prev_cmd, last_applied = tau0, (0.0, 0.0, 0.0)
    est, true = [], []
    for k in range(n):
        t = k * h
        meas = plant.get(list(STATE_NAMES))
        truth = plant.get(list(TRUE_NAMES))
        ref = traj.get(list(REF_NAMES))
        ctl.set({**dict(zip(STATE_NAMES, meas)), **dict(zip(REF_NAMES, ref)),
                 **dict(zip(("X_applied", "M_applied", "N_applied"), last_applied))})
        ctl.do_step(t, h)
        out = ctl.get(list(CTL_NAMES))
        applied = prev_cmd if scheme == "jacobi" else out[:3]
        plant.set(dict(zip("XMN", applied)))
        plant.do_step(t, h)
        traj.do_step(t, h)
        last_applied, prev_cmd = applied, out[:3]
        est.append(out[3:6])
        true.append((truth[0], truth[3], truth[4]))
    return np.array(est), np.array(true)


def test_closed_loop_applied_force_under_gauss_seidel_equals_mode_1(sim):
    est1, _ = _loop_with_applied(sim, {"kinematic_law": 2}, 2, 3.0, "gauss-seidel", 1)
    est2, _ = _loop_with_applied(sim, {"kinematic_law": 2}, 2, 3.0, "gauss-seidel", 2)
    np.testing.assert_array_equal(est1, est2)


def test_closed_loop_applied_force_fixes_the_estimate_under_jacobi(sim):
    """Case 2 (disturbance always on), Proposed, bounded law, 15 s under Jacobi:
    observer_force = 2 must estimate far better than the own command."""
    rms = {}
    for mode in (1, 2):
        est, true = _loop_with_applied(sim, {"kinematic_law": 2}, 2, 15.0, "jacobi", mode)
        window = slice(500, None)
        rms[mode] = np.sqrt(np.mean((est[window] - true[window]) ** 2, axis=0))
    assert np.all(rms[2] < 0.5 * rms[1]), rms


@pytest.mark.parametrize("params", [
    {"method": 4, "kinematic_law": 2, "observer_force": 2, "saturation_handling": 2,
     "X_max": 200.0, "M_max": 30.0, "N_max": 30.0},
    {"method": 2, "kinematic_law": 2, "observer_force": 2, "sto_discretization": 1}])
def test_state_of_the_extensions_is_saved_and_restored(fmus, params):
    """The filtered flow angles, the anti-windup state and the kept nu_{k-1}, f_{k-1} are part
    of the FMU state: get/set and serialised state continue bit for bit."""
    steps = _job_steps(120, applied=(50.0, -3.0, 2.0))
    res = run_job(op="state", fmu=str(fmus["AUVController"]), params=params,
                  inputs=list(INPUT_NAMES), steps=steps, h=0.01, k=50)
    assert res["rerun"] == res["full"]
    assert res["restored"] == res["full"][50:]
    assert res["deserialized"] == res["full"][50:]


@pytest.mark.parametrize("preset", ["benchmark", "remus100"])
def test_feasibility_is_the_effort_that_holds_the_settled_helix(preset):
    """Case 2's helix has constant speed and rates: the surge force and yaw moment that
    :func:`harness.studies.extensions.feasibility` gives for the path (no disturbance) are
    those that make the plant's own derivatives (auvplant.dynamics.derivatives) zero in surge,
    sway, heave and yaw at the settled sway and heave."""
    from auvmodel.vehicle import PRESETS, coefficients
    from auvplant.dynamics import derivatives
    from harness.studies.extensions import feasibility
    p = PRESETS[preset]
    f = feasibility(preset, 2)
    U, theta = math.hypot(2.0, 0.2), math.atan2(0.2, 2.0)
    r = 0.05 * math.cos(theta)
    v = -p.m1 * U * r / p.d2
    c = coefficients(p)
    d = derivatives(c, theta, 0.0, U, v, 0.0, 0.0, r, f["path_X"], 0.0, 0.0, 0.0, 0.0)
    assert abs(d[6]) < 1e-12                      # the sway is settled
    assert d[5] == pytest.approx(0.0, abs=1e-6)   # X holds the speed
    N_needed = -d[9] * p.m5                       # the moment that zeroes r'
    assert f["path_N"] == pytest.approx(abs(N_needed), rel=1e-3)
