"""Dynamic surface control: first-order command filters (10)-(13).

One channel at a time; ``T`` is the filter time constant ``tau_u``,
``tau_q`` or ``tau_r`` of (10)-(12) [s].

:class:`auvctl.controller.Controller` writes these laws out in its fast path;
``tests/test_fastpath.py`` keeps it bit-identical to the functions here.
"""
import math

__all__ = ["filter_rate", "filter_advance"]


def filter_rate(v_d, v_df, T):
    """Filtered-command derivative of eq. (13): ``v_df' = (v_d - v_df) / T``.

    Parameters
    ----------
    v_d : float
        Virtual command of (7) [m/s or rad/s].
    v_df : float
        Filter state [same unit as ``v_d``].
    T : float
        Time constant [s], > 0.

    Returns
    -------
    float
        ``v_df'`` [m/s^2 or rad/s^2].
    """
    return (v_d - v_df) / T


def filter_advance(v_d, v_df, T, h):
    """Advance the filter (10)-(12) over ``h`` with ``v_d`` held (exact ZOH).

    ``v_df(t + h) = v_d + (v_df(t) - v_d) exp(-h / T)`` (SPEC section 4, step 5).

    Parameters
    ----------
    v_d, v_df : float
        Held command and filter state at ``t``.
    T, h : float
        Time constant and step [s].

    Returns
    -------
    float
        Filter state at ``t + h``.
    """
    return v_d + (v_df - v_d) * math.exp(-h / T)
