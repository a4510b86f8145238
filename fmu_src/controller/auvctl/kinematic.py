"""Kinematic level: reference angles, tracking errors (4) and the backstepping
virtual velocities (7) of Yuan et al. (2026).

:func:`kinematic_law` is what the controller executes once per step (SPEC
section 4, step 1); it calls :func:`reference_angles` (SPEC section 2). The
harness calls it too, with ``yaw_terms=True``, to split the yaw-rate command of
a run into its terms. Standard library only (it runs inside the
FMU). ``sign`` is written out as ``1.0 if x > 0.0 else (-1.0 if x < 0.0 else
0.0)``, i.e. ``sign(0) = 0`` (SPEC section 3.3).
"""
import math

__all__ = ["reference_angles", "kinematic_law"]

_sin, _cos, _sqrt, _atan2, _remainder = math.sin, math.cos, math.sqrt, math.atan2, math.remainder
_PI, _TWO_PI = math.pi, 2.0 * math.pi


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
    h = _sqrt(h2)
    theta_r = -_atan2(zd_r, h)
    psi_r = _atan2(yd_r, xd_r)
    if h2 > 0.0:
        psi_r_dot = (xd_r * ydd_r - yd_r * xdd_r) / h2
        h_dot = (xd_r * xdd_r + yd_r * ydd_r) / h
        theta_r_dot = -(h * zdd_r - zd_r * h_dot) / v2
    else:
        psi_r_dot = 0.0
        theta_r_dot = 0.0
    return _sqrt(v2), theta_r, psi_r, theta_r_dot, psi_r_dot


def kinematic_law(gains, literal_yaw, measurement, reference, yaw_terms=False):
    """Tracking errors (4) and the virtual velocities ``v_d = (u_d, q_d, r_d)`` of (7).

    Errors (4): ``[x_e, y_e, z_e] = R1 (P - P_r)`` with ``R1`` the earth-to-body
    rotation of (4); ``theta_e = theta - theta_r``; ``psi_e = psi - psi_r``
    wrapped to (-pi, pi] (reference angles by :func:`reference_angles`).

    Virtual velocities (7), exactly as printed (SPEC 3.1):

    ``u_d = -k_x x_e + v_p sin(theta_r) sin(theta)
    + v_p cos(theta_r) cos(theta) cos(psi_e) - k_y |y_e| sign(x_e) / (o + |x_e|)``

    ``q_d = -k_theta sin(theta_e) + theta_r' + v_p z_e cos(psi_e)
    - k_z |z_e| sign(sin theta_e) / (o + |sin theta_e|)``

    ``r_d = (-k_psi sin(psi_e) + psi_r_term - v_p y_e cos(theta_r)) cos(theta)``

    where ``psi_r_term`` reads the ``psi_r' / cos(theta_r)`` of (4) and (7) as
    ``d psi_r/dt`` (``literal_yaw`` False, ``yaw_reference_term = 1``, the
    default: the consistent term for ``psi_r = atan2(y_r', x_r')``) or as the
    printed ``(d psi_r/dt) / cos(theta_r)`` (``literal_yaw`` True,
    ``yaw_reference_term = 2``; SPEC 2).

    Parameters
    ----------
    gains : tuple of float
        ``(k_x, k_y, k_z, k_theta, k_psi, o)``: surge position gain [1/s],
        sway-error gain [m/s], heave-error gain [rad/(m.s)], pitch and yaw
        gains [rad/s], and the small positive constant ``o`` of (7) [m or 1]
        keeping the denominators non-zero.
    literal_yaw : bool
        The reading of ``psi_r' / cos(theta_r)`` (above).
    measurement : sequence of 10 float
        ``(x, y, z, theta, psi, u, v, w, q, r)`` [m, rad, m/s, rad/s].
    reference : sequence of 9 float
        ``(x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)`` [m, m/s, m/s^2].
    yaw_terms : bool, optional
        Return the three terms of ``r_d`` instead (used to explain a run).

    Returns
    -------
    v_d : tuple of float
        ``(u_d, q_d, r_d)`` [m/s, rad/s, rad/s].
    errors : tuple of float
        ``(x_e, y_e, z_e, theta_e, psi_e)`` [m, m, m, rad, rad].

    or, with ``yaw_terms``,

    heading, reference, lateral : float
        ``-k_psi sin(psi_e)``, ``psi_r_term`` and ``-v_p y_e cos(theta_r)`` [rad/s],
        whose sum times ``cos(theta)`` is ``r_d``.

    Notes
    -----
    In (6) the paper prints ``+ v_p z_e cos(psi_e)`` in the pitch term; the
    derivation from (4) gives ``-v_p z_e cos(psi_e)``, which is the sign that
    (7) cancels, so (7) is implemented exactly as printed.
    """
    k_x, k_y, k_z, k_theta, k_psi, o = gains
    x, y, z, theta, psi, u, v, w, q, r = measurement
    x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r = reference
    v_p, theta_r, psi_r, theta_r_dot, psi_r_dot = reference_angles(
        xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)
    # errors (4)
    ct, st = _cos(theta), _sin(theta)
    cp, sp = _cos(psi), _sin(psi)
    dx, dy, dz = x - x_r, y - y_r, z - z_r
    x_e = cp * ct * dx + sp * ct * dy - st * dz
    y_e = -sp * dx + cp * dy
    z_e = cp * st * dx + sp * st * dy + ct * dz
    theta_e = theta - theta_r
    psi_e = _remainder(psi - psi_r, _TWO_PI)         # wrapped to (-pi, pi]
    if psi_e == -_PI:
        psi_e = _PI
    # virtual velocities (7)
    st_r, ct_r = _sin(theta_r), _cos(theta_r)
    c_pe = _cos(psi_e)
    s_te = _sin(theta_e)
    sign_x_e = 1.0 if x_e > 0.0 else (-1.0 if x_e < 0.0 else 0.0)
    sign_s_te = 1.0 if s_te > 0.0 else (-1.0 if s_te < 0.0 else 0.0)
    u_d = (-k_x * x_e + v_p * st_r * st
           + v_p * ct_r * ct * c_pe
           - k_y * abs(y_e) * sign_x_e / (o + abs(x_e)))
    q_d = (-k_theta * s_te + theta_r_dot + v_p * z_e * c_pe
           - k_z * abs(z_e) * sign_s_te / (o + abs(s_te)))
    heading = -k_psi * _sin(psi_e)
    psi_r_term = psi_r_dot / ct_r if literal_yaw else psi_r_dot
    lateral = -v_p * y_e * ct_r
    if yaw_terms:
        return heading, psi_r_term, lateral
    r_d = (heading + psi_r_term + lateral) * ct
    return (u_d, q_d, r_d), (x_e, y_e, z_e, theta_e, psi_e)
