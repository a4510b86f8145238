"""Measurement filter and delay predictor of the controller (``measurement_filter = 2``,
SPEC 6.1): an extension beyond the paper, which assumes exact, undelayed measurements.

Two pieces, each a plain function the controller executes once per step:

* :func:`observer_step`, a fixed-gain (Luenberger) observer of the whole measured state
  ``x = (x, y, z, theta, psi, u, v, w, q, r)`` on the controller's own model (2)-(3):
  predict with the model over the step, then correct towards the measurement with
  one gain per sensor group (position, attitude, velocity and rate),
  ``x_hat+ = x_pred + G (y - x_pred)``, ``G = 1 - exp(-L h)``. It is the fixed-gain
  observer of Fossen (2021), *Handbook of Marine Craft Hydrodynamics and Motion
  Control*, 2nd ed., section 13.2 (``x_hat' = f(x_hat, u) + K (y - h(x_hat))``),
  sampled as a discrete predictor-corrector. The white noise of a measurement enters
  the estimate only through ``G``, i.e. ``L h`` per step (0.5 % at ``L`` = 0.5 1/s,
  ``h`` = 0.01 s), while the model carries the motion between measurements, so the
  estimate is not delayed by a low-pass filter's lag.
* :func:`predict`, the state predictor over a known measurement delay ``D h``: the
  estimate of the delayed state propagated through the same model with the forces
  that acted over the last ``D`` steps (Smith 1957; the state-prediction form of
  Artstein 1982 and Krstic 2009, *Delay Compensation for Nonlinear, Adaptive, and PDE
  Systems*, ch. 1-2: ``x(t) = x(t - d) + int_{t-d}^t f(x, u) ds``, exact for an exact
  model).

Stability (written out in SPEC 6.1, "Stability argument"):

1. One channel, exact model, constant ``Delta`` (proved): with the disturbance estimate
   updated by the observer's correction (:func:`disturbance_update`, or the implicit
   super-twisting observer of :mod:`auvctl.observers` in its sliding set, whose update then
   has exactly this form) and low-passed with ``a = exp(-h/T_Delta)``, the velocity error
   ``eps`` and ``d = Delta - D_f`` obey ``eps+ = (1 - G)(eps + h d)``,
   ``d+ = d - (1 - a)(G d + (G/h) eps)``: determinant ``1 - G``, trace
   ``2 - G - (1 - a) G``, so Jury's test puts both eigenvalues inside the unit circle for
   every ``0 < G < 1``, ``0 <= a < 1``. Position and attitude errors are a cascade driven by
   the velocity errors, contracted by ``1 - G`` per step.
2. Coupled sway-yaw / heave-pitch (linearised, evidence): for the directionally unstable
   ``benchmark`` vehicle the error is stable only with the disturbance state (up to
   2.9 m/s at the default gains); the filter therefore always carries one.
3. Predictor (proved for an exact model): the prediction is the model's solution over the
   delay, so the law acts on the current state (Smith 1957; Artstein 1982; Krstic 2009);
   with an estimation error ``e0`` and a model error ``delta``, Gronwall's inequality bounds
   the prediction error by ``e^(l d) e0 + (e^(l d) - 1) delta / l``.
4. In a current (``flow_estimate = 2``): the current estimate is advanced on the
   measurement, not on this filter's estimate, so estimator and filter are a cascade; the
   filter's model error is then a bounded multiple of the estimator's error, which
   converges, and the exponentially stable filter error follows it to zero (Khalil 2002,
   *Nonlinear Systems*, Lemma 4.7). Fed back, the equilibrium was 71 % of the current.
5. The closed loop on the estimate (certainty equivalence) is shown by runs only.

The model is (2)-(3) with the controller's parameters and the disturbance estimate
``Delta_hat`` [m/s^2, rad/s^2] of the actuated channels (0 where the method has none);
the unactuated sway and heave rows carry no disturbance. Arguments and results are
plain tuples; ``c`` is :func:`auvmodel.vehicle.coefficients` of the controller's model.
Standard library only (it runs inside the FMU).
"""
import math

from auvmodel.vehicle import drift

from .kinematic import body_current

__all__ = ["model_rates", "observer_gains", "euler", "correct", "observer_step",
           "disturbance_update", "predict", "low_pass", "delay_steps"]

_sin, _cos, _exp, _remainder = math.sin, math.cos, math.exp, math.remainder
_TWO_PI = 2.0 * math.pi


def model_rates(c, x, force, D, c_hat=None):
    """Right-hand side of the kinematics (2) and dynamics (3) of the controller's model.

    With a current estimate ``c_hat`` the unactuated sway and heave rows take the
    relative-velocity form of (3) in an irrotational current (Fossen 2021, section 10.3,
    Property 10.1; the plant's :func:`auvplant.dynamics.derivatives_in_current`): with
    ``(u_c, v_c, w_c) = R^T c_hat`` (:func:`auvctl.kinematic.body_current`) and the
    relative velocities ``u_r = u - u_c`` etc.,

    ``v' = (-m1 u_r r - d2 v_r) / m2 + v_c'``,  ``w' = (m1 u_r q - d3 w_r) / m3 + w_c'``,

    ``v_c' = -r (cos(psi) c_x + sin(psi) c_y) / cos(theta)``,
    ``w_c' = q u_c + r tan(theta) v_c`` (the derivative of ``R^T c_hat`` along (2), the
    current constant in the earth frame). The kinematics stay (2) of the ground velocity
    ``x[5:8]``, and the actuated rows stay ``f0(nu) + force / m + D``: their disturbance
    estimate ``D`` is that of the observers, which read the model drift ``f0`` at the
    ground velocity, so it carries the current's part of those rows already. Without
    ``c_hat`` (or with no current estimate, ``flow_estimate = 1``) the rows are (3) of the
    ground velocity, a model that knows no current.

    Parameters
    ----------
    c : tuple of float
        :func:`auvmodel.vehicle.coefficients` of the controller's model.
    x : sequence of 10 float
        ``(x, y, z, theta, psi, u, v, w, q, r)`` [m, rad, m/s, rad/s].
    force : triple of float
        ``(X, M, N)`` acting [N, N.m, N.m].
    D : triple of float
        Disturbance estimate ``Delta_hat`` of the surge, pitch and yaw channels
        [m/s^2, rad/s^2, rad/s^2].
    c_hat : triple of float or None
        Earth-frame current estimate [m/s] (z down), held over the step.

    Returns
    -------
    tuple of 10 float
        ``x'`` [m/s, rad/s, m/s^2, rad/s^2].
    """
    _, _, _, theta, psi, u, v, w, q, r = x
    m1, m2, m3, m4, m5, d1, d2, d3 = c[:8]
    ct, st, cp, sp = _cos(theta), _sin(theta), _cos(psi), _sin(psi)
    f_u, f_q, f_r = drift(c, u, v, w, q, r, st)
    if c_hat is None:
        dv, dw = (-m1 * u * r - d2 * v) / m2, (m1 * u * q - d3 * w) / m3
    else:
        u_c, v_c, w_c = body_current(c_hat, ct, st, cp, sp)
        u_r = u - u_c
        dv = (-m1 * u_r * r - d2 * (v - v_c)) / m2 - r * (cp * c_hat[0] + sp * c_hat[1]) / ct
        dw = (m1 * u_r * q - d3 * (w - w_c)) / m3 + (q * u_c + r * (st / ct) * v_c)
    return (u * cp * ct - v * sp + w * cp * st,
            u * sp * ct + v * cp + w * sp * st,
            -u * st + w * ct,
            q,
            r / ct,
            f_u + force[0] / m1 + D[0],
            dv,
            dw,
            f_q + force[1] / m4 + D[1],
            f_r + force[2] / m5 + D[2])


def observer_gains(L_position, L_attitude, L_velocity, L_rate, h):
    """Correction gains ``G = 1 - exp(-L h)`` of :func:`observer_step` for the ten
    channels (``L`` [1/s] per group: x y z, theta psi, u v w, q r; ``h`` [s]).

    ``1 - exp(-L h)`` is the exact zero-order-hold discretisation of the correction
    ``x_hat' = L (y - x_hat)`` alone, so ``0 < G < 1`` for every ``L h > 0``: the
    correction never overshoots the measurement, whatever the step."""
    g = [1.0 - _exp(-L * h) for L in (L_position, L_attitude, L_velocity, L_rate)]
    return (g[0],) * 3 + (g[1],) * 2 + (g[2],) * 3 + (g[3],) * 2


def euler(c, x, force, D, h, c_hat=None):
    """One forward-Euler step of :func:`model_rates` over ``h`` [s]."""
    dx = model_rates(c, x, force, D, c_hat)
    return tuple(a + h * b for a, b in zip(x, dx))


def correct(x_pred, y, gains):
    """The observer's correction ``x_pred + G (y - x_pred)``, the yaw innovation wrapped
    to (-pi, pi] (:func:`observer_step`)."""
    innov = [yi - pi for yi, pi in zip(y, x_pred)]
    innov[4] = _remainder(innov[4], _TWO_PI)
    return tuple(pi + g * e for pi, g, e in zip(x_pred, gains, innov))


def disturbance_update(D_f, x_pred, x_hat, h):
    """The disturbance estimate of the filter's own linear observer (methods without a
    disturbance observer): ``D = D_f + (x_hat - x_pred) / h`` on the u, q, r channels, the
    correction the observer just made, read as the acceleration the model missed over the
    step. Low-passed by the caller (``T_Delta``), this is the linear regime of the
    implicit super-twisting observer run on the filter's estimate (SPEC 6.1)."""
    return ((x_hat[5] - x_pred[5]) / h + D_f[0], (x_hat[8] - x_pred[8]) / h + D_f[1],
            (x_hat[9] - x_pred[9]) / h + D_f[2])


def observer_step(c, x_hat, y, force, D, gains, h, c_hat=None):
    """One step of the fixed-gain observer: predict ``x_hat`` over ``h`` with the
    model and ``force`` (the force that acted over that step), then correct towards
    the measurement ``y`` (the yaw innovation wrapped to (-pi, pi]).

    ``x_pred = x_hat + h F(x_hat, force, D)`` (forward Euler of (2)-(3),
    :func:`model_rates`); ``x_hat+ = x_pred + G (y - x_pred)``.

    Error dynamics with an exact model and no noise (per channel, linearised):
    ``e+ = (1 - G)(e + h (A e))``; with ``G = 1 - exp(-L h)`` and ``|A| < L`` the
    error decays (section "Stability" of SPEC 6.1). Noise ``n`` enters as ``G n``.

    Returns
    -------
    tuple of 10 float
        The corrected estimate.
    """
    return correct(euler(c, x_hat, force, D, h, c_hat), y, gains)


def predict(c, x, forces, D, h, c_hat=None):
    """The state ``len(forces)`` steps after ``x``: forward Euler of (2)-(3) with the
    forces that acted over those steps, oldest first, and the disturbance estimate
    ``D`` held (Smith-predictor / state-prediction over a known delay). With no
    forces it returns ``x``."""
    for force in forces:
        x = euler(c, x, force, D, h, c_hat)
    return tuple(x)


def low_pass(x_f, x, a):
    """First-order low-pass step ``x_f+ = a x_f + (1 - a) x`` per channel, with
    ``a = exp(-h / T)`` (exact ZOH of ``T x_f' = x - x_f`` with ``x`` held)."""
    return tuple(a * f + (1.0 - a) * v for f, v in zip(x_f, x))


#: Relative tolerance of "meas_delay is a multiple of h" (as the sensors' ``delay``).
STEP_TOLERANCE = 1e-9
#: Largest known delay in communication steps (the force buffer is controller state).
MAX_DELAY_STEPS = 10_000


def delay_steps(delay, h):
    """The known measurement delay in whole steps, ``D = meas_delay / h``.

    Raises
    ------
    ValueError
        ``delay / h`` is not an integer within :data:`STEP_TOLERANCE` (relative) or
        exceeds :data:`MAX_DELAY_STEPS`; the message names ``meas_delay`` and ``h``.
    """
    ratio = delay / h
    n = round(ratio)
    if abs(ratio - n) > STEP_TOLERANCE * max(1.0, n) or n > MAX_DELAY_STEPS:
        raise ValueError(f"meas_delay = {delay!r} s is not a whole number of communication "
                         f"steps h = {h!r} s (meas_delay / h = {ratio:.6g}, at most "
                         f"{MAX_DELAY_STEPS})")
    return int(n)
