"""Plant stepper: integrates (2)-(3) over one communication step.

The control ``(X, M, N)`` and the external disturbance inputs are held over
the step (zero-order hold); the scenario disturbance is evaluated inside the
step at every Runge-Kutta stage. The step is split at the scenario's
switching instants, and each piece is integrated with ``n_substeps`` classic
fourth-order Runge-Kutta steps using the formula of the piece's segment, so a
switch never falls inside a Runge-Kutta step.

The vehicle equations and the Runge-Kutta step are those of
:mod:`auvmodel.vehicle` (:func:`~auvmodel.vehicle.rk4_step` of
:func:`~auvmodel.vehicle.derivatives`); this module only cuts the step and
holds the inputs.
"""
from auvmodel.vehicle import VehicleParams, coefficients, rk4_step
from .disturbances import SCENARIOS

__all__ = ["Plant"]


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
        lo, hi = t0 + eps, t1 - eps
        sc = self.scenario
        if self.vehicle is not self._coeff_of:
            self._coeff = coefficients(self.vehicle)
            self._coeff_of = self.vehicle
        c = self._coeff
        y = self.state
        n = self.n_substeps
        a = t0
        for b in sc.breakpoints:   # a switching instant inside the step ends a piece there
            if lo < b < hi:
                y, _, _, _ = _piece(c, X, M, N, tau_ext, sc, n, a, b, y)
                a = b
        # the last (mostly the only) piece [a, t1], as in _piece
        seg = sc.segment(0.5 * (a + t1))
        value = sc.value
        hs = (t1 - a) / n
        for j in range(n):
            y, t_end, d_end = rk4_step(c, X, M, N, tau_ext, value, seg, a + j * hs, y, hs)
        self._last_value = (t_end, seg, d_end, sc)
        self.state = y
        self.t = t1
        return y


def _piece(c, X, M, N, tau_ext, scenario, n, a, b, y):
    """Integrate ``[a, b]`` (no switching instant inside) with ``n`` RK4 steps using the
    formula of the segment at the midpoint; returns the state, ``b`` as reached, the
    disturbance there and the segment."""
    seg = scenario.segment(0.5 * (a + b))
    value = scenario.value
    hs = (b - a) / n
    for j in range(n):
        y, t_end, d_end = rk4_step(c, X, M, N, tau_ext, value, seg, a + j * hs, y, hs)
    return y, t_end, d_end, seg
