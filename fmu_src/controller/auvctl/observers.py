"""Disturbance observers: super-twisting observer (21) and ESO (A3).

Per channel, in acceleration units: the lumped disturbance estimate is
``Delta_hat = M^-1 tau_d_hat`` [m/s^2 or rad/s^2] of (20). ``f`` is the model
drift of (3) and ``tau / M`` the control acceleration, both held over the
step. Discretisations are those of SPEC section 4. The functions work on the
three channels at once (arguments and results are triples ``(u, q, r)``) and
are what the controller executes; ``sign`` is written out as ``1.0 if x > 0.0
else (-1.0 if x < 0.0 else 0.0)``, i.e. ``sign(0) = 0``.
"""
import math

__all__ = ["sto_implicit_constants", "sto_correct_implicit", "sto_predict",
           "sto_advance_explicit", "eso_advance", "levant_condition"]

_sqrt = math.sqrt


def sto_implicit_constants(h, lambda1, lambda2):
    """Per-channel constants of :func:`sto_correct_implicit` for the step ``h`` [s]:
    ``(h^2 lambda2, h lambda2, h lambda1, (h lambda1)^2)`` for each channel."""
    return tuple((h * h * l2, h * l2, h * l1, (h * l1) * (h * l1))
                 for l1, l2 in zip(lambda1, lambda2))


def sto_correct_implicit(pred, nu, D_prev, constants):
    """Implicit (backward-Euler) super-twisting correction of eq. (21).

    Brogliato, Polyakov & Efimov (IEEE TAC 65(8), 2020); SPEC section 4, step 2.
    With ``w = pred - nu`` and ``b = h^2 lambda2``: if ``|w| <= b`` the error
    ``e = nu_hat - nu`` is exactly 0 and the set-valued sign is ``w / b``;
    otherwise ``sgn = sign(w)`` and ``e = sgn y^2`` with
    ``y = (-h lambda1 + sqrt(h^2 lambda1^2 + 4 (|w| - b))) / 2``; then
    ``D = D_prev - h lambda2 sgn``.

    Parameters
    ----------
    pred : triple of float
        ``nu_hat_{k-1} + h (f_{k-1} + tau_{k-1}/M + D_{k-1})`` (:func:`sto_predict`).
    nu : triple of float
        Measured velocity at step k [m/s or rad/s].
    D_prev : triple of float
        Disturbance estimate ``Delta_hat_{k-1}`` [m/s^2 or rad/s^2].
    constants : tuple
        :func:`sto_implicit_constants` of the step ``h`` from k-1 to k and the
        STO gains ``lambda1, lambda2`` of (21).

    Returns
    -------
    nu_hat, D : list of float
        Corrected velocity estimate and disturbance estimate at step k.
    """
    nu_hat = [0.0, 0.0, 0.0]
    D = [0.0, 0.0, 0.0]
    for i in (0, 1, 2):
        b, hl2, hl1, hl1sq = constants[i]
        nu_i = nu[i]
        w = pred[i] - nu_i
        aw = abs(w)
        if aw <= b:
            nu_hat[i] = nu_i
            D[i] = D_prev[i] - hl2 * (w / b)
        else:
            sgn = 1.0 if w > 0.0 else -1.0
            y = 0.5 * (-hl1 + _sqrt(hl1sq + 4.0 * (aw - b)))
            nu_hat[i] = nu_i + sgn * y * y
            D[i] = D_prev[i] - hl2 * sgn
    return nu_hat, D


def sto_predict(nu_hat, f, tau, M, D, h):
    """Forward prediction of the STO velocity estimate over ``h`` (eq. (21)):
    ``nu_hat + h (f + tau / M + D)`` [m/s or rad/s], which
    :func:`sto_correct_implicit` compares with the next measurement.

    ``f, D`` [m/s^2 or rad/s^2], ``tau`` [N or N.m], ``M = (m1, m4, m5)``
    [kg, kg.m^2], ``h`` [s].
    """
    return (nu_hat[0] + h * (f[0] + tau[0] / M[0] + D[0]),
            nu_hat[1] + h * (f[1] + tau[1] / M[1] + D[1]),
            nu_hat[2] + h * (f[2] + tau[2] / M[2] + D[2]))


def sto_advance_explicit(nu_hat, nu, f, tau, M, D, h, lambda1, lambda2):
    """Forward-Euler step of the super-twisting observer (21).

    ``e = nu_hat - nu``;
    ``nu_hat+ = nu_hat + h (f + tau/M + D - lambda1 |e|^(1/2) sign e)``;
    ``D+ = D - h lambda2 sign e``. The estimate moves in steps of
    ``lambda2 h`` and chatters (SPEC section 4, step 5). Units as in
    :func:`sto_predict`.

    Returns
    -------
    nu_hat, D : tuple of float
        Estimates at the next step.
    """
    new_nu_hat = [0.0, 0.0, 0.0]
    new_D = [0.0, 0.0, 0.0]
    for i in (0, 1, 2):
        e = nu_hat[i] - nu[i]
        sgn = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        new_nu_hat[i] = nu_hat[i] + h * (f[i] + tau[i] / M[i] + D[i]
                                         - lambda1[i] * _sqrt(abs(e)) * sgn)
        new_D[i] = D[i] - h * lambda2[i] * sgn
    return new_nu_hat, new_D


def eso_advance(z1, z2, nu, f, tau, M, h, lambda1, lambda2):
    """Forward-Euler step of the linear extended state observer (A3).

    ``e = z1 - nu``; ``z1+ = z1 + h (f + z2 + tau/M - lambda1 e)``;
    ``z2+ = z2 - h lambda2 e`` (the control term ``M^-1 tau`` is counted
    once; (A3) prints it twice, SPEC section 3). Units as in :func:`sto_predict`.

    Returns
    -------
    z1, z2 : list of float
        Velocity estimate [m/s or rad/s] and disturbance estimate
        [m/s^2 or rad/s^2] at the next step.
    """
    new_z1 = [0.0, 0.0, 0.0]
    new_z2 = [0.0, 0.0, 0.0]
    for i in (0, 1, 2):
        e = z1[i] - nu[i]
        new_z1[i] = z1[i] + h * (f[i] + z2[i] + tau[i] / M[i] - lambda1[i] * e)
        new_z2[i] = z2[i] - h * lambda2[i] * e
    return new_z1, new_z2


def levant_condition(lambda1, lambda2, delta_bar):
    """Levant's sufficient condition (24) for STO convergence (one channel).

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
