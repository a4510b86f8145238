"""Plant stepper: the actuator model and the integration of (2)-(3) over one
communication step.

The commanded ``(X, M, N)`` and the external disturbance inputs are held over
the step (zero-order hold); the scenario disturbance is evaluated inside the
step at every Runge-Kutta stage. The step is split at the scenario's
switching instants, and each piece is integrated with ``n_substeps`` classic
fourth-order Runge-Kutta steps using the formula of the piece's segment, so a
switch never falls inside a Runge-Kutta step.

Actuator model (:class:`Actuator`), per channel ``c`` in ``X, M, N``: the command is
saturated, ``s = sat(c) = min(max(c, -c_max), c_max)`` (``c_max = 0``: no limit), and
the applied force ``a`` follows the first-order lag ``a' = (s - a) / T`` (``T =
T_thruster``; ``T = 0``: ``a = s``). The command is held over the step
``[t_k, t_k + h]``, so inside it ``a(t) = s + (a_k - s) exp(-(t - t_k) / T)``
exactly; each Runge-Kutta stage takes ``a`` at its own time from this closed form
(the lag needs no state of its own in the integrator), and ``a_k`` is the plant's
actuator state. The force reported as applied over the step is its mean, the
impulse over ``h``: ``s + (a_k - s) (T / h) (1 - exp(-h / T))`` (``s`` for ``T = 0``).

Ocean current (:class:`auvplant.current.OceanCurrent`, optional): its earth-frame velocity
is held over the step (the Runge-Kutta steps integrate Fossen's relative-velocity equations,
:func:`~auvplant.dynamics.derivatives_in_current`), and its speed then advances to the next
sample. Without a current (``current=None``, the default) the step is the plain (2)-(3).

The vehicle equations and the Runge-Kutta step are those of
:mod:`auvplant.dynamics` (:func:`~auvplant.dynamics.rk4_step` of
:func:`~auvplant.dynamics.derivatives`); this module only cuts the step, holds the
inputs and evaluates the actuator.
"""
import math

from auvmodel.vehicle import VehicleParams, coefficients

from .dynamics import rk4_step
from .disturbances import SCENARIOS

__all__ = ["Plant", "Actuator", "saturate"]

_exp, _expm1 = math.exp, math.expm1


def saturate(value, limit):
    """``value`` clipped to ``[-limit, limit]``; ``limit = 0`` means no limit."""
    if limit > 0.0:
        if value > limit:
            return limit
        if value < -limit:
            return -limit
    return value


class Actuator:
    """Saturation and first-order lag of the three actuated channels ``X, M, N``.

    Parameters
    ----------
    limits : tuple of 3 float
        ``(X_max, M_max, N_max)`` [N, N.m, N.m]; 0 = no limit.
    T : float
        Lag time constant ``T_thruster`` [s]; 0 = no lag.
    applied : tuple of 3 float
        The applied force ``a(t_k)`` at the start (used only with ``T > 0``;
        the plant starts with its thrusters at rest, 0).

    Attributes
    ----------
    applied : tuple of 3 float
        ``a(t_k)`` now (with ``T = 0``, the saturated command of the last step).
    mean : tuple of 3 float
        The mean applied force over the last step (impulse / h).
    """

    def __init__(self, limits=(0.0, 0.0, 0.0), T=0.0, applied=(0.0, 0.0, 0.0)):
        self.limits = tuple(float(x) for x in limits)
        self.T = float(T)
        self.applied = tuple(float(x) for x in applied)
        self.mean = self.applied
        self._s = self._a0 = self.applied
        self._t0 = 0.0
        self._active = any(self.limits) or self.T > 0.0

    def command(self, X, M, N):
        """The saturated command ``sat(X), sat(M), sat(N)``."""
        if not self._active:
            return (X, M, N)
        lx, lm, ln = self.limits
        return (saturate(X, lx), saturate(M, lm), saturate(N, ln))

    def begin(self, X, M, N, t0):
        """Start a step at ``t0`` with the command ``(X, M, N)`` held."""
        self._s = self.command(X, M, N)
        self._a0 = self.applied
        self._t0 = t0

    def at(self, t):
        """The applied force at ``t`` inside the step begun by :meth:`begin`:
        ``s + (a_k - s) exp(-(t - t_k) / T)``."""
        if self.T <= 0.0:
            return self._s
        f = _exp(-(t - self._t0) / self.T)
        return tuple(s + (a - s) * f for s, a in zip(self._s, self._a0))

    def end(self, t1):
        """Close the step at ``t1``: ``a(t1)`` becomes the actuator state and the
        mean over the step ``(T/h)(1 - exp(-h/T))`` weighting is recorded."""
        s = self._s
        if self.T <= 0.0:
            self.applied = self.mean = s
            return
        h = t1 - self._t0
        self.applied = self.at(t1)
        w = -_expm1(-h / self.T) * (self.T / h)     # (1 - exp(-h/T)) T / h, in (0, 1]
        self.mean = tuple(si + (a - si) * w for si, a in zip(s, self._a0))


class Plant:
    """The 5-DOF AUV with its actuator model and a disturbance scenario, stepped in time.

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
    actuator : Actuator, optional
        Default: no limit, no lag (the command is applied as it is).
    current : auvplant.current.OceanCurrent, optional
        Default None: no current.

    Attributes
    ----------
    t : float
        Current time [s].
    state : tuple of float
        Current 10-element state.
    actuator : Actuator
    current : OceanCurrent or None
    """

    def __init__(self, vehicle=None, x0=(0.0,) * 10, scenario=0, n_substeps=1, t0=0.0,
                 actuator=None, current=None):
        self.vehicle = VehicleParams() if vehicle is None else vehicle
        self.scenario = SCENARIOS[scenario]
        self.n_substeps = int(n_substeps)
        self.t = float(t0)
        self.state = tuple(float(a) for a in x0)
        self.actuator = Actuator() if actuator is None else actuator
        self.current = current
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
        """Advance by ``h`` [s] with the command ``X`` [N], ``M``, ``N`` [N.m] and the
        additive ``tau_ext`` (5 values) held, through the actuator model, in the current
        (held over the step, then advanced). Returns the new state; ``actuator.mean`` is
        the force applied over the step."""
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
        act = self.actuator
        act.begin(X, M, N, t0)
        cur = self.current
        vc = None if cur is None else cur.velocity()
        a = t0
        for b in sc.breakpoints:   # a switching instant inside the step ends a piece there
            if lo < b < hi:
                y = _piece(c, act, tau_ext, sc, n, a, b, y, vc)[0]
                a = b
        # the last (mostly the only) piece [a, t1], as in _piece
        seg = sc.segment(0.5 * (a + t1))
        value = sc.value
        hs = (t1 - a) / n
        if act.T <= 0.0:     # held force: the same triple at every stage
            F = act.at(a)
            for j in range(n):
                y, t_end, d_end = rk4_step(c, F, F, F, tau_ext, value, seg, a + j * hs, y, hs,
                                           vc)
        else:
            at = act.at
            for j in range(n):
                tj = a + j * hs
                y, t_end, d_end = rk4_step(c, at(tj), at(tj + 0.5 * hs), at(tj + hs), tau_ext,
                                           value, seg, tj, y, hs, vc)
        act.end(t1)
        if cur is not None:
            cur.advance(h)
        self._last_value = (t_end, seg, d_end, sc)
        self.state = y
        self.t = t1
        return y


def _piece(c, act, tau_ext, scenario, n, a, b, y, vc=None):
    """Integrate ``[a, b]`` (no switching instant inside) with ``n`` RK4 steps using the
    formula of the segment at the midpoint and the actuator's force at each stage (in the
    earth-frame current ``vc``, None: none);
    returns the state, ``b`` as reached, the disturbance there and the segment."""
    seg = scenario.segment(0.5 * (a + b))
    value = scenario.value
    hs = (b - a) / n
    at = act.at
    for j in range(n):
        tj = a + j * hs
        y, t_end, d_end = rk4_step(c, at(tj), at(tj + 0.5 * hs), at(tj + hs), tau_ext, value,
                                   seg, tj, y, hs, vc)
    return y, t_end, d_end, seg
