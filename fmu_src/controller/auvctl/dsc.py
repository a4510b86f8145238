"""Dynamic surface control: first-order command filters (10)-(13).

The functions work on the three channels at once: arguments and results are
triples ``(u, q, r)``; ``T`` holds the filter time constants ``tau_u``,
``tau_q``, ``tau_r`` of (10)-(12) [s]. They are what the controller executes
(SPEC section 4, steps 3 and 5).
"""
import math

__all__ = ["filter_rate", "filter_decay", "filter_advance"]

_exp = math.exp


def filter_rate(v_d, v_df, T):
    """Filtered-command derivative of eq. (13): ``v_df' = (v_d - v_df) / T``.

    Parameters
    ----------
    v_d : triple of float
        Virtual command of (7) [m/s or rad/s].
    v_df : triple of float
        Filter state [same unit as ``v_d``].
    T : triple of float
        Time constants [s], > 0.

    Returns
    -------
    tuple of float
        ``v_df'`` [m/s^2 or rad/s^2].
    """
    return ((v_d[0] - v_df[0]) / T[0], (v_d[1] - v_df[1]) / T[1], (v_d[2] - v_df[2]) / T[2])


def filter_decay(T, h):
    """``exp(-h / T)`` per channel: the constants of :func:`filter_advance` for a step ``h`` [s]."""
    return _exp(-h / T[0]), _exp(-h / T[1]), _exp(-h / T[2])


def filter_advance(v_d, v_df, decay):
    """Advance the filters (10)-(12) over one step with ``v_d`` held (exact ZOH).

    ``v_df(t + h) = v_d + (v_df(t) - v_d) exp(-h / T)`` (SPEC section 4, step 5).

    Parameters
    ----------
    v_d, v_df : triple of float
        Held command and filter state at ``t`` [m/s or rad/s].
    decay : triple of float
        ``exp(-h / T)`` (:func:`filter_decay`).

    Returns
    -------
    tuple of float
        Filter state at ``t + h``.
    """
    return (v_d[0] + (v_df[0] - v_d[0]) * decay[0],
            v_d[1] + (v_df[1] - v_d[1]) * decay[1],
            v_d[2] + (v_df[2] - v_d[2]) * decay[2])
