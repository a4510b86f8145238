"""5-DOF underactuated AUV model, eqs. (1)-(3) of Yuan et al. (2026).

State ``eta = (x, y, z, theta, psi)`` [m, m, m, rad, rad] in the earth frame
(z positive down, pitch positive nose-up) and ``nu = (u, v, w, q, r)``
[m/s, m/s, m/s, rad/s, rad/s] in the body frame. Controls ``X`` [N], ``M``,
``N`` [N.m]; lumped disturbance ``tau_d = (tau_du, tau_dv, tau_dw, tau_dq,
tau_dr)`` [N, N, N, N.m, N.m] enters as in (3).

This module is the single place of the vehicle equations, and its functions
are the ones the FMUs execute: the plant FMU advances the state with
:func:`rk4_step`, the classic Runge-Kutta step of :func:`derivatives` (eqs.
(2)-(3)); :func:`derivatives` takes the surge, pitch and yaw accelerations
from :func:`drift`, the model drift ``f0`` of (3) on the actuated channels,
which is also the controller's nominal model (the ``C(v)v + D(v)v + g(eta)``
of (33), divided by ``-M``). The constants they need are computed once per
parameter set by :func:`coefficients`. An ocean current (Fossen 2021, section 10.3)
enters through :func:`derivatives_in_current`, the relative-velocity form of (2)-(3);
:func:`steady_need` is the steady force and moments a reference path needs (in a current).
Standard library only, because it runs inside FMUs (see the FMU documentation).
"""
from dataclasses import dataclass, fields
import math

_cos, _sin = math.cos, math.sin

__all__ = ["VehicleParams", "PRESETS", "VEHICLE_PARAMETER_NAMES", "VEHICLE_DOC", "STATE_NAMES",
           "STATE_UNITS", "STATE_DOC", "REALISTIC_LIMITS", "LIMIT_SOURCES", "coefficients",
           "drift", "derivatives", "current_earth", "current_body", "derivatives_in_current",
           "rk4_step", "steady_need", "validate_vehicle", "vehicle_problem"]


@dataclass(frozen=True)
class VehicleParams:
    """Diagonal inertia, linear damping and restoring coefficient of (3).

    Attributes
    ----------
    m1, m2, m3 : float
        Surge, sway, heave mass including added mass [kg].
    m4, m5 : float
        Pitch and yaw inertia including added inertia [kg.m^2].
    d1, d2, d3 : float
        Linear surge, sway, heave damping [N.s/m].
    d4, d5 : float
        Linear pitch and yaw damping [N.m.s].
    W_GML : float
        Weight times longitudinal metacentric height [N.m]; restoring moment
        ``Mg = W_GML sin(theta)``.
    """

    m1: float = 215.0
    m2: float = 265.0
    m3: float = 265.0
    m4: float = 80.0
    m5: float = 80.0
    d1: float = 70.0
    d2: float = 100.0
    d3: float = 100.0
    d4: float = 50.0
    d5: float = 50.0
    W_GML: float = 36.26


VEHICLE_PARAMETER_NAMES = tuple(f.name for f in fields(VehicleParams))

#: The 10-element state of (1)-(3): names, units and meaning.
STATE_NAMES = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
STATE_UNITS = ("m", "m", "m", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s")
STATE_DOC = ("position x (earth frame)", "position y", "depth z (positive down)",
              "pitch (positive nose-up)", "yaw", "surge velocity", "sway velocity",
              "heave velocity", "pitch rate", "yaw rate")

#: Units and meaning of the vehicle parameters (shared with the controller model).
VEHICLE_DOC = {
    **{n: ("kg", "mass incl. added mass") for n in ("m1", "m2", "m3")},
    **{n: ("kg.m2", "inertia incl. added inertia") for n in ("m4", "m5")},
    **{n: ("N.s/m", "linear damping") for n in ("d1", "d2", "d3")},
    **{n: ("N.m.s", "linear damping") for n in ("d4", "d5")},
    "W_GML": ("N.m", "weight x longitudinal metacentric height"),
}


#: Vehicle presets (SPEC section 1). ``benchmark`` is the 5-DOF set of the
#: underactuated-AUV literature (W = 1813 N, GM_L = 0.02 m assumed);
#: ``remus100`` is derived from Prestero (2001), see ``plant/REMUS100.md`` (option (b): linearised at the cruise point u0 = 1.5 m/s).
PRESETS = {
    "benchmark": VehicleParams(),
    "remus100": VehicleParams(m1=31.41, m2=65.98, m3=65.98, m4=8.33, m5=8.33,
                              d1=2.43, d2=42.9, d3=42.9, d4=3.0, d5=3.0,
                              W_GML=5.86),
}


#: Actuator limits near each preset's real authority [N, N.m, N.m], the values of the
#: plant's (and controller's) ``X_max M_max N_max``; their derivation is
#: :data:`LIMIT_SOURCES` (also in ``plant/AUVPlant.html`` and ``plant/REMUS100.md``).
REALISTIC_LIMITS = {
    "benchmark": {"X_max": 500.0, "M_max": 100.0, "N_max": 100.0},
    "remus100": {"X_max": 20.0, "M_max": 6.0, "N_max": 6.0},
}
#: Where each preset's :data:`REALISTIC_LIMITS` come from.
LIMIT_SOURCES = {
    "benchmark": ("no actuator data is published for this literature model, so the limits are "
                  "assumed: X_max = 500 N, about 3.5 times the linear surge drag d1 u = 140 N "
                  "at 2 m/s (0.23 g on m1 = 215 kg), and M_max = N_max = 100 N.m, about 6 times "
                  "the largest disturbance moment of (47) (16 N.m) and 2.8 times the largest "
                  "restoring moment W_GML = 36.26 N.m"),
    "remus100": ("Prestero (2001), plant/REMUS100.md: the fin moment is 6.15 kg/rad x u^2 "
                 "x delta (Table 4.2, M_uu_delta_s = N_uu_delta_r) and the fins stall near "
                 "13.6 deg (0.237 rad), so at 2 m/s M_max = N_max = 6.15 x 4 x 0.237 = 5.8 N.m, "
                 "rounded to 6 N.m. The thesis gives no thrust limit, only the cruise thrust "
                 "X_prop = 3.86 N at 1.51 m/s (Table 4.3); X_max = 20 N is assumed, 1.3 times "
                 "the drag 0.5 rho A_f c_d u^2 = 15.5 N at 2 m/s with the tow-tank c_d = 0.267 "
                 "(A_f = 0.029 m^2, Section 5.4) and 3 times the preset's quadratic drag "
                 "1.62 u^2 = 6.5 N"),
}


def vehicle_problem(name, value):
    """The problem with one vehicle parameter ``name = value`` (None if valid):
    masses and inertias ``m1..m5`` finite and > 0, damping ``d1..d5`` and
    ``W_GML`` finite and >= 0. The message names the parameter and its value."""
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        return f"{name} = {value!r} is not a finite number"
    if name.startswith("m") and value <= 0.0:
        return f"{name} = {value!r} must be > 0 (mass or inertia)"
    if value < 0.0:
        return f"{name} = {value!r} must be >= 0"
    return None


def validate_vehicle(p):
    """Return a list of readable problems with vehicle parameters ``p``
    (:func:`vehicle_problem` of each)."""
    problems = (vehicle_problem(name, getattr(p, name)) for name in VEHICLE_PARAMETER_NAMES)
    return [m for m in problems if m]


def coefficients(p):
    """The constants of (3) used by :func:`drift`, computed once per parameter set.

    Parameters
    ----------
    p : VehicleParams

    Returns
    -------
    tuple of float
        ``(m1, m2, m3, m4, m5, d1, d2, d3, d4, d5, W_GML, -m1, -(m1 - m3), m1 - m2)``
        [kg, kg.m^2, N.s/m, N.m.s, N.m as in :class:`VehicleParams`].
    """
    return (p.m1, p.m2, p.m3, p.m4, p.m5, p.d1, p.d2, p.d3, p.d4, p.d5, p.W_GML,
            -p.m1, -(p.m1 - p.m3), p.m1 - p.m2)


def drift(c, u, v, w, q, r, sin_theta):
    """Model drift ``f0`` of eq. (3) on the actuated channels: the surge, pitch
    and yaw accelerations with no control and no disturbance,

    ``f_u = (m2 v r - m3 w q - d1 u) / m1``,
    ``f_q = (-(m1 - m3) u w - d4 q - W_GML sin(theta)) / m4``,
    ``f_r = ((m1 - m2) u v - d5 r) / m5``.

    The controller uses them as ``f(v)`` of (20) and (33) (the
    ``-M^-1 (C(v)v + D(v)v + g(eta))`` of (33)); :func:`derivatives` adds the
    forces to them.

    Parameters
    ----------
    c : tuple of float
        :func:`coefficients` of the vehicle.
    u, v, w : float
        Body velocities [m/s].
    q, r : float
        Pitch and yaw rates [rad/s].
    sin_theta : float
        ``sin(theta)`` of the pitch (restoring moment ``W_GML sin(theta)``).

    Returns
    -------
    f_u, f_q, f_r : float
        [m/s^2, rad/s^2, rad/s^2].
    """
    m1, m2, m3, m4, m5, d1, d2, d3, d4, d5, W_GML, m1_neg, m13_neg, m12 = c
    return ((m2 * v * r - m3 * w * q - d1 * u) / m1,
            (m13_neg * u * w - d4 * q - W_GML * sin_theta) / m4,
            (m12 * u * v - d5 * r) / m5)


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
        :func:`coefficients` of the vehicle.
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


def current_earth(V_c, beta_c, alpha_c):
    """Earth-frame velocity of an irrotational ocean current, Fossen's notation.

    Fossen (2021), Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed.,
    section 10.3 (3-D irrotational current; the same flow-axes form as the body velocity
    in terms of angle of attack and sideslip):

    ``v_c^n = V_c (cos(alpha_c) cos(beta_c), sin(beta_c), sin(alpha_c) cos(beta_c))``.

    With ``alpha_c = 0`` the current is horizontal, flowing towards the direction
    ``beta_c`` (from the x axis towards y); ``alpha_c > 0`` tilts it downwards (z down).

    Parameters
    ----------
    V_c : float
        Current speed [m/s].
    beta_c, alpha_c : float
        Horizontal direction and vertical angle [rad].

    Returns
    -------
    tuple of 3 float
        ``(x_c', y_c', z_c')`` [m/s] in the earth frame.
    """
    cb = _cos(beta_c)
    return (V_c * _cos(alpha_c) * cb, V_c * _sin(beta_c), V_c * _sin(alpha_c) * cb)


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
        ``(c, (x_c', y_c', z_c'))``: :func:`coefficients` of the vehicle and the
        earth-frame current [m/s] (:func:`current_earth`), held.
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


def steady_need(c, u, theta, q, r, u_dot=0.0, q_dot=0.0, r_dot=0.0):
    """The surge force and the pitch and yaw moments that hold a motion with surge ``u``,
    pitch ``theta`` and rates ``q``, ``r`` (their rates of change ``u_dot``, ``q_dot``,
    ``r_dot``) once the unactuated sway and heave of (3) have settled, from (3).

    Settled sway and heave (``v' = w' = 0`` in (3) with no sway/heave force):
    ``v = -(m1/d2) u r``, ``w = (m1/d3) u q`` (0 where ``d2`` or ``d3`` is 0); then (3)
    needs

    ``X = m1 u' + d1 u - m2 v r + m3 w q``,
    ``M = m4 q' + d4 q + (m1 - m3) u w + W_GML sin(theta)``,
    ``N = m5 r' + d5 r - (m1 - m2) u v``.

    The Munk moments ``(m1 - m3) u w`` and ``-(m1 - m2) u v`` of the settled sway and heave
    are most of what a turn at cruise needs. In a current the velocities are the relative
    ones (Fossen's relative-velocity form, :func:`derivatives_in_current`). The flow angles
    of the settled motion are ``atan(v/u)``, ``atan(w/u)``
    (:func:`auvctl.kinematic.steady_flow_angles`).

    Parameters
    ----------
    c : tuple of float
        :func:`coefficients` of the vehicle.
    u : float
        Surge speed (relative to the water) [m/s].
    theta : float
        Pitch [rad].
    q, r : float
        Pitch and yaw rates [rad/s].
    u_dot, q_dot, r_dot : float
        Their rates of change [m/s^2, rad/s^2, rad/s^2].

    Returns
    -------
    X, M, N : float
        [N, N.m, N.m].
    v, w : float
        Settled sway and heave [m/s].
    """
    m1, m2, m3, m4, m5, d1, d2, d3, d4, d5, W_GML, m1_neg, m13_neg, m12 = c
    v = -m1 * u * r / d2 if d2 > 0.0 else 0.0
    w = m1 * u * q / d3 if d3 > 0.0 else 0.0
    return (m1 * u_dot + d1 * u - m2 * v * r + m3 * w * q,
            m4 * q_dot + d4 * q - m13_neg * u * w + W_GML * _sin(theta),
            m5 * r_dot + d5 * r - m12 * u * v,
            v, w)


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
        :func:`coefficients` of the vehicle.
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
        Earth-frame current ``v_c^n`` [m/s] held over the step (:func:`current_earth`);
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
