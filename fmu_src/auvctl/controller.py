"""Sampled-data trajectory-tracking controller: the four methods of the paper
composed per ``method``, stepped with the semantics of SPEC section 4.

Typical use (one communication step ``h``)::

    ctl = Controller(ControllerParams(method=METHODS["Proposed"]))
    out = ctl.step(measurement, reference, h)   # tau_k from inputs at t_k
    out.X, out.M, out.N                          # hold over [t_k, t_k + h]

``measurement`` is ``(x, y, z, theta, psi, u, v, w, q, r)`` and ``reference``
is ``(x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)``, in the order of
:data:`auvctl.params.INPUTS`. The controller imports :mod:`math` only.
"""
from collections import namedtuple
from dataclasses import dataclass, field, asdict
import math

from auvplant.vehicle import drift

from . import dsc, laws, observers
from .kinematic import kinematic_law, reference_angles, tracking_errors
from .params import (CHANNELS, INPUT_NAMES, METHODS, OUTPUT_NAMES, ControllerParams,
                     method_gains, validate_params)

__all__ = ["Controller", "ControllerOutput", "ControllerState"]

BSMC, BDSC_ESO, NTSMC, PROPOSED = (METHODS[m] for m in ("BSMC", "BDSC_ESO", "NTSMC", "Proposed"))
IMPLICIT = 2
PAPER_LITERAL = 2

#: Controller outputs in the order of :data:`auvctl.params.OUTPUTS`.
ControllerOutput = namedtuple("ControllerOutput", OUTPUT_NAMES)


def _triple():
    return field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class ControllerState:
    """Every internal state of the controller, per channel (u, q, r).

    Attributes
    ----------
    k : int
        Number of steps taken (0 before the first ``step``).
    h_prev : float
        Step from ``t_{k-1}`` to ``t_k`` [s].
    v_d_prev : list of float
        Previous virtual command ``v_d,k-1`` (BSMC backward difference).
    v_df : list of float
        DSC filter states ``v_df,k`` of (10)-(12).
    z1, z2 : list of float
        ESO states of (A3): velocity and disturbance estimates.
    nu_hat, D : list of float
        STO states of (21): velocity estimate and ``Delta_hat``.
    pred : list of float
        Implicit STO: prediction ``nu_hat + h (f + tau/M + D)`` made at the
        end of the previous step.
    """

    k: int = 0
    h_prev: float = 0.0
    v_d_prev: list = _triple()
    v_df: list = _triple()
    z1: list = _triple()
    z2: list = _triple()
    nu_hat: list = _triple()
    D: list = _triple()
    pred: list = _triple()

    def to_dict(self):
        """Plain-``dict`` copy (JSON-serialisable, floats exact)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d):
        return cls(**{k: (list(v) if isinstance(v, list) else v) for k, v in d.items()})


class Controller:
    """Stepper for one of the four controllers of the paper.

    Parameters
    ----------
    params : ControllerParams, optional
        All gains, model and options (default: the paper's, Proposed method).

    Raises
    ------
    ValueError
        If a parameter is invalid; the message names each parameter and value.

    Attributes
    ----------
    params : ControllerParams
    state : ControllerState
    """

    def __init__(self, params=None):
        self.params = ControllerParams() if params is None else params
        self.configure()
        self.reset()

    def configure(self):
        """Validate ``params`` and derive the per-channel gains of the selected
        method. Call again after changing a parameter (state is kept)."""
        p = self.params
        problems = validate_params(p)
        if problems:
            raise ValueError("; ".join(problems))
        self._method = p.method
        self._implicit = p.sto_discretization == IMPLICIT
        self._literal_yaw = p.yaw_reference_term == PAPER_LITERAL
        self._vehicle = p.vehicle
        self._mass = (p.m1, p.m4, p.m5)
        self._kin = (p.k_x, p.k_y, p.k_z, p.k_theta, p.k_psi, p.o)
        self._T = (p.T_u, p.T_q, p.T_r)
        self._limits = (p.X_max, p.M_max, p.N_max)
        m = self._method
        self._k1 = method_gains(p, "k1")
        self._k2 = method_gains(p, "k2")
        if m in (NTSMC, PROPOSED):
            self._k_v = method_gains(p, "k_v")
            prefix = "NTSMC" if m == NTSMC else "Proposed"
            self._p, self._q = getattr(p, prefix + "_p"), getattr(p, prefix + "_q")
        if m in (BDSC_ESO, PROPOSED):
            self._lambda1 = method_gains(p, "lambda1")
            self._lambda2 = method_gains(p, "lambda2")

    def reset(self):
        """Return to the state before the first step (k = 0)."""
        self.state = ControllerState()

    # ------------------------------------------------------------------
    def step(self, measurement, reference, h):
        """Compute ``tau_k`` from the inputs at ``t_k``, then advance to ``t_k + h``.

        Parameters
        ----------
        measurement : sequence of 10 float
            ``(x, y, z, theta, psi, u, v, w, q, r)`` [m, rad, m/s, rad/s].
        reference : sequence of 9 float
            ``(x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)``
            [m, m/s, m/s^2].
        h : float
            Communication step [s], > 0.

        Returns
        -------
        ControllerOutput
            ``tau_k`` and the signals of SPEC section 6, held over the step.

        Raises
        ------
        ValueError
            On a non-finite input or step, naming it; the state is unchanged.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"communication step h = {h!r} must be finite and > 0")
        out, work = self._evaluate(measurement, reference)
        self._advance(work, h)
        return out

    def evaluate(self, measurement, reference):
        """``tau_k`` and outputs for the current inputs without changing the
        state (initialization mode, SPEC section 4)."""
        return self._evaluate(measurement, reference)[0]

    # ------------------------------------------------------------------
    def _evaluate(self, measurement, reference):
        for name, value in zip(INPUT_NAMES, (*measurement, *reference)):
            if not math.isfinite(value):
                raise ValueError(f"input {name} = {value!r} is not finite")
        x, y, z, theta, psi, u, v, w, q, r = measurement
        x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r = reference
        st = self.state
        first = st.k == 0
        method = self._method

        # 1. errors (4) and virtual velocities (7)
        v_p, theta_r, psi_r, theta_r_dot, psi_r_dot = reference_angles(
            xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)
        x_e, y_e, z_e, theta_e, psi_e = tracking_errors(
            x, y, z, theta, psi, x_r, y_r, z_r, theta_r, psi_r)
        psi_term = psi_r_dot / math.cos(theta_r) if self._literal_yaw else psi_r_dot
        k_x, k_y, k_z, k_theta, k_psi, o = self._kin
        v_d = kinematic_law(k_x, k_y, k_z, k_theta, k_psi, o, x_e, y_e, z_e, theta_e, psi_e,
                            theta, v_p, theta_r, theta_r_dot, psi_term)
        fu, _, _, fq, fr = drift(self._vehicle, u, v, w, q, r, theta)
        f = (fu, fq, fr)
        nu = (u, q, r)

        tau = [0.0, 0.0, 0.0]
        est = [0.0, 0.0, 0.0]
        v_ref = [0.0, 0.0, 0.0]
        s = [0.0, 0.0, 0.0]
        obs = [None, None, None]
        for i in range(3):
            # 2. observer correction with the new measurement
            if method == PROPOSED:
                if first:
                    obs[i] = (nu[i], 0.0)
                elif self._implicit:
                    obs[i] = observers.sto_correct_implicit(
                        st.pred[i], nu[i], st.D[i], st.h_prev, self._lambda1[i], self._lambda2[i])
                else:
                    obs[i] = (st.nu_hat[i], st.D[i])
                est[i] = obs[i][1]
            elif method == BDSC_ESO:
                obs[i] = (nu[i], 0.0) if first else (st.z1[i], st.z2[i])
                est[i] = obs[i][1]
            # 3. reference velocity and its derivative
            if method == BSMC:
                v_ref[i] = v_d[i]
                v_ref_dot = 0.0 if first else (v_d[i] - st.v_d_prev[i]) / st.h_prev
            else:
                v_ref[i] = v_d[i] if first else st.v_df[i]
                v_ref_dot = dsc.filter_rate(v_d[i], v_ref[i], self._T[i])
            # 4. dynamic-level law and force
            v_e = nu[i] - v_ref[i]
            if method == PROPOSED:
                s[i], a = laws.proposed(v_e, v_ref_dot, self._k_v[i], self._p, self._k1[i],
                                        self._k2[i], self._q, est[i])
            elif method == NTSMC:
                s[i], a = laws.ntsmc(v_e, v_ref_dot, self._k_v[i], self._p, self._k1[i],
                                     self._k2[i], self._q)
            elif method == BDSC_ESO:
                s[i], a = laws.bdsc_eso(v_e, v_ref_dot, self._k1[i], self._k2[i], est[i])
            else:
                s[i], a = laws.bsmc(v_e, v_ref_dot, self._k1[i], self._k2[i])
            t = self._mass[i] * (a - f[i])
            lim = self._limits[i]
            if lim > 0.0:
                t = -lim if t < -lim else (lim if t > lim else t)
            tau[i] = t

        m1, m4, m5 = self._mass
        out = ControllerOutput(
            tau[0], tau[1], tau[2], m1 * est[0], m4 * est[1], m5 * est[2],
            v_d[0], v_d[1], v_d[2], v_ref[0], v_ref[1], v_ref[2],
            x_e, y_e, z_e, theta_e, psi_e, s[0], s[1], s[2])
        for name, value in zip(OUTPUT_NAMES, out):
            if not math.isfinite(value):
                raise ValueError(f"output {name} = {value!r} is not finite "
                                 f"(inputs {dict(zip(INPUT_NAMES, (*measurement, *reference)))})")
        return out, (v_d, v_ref, nu, f, tau, obs)

    def _advance(self, work, h):
        """5. Advance filters and observers to ``t_k + h`` (SPEC section 4)."""
        v_d, v_ref, nu, f, tau, obs = work
        st = self.state
        method = self._method
        mass = self._mass
        for i in range(3):
            if method == BSMC:
                st.v_d_prev[i] = v_d[i]
            else:
                st.v_df[i] = dsc.filter_advance(v_d[i], v_ref[i], self._T[i], h)
            b = tau[i] / mass[i]
            if method == BDSC_ESO:
                st.z1[i], st.z2[i] = observers.eso_advance(
                    obs[i][0], obs[i][1], nu[i], f[i], b, h, self._lambda1[i], self._lambda2[i])
            elif method == PROPOSED:
                nu_hat, D = obs[i]
                if self._implicit:
                    st.nu_hat[i], st.D[i] = nu_hat, D
                    st.pred[i] = observers.sto_predict(nu_hat, f[i], b, D, h)
                else:
                    st.nu_hat[i], st.D[i] = observers.sto_advance_explicit(
                        nu_hat, nu[i], f[i], b, D, h, self._lambda1[i], self._lambda2[i])
        st.h_prev = h
        st.k += 1
