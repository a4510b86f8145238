"""Disturbance scenarios (45) and (47): lumped ``tau_d`` [N, N, N, N.m, N.m].

A scenario is piecewise smooth in time. :func:`value` evaluates the formula of
a given segment, so an integrator that knows the segment of its step (the
plant takes the segment at the middle of each piece between switching
instants) never mixes two segments inside one Runge-Kutta step. The value at
a switching instant itself follows the paper: case 1 is on for
``50 <= t <= 100`` s, case 2 switches at ``t = 50`` and ``t = 100`` s to the
next formula (right-continuous). ``tau_dv`` and ``tau_dw`` are 0 in both.
"""
from collections import namedtuple
import math

__all__ = ["Scenario", "SCENARIOS"]

Scenario = namedtuple("Scenario", "name breakpoints segment value")
Scenario.__doc__ = """A disturbance scenario.

name : str
breakpoints : tuple of float, switching instants [s]
segment(t) -> int, the segment containing t
value(t, segment) -> 5-tuple, tau_d of that segment's formula at t
"""

_ZERO = (0.0, 0.0, 0.0, 0.0, 0.0)


def _none_segment(t):
    return 0


def _none_value(t, seg):
    return _ZERO


def _case1_segment(t):
    if t < 50.0:
        return 0
    return 1 if t <= 100.0 else 2


def _case1_value(t, seg):
    """Eq. (45): tau_du = 10, tau_dq = 6 cos(0.7 t), tau_dr = 5 sin(0.2 t) in segment 1."""
    if seg != 1:
        return _ZERO
    return (10.0, 0.0, 0.0, 6.0 * math.cos(0.7 * t), 5.0 * math.sin(0.2 * t))


def _case2_segment(t):
    if t < 50.0:
        return 0
    return 1 if t < 100.0 else 2


def _case2_value(t, seg):
    """Eq. (47): persistent multi-frequency disturbance, three segments."""
    if seg == 0:
        return (8.0 + 3.0 * math.sin(0.5 * t) + 2.0 * math.cos(0.7 * t), 0.0, 0.0,
                10.0 + 3.0 * math.sin(0.3 * t) - 2.0 * math.cos(0.5 * t),
                7.0 + 3.0 * math.sin(0.5 * t) - 5.0 * math.sin(0.9 * t))
    if seg == 1:
        return (10.0 + 5.0 * math.cos(1.3 * t) + 3.0 * math.sin(0.3 * t), 0.0, 0.0,
                9.0 - 3.0 * math.cos(1.5 * t) + 2.0 * math.cos(0.5 * t),
                8.0 + 2.0 * math.sin(1.3 * t) - 3.0 * math.cos(0.5 * t))
    return (9.0 - 3.0 * math.cos(0.7 * t) + 5.0 * math.cos(0.5 * t), 0.0, 0.0,
            6.0 + 3.0 * math.sin(0.8 * t) - 5.0 * math.sin(0.3 * t),
            9.0 - 5.0 * math.cos(0.7 * t) + 3.0 * math.sin(0.5 * t))


#: ``scenario`` parameter of AUVPlant.fmu -> scenario.
SCENARIOS = {
    0: Scenario("none", (), _none_segment, _none_value),
    1: Scenario("case 1, eq. (45)", (50.0, 100.0), _case1_segment, _case1_value),
    2: Scenario("case 2, eq. (47)", (50.0, 100.0), _case2_segment, _case2_value),
}

