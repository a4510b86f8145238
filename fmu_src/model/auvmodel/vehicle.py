"""5-DOF underactuated AUV model, eqs. (1)-(3) of Yuan et al. (2026).

State ``eta = (x, y, z, theta, psi)`` [m, m, m, rad, rad] in the earth frame
(z positive down, pitch positive nose-up) and ``nu = (u, v, w, q, r)``
[m/s, m/s, m/s, rad/s, rad/s] in the body frame. Controls ``X`` [N], ``M``,
``N`` [N.m]; lumped disturbance ``tau_d = (tau_du, tau_dv, tau_dw, tau_dq,
tau_dr)`` [N, N, N, N.m, N.m] enters as in (3).

This module is the single place of the vehicle equations: the plant FMU
integrates :func:`derivatives`, and the controller's model drift ``f0`` of
(3) (the ``C(v)v + D(v)v + g(eta)`` of (33), divided by ``-M``) is
:func:`drift`. It imports the standard library only, because it runs inside
FMUs (see the FMU documentation). For speed, :meth:`auvplant.plant.Plant.step`
writes out the Runge-Kutta step of :func:`derivatives` and the controller writes
out :func:`drift`; ``tests/test_fastpath.py`` keeps both bit-identical to the
functions here.
"""
from dataclasses import dataclass, fields
import math

__all__ = ["VehicleParams", "PRESETS", "VEHICLE_PARAMETER_NAMES", "VEHICLE_DOC", "STATE_NAMES",
           "STATE_UNITS", "STATE_DOC", "drift",
           "derivatives", "kinematics", "validate_vehicle", "vehicle_problem"]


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


def kinematics(theta, psi, u, v, w, q, r):
    """Earth-frame rates of eq. (2).

    Parameters
    ----------
    theta, psi : float
        Pitch and yaw [rad]; ``|theta| < pi/2``.
    u, v, w : float
        Body velocities [m/s].
    q, r : float
        Pitch and yaw rates [rad/s].

    Returns
    -------
    tuple of float
        ``(x', y', z', theta', psi')`` [m/s, m/s, m/s, rad/s, rad/s].
    """
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (u * cp * ct - v * sp + w * cp * st,
            u * sp * ct + v * cp + w * sp * st,
            -u * st + w * ct,
            q,
            r / ct)


def drift(p, u, v, w, q, r, theta):
    """Model drift ``f0`` of eq. (3): body accelerations with no control and no
    disturbance.

    ``nu' = f0 + (X/m1, 0, 0, M/m4, N/m5) + tau_d / M``. The controller uses the
    surge, pitch and yaw components as ``f(v)`` of (20) and (33).

    Parameters
    ----------
    p : VehicleParams
    u, v, w : float
        Body velocities [m/s].
    q, r : float
        Pitch and yaw rates [rad/s].
    theta : float
        Pitch [rad] (restoring moment ``W_GML sin(theta)``).

    Returns
    -------
    tuple of float
        ``(f_u, f_v, f_w, f_q, f_r)`` [m/s^2, m/s^2, m/s^2, rad/s^2, rad/s^2].
    """
    m1, m2, m3 = p.m1, p.m2, p.m3
    return ((m2 * v * r - m3 * w * q - p.d1 * u) / m1,
            (-m1 * u * r - p.d2 * v) / m2,
            (m1 * u * q - p.d3 * w) / m3,
            (-(m1 - m3) * u * w - p.d4 * q - p.W_GML * math.sin(theta)) / p.m4,
            ((m1 - m2) * u * v - p.d5 * r) / p.m5)


def derivatives(p, state, X, M, N, tau_d):
    """Right-hand side of (2)-(3) for the 10-element plant state.

    Parameters
    ----------
    p : VehicleParams
    state : sequence of float
        ``(x, y, z, theta, psi, u, v, w, q, r)`` [SI units].
    X : float
        Surge force [N].
    M, N : float
        Pitch and yaw moments [N.m].
    tau_d : sequence of float
        ``(tau_du, tau_dv, tau_dw, tau_dq, tau_dr)`` [N, N, N, N.m, N.m].

    Returns
    -------
    tuple of float
        Time derivative of ``state``.
    """
    _, _, _, theta, psi, u, v, w, q, r = state
    fu, fv, fw, fq, fr = drift(p, u, v, w, q, r, theta)
    du, dv, dw, dq, dr = tau_d
    return kinematics(theta, psi, u, v, w, q, r) + (
        fu + (X + du) / p.m1,
        fv + dv / p.m2,
        fw + dw / p.m3,
        fq + (M + dq) / p.m4,
        fr + (N + dr) / p.m5)
