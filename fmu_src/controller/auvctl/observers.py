"""Disturbance observers: super-twisting observer (21) and ESO (A3).

Per channel, in acceleration units: the lumped disturbance estimate is
``Delta_hat = M^-1 tau_d_hat`` [m/s^2 or rad/s^2] of (20). ``f`` is the model
drift of (3) and ``b`` the control acceleration ``tau / M``, both held over
the step. Discretisations are those of SPEC section 4.

:class:`auvctl.controller.Controller` writes these laws out in its fast path;
``tests/test_fastpath.py`` keeps it bit-identical to the functions here.
"""
import math

from .signals import sign

__all__ = ["sto_predict", "sto_correct_implicit", "sto_advance_explicit",
           "eso_advance", "levant_condition"]


def sto_predict(nu_hat, f, b, D, h):
    """Forward prediction of the STO velocity estimate over ``h`` (eq. (21)).

    ``nu_hat + h (f + b + D)`` [m/s or rad/s] with ``f, b, D`` in
    [m/s^2 or rad/s^2] and ``h`` [s]; the implicit correction
    (:func:`sto_correct_implicit`) subtracts the measured velocity from it.
    """
    return nu_hat + h * (f + b + D)


def sto_correct_implicit(pred, nu, D_prev, h, lambda1, lambda2):
    """Implicit (backward-Euler) super-twisting correction of eq. (21).

    Brogliato, Polyakov & Efimov (IEEE TAC 65(8), 2020); SPEC section 4, step 2.
    With ``w = pred - nu`` and ``b = h^2 lambda2``: if ``|w| <= b`` the error
    ``e = nu_hat - nu`` is exactly 0 and the set-valued sign is ``w / b``;
    otherwise ``sgn = sign(w)`` and ``e = sgn y^2`` with
    ``y = (-h lambda1 + sqrt(h^2 lambda1^2 + 4 (|w| - b))) / 2``.

    Parameters
    ----------
    pred : float
        ``nu_hat_{k-1} + h (f_{k-1} + b_{k-1} + D_{k-1})`` (:func:`sto_predict`).
    nu : float
        Measured velocity at step k [m/s or rad/s].
    D_prev : float
        Disturbance estimate ``Delta_hat_{k-1}`` [m/s^2 or rad/s^2].
    h : float
        Step from k-1 to k [s], > 0.
    lambda1, lambda2 : float
        STO gains of (21), > 0.

    Returns
    -------
    nu_hat, D : float
        Corrected velocity estimate and disturbance estimate at step k.
    """
    w = pred - nu
    b = h * h * lambda2
    aw = abs(w)
    if aw <= b:
        return nu, D_prev - h * lambda2 * (w / b)
    s = 1.0 if w > 0.0 else -1.0
    hl1 = h * lambda1
    y = 0.5 * (-hl1 + math.sqrt(hl1 * hl1 + 4.0 * (aw - b)))
    return nu + s * y * y, D_prev - h * lambda2 * s


def sto_advance_explicit(nu_hat, nu, f, b, D, h, lambda1, lambda2):
    """Forward-Euler step of the super-twisting observer (21).

    ``e = nu_hat - nu``;
    ``nu_hat+ = nu_hat + h (f + b + D - lambda1 |e|^(1/2) sign e)``;
    ``D+ = D - h lambda2 sign e``. The estimate moves in steps of
    ``lambda2 h`` and chatters (SPEC section 4, step 5). Units as in
    :func:`sto_correct_implicit`; ``f, b`` [m/s^2 or rad/s^2].

    Returns
    -------
    nu_hat, D : float
        Estimates at the next step.
    """
    e = nu_hat - nu
    se = sign(e)
    return (nu_hat + h * (f + b + D - lambda1 * math.sqrt(abs(e)) * se),
            D - h * lambda2 * se)


def eso_advance(z1, z2, nu, f, b, h, lambda1, lambda2):
    """Forward-Euler step of the linear extended state observer (A3).

    ``e = z1 - nu``; ``z1+ = z1 + h (f + z2 + b - lambda1 e)``;
    ``z2+ = z2 - h lambda2 e`` (the control term ``M^-1 tau = b`` is counted
    once; (A3) prints it twice, SPEC section 3).

    Returns
    -------
    z1, z2 : float
        Velocity estimate [m/s or rad/s] and disturbance estimate
        [m/s^2 or rad/s^2] at the next step.
    """
    e = z1 - nu
    return z1 + h * (f + z2 + b - lambda1 * e), z2 - h * lambda2 * e


def levant_condition(lambda1, lambda2, delta_bar):
    """Levant's sufficient condition (24) for STO convergence.

    ``lambda1 > 0``, ``lambda2 > delta_bar`` and
    ``lambda1^2 >= 4 delta_bar (lambda2 + delta_bar) / (lambda2 - delta_bar)``,
    with ``delta_bar`` the bound of ``|Delta'|`` [acceleration units per s].

    Returns
    -------
    bool
    """
    if not (lambda1 > 0.0 and lambda2 > delta_bar):
        return False
    return lambda1 * lambda1 >= 4.0 * delta_bar * (lambda2 + delta_bar) / (lambda2 - delta_bar)
