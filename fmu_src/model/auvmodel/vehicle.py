"""5-DOF underactuated AUV model, eqs. (1)-(3) of Yuan et al. (2026): what the plant and
the controller share.

State ``eta = (x, y, z, theta, psi)`` [m, m, m, rad, rad] in the earth frame
(z positive down, pitch positive nose-up) and ``nu = (u, v, w, q, r)``
[m/s, m/s, m/s, rad/s, rad/s] in the body frame. Controls ``X`` [N], ``M``,
``N`` [N.m]; lumped disturbance ``tau_d = (tau_du, tau_dv, tau_dw, tau_dq,
tau_dr)`` [N, N, N, N.m, N.m] enters as in (3).

This module holds the vehicle's parameters and the formulas both sides use:
:func:`drift`, the model drift ``f0`` of (3) on the actuated channels, which is the
controller's nominal model (the ``C(v)v + D(v)v + g(eta)`` of (33), divided by ``-M``)
and the plant's surge, pitch and yaw accelerations; :func:`coefficients`, the constants
they need, once per parameter set; :func:`current_earth`, an ocean current's velocity
(Fossen 2021, section 10.3); :func:`steady_need`, the steady force and moments a
reference path needs (in a current). The plant's own equations and integrator
(:mod:`auvplant.dynamics`: ``derivatives``, the relative-velocity form in a current,
``rk4_step``) live with the plant, so the controller FMU ships none of them.
Standard library only, because it runs inside FMUs (see the FMU documentation).
"""
from dataclasses import dataclass, fields
import math

_cos, _sin = math.cos, math.sin

__all__ = ["VehicleParams", "PRESETS", "VEHICLE_PARAMETER_NAMES", "VEHICLE_DOC", "STATE_NAMES",
           "STATE_UNITS", "STATE_DOC", "REALISTIC_LIMITS", "LIMIT_SOURCES", "coefficients",
           "drift", "current_earth", "steady_need", "validate_vehicle", "vehicle_problem"]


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
    ``-M^-1 (C(v)v + D(v)v + g(eta))`` of (33)); :func:`auvplant.dynamics.derivatives` adds the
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
    ones (Fossen's relative-velocity form, :func:`auvplant.dynamics.derivatives_in_current`). The flow angles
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

