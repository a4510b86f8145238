"""Dynamic-level laws: sliding variable ``s`` and control force ``tau``.

The functions work on the three actuated channels at once: arguments and
results are triples ``(u, q, r)``, gains are per-channel triples. ``nu`` is
the measured velocity ``(u, q, r)`` [m/s, rad/s, rad/s], ``v_ref`` the
reference velocity, ``v_e = nu - v_ref`` the velocity error (30) and
``v_ref_dot`` the reference acceleration (``v_d'`` for BSMC, ``v_df'`` of (13)
otherwise) [m/s^2 or rad/s^2]. ``f`` is the model drift ``f0`` of (3)
[m/s^2 or rad/s^2] and ``M = (m1, m4, m5)`` [kg, kg.m^2, kg.m^2]. The control
force is ``tau = M (a - f0)`` [N, N.m, N.m], which is the form of (33) and
(A1)-(A5) with ``C(v)v + D(v)v + g(eta) = -M f0`` (SPEC 3.2);
:func:`saturate` applies the actuator limits.

These are the functions the controller executes (SPEC section 4, step 4).
``sign`` is written out as ``1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)``,
i.e. ``sign(0) = 0`` (SPEC 3.3).
"""
__all__ = ["bsmc", "bdsc_eso", "ntsmc", "saturate"]


def bsmc(nu, v_d, v_d_prev, h_prev, f, k1, k2, M):
    """Backstepping sliding mode, eq. (A1): ``v_ref = v_d``, ``s = v_e = nu - v_d``,
    ``tau = M (-k1 s - k2 sign(s) + v_d' - f0)``, with ``v_d'`` the backward
    difference ``(v_d,k - v_d,k-1) / h_{k-1}`` of the sampled command (0 on the first
    step; (A1) prints ``v_d''``, SPEC 3.3).

    Parameters
    ----------
    v_d_prev : triple of float or None
        ``v_d,k-1``; None on the first step.
    h_prev : float
        ``h_{k-1}`` [s].
    k1 : triple of float
        [1/s] per channel.
    k2 : triple of float
        [m/s^2 or rad/s^2] per channel.

    Returns
    -------
    s, tau : list of float
        Sliding variable [m/s or rad/s] and force [N or N.m] per channel.
    """
    s = [0.0, 0.0, 0.0]
    tau = [0.0, 0.0, 0.0]
    for i in (0, 1, 2):
        v_d_dot = 0.0 if v_d_prev is None else (v_d[i] - v_d_prev[i]) / h_prev
        v_e = nu[i] - v_d[i]
        sgn = 1.0 if v_e > 0.0 else (-1.0 if v_e < 0.0 else 0.0)
        s[i] = v_e
        tau[i] = M[i] * (-k1[i] * v_e - k2[i] * sgn + v_d_dot - f[i])
    return s, tau


def bdsc_eso(nu, v_ref, v_ref_dot, f, z2, k1, k2, M):
    """BDSC with ESO, eq. (A4) with the ESO estimate fed forward (SPEC 3):
    ``s = v_e``, ``tau = M (-k1 s - k2 sign(s) + v_df' - z2 - f0)``.

    ``z2`` is the ESO disturbance estimate of (A3) [m/s^2 or rad/s^2].

    Returns
    -------
    s, tau : list of float
        Sliding variable [m/s or rad/s] and force [N or N.m] per channel.
    """
    s = [0.0, 0.0, 0.0]
    tau = [0.0, 0.0, 0.0]
    for i in (0, 1, 2):
        v_e = nu[i] - v_ref[i]
        sgn = 1.0 if v_e > 0.0 else (-1.0 if v_e < 0.0 else 0.0)
        s[i] = v_e
        tau[i] = M[i] * (-k1[i] * v_e - k2[i] * sgn + v_ref_dot[i] - z2[i] - f[i])
    return s, tau


def ntsmc(nu, v_ref, v_ref_dot, f, D, k_v, p, k1, k2, q, M):
    """Non-singular terminal sliding mode, eqs. (31)-(32) and (A5)-(A6), and,
    with the super-twisting estimate ``D``, the Proposed law (33).

    ``s = v_e + k_v |v_e|^p sign(v_e)`` (31);
    ``tau = M ((-k1 s - k2 |s|^q sign s) / (1 + k_v p |v_e|^(p-1)) + v_df' - D - f0)``
    (33), with ``D = Delta_hat`` of (21) ((33) prints ``Delta_tilde``; SPEC 3),
    or without the ``- D`` term for NTSMC (pass ``D = None``; (A5) prints
    ``- Delta_hat`` but Method 3 has no observer, SPEC 3.3).

    The fraction is evaluated as ``num |v_e|^(1-p) / (|v_e|^(1-p) + k_v p)``,
    equal for ``v_e != 0`` and equal to the limit 0 at ``v_e = 0`` (SPEC 3.2),
    so it never divides by zero or returns NaN.

    Parameters
    ----------
    D : triple of float or None
        ``Delta_hat`` [m/s^2 or rad/s^2] (Proposed) or None (NTSMC).
    k_v : triple of float
        Sliding-surface gain of (31) per channel.
    p, q : float
        Exponents of (31) and (32), in (0, 1).
    k1 : triple of float
        [1/s] per channel.
    k2 : triple of float
        Per channel.

    Returns
    -------
    s, tau : list of float
        Sliding variable [m/s or rad/s] and force [N or N.m] per channel.
    """
    one_minus_p = 1.0 - p
    s = [0.0, 0.0, 0.0]
    tau = [0.0, 0.0, 0.0]
    for i in (0, 1, 2):
        v_e = nu[i] - v_ref[i]
        ae = abs(v_e)
        sgn = 1.0 if v_e > 0.0 else (-1.0 if v_e < 0.0 else 0.0)
        si = v_e + k_v[i] * (ae ** p) * sgn                              # (31)
        sgn_s = 1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0)
        num = -k1[i] * si - k2[i] * (abs(si) ** q) * sgn_s
        w = ae ** one_minus_p
        a = num * w / (w + k_v[i] * p) + v_ref_dot[i]
        if D is not None:
            a = a - D[i]
        s[i] = si
        tau[i] = M[i] * (a - f[i])
    return s, tau


def saturate(tau, limits):
    """Actuator limits ``|X| <= X_max``, ``|M| <= M_max``, ``|N| <= N_max`` where a
    limit is > 0 (0 = no limit; SPEC 3.2). ``tau``, ``limits`` [N, N.m, N.m].

    Returns
    -------
    list of float
    """
    out = [0.0, 0.0, 0.0]
    for i in (0, 1, 2):
        t, lim = tau[i], limits[i]
        if lim > 0.0:
            t = -lim if t < -lim else (lim if t > lim else t)
        out[i] = t
    return out
