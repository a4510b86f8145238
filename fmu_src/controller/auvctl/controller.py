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

from .params import (CHANNELS, INPUT_NAMES, METHODS, OUTPUT_NAMES, ControllerParams,
                     method_gains, validate_params)

__all__ = ["Controller", "ControllerOutput", "ControllerState"]

BSMC, BDSC_ESO, NTSMC, PROPOSED = (METHODS[m] for m in ("BSMC", "BDSC_ESO", "NTSMC", "Proposed"))
IMPLICIT = 2
PAPER_LITERAL = 2
_CH = (0, 1, 2)
_ZEROS = (0.0, 0.0, 0.0)
_isfinite, _sqrt, _exp, _cos, _sin, _atan2, _remainder, _sum = (
    math.isfinite, math.sqrt, math.exp, math.cos, math.sin, math.atan2, math.remainder, sum)
_PI, _TWO_PI = math.pi, 2.0 * math.pi
_new_output = tuple.__new__

def _check_state(*parts):
    """Refuse a step whose advanced filter/observer state is not finite (the
    state is then left as it was): ``ValueError``."""
    if not _isfinite(_sum(parts[0]) + _sum(_sum(x) for x in parts[1:])):
        raise ValueError("the advanced filter or observer state would not be finite "
                         "(step size or inputs too large); state kept")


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
        # constants of the kernels, computed exactly as in the laws
        self._kin_c = (-p.k_x, p.k_y, p.k_z, -p.k_theta, -p.k_psi, p.o)
        vp = self._vehicle
        self._drift_c = (vp.m1, vp.m2, vp.m3, vp.m4, vp.m5, vp.d1, vp.d4, vp.d5, vp.W_GML,
                         -(vp.m1 - vp.m3), vp.m1 - vp.m2)
        self._neg_k1 = tuple(-k for k in self._k1)
        self._limited = tuple(lim > 0.0 for lim in self._limits)
        if m in (NTSMC, PROPOSED):
            self._one_minus_p = 1.0 - self._p
            self._kvp = tuple(k * self._p for k in self._k_v)
        self._sto = m == PROPOSED
        # plain function, not a bound method: no reference cycle through the instance
        C = Controller
        self._kernel = {BSMC: C._kernel_bsmc, BDSC_ESO: C._kernel_bdsc_eso,
                        NTSMC: C._kernel_terminal, PROPOSED: C._kernel_terminal}[m]
        self._decay_h = self._sto_h = None   # caches keyed by the step size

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
        if not (h > 0.0 and _isfinite(h)):
            raise ValueError(f"communication step h = {h!r} must be finite and > 0")
        return self._kernel(self, measurement, reference, h)

    def evaluate(self, measurement, reference):
        """``tau_k`` and outputs for the current inputs without changing the
        state (initialization mode, SPEC section 4)."""
        return self._kernel(self, measurement, reference, None)

    # ------------------------------------------------------------------
    # The per-method kernels below compose the laws of kinematic.py, dsc.py,
    # observers.py and laws.py following SPEC section 4:
    #   1. errors (4), virtual velocities (7) and model drift f0 of (3);
    #   2. observer correction with the new measurement;
    #   3. reference velocity v_ref and its derivative;
    #   4. dynamic-level law and force tau = M (a - f0), limited;
    #   5. (step only, after the outputs proved finite) advance filters and
    #      observers to t_k + h with tau held.
    # For speed (the FMU calls this every communication step) the
    # laws of kinematic.py, dsc.py, observers.py, laws.py and the drift of
    # auvmodel.vehicle are written out here, operation for operation, with
    # shared sines/cosines and per-h constants computed once. The functions
    # named in the comments are the definitions; tests/test_fastpath.py
    # asserts that every output, state and error message is bit-identical to
    # the plain composition of those functions over many random states.
    # ------------------------------------------------------------------
    def _kinematic_level(self, measurement, reference):
        """Step 1 after checking the inputs: ``(v_d, errors, nu, f)``.

        :func:`~auvctl.kinematic.reference_angles`,
        :func:`~auvctl.kinematic.tracking_errors` (4),
        :func:`~auvctl.kinematic.kinematic_law` (7) and the surge, pitch and
        yaw rows of :func:`auvmodel.vehicle.drift` (3), written out with the
        shared sines and cosines computed once.
        """
        try:
            finite = _isfinite(_sum(measurement) + _sum(reference))
        except TypeError:
            finite = False
        if not finite:  # find and name the offending input (or overflow only)
            for name, value in zip(INPUT_NAMES, (*measurement, *reference)):
                if not _isfinite(value):
                    raise ValueError(f"input {name} = {value!r} is not finite")
        x, y, z, theta, psi, u, v, w, q, r = measurement
        x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r = reference
        # kinematic.reference_angles
        h2 = xd_r * xd_r + yd_r * yd_r
        v2 = h2 + zd_r * zd_r
        hv = _sqrt(h2)
        theta_r = -_atan2(zd_r, hv)
        psi_r = _atan2(yd_r, xd_r)
        if h2 > 0.0:
            psi_r_dot = (xd_r * ydd_r - yd_r * xdd_r) / h2
            h_dot = (xd_r * xdd_r + yd_r * ydd_r) / hv
            theta_r_dot = -(hv * zdd_r - zd_r * h_dot) / v2
        else:
            psi_r_dot = 0.0
            theta_r_dot = 0.0
        v_p = _sqrt(v2)
        # kinematic.tracking_errors, eq. (4)
        dx, dy, dz = x - x_r, y - y_r, z - z_r
        ct, st = _cos(theta), _sin(theta)
        cp, sp = _cos(psi), _sin(psi)
        x_e = cp * ct * dx + sp * ct * dy - st * dz
        y_e = -sp * dx + cp * dy
        z_e = cp * st * dx + sp * st * dy + ct * dz
        theta_e = theta - theta_r
        psi_e = _remainder(psi - psi_r, _TWO_PI)                        # signals.wrap_angle
        if psi_e == -_PI:
            psi_e = _PI
        # kinematic.kinematic_law, eq. (7)
        k_x_neg, k_y, k_z, k_theta_neg, k_psi_neg, o = self._kin_c
        st_r, ct_r = _sin(theta_r), _cos(theta_r)
        psi_term = psi_r_dot / ct_r if self._literal_yaw else psi_r_dot
        c_pe = _cos(psi_e)
        s_te = _sin(theta_e)
        sg_x = 1.0 if x_e > 0.0 else (-1.0 if x_e < 0.0 else 0.0)      # signals.sign
        sg_t = 1.0 if s_te > 0.0 else (-1.0 if s_te < 0.0 else 0.0)
        u_d = (k_x_neg * x_e + v_p * st_r * st
               + v_p * ct_r * ct * c_pe
               - k_y * abs(y_e) * sg_x / (o + abs(x_e)))
        q_d = (k_theta_neg * s_te + theta_r_dot + v_p * z_e * c_pe
               - k_z * abs(z_e) * sg_t / (o + abs(s_te)))
        r_d = (k_psi_neg * _sin(psi_e) + psi_term - v_p * y_e * ct_r) * ct
        # vehicle.drift, eq. (3): surge, pitch and yaw rows
        m1, m2, m3, m4, m5, d1, d4, d5, W_GML, m13_neg, m12 = self._drift_c
        fu = (m2 * v * r - m3 * w * q - d1 * u) / m1
        fq = (m13_neg * u * w - d4 * q - W_GML * st) / m4
        fr = (m12 * u * v - d5 * r) / m5
        return (u_d, q_d, r_d), (x_e, y_e, z_e, theta_e, psi_e), (u, q, r), (fu, fq, fr)

    @staticmethod
    def _output(values, measurement, reference):
        """The :class:`ControllerOutput` of ``values``, checked finite."""
        out = _new_output(ControllerOutput, values)
        if not _isfinite(_sum(out)):  # find and name the offending output (or overflow only)
            for name, value in zip(OUTPUT_NAMES, out):
                if not _isfinite(value):
                    inputs = dict(zip(INPUT_NAMES, (*measurement, *reference)))
                    raise ValueError(f"output {name} = {value!r} is not finite (inputs {inputs})")
        return out

    def _decay(self, h):
        """``exp(-h / T)`` per channel of :func:`auvctl.dsc.filter_advance`, cached per ``h``."""
        if h != self._decay_h:
            T = self._T
            self._decay_exp = (_exp(-h / T[0]), _exp(-h / T[1]), _exp(-h / T[2]))
            self._decay_h = h
        return self._decay_exp

    def _limit(self, i, t):
        """Actuator limit ``|tau_i| <= lim_i`` (only called when ``lim_i > 0``)."""
        lim = self._limits[i]
        return -lim if t < -lim else (lim if t > lim else t)

    def _kernel_bsmc(self, measurement, reference, h):
        """BSMC, eq. (A1): ``v_ref = v_d``, ``v_ref'`` the backward difference of ``v_d``."""
        v_d, errors, nu, f = self._kinematic_level(measurement, reference)
        st = self.state
        first = st.k == 0
        h_prev = st.h_prev
        v_d_prev = st.v_d_prev
        mass, k1n, k2, limited = self._mass, self._neg_k1, self._k2, self._limited
        tau = [0.0, 0.0, 0.0]
        s = [0.0, 0.0, 0.0]
        for i in _CH:
            vd = v_d[i]
            v_ref_dot = 0.0 if first else (vd - v_d_prev[i]) / h_prev
            v_e = nu[i] - vd
            sg = 1.0 if v_e > 0.0 else (-1.0 if v_e < 0.0 else 0.0)     # signals.sign
            a = k1n[i] * v_e - k2[i] * sg + v_ref_dot                   # laws.bsmc
            t = mass[i] * (a - f[i])
            tau[i] = self._limit(i, t) if limited[i] else t
            s[i] = v_e
        m1, m4, m5 = mass
        out = self._output((tau[0], tau[1], tau[2], m1 * 0.0, m4 * 0.0, m5 * 0.0,
                            *v_d, *v_d, *errors, s[0], s[1], s[2]), measurement, reference)
        if h is not None:
            v_d_prev[:] = v_d
            st.h_prev = h
            st.k += 1
        return out

    def _kernel_bdsc_eso(self, measurement, reference, h):
        """BDSC-ESO, eqs. (A2)-(A4): DSC filters (10)-(13) and the ESO (A3)."""
        v_d, errors, nu, f = self._kinematic_level(measurement, reference)
        st = self.state
        first = st.k == 0
        T, mass, k1n, k2, limited = self._T, self._mass, self._neg_k1, self._k2, self._limited
        z1, z2, v_df = st.z1, st.z2, st.v_df
        est = _ZEROS if first else (z2[0], z2[1], z2[2])
        v_ref = v_d if first else (v_df[0], v_df[1], v_df[2])
        tau = [0.0, 0.0, 0.0]
        s = [0.0, 0.0, 0.0]
        for i in _CH:
            vr = v_ref[i]
            v_ref_dot = (v_d[i] - vr) / T[i]                             # dsc.filter_rate
            v_e = nu[i] - vr
            sg = 1.0 if v_e > 0.0 else (-1.0 if v_e < 0.0 else 0.0)     # signals.sign
            a = k1n[i] * v_e - k2[i] * sg + v_ref_dot - est[i]          # laws.bdsc_eso
            t = mass[i] * (a - f[i])
            tau[i] = self._limit(i, t) if limited[i] else t
            s[i] = v_e
        m1, m4, m5 = mass
        out = self._output((tau[0], tau[1], tau[2], m1 * est[0], m4 * est[1], m5 * est[2],
                            *v_d, *v_ref, *errors, s[0], s[1], s[2]), measurement, reference)
        if h is not None:
            decay, l1, l2 = self._decay(h), self._lambda1, self._lambda2
            obs1 = nu if first else (z1[0], z1[1], z1[2])
            new = [0.0] * 9
            for i in _CH:
                vd = v_d[i]
                new[i] = vd + (v_ref[i] - vd) * decay[i]                # dsc.filter_advance
                b = tau[i] / mass[i]
                e = obs1[i] - nu[i]                                     # observers.eso_advance
                new[3 + i] = obs1[i] + h * (f[i] + est[i] + b - l1[i] * e)
                new[6 + i] = est[i] - h * l2[i] * e
            _check_state(new)
            v_df[:], z1[:], z2[:] = new[0:3], new[3:6], new[6:9]
            st.h_prev = h
            st.k += 1
        return out

    def _kernel_terminal(self, measurement, reference, h):
        """NTSMC, eqs. (A5)-(A6), and, with the super-twisting observer (21),
        the Proposed law (33); both with the DSC filters (10)-(13)."""
        v_d, errors, nu, f = self._kinematic_level(measurement, reference)
        st = self.state
        first = st.k == 0
        sto = self._sto
        v_df = st.v_df
        v_ref = v_d if first else (v_df[0], v_df[1], v_df[2])
        if not sto:
            est = _ZEROS
        elif first:
            nu_hat, est = nu, _ZEROS
        elif self._implicit:
            # observers.sto_correct_implicit per channel, h-constants cached
            h_prev = st.h_prev
            if h_prev != self._sto_h:
                l1, l2 = self._lambda1, self._lambda2
                self._sto_c = tuple((h_prev * h_prev * l2[i], h_prev * l2[i], h_prev * l1[i],
                                     (h_prev * l1[i]) * (h_prev * l1[i])) for i in _CH)
                self._sto_h = h_prev
            pred, D_prev, sto_c = st.pred, st.D, self._sto_c
            nu_hat = [0.0, 0.0, 0.0]
            est = [0.0, 0.0, 0.0]
            for i in _CH:
                b, hl2, hl1, hl1sq = sto_c[i]
                nui = nu[i]
                w = pred[i] - nui
                aw = abs(w)
                if aw <= b:
                    nu_hat[i] = nui
                    est[i] = D_prev[i] - hl2 * (w / b)
                else:
                    sg = 1.0 if w > 0.0 else -1.0
                    y = 0.5 * (-hl1 + _sqrt(hl1sq + 4.0 * (aw - b)))
                    nu_hat[i] = nui + sg * y * y
                    est[i] = D_prev[i] - hl2 * sg
        else:
            nu_hat, est = st.nu_hat, st.D
        T, mass, limited = self._T, self._mass, self._limited
        k_v, p, k1n, k2, q = self._k_v, self._p, self._neg_k1, self._k2, self._q
        one_minus_p, kvp = self._one_minus_p, self._kvp
        tau = [0.0, 0.0, 0.0]
        s = [0.0, 0.0, 0.0]
        for i in _CH:
            vr = v_ref[i]
            v_ref_dot = (v_d[i] - vr) / T[i]                             # dsc.filter_rate
            v_e = nu[i] - vr
            ae = abs(v_e)
            sg = 1.0 if v_e > 0.0 else (-1.0 if v_e < 0.0 else 0.0)     # signals.sign
            si = v_e + k_v[i] * (ae ** p) * sg                          # laws.ntsmc
            ss = 1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0)
            num = k1n[i] * si - k2[i] * (abs(si) ** q) * ss             # laws.ntsmc_fraction
            w = ae ** one_minus_p
            a = num * w / (w + kvp[i]) + v_ref_dot
            if sto:
                a = a - est[i]                                          # laws.proposed
            t = mass[i] * (a - f[i])
            tau[i] = self._limit(i, t) if limited[i] else t
            s[i] = si
        m1, m4, m5 = mass
        out = self._output((tau[0], tau[1], tau[2], m1 * est[0], m4 * est[1], m5 * est[2],
                            *v_d, *v_ref, *errors, s[0], s[1], s[2]), measurement, reference)
        if h is not None:
            decay = self._decay(h)
            new_vdf = [v_d[i] + (v_ref[i] - v_d[i]) * decay[i] for i in _CH]   # dsc.filter_advance
            if not sto:
                _check_state(new_vdf)
            if sto:
                b0, b1, b2 = tau[0] / mass[0], tau[1] / mass[1], tau[2] / mass[2]
                f0, f1, f2 = f
                if self._implicit:                                      # observers.sto_predict
                    pred = (nu_hat[0] + h * (f0 + b0 + est[0]),
                            nu_hat[1] + h * (f1 + b1 + est[1]),
                            nu_hat[2] + h * (f2 + b2 + est[2]))
                    _check_state(new_vdf, nu_hat, est, pred)
                    st.nu_hat[:] = nu_hat
                    st.D[:] = est
                    st.pred[:] = pred
                else:                                           # observers.sto_advance_explicit
                    l1, l2 = self._lambda1, self._lambda2
                    e0, e1, e2 = nu_hat[0] - nu[0], nu_hat[1] - nu[1], nu_hat[2] - nu[2]
                    s0 = 1.0 if e0 > 0.0 else (-1.0 if e0 < 0.0 else 0.0)
                    s1 = 1.0 if e1 > 0.0 else (-1.0 if e1 < 0.0 else 0.0)
                    s2 = 1.0 if e2 > 0.0 else (-1.0 if e2 < 0.0 else 0.0)
                    D0, D1, D2 = est
                    new_nu_hat = (
                        nu_hat[0] + h * (f0 + b0 + D0 - l1[0] * _sqrt(abs(e0)) * s0),
                        nu_hat[1] + h * (f1 + b1 + D1 - l1[1] * _sqrt(abs(e1)) * s1),
                        nu_hat[2] + h * (f2 + b2 + D2 - l1[2] * _sqrt(abs(e2)) * s2))
                    new_D = (D0 - h * l2[0] * s0, D1 - h * l2[1] * s1, D2 - h * l2[2] * s2)
                    _check_state(new_vdf, new_nu_hat, new_D)
                    st.nu_hat[:] = new_nu_hat
                    st.D[:] = new_D
            v_df[:] = new_vdf
            st.h_prev = h
            st.k += 1
        return out
