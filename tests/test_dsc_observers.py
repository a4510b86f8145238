"""DSC filters (10)-(14), super-twisting observer (21) and ESO (A3), on three channels."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvctl import dsc, observers

ONE = (1.0, 1.0, 1.0)


def triple(x):
    return (x, x, x)


def test_filter_advance_is_exact_first_order_response():
    # T v' + v = v_d with v_d held: v(t) = v_d + (v0 - v_d) exp(-t/T), per channel
    T, v_d, v0 = (0.1, 0.2, 0.05), (2.0, -1.0, 0.5), (-1.0, 0.0, 0.5)
    v = v0
    decay = dsc.filter_decay(T, 0.01)
    for _ in range(50):
        v = dsc.filter_advance(v_d, v, decay)
    for i in range(3):
        assert v[i] == pytest.approx(v_d[i] + (v0[i] - v_d[i]) * math.exp(-0.5 / T[i]), rel=1e-13)
    assert dsc.filter_rate(v_d, v0, T) == pytest.approx((30.0, -5.0, 0.0))


@pytest.mark.parametrize("T", [0.05, 0.1, 0.3])
def test_filter_error_respects_theorem1_bound(T):
    """|e_f| = |v_df - v_d| stays below ||T|| v_bar (14) once the transient is over,
    plus the O(h v_bar) of sampling: the filter sees v_d through a zero-order hold."""
    A, omega, h = 1.5, 2.0, 1e-3
    v_bar = A * omega                       # bound of |v_d'| for v_d = A sin(omega t)
    v_df, worst = triple(0.0), 0.0
    decay = dsc.filter_decay(triple(T), h)
    for k in range(int(20.0 / h)):
        t = k * h
        v_d = A * math.sin(omega * t)
        if t > 10 * T:
            worst = max(worst, abs(v_df[0] - v_d))
        v_df = dsc.filter_advance(triple(v_d), v_df, decay)
    assert worst <= (T + h) * v_bar
    # and the bound is not vacuous: the error reaches a sizeable fraction of it
    assert worst >= 0.5 * T * v_bar / math.sqrt(1 + (omega * T) ** 2)


def simulate(observer, delta, T_end=10.0, h=0.01, a=0.5, b=0.2, lambdas=(1.5, 5.0)):
    """Scalar plant nu' = -a nu + b + Delta(t), integrated exactly between samples;
    the observer sees nu_k, the drift f_k = -a nu_k and the control b held; the same
    plant in all three channels (unit mass), which must give three equal estimates."""
    l1, l2 = triple(lambdas[0]), triple(lambdas[1])
    constants = observers.sto_implicit_constants(h, l1, l2)
    nu = 0.3
    nu_hat, D, z1, z2 = triple(0.3), triple(0.0), triple(0.3), triple(0.0)
    pred = None
    out = []
    for k in range(int(round(T_end / h))):
        t = k * h
        if observer == "implicit" and pred is not None:
            nu_hat, D = observers.sto_correct_implicit(pred, triple(nu), D, constants)
        est = {"implicit": D, "explicit": D, "eso": z2}[observer]
        assert est[0] == est[1] == est[2]
        out.append((t, est[0], delta(t)))
        f = triple(-a * nu)
        if observer == "implicit":
            pred = observers.sto_predict(nu_hat, f, triple(b), ONE, D, h)
        elif observer == "explicit":
            nu_hat, D = observers.sto_advance_explicit(nu_hat, triple(nu), f, triple(b), ONE, D, h,
                                                       l1, l2)
        else:
            z1, z2 = observers.eso_advance(z1, z2, triple(nu), f, triple(b), ONE, h, triple(2.0),
                                           triple(20.0))
        sol = solve_ivp(lambda tt, y: -a * y + b + delta(tt), (t, t + h), [nu],
                        rtol=1e-12, atol=1e-14)
        nu = sol.y[0, -1]
    return np.array(out)


#: the explicit estimate chatters in steps of lambda2 h; measured band 3 lambda2 h
EXPLICIT_BAND = 4 * 5.0 * 0.01


def converge_time(res, t_from, tol):
    t, est, true = res.T
    bad = (t >= t_from) & (np.abs(est - true) > tol)
    return t[bad][-1] - t_from if bad.any() else 0.0


@pytest.mark.parametrize("observer", ["implicit", "explicit"])
def test_sto_converges_in_finite_time_to_constant(observer):
    res = simulate(observer, lambda t: 0.4)
    tol = 1e-3 if observer == "implicit" else EXPLICIT_BAND
    assert converge_time(res, 0.0, tol) < 1.0


@pytest.mark.parametrize("observer", ["implicit", "explicit"])
def test_sto_tracks_a_step_disturbance(observer):
    res = simulate(observer, lambda t: 0.0 if t < 5.0 else 0.3)
    tol = 1e-3 if observer == "implicit" else EXPLICIT_BAND
    assert converge_time(res, 5.0, tol) < 0.5


def test_implicit_sto_is_chattering_free_and_explicit_chatters():
    imp = simulate("implicit", lambda t: 0.4)
    exp = simulate("explicit", lambda t: 0.4)
    late = imp[:, 0] > 3.0
    tv_imp = np.abs(np.diff(imp[late, 1])).sum()
    tv_exp = np.abs(np.diff(exp[late, 1])).sum()
    assert np.max(np.abs(imp[late, 1] - 0.4)) < 5e-4   # O(h) from the drift held over a step
    assert tv_imp < 1e-3            # no chattering once converged
    assert tv_exp > 100 * tv_imp    # explicit estimate jumps by lambda2 h back and forth
    assert np.max(np.abs(np.diff(exp[late, 1]))) == pytest.approx(5.0 * 0.01, rel=1e-9)


def test_eso_converges_asymptotically_with_lag():
    res = simulate("eso", lambda t: 0.0 if t < 2.0 else 0.3)
    t_conv = converge_time(res, 2.0, 0.015)
    assert 1.0 < t_conv < 5.0        # asymptotic: ~3 s to 5 %, as the paper reports


def test_implicit_correction_branches():
    h, l1, l2 = 0.01, 1.5, 5.0
    constants = observers.sto_implicit_constants(h, triple(l1), triple(l2))
    # channel u inside the band |w| <= h^2 lambda2: exact, sgn = w / b; channel q outside:
    # e solves |e| + h l1 |e|^(1/2) = |w| - b; channel r outside, below the measurement
    nu_hat, D = observers.sto_correct_implicit((1.0 + 2e-4, 1.5, 0.5), ONE, triple(0.1),
                                               constants)
    assert nu_hat[0] == 1.0 and D[0] == pytest.approx(0.1 - h * l2 * 2e-4 / (h * h * l2))
    e = nu_hat[1] - 1.0
    assert e > 0 and e + h * l1 * math.sqrt(e) == pytest.approx(0.5 - h * h * l2, rel=1e-12)
    assert D[1] == pytest.approx(0.1 - h * l2)
    assert nu_hat[2] == pytest.approx(2.0 - nu_hat[1], rel=1e-12) and D[2] == pytest.approx(0.1 + h * l2)


@pytest.mark.parametrize("l1,l2,d,ok", [(1.5, 5.0, 0.1, True), (1.5, 5.0, 0.0, True),
                                        (1.5, 0.05, 0.1, False), (0.5, 5.0, 0.1, False),
                                        (0.0, 5.0, 0.0, False)])
def test_levant_condition(l1, l2, d, ok):
    assert observers.levant_condition(l1, l2, d) is ok
