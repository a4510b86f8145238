"""Plant stepper: integrates (2)-(3) over one communication step.

The control ``(X, M, N)`` and the external disturbance inputs are held over
the step (zero-order hold); the scenario disturbance is evaluated inside the
step at every Runge-Kutta stage. The step is split at the scenario's
switching instants, and each piece is integrated with ``n_substeps`` classic
fourth-order Runge-Kutta steps using the formula of the piece's segment, so a
switch never falls inside a Runge-Kutta step.
"""
from .vehicle import VehicleParams, derivatives
from .disturbances import SCENARIOS

__all__ = ["Plant", "rk4"]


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

    def disturbance(self, t=None):
        """Scenario ``tau_d`` at ``t`` (default: the current time)."""
        t = self.t if t is None else t
        return self.scenario.value(t, self.scenario.segment(t))

    def step(self, X, M, N, h, tau_ext=(0.0, 0.0, 0.0, 0.0, 0.0)):
        """Advance by ``h`` [s] with ``X`` [N], ``M``, ``N`` [N.m] and the
        additive ``tau_ext`` (5 values) held. Returns the new state."""
        t0, t1 = self.t, self.t + h
        eps = 1e-9 * h
        cuts = [t0] + [b for b in self.scenario.breakpoints if t0 + eps < b < t1 - eps] + [t1]
        p, value, segment = self.vehicle, self.scenario.value, self.scenario.segment
        y = self.state
        for a, b in zip(cuts[:-1], cuts[1:]):
            seg = segment(0.5 * (a + b))

            def fun(t, s, seg=seg):
                d = value(t, seg)
                return derivatives(p, s, X, M, N, tuple(di + ei for di, ei in zip(d, tau_ext)))

            n = self.n_substeps
            hs = (b - a) / n
            for j in range(n):
                y = rk4(fun, a + j * hs, y, hs)
        self.state = y
        self.t = t1
        return y
