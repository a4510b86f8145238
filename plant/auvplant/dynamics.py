"""The plant's equations of motion and integrator: eqs. (2)-(3) of Yuan et al. (2026),
their relative-velocity form in an ocean current (Fossen 2021, section 10.3) and the
classic Runge-Kutta step the plant FMU takes.

State ``(x, y, z, theta, psi, u, v, w, q, r)`` [m, m, m, rad, rad, m/s, m/s, m/s, rad/s,
rad/s]. :func:`derivatives` takes the surge, pitch and yaw accelerations from
:func:`auvmodel.vehicle.drift`, the controller's nominal model, so the two cannot
disagree; the rest is the plant's alone and lives here, so the controller FMU does not
ship it. Standard library only, because it runs inside the plant FMU.
"""
import math

from auvmodel.vehicle import drift

__all__ = ["derivatives", "current_body", "derivatives_in_current", "rk4_step"]

_cos, _sin = math.cos, math.sin


def derivatives(c, theta, psi, u, v, w, q, r, X, Y, Z, M, N):
    """Right-hand side of the kinematics (2) and dynamics (3) for the 10-element
    plant state (the position does not enter).

    Kinematics (2):

    ``x' = u cos(psi) cos(theta) - v sin(psi) + w cos(psi) sin(theta)``,
    ``y' = u sin(psi) cos(theta) + v cos(psi) + w sin(psi) sin(theta)``,
    ``z' = -u sin(theta) + w cos(theta)``, ``theta' = q``, ``psi' = r / cos(theta)``.

    Dynamics (3): ``nu' = f0(nu, theta) + M^-1 tau`` with the total generalized
    force ``tau = (X, Y, Z, M, N)`` (control plus disturbance) and the model
    drift ``f0``, whose actuated rows are :func:`drift` and whose sway and heave
    rows are ``(-m1 u r - d2 v) / m2`` and ``(m1 u q - d3 w) / m3``.

    Parameters
    ----------
    c : tuple of float
        :func:`auvmodel.vehicle.coefficients` of the vehicle.
    theta, psi : float
        Pitch and yaw [rad]; ``|theta| < pi/2``.
    u, v, w : float
        Body velocities [m/s].
    q, r : float
        Pitch and yaw rates [rad/s].
    X, Y, Z : float
        Total surge, sway and heave force [N]: ``X + tau_du``, ``tau_dv``, ``tau_dw``.
    M, N : float
        Total pitch and yaw moment [N.m]: ``M + tau_dq``, ``N + tau_dr``.

    Returns
    -------
    tuple of float
        ``(x', y', z', theta', psi', u', v', w', q', r')`` [m/s, m/s, m/s, rad/s,
        rad/s, m/s^2, m/s^2, m/s^2, rad/s^2, rad/s^2].
    """
    m1, m2, m3, m4, m5, d1, d2, d3, d4, d5, W_GML, m1_neg, m13_neg, m12 = c
    ct = _cos(theta)
    st = _sin(theta)
    cp = _cos(psi)
    sp = _sin(psi)
    f_u, f_q, f_r = drift(c, u, v, w, q, r, st)
    return (u * cp * ct - v * sp + w * cp * st,
            u * sp * ct + v * cp + w * sp * st,
            -u * st + w * ct,
            q,
            r / ct,
            f_u + X / m1,
            (m1_neg * u * r - d2 * v) / m2 + Y / m2,
            (m1 * u * q - d3 * w) / m3 + Z / m3,
            f_q + M / m4,
            f_r + N / m5)


def current_body(theta, psi, vc):
    """Body-frame components ``(u_c, v_c, w_c)`` [m/s] of the earth-frame current ``vc``:
    ``nu_c = R(theta, psi)^T v_c^n`` with ``R`` the rotation of the kinematics (2) (no roll),
    whose columns are the body axes in the earth frame."""
    vx, vy, vz = vc
    ct, st, cp, sp = _cos(theta), _sin(theta), _cos(psi), _sin(psi)
    a = cp * vx + sp * vy                 # horizontal current along the heading
    return (ct * a - st * vz, cp * vy - sp * vx, st * a + ct * vz)


def derivatives_in_current(cc, theta, psi, u, v, w, q, r, X, Y, Z, M, N):
    """Right-hand side of (2)-(3) in an irrotational ocean current, Fossen's
    relative-velocity equations of motion (Fossen 2021, section 10.3, Property 10.1).

    The state keeps the ground (earth-referenced) velocity ``nu = (u, v, w, q, r)``. With
    the current ``v_c^n`` constant in the earth frame, its body components
    ``nu_c = R(theta, psi)^T v_c^n`` (:func:`current_body`, no angular part: the current is
    irrotational) give the relative velocity ``nu_r = nu - nu_c``, and

    ``M nu_r' + C(nu_r) nu_r + D nu_r + g(eta) = tau`` (relative-velocity form of (1)),
    ``eta' = J(eta) nu = J(eta) nu_r + (v_c^n, 0, 0)`` (kinematics (2)),
    ``nu' = nu_r' + d(nu_c)/dt``.

    The whole ``C`` (rigid-body and added-mass Coriolis and the Munk moments, lumped in
    the masses ``m1..m5`` of (3)) and the damping ``D`` take the relative velocity; this is
    exact for the rigid-body part too because the paper's ``C_RB`` does not depend on the
    linear velocity (Property 10.1: ``M_RB nu' + C_RB(nu) nu = M_RB nu_r' + C_RB(nu_r) nu_r``
    when ``v_c^n`` is constant). The restoring moment ``g(eta)`` and the kinematics take
    the attitude and the ground velocity. ``d(nu_c)/dt`` is the exact derivative of
    ``R(theta, psi)^T v_c^n`` along (2) (``theta' = q``, ``psi' = r / cos(theta)``):

    ``u_c' = r v_c - q w_c``, ``v_c' = -r (cos(psi) x_c' + sin(psi) y_c') / cos(theta)``,
    ``w_c' = q u_c + r tan(theta) v_c``,

    so that ``nu - nu_c`` obeys the relative-velocity equations exactly (it is
    ``-omega x nu_c`` with the roll rate ``p = -r tan(theta)`` that (2) implies with no
    roll; at ``theta = 0`` it is Fossen's ``(r v_c, -r u_c, 0)`` of the REMUS 100 model).

    Parameters
    ----------
    cc : tuple
        ``(c, (x_c', y_c', z_c'))``: :func:`auvmodel.vehicle.coefficients` of the vehicle and the
        earth-frame current [m/s] (:func:`auvmodel.vehicle.current_earth`), held.
    theta, psi, u, v, w, q, r, X, Y, Z, M, N : float
        As in :func:`derivatives` (``u, v, w`` ground-referenced).

    Returns
    -------
    tuple of float
        ``(x', y', z', theta', psi', u', v', w', q', r')`` as in :func:`derivatives`.
    """
    c, vc = cc
    vx, vy, vz = vc
    ct, st, cp, sp = _cos(theta), _sin(theta), _cos(psi), _sin(psi)
    a = cp * vx + sp * vy
    u_c = ct * a - st * vz
    v_c = cp * vy - sp * vx
    w_c = st * a + ct * vz
    d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 = derivatives(
        c, theta, psi, u - u_c, v - v_c, w - w_c, q, r, X, Y, Z, M, N)
    return (d0 + vx, d1 + vy, d2 + vz, d3, d4,
            d5 + (r * v_c - q * w_c),
            d6 - r * a / ct,
            d7 + (q * u_c + r * (st / ct) * v_c),
            d8, d9)


def rk4_step(c, F0, F_mid, F1, tau_ext, disturbance, segment, t, state, h, current=None):
    """One classic fourth-order Runge-Kutta step of :func:`derivatives` (in a current:
    of :func:`derivatives_in_current`).

    ``k1 = F(t, y)``, ``k2 = F(t + h/2, y + h/2 k1)``, ``k3 = F(t + h/2, y + h/2 k2)``,
    ``k4 = F(t + h, y + h k3)``, ``y(t + h) = y + h/6 (k1 + 2 (k2 + k3) + k4)``, with
    the applied control forces given at the stage times ``t``, ``t + h/2`` and ``t + h``
    (``F0``, ``F_mid``, ``F1``; the same triple three times for a control held over the
    step), ``tau_ext`` held and the disturbance evaluated at each stage's time.

    Parameters
    ----------
    c : tuple of float
        :func:`auvmodel.vehicle.coefficients` of the vehicle.
    F0, F_mid, F1 : tuple of 3 float
        Applied ``(X, M, N)`` [N, N.m, N.m] at ``t``, ``t + h/2`` and ``t + h``
        (the plant's actuator model, :mod:`auvplant.plant`, gives them).
    tau_ext : tuple of 5 float
        Additive disturbance ``(tau_du, ..., tau_dr)`` [N, N, N, N.m, N.m], held.
    disturbance : callable
        ``disturbance(t, segment)`` -> the 5 components of the time-varying
        disturbance ``tau_d(t)`` [N, N, N, N.m, N.m], evaluated with the formula
        of ``segment`` (:data:`auvplant.disturbances.Scenario`), smooth over the step.
    segment : int
        Passed to ``disturbance``.
    t : float
        Time at the start of the step [s].
    state : tuple of 10 float
        ``(x, y, z, theta, psi, u, v, w, q, r)`` at ``t``.
    h : float
        Step [s].
    current : tuple of 3 float, optional
        Earth-frame current ``v_c^n`` [m/s] held over the step (:func:`auvmodel.vehicle.current_earth`);
        None (the default): no current, :func:`derivatives` itself.

    Returns
    -------
    state : tuple of 10 float
        The state at ``t + h``.
    t_end : float
        ``t + h`` [s].
    tau_d_end : tuple of 5 float
        ``disturbance(t + h, segment)``, evaluated by the last stage.
    """
    if current is None:
        f = derivatives
    else:
        f, c = derivatives_in_current, (c, current)
    e0, e1, e2, e3, e4 = tau_ext
    X, M, N = F0
    h2 = 0.5 * h
    x0, y0, z0, th0, ps0, u0, v0, w0, q0, r0 = state
    d0, d1, d2, d3, d4 = disturbance(t, segment)
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = f(
        c, th0, ps0, u0, v0, w0, q0, r0,
        X + (d0 + e0), d1 + e1, d2 + e2, M + (d3 + e3), N + (d4 + e4))
    d0, d1, d2, d3, d4 = disturbance(t + h2, segment)
    X, M, N = F_mid
    X_u = X + (d0 + e0)
    Y_v = d1 + e1
    Z_w = d2 + e2
    M_q = M + (d3 + e3)
    N_r = N + (d4 + e4)
    th, ps = th0 + h2 * a3, ps0 + h2 * a4
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = f(
        c, th, ps, u0 + h2 * a5, v0 + h2 * a6, w0 + h2 * a7,
        q0 + h2 * a8, r0 + h2 * a9, X_u, Y_v, Z_w, M_q, N_r)
    th, ps = th0 + h2 * b3, ps0 + h2 * b4
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = f(
        c, th, ps, u0 + h2 * b5, v0 + h2 * b6, w0 + h2 * b7,
        q0 + h2 * b8, r0 + h2 * b9, X_u, Y_v, Z_w, M_q, N_r)
    t_end = t + h
    tau_d_end = disturbance(t_end, segment)
    d0, d1, d2, d3, d4 = tau_d_end
    X, M, N = F1
    th, ps = th0 + h * c3, ps0 + h * c4
    k0, k1, k2, k3, k4, k5, k6, k7, k8, k9 = f(
        c, th, ps, u0 + h * c5, v0 + h * c6, w0 + h * c7,
        q0 + h * c8, r0 + h * c9,
        X + (d0 + e0), d1 + e1, d2 + e2, M + (d3 + e3), N + (d4 + e4))
    h6 = h / 6.0
    return ((x0 + h6 * (a0 + 2.0 * (b0 + c0) + k0),
             y0 + h6 * (a1 + 2.0 * (b1 + c1) + k1),
             z0 + h6 * (a2 + 2.0 * (b2 + c2) + k2),
             th0 + h6 * (a3 + 2.0 * (b3 + c3) + k3),
             ps0 + h6 * (a4 + 2.0 * (b4 + c4) + k4),
             u0 + h6 * (a5 + 2.0 * (b5 + c5) + k5),
             v0 + h6 * (a6 + 2.0 * (b6 + c6) + k6),
             w0 + h6 * (a7 + 2.0 * (b7 + c7) + k7),
             q0 + h6 * (a8 + 2.0 * (b8 + c8) + k8),
             r0 + h6 * (a9 + 2.0 * (b9 + c9) + k9)),
            t_end, tau_d_end)
