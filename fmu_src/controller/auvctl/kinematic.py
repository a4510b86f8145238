"""Kinematic level: reference angles, tracking errors (4) and the backstepping
virtual velocities (7) of Yuan et al. (2026).

All functions are scalar and use :mod:`math` only (they run inside the FMU).

:class:`auvctl.controller.Controller` writes these laws out in its fast path;
``tests/test_fastpath.py`` keeps it bit-identical to the functions here.
"""
import math

from .signals import sign, wrap_angle

__all__ = ["reference_angles", "tracking_errors", "kinematic_law"]


def reference_angles(xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r):
    """Reference speed, angles and their analytic rates (text below (3); SPEC 2).

    ``v_p = |P_r'|``, ``theta_r = -atan(z_r' / sqrt(x_r'^2 + y_r'^2))``,
    ``psi_r = atan2(y_r', x_r')``; the rates follow by differentiating these
    definitions with the reference acceleration ``P_r''``.

    Parameters
    ----------
    xd_r, yd_r, zd_r : float
        Reference velocity ``P_r'`` [m/s] (earth frame, z down).
    xdd_r, ydd_r, zdd_r : float
        Reference acceleration ``P_r''`` [m/s^2].

    Returns
    -------
    v_p : float
        Reference speed [m/s].
    theta_r, psi_r : float
        Reference pitch and yaw [rad].
    theta_r_dot, psi_r_dot : float
        ``d theta_r / dt`` and ``d psi_r / dt`` [rad/s].

    Notes
    -----
    ``-atan2(z', h)`` equals ``-atan(z'/h)`` for horizontal speed ``h > 0`` and
    gives the limit ``-+pi/2`` at ``h = 0``. At ``h = 0`` (a vertical reference)
    ``psi_r`` is undefined: this function then returns ``psi_r = 0`` and zero
    rates instead of dividing by zero.
    """
    h2 = xd_r * xd_r + yd_r * yd_r
    v2 = h2 + zd_r * zd_r
    h = math.sqrt(h2)
    theta_r = -math.atan2(zd_r, h)
    psi_r = math.atan2(yd_r, xd_r)
    if h2 > 0.0:
        psi_r_dot = (xd_r * ydd_r - yd_r * xdd_r) / h2
        h_dot = (xd_r * xdd_r + yd_r * ydd_r) / h
        theta_r_dot = -(h * zdd_r - zd_r * h_dot) / v2
    else:
        psi_r_dot = 0.0
        theta_r_dot = 0.0
    return math.sqrt(v2), theta_r, psi_r, theta_r_dot, psi_r_dot


def tracking_errors(x, y, z, theta, psi, x_r, y_r, z_r, theta_r, psi_r):
    """Body-frame position errors and angle errors of eq. (4).

    ``[x_e, y_e, z_e] = R1 (P - P_r)`` with ``R1`` the earth-to-body rotation of
    (4); ``theta_e = theta - theta_r``; ``psi_e = psi - psi_r`` wrapped to
    (-pi, pi].

    Parameters
    ----------
    x, y, z : float
        Vehicle position [m].
    theta, psi : float
        Vehicle pitch and yaw [rad].
    x_r, y_r, z_r : float
        Reference position [m].
    theta_r, psi_r : float
        Reference pitch and yaw [rad] (:func:`reference_angles`).

    Returns
    -------
    tuple of float
        ``(x_e, y_e, z_e, theta_e, psi_e)`` [m, m, m, rad, rad].
    """
    dx, dy, dz = x - x_r, y - y_r, z - z_r
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (cp * ct * dx + sp * ct * dy - st * dz,
            -sp * dx + cp * dy,
            cp * st * dx + sp * st * dy + ct * dz,
            theta - theta_r,
            wrap_angle(psi - psi_r))


def kinematic_law(k_x, k_y, k_z, k_theta, k_psi, o,
                  x_e, y_e, z_e, theta_e, psi_e, theta,
                  v_p, theta_r, theta_r_dot, psi_r_term):
    """Virtual velocities ``v_d = (u_d, q_d, r_d)`` of eq. (7).

    ``u_d = -k_x x_e + v_p sin(theta_r) sin(theta)
    + v_p cos(theta_r) cos(theta) cos(psi_e) - k_y |y_e| sign(x_e) / (o + |x_e|)``

    ``q_d = -k_theta sin(theta_e) + theta_r' + v_p z_e cos(psi_e)
    - k_z |z_e| sign(sin theta_e) / (o + |sin theta_e|)``

    ``r_d = (-k_psi sin(psi_e) + psi_r_term - v_p y_e cos(theta_r)) cos(theta)``

    Parameters
    ----------
    k_x : float
        Surge position gain [1/s].
    k_y : float
        Sway-error gain [m/s].
    k_z : float
        Heave-error gain [rad/(m.s)].
    k_theta, k_psi : float
        Pitch and yaw gains [rad/s].
    o : float
        Small positive constant of (7) keeping the denominators non-zero.
    x_e, y_e, z_e, theta_e, psi_e : float
        Errors of (4) [m, m, m, rad, rad].
    theta : float
        Vehicle pitch [rad].
    v_p : float
        Reference speed [m/s].
    theta_r, theta_r_dot : float
        Reference pitch [rad] and its rate [rad/s].
    psi_r_term : float
        The term written ``psi_r' / cos(theta_r)`` in (7) [rad/s]. With
        ``psi_r = atan2(y_r', x_r')`` this is ``d psi_r / dt`` (SPEC 2, the
        default); the literal reading passes ``(d psi_r/dt) / cos(theta_r)``.

    Returns
    -------
    tuple of float
        ``(u_d, q_d, r_d)`` [m/s, rad/s, rad/s].

    Notes
    -----
    In (6) the paper prints ``+ v_p z_e cos(psi_e)`` in the pitch term; the
    derivation from (4) gives ``-v_p z_e cos(psi_e)``, which is the sign that
    (7) cancels, so (7) is implemented exactly as printed.
    """
    st_r, ct_r = math.sin(theta_r), math.cos(theta_r)
    c_pe = math.cos(psi_e)
    s_te = math.sin(theta_e)
    u_d = (-k_x * x_e + v_p * st_r * math.sin(theta)
           + v_p * ct_r * math.cos(theta) * c_pe
           - k_y * abs(y_e) * sign(x_e) / (o + abs(x_e)))
    q_d = (-k_theta * s_te + theta_r_dot + v_p * z_e * c_pe
           - k_z * abs(z_e) * sign(s_te) / (o + abs(s_te)))
    r_d = (-k_psi * math.sin(psi_e) + psi_r_term - v_p * y_e * ct_r) * math.cos(theta)
    return u_d, q_d, r_d
