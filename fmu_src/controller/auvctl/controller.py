"""Sampled-data trajectory-tracking controller: the four methods of the paper
composed per ``method``, stepped with the semantics of SPEC section 4.

The laws live in :mod:`auvctl.kinematic` (4), (7), :mod:`auvctl.dsc`
(10)-(13), :mod:`auvctl.observers` (21), (A3), :mod:`auvctl.laws` (A1), (A4),
(31)-(33), and the model drift ``f0`` of (3) in :mod:`auvmodel.vehicle`. Each
works on the three channels (u, q, r) at once and takes constants computed
once by :meth:`Controller.configure` (or once per step size). The steppers
here only compose them, one call per law and step, in the order of SPEC
section 4, steps 1-5.

Typical use (one communication step ``h``)::

    ctl = Controller(ControllerParams(method=METHODS["Proposed"]))
    out = ctl.step(measurement, reference, h)   # tau_k from inputs at t_k
    out.X, out.M, out.N                          # hold over [t_k, t_k + h]

``measurement`` is ``(x, y, z, theta, psi, u, v, w, q, r)`` and ``reference``
is ``(x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)``, in the order of
:data:`auvctl.params.INPUTS`. Standard library only (:mod:`math`).
"""
from collections import namedtuple
from dataclasses import dataclass, field, asdict
import math

from auvmodel.vehicle import coefficients, drift
from .dsc import filter_advance, filter_decay, filter_rate
from .kinematic import (current_estimate_advance, current_flow_angles,
                        feasible_rate_bounds, flow_angles, kinematic_law, kinematic_law_bounded,
                        path_rate_bounds, reference_angles, steady_flow_angles)
from .navigation import (correct, delay_steps, disturbance_update, euler, low_pass,
                         observer_gains, predict)
from .laws import (anti_windup_advance, anti_windup_constants, anti_windup_inputs,
                   backward_difference, bdsc_eso, ntsmc, saturate)
from .observers import (eso_advance, sto_advance_explicit, sto_correct_implicit,
                        sto_implicit_constants, sto_predict)
from .params import (INPUT_NAMES, METHODS, OUTPUT_NAMES, ControllerParams, method_gains,
                     validate_params)

__all__ = ["Controller", "ControllerOutput", "ControllerState"]

BSMC, BDSC_ESO, NTSMC, PROPOSED = (METHODS[m] for m in ("BSMC", "BDSC_ESO", "NTSMC", "Proposed"))
IMPLICIT = 2
PAPER_LITERAL = 2
COMPENSATED = 2      # kinematic_law
ANTI_WINDUP = 2      # saturation_handling
APPLIED = 2          # observer_force
PATH_RATE = 2        # rate_bound
CURRENT = 2          # flow_estimate
OBSERVER = 2         # measurement_filter
_ZEROS = (0.0, 0.0, 0.0)
_isfinite, _sin, _cos, _sum, _exp = math.isfinite, math.sin, math.cos, sum, math.exp
_new_output = tuple.__new__


def _check_inputs(measurement, reference, applied=_ZEROS):
    """Refuse non-finite inputs, naming the first one: ``ValueError``."""
    try:
        finite = _isfinite(_sum(measurement) + _sum(reference) + _sum(applied))
    except TypeError:
        finite = False
    if not finite:  # find and name the offending input (or overflow only)
        for name, value in zip(INPUT_NAMES, (*measurement, *reference, *applied)):
            if not _isfinite(value):
                raise ValueError(f"input {name} = {value!r} is not finite")


def _checked(out, measurement, reference):
    """Refuse a step whose output is not finite, naming the first such output and
    listing the inputs: ``ValueError``; otherwise return ``out``."""
    for name, value in zip(OUTPUT_NAMES, out):
        if not _isfinite(value):
            inputs = dict(zip(INPUT_NAMES, (*measurement, *reference)))
            raise ValueError(f"output {name} = {value!r} is not finite (inputs {inputs})")
    return out   # only an overflow of the sum: every output is finite


def _refuse_state():
    """A step whose advanced filter/observer state is not finite is refused (the
    state is then left as it was): ``ValueError``."""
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
        end of the previous step (``observer_force = 1``).
    flow_f : list of float
        Low-pass filtered corrections ``beta - beta_ss``, ``alpha - alpha_ss`` of the
        flow angles (``kinematic_law = 2``) [rad].
    xi : list of float
        Anti-windup auxiliary state of :func:`auvctl.laws.anti_windup_advance`
        (``saturation_handling = 2``) [m/s, rad/s].
    nu_prev, f_prev : list of float
        ``nu_{k-1}`` and ``f0_{k-1}`` (``observer_force = 2``: the observers
        advance over ``[t_{k-1}, t_k]`` at step k, with the applied force).
    c_hat : list of float
        Earth-frame current estimate (``kinematic_law = 2``, ``flow_estimate = 2``)
        [m/s], 0 at k = 0.
    vw_r : list of float
        Its prediction of the sway and heave through the water [m/s].
    x_hat : list of float
        ``measurement_filter = 2``: the observer's estimate of the measured (delayed)
        state, 10 values (empty before the first step) [m, rad, m/s, rad/s].
    forces : list of list of float
        ``measurement_filter = 2``: the forces that acted over the last ``D + 1`` steps,
        oldest first (``D`` = ``meas_delay / h``) [N, N.m].
    D_f : list of float
        ``measurement_filter = 2``: the low-passed disturbance estimate fed forward.
    tau_prev : list of float
        ``measurement_filter = 2``: the last command ``tau_{k-1}`` (the force of the
        last step with ``observer_force = 1``) [N, N.m].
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
    xi: list = _triple()
    flow_f: list = field(default_factory=lambda: [0.0, 0.0])
    nu_prev: list = _triple()
    f_prev: list = _triple()
    c_hat: list = _triple()
    vw_r: list = field(default_factory=lambda: [0.0, 0.0])
    x_hat: list = field(default_factory=list)
    forces: list = field(default_factory=list)
    D_f: list = _triple()
    tau_prev: list = _triple()

    def to_dict(self):
        """Plain-``dict`` copy (JSON-serialisable, floats exact)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d):
        return cls(**{k: ([list(a) if isinstance(a, list) else a for a in v]
                          if isinstance(v, list) else v) for k, v in d.items()})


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
    rate_caps : list of tuple
        ``kinematic_law = 2``: the rate bounds that capped a rate the reference path
        itself asks for, once per channel and run (since :meth:`reset`), as
        ``(channel, asked, allowed, bound)``: ``"q_d"`` or ``"r_d"``, the path's rate
        and the bound [rad/s], and what set the bound (see :meth:`_check_path_rates`).
        The caller takes the entries (and clears the list); always empty with
        ``kinematic_law = 1``.
    """

    def __init__(self, params=None):
        self.params = ControllerParams() if params is None else params
        self.configure()
        self.reset()

    def configure(self):
        """Validate ``params`` and derive the constants of the laws for the
        selected method. Call again after changing a parameter (state is kept)."""
        p = self.params
        problems = validate_params(p)
        if problems:
            raise ValueError("; ".join(problems))
        m = self._method = p.method
        self._implicit = p.sto_discretization == IMPLICIT
        self._literal_yaw = p.yaw_reference_term == PAPER_LITERAL
        self._kin = (p.k_x, p.k_y, p.k_z, p.k_theta, p.k_psi, p.o)
        self._vehicle = coefficients(p.vehicle)
        self._M = (p.m1, p.m4, p.m5)
        self._T = (p.T_u, p.T_q, p.T_r)
        self._limits = (p.X_max, p.M_max, p.N_max)
        self._limited = any(lim > 0.0 for lim in self._limits)
        self._bounded = p.kinematic_law == COMPENSATED
        self._bounds = (p.u_d_max, p.du_max, p.q_d_max, p.r_d_max, p.Delta_los, p.L_los)
        self._m1_d = (p.m1 / p.d2 if p.d2 > 0.0 else 0.0, p.m1 / p.d3 if p.d3 > 0.0 else 0.0)
        self._c_q = (p.d4, abs(p.m3 - p.m1) * self._m1_d[1])
        self._c_r = (p.d5, abs(p.m2 - p.m1) * self._m1_d[0])
        self._rate_margin = p.rate_margin
        self._rate_path = p.rate_bound == PATH_RATE
        self._current = p.flow_estimate == CURRENT
        # the measurement filter's model takes the current estimate (flow_estimate = 2)
        self._nav_current = self._current and self._bounded
        self._T_current = p.T_current
        self._V_c_max = p.V_c_max
        self._anti_windup = p.saturation_handling == ANTI_WINDUP and self._limited
        self._k_xi = p.k_xi
        self._T_flow = p.T_flow
        self._applied = p.observer_force == APPLIED
        self._filtered = p.measurement_filter == OBSERVER
        self._L_nav = (p.L_position, p.L_attitude, p.L_velocity, p.L_rate)
        self._T_Delta = p.T_Delta
        self._meas_delay = p.meas_delay
        self._k1 = method_gains(p, "k1")
        self._k2 = method_gains(p, "k2")
        if m in (NTSMC, PROPOSED):
            self._k_v = method_gains(p, "k_v")
            prefix = "NTSMC" if m == NTSMC else "Proposed"
            self._p, self._q = getattr(p, prefix + "_p"), getattr(p, prefix + "_q")
            self._phi = p.phi_layer
        self._terminal = m in (NTSMC, PROPOSED)     # the law of step 4: ntsmc, else bdsc_eso
        if m in (BDSC_ESO, PROPOSED):
            self._lambda1 = method_gains(p, "lambda1")
            self._lambda2 = method_gains(p, "lambda2")
        # plain function, not a bound method: no reference cycle through the instance
        C = Controller
        self._kernel = {BSMC: C._step_bsmc, BDSC_ESO: C._step_bdsc_eso,
                        NTSMC: C._step_ntsmc, PROPOSED: C._step_proposed}[m]
        # constants cached per step size
        self._decay_h = self._sto_h = self._aw_h = self._flow_h = self._cur_h = None
        self._nav_h = None

    def reset(self):
        """Return to the state before the first step (k = 0)."""
        self.state = ControllerState()
        self.rate_caps = []
        self._capped = ()            # channels reported in rate_caps since the reset

    # ------------------------------------------------------------------
    def step(self, measurement, reference, h, applied=_ZEROS):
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
        applied : sequence of 3 float, optional
            ``(X_applied, M_applied, N_applied)`` [N, N.m, N.m]: the force the plant
            applied over ``[t_{k-1}, t_k]``, read by the observers with
            ``observer_force = 2`` (ignored at k = 0 and with ``observer_force = 1``).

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
        try:
            finite = _isfinite(_sum(measurement) + _sum(reference) + _sum(applied))
        except TypeError:
            finite = False
        if not finite:
            _check_inputs(measurement, reference, applied)
        return self._kernel(self, measurement, reference, applied, h)

    def evaluate(self, measurement, reference, applied=_ZEROS):
        """``tau_k`` and outputs for the current inputs without changing the
        state (initialization mode, SPEC section 4)."""
        _check_inputs(measurement, reference, applied)
        return self._kernel(self, measurement, reference, applied, None)

    # ------------------------------------------------------------------
    # One stepper per method, each the composition of SPEC section 4:
    #   1. errors (4), virtual velocities (7) and model drift f0 of (3);
    #   2. observer correction with the new measurement;
    #   3. reference velocity v_ref and its derivative;
    #   4. dynamic-level law and force tau = M (a - f0), limited (one for all: _force);
    #   5. (step only, after the outputs proved finite) advance filters and
    #      observers to t_k + h with tau held.
    # ``h is None`` is evaluate(): steps 1-4 only. The inputs are checked finite before.
    # ------------------------------------------------------------------
    def _decay(self, h):
        """:func:`~auvctl.dsc.filter_decay` of ``h``, cached per step size."""
        if h != self._decay_h:
            self._decay_exp = filter_decay(self._T, h)
            self._decay_h = h
        return self._decay_exp

    def _kinematic_bounded(self, measurement, reference, h, raw):
        """:func:`~auvctl.kinematic.kinematic_law_bounded` with the flow-angle estimates
        ``beta_ss + flow_f[0]``, ``alpha_ss + flow_f[1]``: the steady angles of the
        reference (:func:`~auvctl.kinematic.steady_flow_angles`) plus the measured
        deviations from them (:func:`~auvctl.kinematic.flow_angles`) low-pass filtered
        with ``T_flow`` (exact ZOH, the measured deviation held over the step; at k = 0
        the filter starts at the measured deviation); and, with actuator limits, the
        rate bounds of :func:`~auvctl.kinematic.feasible_rate_bounds`. The filter's
        new value is committed with the step (``self._flow_next``). With
        ``flow_estimate = 2`` the current estimate is advanced on ``raw``, the measurement
        itself (with ``measurement_filter = 2`` ``measurement`` is the filter's estimate,
        whose model takes the current estimate: fed back, the filter would pull the sway
        and heave the estimator reads towards its own model's)."""
        st = self.state
        ref_angles = reference_angles(*reference[3:])
        _, theta_r, _, theta_r_dot, psi_r_dot = ref_angles
        beta_ss, alpha_ss = steady_flow_angles(self._m1_d[0], self._m1_d[1], theta_r,
                                               theta_r_dot, psi_r_dot)
        ff_rates = None
        if self._current:   # the path through the water: its rates and steady angles
            cx, cy, cz = st.c_hat
            xd, yd, zd, xdd, ydd, zdd = reference[3:]
            _, theta_w, _, theta_r_dot, psi_r_dot = reference_angles(xd - cx, yd - cy, zd - cz,
                                                                     xdd, ydd, zdd)
            ff_rates = (theta_r_dot, psi_r_dot)
            beta_ss, alpha_ss = steady_flow_angles(self._m1_d[0], self._m1_d[1], theta_w,
                                                   theta_r_dot, psi_r_dot)
            theta_r = theta_w
            angles = current_flow_angles(st.c_hat, measurement[3], measurement[4], measurement[5],
                                         beta_ss, alpha_ss)
        else:
            beta, alpha = flow_angles(measurement)
            db, da = beta - beta_ss, alpha - alpha_ss
            fb, fa = (db, da) if st.k == 0 else st.flow_f
            angles = (beta_ss + fb, alpha_ss + fa)
        b = self._bounds
        if self._limited:
            if self._rate_path:
                r_path = psi_r_dot if self._literal_yaw else psi_r_dot * _cos(theta_r)
                q_max, r_max, _, _ = path_rate_bounds(self._c_q, self._c_r, self._limits,
                                                      self._rate_margin, measurement[5], b[2],
                                                      b[3], theta_r_dot, r_path)
            else:
                q_max, r_max = feasible_rate_bounds(self._c_q, self._c_r, self._limits,
                                                    self._rate_margin, measurement[5], b[2], b[3])
            b = (b[0], b[1], q_max, r_max, b[4], b[5])
        out = kinematic_law_bounded(self._kin, b, self._literal_yaw, measurement, reference,
                                    angles, ref_angles, ff_rates)
        if h is not None and len(self._capped) < 2:
            self._check_path_rates((0.0, theta_r, 0.0, theta_r_dot, psi_r_dot), b[2], b[3],
                                   measurement[5])
        if h is not None:
            if self._current:
                self._c_next = self._current_next(raw, h)
            else:
                if h != self._flow_h:
                    self._flow_decay = _exp(-h / self._T_flow)
                    self._flow_h = h
                e = self._flow_decay
                self._flow_next = (db + (fb - db) * e, da + (fa - da) * e)
        return out

    def _current_next(self, measurement, h):
        """The current observer at ``t_k + h``
        (:func:`~auvctl.kinematic.current_estimate_advance`), refused if not finite; at
        k = 0 the prediction of sway and heave through the water starts at the measured
        ones (no current assumed)."""
        st = self.state
        if h != self._cur_h:
            p = self.params
            self._cur_c = ((_exp(-h * p.d2 / p.m2), _exp(-h * p.d3 / p.m3)),
                           1.0 - _exp(-h / self._T_current))
            self._cur_h = h
        vw_r = (measurement[6], measurement[7]) if st.k == 0 else st.vw_r
        c, vw = current_estimate_advance(st.c_hat, vw_r, measurement, self._m1_d,
                                         self._cur_c[0], self._cur_c[1], self._V_c_max)
        if not _isfinite(_sum(c) + _sum(vw)):
            _refuse_state()
        return c, vw

    def _check_path_rates(self, ref_angles, q_max, r_max, u):
        """Record in :attr:`rate_caps` (once per channel) a rate bound that caps the
        rate the reference path itself needs: the feed-forward of ``q_d`` and ``r_d`` in
        :func:`~auvctl.kinematic.kinematic_law_bounded` at zero error, ``theta_r'`` and
        ``psi_r_term cos(theta_r)`` (``psi_r'`` with the literal reading of (7),
        ``psi_r' cos(theta_r)`` otherwise, the body yaw rate of the path by (2)), above
        the bound ``q_max`` / ``r_max`` [rad/s] of this step. The bound is the
        parameter ``q_d_max`` / ``r_d_max`` or, where smaller, the actuator's of
        :func:`~auvctl.kinematic.feasible_rate_bounds` at the surge ``u`` [m/s]; with
        ``rate_bound = 2`` (:func:`~auvctl.kinematic.path_rate_bounds`) the bound caps the
        path's rate only where its steady moment does not fit the whole limit, and the
        entry says so."""
        _, theta_r, _, theta_r_dot, psi_r_dot = ref_angles
        r_path = psi_r_dot if self._literal_yaw else psi_r_dot * _cos(theta_r)
        p = self.params
        for channel, asked, allowed, fixed, limit in (
                ("q_d", theta_r_dot, q_max, p.q_d_max, "M_max / (d4 + |m3 - m1| m1 u^2/d3)"),
                ("r_d", r_path, r_max, p.r_d_max, "N_max / (d5 + |m2 - m1| m1 u^2/d2)")):
            if abs(asked) > allowed and channel not in self._capped:
                self._capped += (channel,)
                if allowed == fixed:
                    bound = f"{channel}_max = {fixed:g} rad/s"
                elif self._rate_path:   # rate_bound = 2 caps only what the whole limit cannot hold
                    bound = (f"the actuator's {limit} at u = {u:.3g} m/s: the steady moment of "
                             f"the path's rate does not fit the limit (rate_bound = 2)")
                else:
                    bound = f"the actuator's rate_margin {limit} at u = {u:.3g} m/s"
                self.rate_caps.append((channel, asked, allowed, bound))

    def _navigate(self, measurement, applied, h):
        """``measurement_filter = 2``: the estimate the laws use in place of the
        measurement (SPEC 6.1). The measurement of step k is that of ``t_{k-D}``
        (``D = meas_delay / h``); the force buffer holds the forces of the last ``D + 1``
        steps, the newest that of ``[t_{k-1}, t_k]``: the input ``applied`` with
        ``observer_force = 2``, else the last command ``tau_{k-1}``. Then
        :func:`~auvctl.navigation.observer_step` (with the force of
        ``[t_{k-D-1}, t_{k-D}]``, the oldest) corrects the estimate of the delayed state,
        and :func:`~auvctl.navigation.predict` carries it over the ``D`` newer forces to
        ``t_k``, both with the low-passed disturbance estimate ``D_f`` of the last step and,
        with ``flow_estimate = 2``, the current estimate ``c_hat`` of this step (the model's
        sway and heave in the relative-velocity form, :func:`~auvctl.navigation.model_rates`).
        At k = 0 the estimate is the measurement (no prediction: the earlier forces are
        unknown), so ``evaluate`` and the first ``step`` agree. The new observer state is
        committed with the step (``self._nav_next``); ``self._nav_force`` is the force of
        ``[t_{k-D-1}, t_{k-D}]``, which the super-twisting observer integrates."""
        st = self.state
        if st.k == 0:
            D = 0 if h is None else delay_steps(self._meas_delay, h)
            self._nav_next = (list(measurement), [[0.0, 0.0, 0.0] for _ in range(D + 1)])
            self._nav_force = self._nav_D_f = _ZEROS
            return tuple(measurement)
        h_prev = st.h_prev
        if h_prev != self._nav_h:
            self._nav_gains = observer_gains(*self._L_nav, h_prev)
            self._nav_D = delay_steps(self._meas_delay, h_prev)
            self._nav_h = h_prev
        last = list(applied) if self._applied else list(st.tau_prev)
        forces = st.forces[1:] + [last] if len(st.forces) == self._nav_D + 1 else (
            ([[0.0, 0.0, 0.0]] * (self._nav_D + 1) + st.forces + [last])[-(self._nav_D + 1):])
        c_hat = st.c_hat if self._nav_current else None
        x_pred = euler(self._vehicle, st.x_hat, forces[0], st.D_f, h_prev, c_hat)
        x_hat = correct(x_pred, measurement, self._nav_gains)
        est = predict(self._vehicle, x_hat, forces[1:], st.D_f, h_prev, c_hat)
        if not _isfinite(_sum(est)):
            _refuse_state()
        self._nav_next = (list(x_hat), forces)
        if self._method != PROPOSED:   # the filter's own linear disturbance estimate
            self._nav_D_f = low_pass(st.D_f, disturbance_update(st.D_f, x_pred, x_hat, h_prev),
                                     _exp(-h_prev / self._T_Delta))
        self._nav_force = tuple(forces[0])
        return est

    def _kinematics(self, measurement, reference, h, applied=_ZEROS):
        """Step 1: the virtual velocities ``v_d`` and errors (4) of the selected kinematic
        law, the measured ``nu = (u, q, r)`` and the model drift ``f0`` of (3); with
        ``measurement_filter = 2`` all of them of the estimate of :meth:`_navigate`."""
        raw = measurement
        if self._filtered:
            measurement = self._navigate(measurement, applied, h)
        if self._bounded:
            v_d, errors = self._kinematic_bounded(measurement, reference, h, raw)
        else:
            v_d, errors = kinematic_law(self._kin, self._literal_yaw, measurement, reference)
        _, _, _, theta, _, u, v, w, q, r = measurement
        return v_d, errors, (u, q, r), drift(self._vehicle, u, v, w, q, r, _sin(theta))

    def _commit(self, h, tau=None, D_f=None):
        """The end of step 5, shared by every method once its own states are written:
        the anti-windup state ``xi`` (``self._xi_new`` of :meth:`_force`), the flow-angle
        filter or the current estimate, the measurement filter (its estimate, force buffer,
        the command ``tau`` and the low-passed disturbance estimate ``D_f``, None: the
        filter's own), ``h_prev`` and the step counter."""
        st = self.state
        if self._anti_windup:
            st.xi[:] = self._xi_new
        if self._bounded:
            if self._current:
                st.c_hat[:], st.vw_r[:] = self._c_next
            else:
                st.flow_f[:] = self._flow_next
        if self._filtered:
            st.x_hat, st.forces = self._nav_next
            st.tau_prev[:] = tau
            st.D_f[:] = self._nav_D_f if D_f is None else D_f
        st.h_prev = h
        st.k += 1

    def _xi_next(self, tau_l, tau, h):
        """Anti-windup state at ``t_k + h`` (:func:`~auvctl.laws.anti_windup_advance`),
        refused if not finite (before any state is written)."""
        if h != self._aw_h:
            self._aw_c = anti_windup_constants(self._k_xi, h)
            self._aw_h = h
        xi = anti_windup_advance(self.state.xi, tau_l, tau, self._M, self._aw_c)
        if not _isfinite(_sum(xi)):
            _refuse_state()
        return xi

    def _force(self, measurement, reference, h, v_d, errors, nu, f, v_ref, v_ref_dot, D):
        """Step 4, the same for every method: the dynamic-level law of the method
        (:func:`~auvctl.laws.bdsc_eso` for (A1) and (A4), :func:`~auvctl.laws.ntsmc` for
        (A5)-(A6) and (33)) on ``nu``, ``f0`` (or, with anti-windup, on
        :func:`~auvctl.laws.anti_windup_inputs`) with the estimate ``D`` (``z2`` or
        ``Delta_hat``; None without an observer), the force limited by
        :func:`~auvctl.laws.saturate` where a limit is set, and the outputs of SPEC
        section 6 (``tau_d_hat = M D``, 0 without an observer), refused if not finite.
        With anti-windup and ``h`` (a step, not :meth:`evaluate`) it also computes the
        auxiliary state at ``t_k + h`` (:meth:`_xi_next`, committed by :meth:`_commit`).

        One method instead of four copies costs a call per step (0.1-0.25 us measured
        here); the per-channel laws pay for it (benchmarks/PERF.md, "BSMC and BDSC-ESO
        written once").

        Returns
        -------
        out, tau
            The outputs and the applied (limited) force.
        """
        if self._anti_windup:
            nu, f = anti_windup_inputs(nu, f, self.state.xi, self._k_xi)
        if self._terminal:
            s, tau_l = ntsmc(nu, v_ref, v_ref_dot, f, D, self._k_v, self._p, self._k1, self._k2,
                             self._q, self._M, self._phi)
        else:
            s, tau_l = bdsc_eso(nu, v_ref, v_ref_dot, f, D, self._k1, self._k2, self._M)
        tau = saturate(tau_l, self._limits) if self._limited else tau_l
        if D is None:
            out = _new_output(ControllerOutput, (*tau, 0.0, 0.0, 0.0, *v_d, *v_ref, *errors, *s))
        else:
            M = self._M
            out = _new_output(ControllerOutput, (*tau, M[0] * D[0], M[1] * D[1], M[2] * D[2],
                                                     *v_d, *v_ref, *errors, *s))
        if not _isfinite(_sum(out)):
            out = _checked(out, measurement, reference)
        if self._anti_windup and h is not None:
            self._xi_new = self._xi_next(tau_l, tau, h)
        return out, tau

    def _step_bsmc(self, measurement, reference, applied, h):
        """BSMC, eq. (A1): ``v_ref = v_d``, ``v_ref'`` the backward difference of ``v_d``."""
        st = self.state
        # 1. errors (4), virtual velocities (7), model drift f0 of (3)
        v_d, errors, nu, f = self._kinematics(measurement, reference, h, applied)
        # 3. reference velocity v_d and its backward difference (no step 2)
        v_d_dot = backward_difference(v_d, None if st.k == 0 else st.v_d_prev, st.h_prev)
        # 4. law (A1) and force
        out, tau = self._force(measurement, reference, h, v_d, errors, nu, f, v_d, v_d_dot, None)
        # 5. advance
        if h is not None:
            st.v_d_prev[:] = v_d
            self._commit(h, tau)
        return out

    def _step_bdsc_eso(self, measurement, reference, applied, h):
        """BDSC-ESO, eqs. (A2)-(A4): DSC filters (10)-(13) and the ESO (A3)."""
        st, M = self.state, self._M
        first = st.k == 0
        # 1. errors (4), virtual velocities (7), model drift f0 of (3)
        v_d, errors, nu, f = self._kinematics(measurement, reference, h, applied)
        # 2. observer: the ESO corrects in step 5 (at k = 0: z1 = nu, z2 = 0); with the
        #    applied force, it advances here over [t_{k-1}, t_k] instead
        if first:
            z1, z2 = nu, _ZEROS
        elif self._applied:
            z1, z2 = eso_advance(st.z1, st.z2, st.nu_prev, st.f_prev, applied, M, st.h_prev,
                                 self._lambda1, self._lambda2)
        else:
            z1, z2 = st.z1, st.z2   # read before step 5 writes them: no copy
        # 3. reference velocity: DSC filter state (at k = 0: v_df = v_d)
        v_ref = v_d if first else st.v_df   # read before step 5 writes it: no copy
        v_ref_dot = filter_rate(v_d, v_ref, self._T)
        # 4. law (A4) and force
        out, tau = self._force(measurement, reference, h, v_d, errors, nu, f, v_ref, v_ref_dot, z2)
        # 5. advance
        if h is not None:
            v_df = filter_advance(v_d, v_ref, self._decay(h))
            if self._applied:   # keep z_k, nu_k, f_k: step k+1 advances with the applied force
                st.nu_prev[:], st.f_prev[:] = nu, f
            else:
                z1, z2 = eso_advance(z1, z2, nu, f, tau, M, h, self._lambda1, self._lambda2)
            if not _isfinite(_sum(z2, _sum(z1, _sum(v_df)))):
                _refuse_state()
            st.v_df[:], st.z1[:], st.z2[:] = v_df, z1, z2
            self._commit(h, tau)
        return out

    def _step_ntsmc(self, measurement, reference, applied, h):
        """NTSMC, eqs. (A5)-(A6): DSC filters (10)-(13), no observer."""
        st = self.state
        # 1. errors (4), virtual velocities (7), model drift f0 of (3)
        v_d, errors, nu, f = self._kinematics(measurement, reference, h, applied)
        # 3. reference velocity: DSC filter state (at k = 0: v_df = v_d); no step 2
        v_ref = v_d if st.k == 0 else st.v_df   # read before step 5 writes it: no copy
        v_ref_dot = filter_rate(v_d, v_ref, self._T)
        # 4. law (A5)-(A6) and force
        out, tau = self._force(measurement, reference, h, v_d, errors, nu, f, v_ref, v_ref_dot, None)
        # 5. advance
        if h is not None:
            v_df = filter_advance(v_d, v_ref, self._decay(h))
            if not _isfinite(_sum(v_df)):
                _refuse_state()
            st.v_df[:] = v_df
            self._commit(h, tau)
        return out

    def _step_proposed(self, measurement, reference, applied, h):
        """Proposed, eq. (33): NTSMC (31)-(32), DSC filters (10)-(13) and the
        super-twisting observer (21). With ``measurement_filter = 2`` the observer reads
        the filtered estimate of ``t_{k-D}`` (not the prediction) and the force of the
        step before it; the law takes the prediction of :meth:`_navigate` and the
        low-passed estimate ``D_f``."""
        st, M = self.state, self._M
        first = st.k == 0
        # 1. errors (4), virtual velocities (7), model drift f0 of (3)
        v_d, errors, nu, f = self._kinematics(measurement, reference, h, applied)
        filtered = self._filtered
        if filtered:   # the observer's velocity and drift: of the estimate of t_{k-D}
            x_hat = self._nav_next[0]
            nu_o = (x_hat[5], x_hat[8], x_hat[9])
            f_o = drift(self._vehicle, *x_hat[5:10], _sin(x_hat[3]))
            force_o = self._nav_force
        else:
            nu_o, f_o, force_o = nu, f, applied
        by_force = self._applied or filtered
        # 2. observer correction (at k = 0: nu_hat = nu, D = 0)
        if first:
            nu_hat, D = nu_o, _ZEROS
        elif self._implicit:
            if st.h_prev != self._sto_h:
                self._sto_c = sto_implicit_constants(st.h_prev, self._lambda1, self._lambda2)
                self._sto_h = st.h_prev
            # the prediction over [t_{k-1}, t_k]: made at the end of step k-1 with tau_{k-1},
            # or here with the force the plant applied over that interval
            pred = (sto_predict(st.nu_hat, st.f_prev, force_o, M, st.D, st.h_prev)
                    if by_force else st.pred)
            nu_hat, D = sto_correct_implicit(pred, nu_o, st.D, self._sto_c)
        elif by_force:   # explicit, advanced here over [t_{k-1}, t_k] with the applied force
            nu_hat, D = sto_advance_explicit(st.nu_hat, st.nu_prev, st.f_prev, force_o, M, st.D,
                                             st.h_prev, self._lambda1, self._lambda2)
        else:   # explicit: corrected in step 5
            nu_hat, D = tuple(st.nu_hat), tuple(st.D)
        if filtered:   # the estimate fed forward: low-passed with T_Delta (0 at k = 0)
            D_f = _ZEROS if first else low_pass(st.D_f, D, _exp(-st.h_prev / self._T_Delta))
        else:
            D_f = D
        # 3. reference velocity: DSC filter state (at k = 0: v_df = v_d)
        v_ref = v_d if first else st.v_df   # read before step 5 writes it: no copy
        v_ref_dot = filter_rate(v_d, v_ref, self._T)
        # 4. law (33) and force, with the estimate fed forward
        out, tau = self._force(measurement, reference, h, v_d, errors, nu, f, v_ref, v_ref_dot, D_f)
        # 5. advance
        if h is not None:
            v_df = filter_advance(v_d, v_ref, self._decay(h))
            if by_force:   # keep nu_hat_k, D_k, nu_k, f_k: step k+1 advances them
                if not _isfinite(_sum(v_df) + (_sum(nu_hat) + _sum(D))):
                    _refuse_state()
                st.nu_prev[:], st.f_prev[:] = nu_o, f_o
            elif self._implicit:   # keep the corrected estimates and predict for step 2
                pred = sto_predict(nu_hat, f, tau, M, D, h)
                if not _isfinite(_sum(v_df) + (_sum(nu_hat) + _sum(D) + _sum(pred))):
                    _refuse_state()
                st.pred[:] = pred
            else:
                nu_hat, D = sto_advance_explicit(nu_hat, nu, f, tau, M, D, h,
                                                 self._lambda1, self._lambda2)
                if not _isfinite(_sum(v_df) + (_sum(nu_hat) + _sum(D))):
                    _refuse_state()
            st.nu_hat[:], st.D[:] = nu_hat, D
            st.v_df[:] = v_df
            self._commit(h, tau, D_f if filtered else None)
        return out
