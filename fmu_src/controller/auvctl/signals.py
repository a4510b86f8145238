"""Elementary functions shared by the control laws (standard library only).

:class:`auvctl.controller.Controller` writes these functions out in its fast path;
``tests/test_fastpath.py`` keeps it bit-identical to the functions here.
"""
import math

__all__ = ["sign", "sig", "wrap_angle"]

_TWO_PI = 2.0 * math.pi


def sign(x):
    """Signum with ``sign(0) = 0`` (SPEC section 3): -1.0, 0.0 or 1.0."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def sig(x, a):
    """``|x|^a sign(x)``, the odd power used in (21), (31) and (32).

    Returns 0.0 at ``x = 0`` for any exponent ``a > 0``.
    """
    if x > 0.0:
        return x ** a
    if x < 0.0:
        return -((-x) ** a)
    return 0.0


def wrap_angle(a):
    """Wrap an angle [rad] to the interval (-pi, pi]."""
    w = math.remainder(a, _TWO_PI)
    return math.pi if w == -math.pi else w
