"""Plant stepper: integrates (2)-(3) over one communication step.

The control ``(X, M, N)`` and the external disturbance inputs are held over
the step (zero-order hold); the scenario disturbance is evaluated inside the
step at every Runge-Kutta stage. The step is split at the scenario's
switching instants, and each piece is integrated with ``n_substeps`` classic
fourth-order Runge-Kutta steps using the formula of the piece's segment, so a
switch never falls inside a Runge-Kutta step.
"""
import math

from auvmodel.vehicle import VehicleParams
from .disturbances import SCENARIOS

__all__ = ["Plant", "rk4"]

_cos, _sin = math.cos, math.sin


def rk4(fun, t, y, h):
    """One classic Runge-Kutta step of ``y' = fun(t, y)`` (tuples of float)."""
    h2 = 0.5 * h
    k1 = fun(t, y)
    k2 = fun(t + h2, tuple(a + h2 * b for a, b in zip(y, k1)))
    k3 = fun(t + h2, tuple(a + h2 * b for a, b in zip(y, k2)))
    k4 = fun(t + h, tuple(a + h * b for a, b in zip(y, k3)))
    h6 = h / 6.0
    return tuple(a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
                 for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4))


class Plant:
    """The 5-DOF AUV with a disturbance scenario, stepped in time.

    Parameters
    ----------
    vehicle : VehicleParams
    x0 : sequence of 10 float
        Initial ``(x, y, z, theta, psi, u, v, w, q, r)``.
    scenario : int
        0 none, 1 case 1 (45), 2 case 2 (47).
    n_substeps : int
        Runge-Kutta steps per communication step (per piece between switches).
    t0 : float
        Initial time [s].

    Attributes
    ----------
    t : float
        Current time [s].
    state : tuple of float
        Current 10-element state.
    """

    def __init__(self, vehicle=None, x0=(0.0,) * 10, scenario=0, n_substeps=1, t0=0.0):
        self.vehicle = VehicleParams() if vehicle is None else vehicle
        self.scenario = SCENARIOS[scenario]
        self.n_substeps = int(n_substeps)
        self.t = float(t0)
        self.state = tuple(float(a) for a in x0)
        self._coeff_of = self._coeff = None
        self._last_value = None   # (t, segment, tau_d, scenario) of the last RK4 stage

    def disturbance(self, t=None):
        """Scenario ``tau_d`` at ``t`` (default: the current time)."""
        t = self.t if t is None else t
        sc = self.scenario
        seg = sc.segment(t)
        last = self._last_value
        if last is not None and last[0] == t and t != 0.0 and last[1] == seg and last[3] is sc:
            return last[2]  # this formula at this instant: evaluated by the last RK4 stage
        return sc.value(t, seg)

    def step(self, X, M, N, h, tau_ext=(0.0, 0.0, 0.0, 0.0, 0.0)):
        """Advance by ``h`` [s] with ``X`` [N], ``M``, ``N`` [N.m] and the
        additive ``tau_ext`` (5 values) held. Returns the new state."""
        t0 = self.t
        t1 = t0 + h
        eps = 1e-9 * h
        sc = self.scenario
        cuts = [t0]
        for b in sc.breakpoints:
            if t0 + eps < b < t1 - eps:
                cuts.append(b)
        cuts.append(t1)
        if self.vehicle is not self._coeff_of:
            self._coeff = _coefficients(self.vehicle)
            self._coeff_of = self.vehicle
        c = self._coeff
        value, segment = sc.value, sc.segment
        e0, e1, e2, e3, e4 = tau_ext
        y = self.state
        n = self.n_substeps
        for i in range(len(cuts) - 1):
            a, b = cuts[i], cuts[i + 1]
            seg = segment(0.5 * (a + b))
            hs = (b - a) / n
            for j in range(n):
                y, t_end, d_end = _rk4_vehicle(c, value, seg, X, M, N, e0, e1, e2, e3, e4,
                                               a + j * hs, y, hs)
        self._last_value = (t_end, seg, d_end, sc)
        self.state = y
        self.t = t1
        return y


# ----------------------------------------------------------------------
# Fast path of Plant.step: rk4() over vehicle.derivatives, written out for the
# 10-element state, operation for operation (tests/test_fastpath.py asserts
# bit-identity with rk4(derivatives) over many random states). The vehicle
# equations themselves are defined in auvmodel.vehicle.

def _coefficients(p):
    """Constants of :func:`auvmodel.vehicle.derivatives` for :func:`_rk4_vehicle`."""
    return (p.m1, p.m2, p.m3, p.m4, p.m5, p.d1, p.d2, p.d3, p.d4, p.d5, p.W_GML,
            -p.m1, -(p.m1 - p.m3), p.m1 - p.m2)


def _rk4_vehicle(c, value, seg, X, M, N, e0, e1, e2, e3, e4, t, y, h):
    """:func:`rk4` of :func:`auvmodel.vehicle.derivatives` (eqs. (2)-(3)) with
    ``(X, M, N)`` and ``tau_ext = (e0, ..., e4)`` held and the scenario
    disturbance ``value(t, seg)``, written out for the 10-element state.
    Returns the new state, ``t + h`` and the disturbance evaluated there."""
    m1, m2, m3, m4, m5, D1, D2, D3, D4, D5, W_GML, m1_neg, m13_neg, m12 = c
    h2 = 0.5 * h
    x0, y0, z0, th0, ps0, u0, v0, w0, q0, r0 = y
    td0, td1, td2, td3, td4 = value(t, seg)
    gu, gv, gw = (X + (td0 + e0)) / m1, (td1 + e1) / m2, (td2 + e2) / m3
    gq, gr = (M + (td3 + e3)) / m4, (N + (td4 + e4)) / m5
    ct, st, cp, sp = _cos(th0), _sin(th0), _cos(ps0), _sin(ps0)
    a0 = u0 * cp * ct - v0 * sp + w0 * cp * st
    a1 = u0 * sp * ct + v0 * cp + w0 * sp * st
    a2 = -u0 * st + w0 * ct
    a4 = r0 / ct
    a5 = (m2 * v0 * r0 - m3 * w0 * q0 - D1 * u0) / m1 + gu
    a6 = (m1_neg * u0 * r0 - D2 * v0) / m2 + gv
    a7 = (m1 * u0 * q0 - D3 * w0) / m3 + gw
    a8 = (m13_neg * u0 * w0 - D4 * q0 - W_GML * st) / m4 + gq
    a9 = (m12 * u0 * v0 - D5 * r0) / m5 + gr
    a3 = q0
    td0, td1, td2, td3, td4 = value(t + h2, seg)
    gu, gv, gw = (X + (td0 + e0)) / m1, (td1 + e1) / m2, (td2 + e2) / m3
    gq, gr = (M + (td3 + e3)) / m4, (N + (td4 + e4)) / m5
    th, ps, u, v, w = th0 + h2 * a3, ps0 + h2 * a4, u0 + h2 * a5, v0 + h2 * a6, w0 + h2 * a7
    q, r = q0 + h2 * a8, r0 + h2 * a9
    ct, st, cp, sp = _cos(th), _sin(th), _cos(ps), _sin(ps)
    b0 = u * cp * ct - v * sp + w * cp * st
    b1 = u * sp * ct + v * cp + w * sp * st
    b2 = -u * st + w * ct
    b4 = r / ct
    b5 = (m2 * v * r - m3 * w * q - D1 * u) / m1 + gu
    b6 = (m1_neg * u * r - D2 * v) / m2 + gv
    b7 = (m1 * u * q - D3 * w) / m3 + gw
    b8 = (m13_neg * u * w - D4 * q - W_GML * st) / m4 + gq
    b9 = (m12 * u * v - D5 * r) / m5 + gr
    b3 = q
    th, ps, u, v, w = th0 + h2 * b3, ps0 + h2 * b4, u0 + h2 * b5, v0 + h2 * b6, w0 + h2 * b7
    q, r = q0 + h2 * b8, r0 + h2 * b9
    ct, st, cp, sp = _cos(th), _sin(th), _cos(ps), _sin(ps)
    c0 = u * cp * ct - v * sp + w * cp * st
    c1 = u * sp * ct + v * cp + w * sp * st
    c2 = -u * st + w * ct
    c4 = r / ct
    c5 = (m2 * v * r - m3 * w * q - D1 * u) / m1 + gu
    c6 = (m1_neg * u * r - D2 * v) / m2 + gv
    c7 = (m1 * u * q - D3 * w) / m3 + gw
    c8 = (m13_neg * u * w - D4 * q - W_GML * st) / m4 + gq
    c9 = (m12 * u * v - D5 * r) / m5 + gr
    c3 = q
    t_end = t + h
    d_end = value(t_end, seg)
    td0, td1, td2, td3, td4 = d_end
    gu, gv, gw = (X + (td0 + e0)) / m1, (td1 + e1) / m2, (td2 + e2) / m3
    gq, gr = (M + (td3 + e3)) / m4, (N + (td4 + e4)) / m5
    th, ps, u, v, w = th0 + h * c3, ps0 + h * c4, u0 + h * c5, v0 + h * c6, w0 + h * c7
    q, r = q0 + h * c8, r0 + h * c9
    ct, st, cp, sp = _cos(th), _sin(th), _cos(ps), _sin(ps)
    k0 = u * cp * ct - v * sp + w * cp * st
    k1 = u * sp * ct + v * cp + w * sp * st
    k2 = -u * st + w * ct
    k4 = r / ct
    k5 = (m2 * v * r - m3 * w * q - D1 * u) / m1 + gu
    k6 = (m1_neg * u * r - D2 * v) / m2 + gv
    k7 = (m1 * u * q - D3 * w) / m3 + gw
    k8 = (m13_neg * u * w - D4 * q - W_GML * st) / m4 + gq
    k9 = (m12 * u * v - D5 * r) / m5 + gr
    k3 = q
    h6 = h / 6.0
    return (x0 + h6 * (a0 + 2.0 * (b0 + c0) + k0),
            y0 + h6 * (a1 + 2.0 * (b1 + c1) + k1),
            z0 + h6 * (a2 + 2.0 * (b2 + c2) + k2),
            th0 + h6 * (a3 + 2.0 * (b3 + c3) + k3),
            ps0 + h6 * (a4 + 2.0 * (b4 + c4) + k4),
            u0 + h6 * (a5 + 2.0 * (b5 + c5) + k5),
            v0 + h6 * (a6 + 2.0 * (b6 + c6) + k6),
            w0 + h6 * (a7 + 2.0 * (b7 + c7) + k7),
            q0 + h6 * (a8 + 2.0 * (b8 + c8) + k8),
            r0 + h6 * (a9 + 2.0 * (b9 + c9) + k9)), t_end, d_end
