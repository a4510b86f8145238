"""Dynamic-level laws: sliding variable ``s`` and commanded acceleration ``a``.

Per channel (u, q or r). The control force is ``tau = M (a - f0)``
(:mod:`auvctl.controller`), which is the form of (33) and (A1)-(A5) with
``C(v)v + D(v)v + g(eta) = -M f0``. ``v_e = nu - v_ref`` is the velocity error
(30) and ``v_ref_dot`` the reference acceleration (``v_d'`` for BSMC,
``v_df'`` of (13) otherwise) [m/s^2 or rad/s^2].

:class:`auvctl.controller.Controller` writes these laws out in its fast path;
``tests/test_fastpath.py`` keeps it bit-identical to the functions here.
"""
from .signals import sign

__all__ = ["bsmc", "bdsc_eso", "ntsmc", "proposed", "ntsmc_fraction"]


def bsmc(v_e, v_ref_dot, k1, k2):
    """Backstepping sliding mode, eq. (A1): ``s = v_e``,
    ``a = -k1 s - k2 sign(s) + v_d'`` ((A1) prints ``v_d''``; SPEC 3).

    Returns
    -------
    s, a : float
        Sliding variable [m/s or rad/s], acceleration [m/s^2 or rad/s^2].
    """
    return v_e, -k1 * v_e - k2 * sign(v_e) + v_ref_dot


def bdsc_eso(v_e, v_ref_dot, k1, k2, z2):
    """BDSC with ESO, eq. (A4) with the ESO estimate fed forward (SPEC 3):
    ``s = v_e``, ``a = -k1 s - k2 sign(s) + v_df' - z2``.

    ``z2`` is the ESO disturbance estimate of (A3) [m/s^2 or rad/s^2]; returns
    ``s`` [m/s or rad/s] and ``a`` [m/s^2 or rad/s^2].
    """
    return v_e, -k1 * v_e - k2 * sign(v_e) + v_ref_dot - z2


def ntsmc_fraction(v_e, s, k_v, p, k1, k2, q):
    """Reaching-law term of (33)/(A5):
    ``(-k1 s - k2 |s|^q sign s) / (1 + k_v p |v_e|^(p-1))``.

    Evaluated as ``num * |v_e|^(1-p) / (|v_e|^(1-p) + k_v p)``, equal for
    ``v_e != 0`` and equal to the limit 0 at ``v_e = 0`` (SPEC 3), so it never
    divides by zero or returns NaN. ``v_e, s`` [m/s or rad/s]; ``k1`` [1/s];
    returns an acceleration [m/s^2 or rad/s^2].
    """
    num = -k1 * s - k2 * (abs(s) ** q) * sign(s)
    w = abs(v_e) ** (1.0 - p)
    return num * w / (w + k_v * p)


def ntsmc(v_e, v_ref_dot, k_v, p, k1, k2, q):
    """Non-singular terminal sliding mode, eqs. (31)-(32) and (A5)-(A6),
    without observer (SPEC 3): ``s = v_e + k_v |v_e|^p sign(v_e)``,
    ``a = ntsmc_fraction + v_df'``. Returns ``s`` [m/s or rad/s] and ``a``
    [m/s^2 or rad/s^2].
    """
    s = v_e + k_v * (abs(v_e) ** p) * sign(v_e)
    return s, ntsmc_fraction(v_e, s, k_v, p, k1, k2, q) + v_ref_dot


def proposed(v_e, v_ref_dot, k_v, p, k1, k2, q, D):
    """Proposed law, eq. (33): NTSMC (31)-(32) minus the super-twisting
    estimate ``Delta_hat = D`` of (21) ((33) prints ``Delta_tilde``; SPEC 3).
    ``D`` [m/s^2 or rad/s^2]; returns ``s`` [m/s or rad/s] and ``a`` [m/s^2 or rad/s^2].
    """
    s, a = ntsmc(v_e, v_ref_dot, k_v, p, k1, k2, q)
    return s, a - D
