"""Kinematic level: reference angles, tracking errors (4) and the backstepping
virtual velocities (7) of Yuan et al. (2026).

:func:`kinematic_law` is what the controller executes once per step (SPEC
section 4, step 1); it calls :func:`reference_angles` (SPEC section 2). The
harness calls it too, with ``yaw_terms=True``, to split the yaw-rate command of
a run into its terms. Standard library only (it runs inside the
FMU). ``sign`` is written out as ``1.0 if x > 0.0 else (-1.0 if x < 0.0 else
0.0)``, i.e. ``sign(0) = 0`` (SPEC section 3.3).
"""
import math

from auvmodel.vehicle import steady_need

__all__ = ["reference_angles", "kinematic_law", "kinematic_law_bounded", "soft_clip", "flow_angles",
           "steady_flow_angles", "feasible_rate_bounds", "position_feedback", "path_need",
           "path_rate_bounds", "body_current", "current_flow_angles", "current_estimate_advance",
           "steady_offsets"]

_sin, _cos, _sqrt, _atan2, _remainder = math.sin, math.cos, math.sqrt, math.atan2, math.remainder
_tanh, _copysign, _atan, _tan = math.tanh, math.copysign, math.atan, math.tan
_PI, _TWO_PI = math.pi, 2.0 * math.pi


def reference_angles(xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r):
    """Reference speed, angles and their analytic rates (text below (3); SPEC 2).

    ``v_p = |P_r'|``, ``theta_r = -atan(z_r' / sqrt(x_r'^2 + y_r'^2))``,
    ``psi_r = atan2(y_r', x_r')``; the rates follow by differentiating these
    definitions with the reference acceleration ``P_r''``.

    Parameters
    ----------
    xd_r, yd_r, zd_r : float
        Reference velocity ``P_r'`` [m/s] (earth frame, z down).
    xdd_r, ydd_r, zdd_r : float
        Reference acceleration ``P_r''`` [m/s^2].

    Returns
    -------
    v_p : float
        Reference speed [m/s].
    theta_r, psi_r : float
        Reference pitch and yaw [rad].
    theta_r_dot, psi_r_dot : float
        ``d theta_r / dt`` and ``d psi_r / dt`` [rad/s].

    Notes
    -----
    ``-atan2(z', h)`` equals ``-atan(z'/h)`` for horizontal speed ``h > 0`` and
    gives the limit ``-+pi/2`` at ``h = 0``. At ``h = 0`` (a vertical reference)
    ``psi_r`` is undefined: this function then returns ``psi_r = 0`` and zero
    rates instead of dividing by zero.
    """
    h2 = xd_r * xd_r + yd_r * yd_r
    v2 = h2 + zd_r * zd_r
    h = _sqrt(h2)
    theta_r = -_atan2(zd_r, h)
    psi_r = _atan2(yd_r, xd_r)
    if h2 > 0.0:
        psi_r_dot = (xd_r * ydd_r - yd_r * xdd_r) / h2
        h_dot = (xd_r * xdd_r + yd_r * ydd_r) / h
        theta_r_dot = -(h * zdd_r - zd_r * h_dot) / v2
    else:
        psi_r_dot = 0.0
        theta_r_dot = 0.0
    return _sqrt(v2), theta_r, psi_r, theta_r_dot, psi_r_dot


def _errors(measurement, reference, ref_angles=None):
    """Errors (4) and what (7) needs of the reference and the attitude:
    ``(x_e, y_e, z_e, theta_e, psi_e, v_p, theta_r, theta_r', psi_r', cos theta, sin theta)``.
    ``ref_angles``: :func:`reference_angles` of ``reference`` if the caller has them."""
    x, y, z, theta, psi = measurement[:5]
    x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r = reference
    if ref_angles is None:
        ref_angles = reference_angles(xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)
    v_p, theta_r, psi_r, theta_r_dot, psi_r_dot = ref_angles
    ct, st = _cos(theta), _sin(theta)
    cp, sp = _cos(psi), _sin(psi)
    dx, dy, dz = x - x_r, y - y_r, z - z_r
    x_e = cp * ct * dx + sp * ct * dy - st * dz
    y_e = -sp * dx + cp * dy
    z_e = cp * st * dx + sp * st * dy + ct * dz
    theta_e = theta - theta_r
    psi_e = _wrap(psi - psi_r)
    return x_e, y_e, z_e, theta_e, psi_e, v_p, theta_r, theta_r_dot, psi_r_dot, ct, st


def _wrap(angle):
    """``angle`` wrapped to (-pi, pi] [rad]."""
    a = _remainder(angle, _TWO_PI)
    return _PI if a == -_PI else a


def kinematic_law(gains, literal_yaw, measurement, reference, yaw_terms=False):
    """Tracking errors (4) and the virtual velocities ``v_d = (u_d, q_d, r_d)`` of (7).

    Errors (4): ``[x_e, y_e, z_e] = R1 (P - P_r)`` with ``R1`` the earth-to-body
    rotation of (4); ``theta_e = theta - theta_r``; ``psi_e = psi - psi_r``
    wrapped to (-pi, pi] (reference angles by :func:`reference_angles`).

    Virtual velocities (7), exactly as printed (SPEC 3.1):

    ``u_d = -k_x x_e + v_p sin(theta_r) sin(theta)
    + v_p cos(theta_r) cos(theta) cos(psi_e) - k_y |y_e| sign(x_e) / (o + |x_e|)``

    ``q_d = -k_theta sin(theta_e) + theta_r' + v_p z_e cos(psi_e)
    - k_z |z_e| sign(sin theta_e) / (o + |sin theta_e|)``

    ``r_d = (-k_psi sin(psi_e) + psi_r_term - v_p y_e cos(theta_r)) cos(theta)``

    where ``psi_r_term`` reads the ``psi_r' / cos(theta_r)`` of (4) and (7) as
    ``d psi_r/dt`` (``literal_yaw`` False, ``yaw_reference_term = 1``, the
    default: the consistent term for ``psi_r = atan2(y_r', x_r')``) or as the
    printed ``(d psi_r/dt) / cos(theta_r)`` (``literal_yaw`` True,
    ``yaw_reference_term = 2``; SPEC 2).

    Parameters
    ----------
    gains : tuple of float
        ``(k_x, k_y, k_z, k_theta, k_psi, o)``: surge position gain [1/s],
        sway-error gain [m/s], heave-error gain [rad/(m.s)], pitch and yaw
        gains [rad/s], and the small positive constant ``o`` of (7) [m or 1]
        keeping the denominators non-zero.
    literal_yaw : bool
        The reading of ``psi_r' / cos(theta_r)`` (above).
    measurement : sequence of 10 float
        ``(x, y, z, theta, psi, u, v, w, q, r)`` [m, rad, m/s, rad/s].
    reference : sequence of 9 float
        ``(x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)`` [m, m/s, m/s^2].
    yaw_terms : bool, optional
        Return the three terms of ``r_d`` instead (used to explain a run).

    Returns
    -------
    v_d : tuple of float
        ``(u_d, q_d, r_d)`` [m/s, rad/s, rad/s].
    errors : tuple of float
        ``(x_e, y_e, z_e, theta_e, psi_e)`` [m, m, m, rad, rad].

    or, with ``yaw_terms``,

    heading, reference, lateral : float
        ``-k_psi sin(psi_e)``, ``psi_r_term`` and ``-v_p y_e cos(theta_r)`` [rad/s],
        whose sum times ``cos(theta)`` is ``r_d``.

    Notes
    -----
    In (6) the paper prints ``+ v_p z_e cos(psi_e)`` in the pitch term; the
    derivation from (4) gives ``-v_p z_e cos(psi_e)``, which is the sign that
    (7) cancels, so (7) is implemented exactly as printed.
    """
    k_x, k_y, k_z, k_theta, k_psi, o = gains
    x_e, y_e, z_e, theta_e, psi_e, v_p, theta_r, theta_r_dot, psi_r_dot, ct, st = _errors(
        measurement, reference)
    # virtual velocities (7)
    st_r, ct_r = _sin(theta_r), _cos(theta_r)
    c_pe = _cos(psi_e)
    s_te = _sin(theta_e)
    sign_x_e = 1.0 if x_e > 0.0 else (-1.0 if x_e < 0.0 else 0.0)
    sign_s_te = 1.0 if s_te > 0.0 else (-1.0 if s_te < 0.0 else 0.0)
    u_d = (-k_x * x_e + v_p * st_r * st
           + v_p * ct_r * ct * c_pe
           - k_y * abs(y_e) * sign_x_e / (o + abs(x_e)))
    q_d = (-k_theta * s_te + theta_r_dot + v_p * z_e * c_pe
           - k_z * abs(z_e) * sign_s_te / (o + abs(s_te)))
    heading = -k_psi * _sin(psi_e)
    psi_r_term = psi_r_dot / ct_r if literal_yaw else psi_r_dot
    lateral = -v_p * y_e * ct_r
    if yaw_terms:
        return heading, psi_r_term, lateral
    r_d = (heading + psi_r_term + lateral) * ct
    return (u_d, q_d, r_d), (x_e, y_e, z_e, theta_e, psi_e)


#: Knee of :func:`soft_clip`, as a fraction of the bound: identity below it.
SOFT_CLIP_KNEE = 0.75
#: Surge speed [m/s] below which the sideslip and attack angles of
#: :func:`kinematic_law_bounded` are those of this speed (they are undefined at u = 0).
U_MIN = 0.1


def soft_clip(x, bound):
    """Smooth saturation: ``x`` for ``|x| <= a``, ``a = 0.75 bound``
    (:data:`SOFT_CLIP_KNEE`), else ``sign(x) (a + (bound - a) tanh((|x| - a) / (bound - a)))``.

    Odd, strictly increasing (up to rounding), twice continuously
    differentiable (``tanh`` has slope 1 and curvature 0 at the knee) and
    ``|soft_clip(x, bound)| <= bound`` for every finite ``x``. Because it is the
    identity below the knee, a command that never reaches 0.75 of its bound
    is not altered at all (no steady bias, unlike ``bound tanh(x / bound)``).

    Parameters
    ----------
    x : float
        Value to limit [any unit].
    bound : float
        Bound, >= 0 [same unit] (0 gives 0).

    Returns
    -------
    float
    """
    a = SOFT_CLIP_KNEE * bound
    ax = abs(x)
    if ax <= a:
        return x
    b = bound - a
    if not b > 0.0:      # bound 0 (or an underflow of it): the limit of the clip, 0
        return 0.0 * x
    return _copysign(a + b * _tanh((ax - a) / b), x)


def position_feedback(x_e, y_e, z_e, delta):
    """Bounded position feedback ``g = e / sqrt(1 + |e|^2 / Delta^2)``, the gradient of
    the pseudo-Huber function ``Phi(e) = Delta^2 (sqrt(1 + |e|^2 / Delta^2) - 1)``.

    ``g`` is parallel to ``e = (x_e, y_e, z_e)``, ``|g| < Delta`` and ``g = e + O(|e|^3)``
    near 0; replacing ``|e|^2 / 2`` by ``Phi(e)`` in the Lyapunov function (5) turns
    the cross terms of (6) into ``g``-terms (the rotation terms of (4) still cancel
    since ``g`` is parallel to ``e``). [m]

    Returns
    -------
    tuple of float
        ``(g_x, g_y, g_z)`` [m].
    """
    c = 1.0 / _sqrt(1.0 + (x_e * x_e + y_e * y_e + z_e * z_e) / (delta * delta))
    return x_e * c, y_e * c, z_e * c


def flow_angles(measurement):
    """Sideslip ``beta = atan2(v, u)`` and angle of attack ``alpha = atan2(w, u)`` [rad]
    of the measured body velocity, with ``u`` replaced by :data:`U_MIN` [m/s] below it
    (the angles are undefined at ``u = 0``)."""
    u, v, w = measurement[5], measurement[6], measurement[7]
    u_pos = u if u > U_MIN else U_MIN
    return _atan2(v, u_pos), _atan2(w, u_pos)


def steady_flow_angles(m1_d2, m1_d3, theta_r, theta_r_dot, psi_r_dot):
    """Flow angles of the steady motion along the reference, from the model (3).

    On the reference the body rates are ``q_r = theta_r'`` and
    ``r_r = psi_r' cos(theta_r)`` (kinematics (2), no roll). With those rates held,
    the unactuated sway and heave of (3), ``m2 v' = -m1 u r - d2 v`` and
    ``m3 w' = m1 u q - d3 w``, settle at ``v = -(m1/d2) u r_r`` and
    ``w = (m1/d3) u q_r``, so for any ``u > 0``

    ``beta_ss = atan(-(m1/d2) r_r)``, ``alpha_ss = atan((m1/d3) q_r)``.

    Parameters
    ----------
    m1_d2, m1_d3 : float
        ``m1/d2``, ``m1/d3`` of the controller's model [s].
    theta_r, theta_r_dot, psi_r_dot : float
        Reference pitch [rad] and the rates of the reference angles [rad/s]
        (:func:`reference_angles`).

    Returns
    -------
    beta_ss, alpha_ss : float
        [rad].
    """
    return (_atan(-m1_d2 * psi_r_dot * _cos(theta_r)), _atan(m1_d3 * theta_r_dot))


def steady_offsets(gains, theta_e, psi_e, v_p, theta_r):
    """The position errors at which (7) holds a steady angle error [m].

    In steady tracking ``r = r_d`` with ``psi' = psi_r'`` and ``q = q_d`` with
    ``theta' = theta_r'``; then the yaw line of (7) leaves
    ``-k_psi sin(psi_e) - v_p y_e cos(theta_r) = 0`` and the pitch line
    ``-k_theta sin(theta_e) + v_p z_e cos(psi_e) - k_z |z_e| sign(sin theta_e) / (o + |sin theta_e|) = 0``:

    ``y_e = -k_psi sin(psi_e) / (v_p cos(theta_r))``,
    ``z_e = k_theta sin(theta_e) / (v_p cos(psi_e) - k_z sign(sin theta_e) / (o + |sin theta_e|))``
    (the branch ``z_e >= 0``; the branch ``z_e < 0`` has ``+ k_z`` and is taken when the
    first gives a negative ``z_e``). A vehicle that crabs (sway, heave) must hold
    ``psi_e``, ``theta_e`` off zero by its flow angles, so (7) holds these offsets.

    Parameters
    ----------
    gains : tuple of float
        ``(k_x, k_y, k_z, k_theta, k_psi, o)`` of :func:`kinematic_law`.
    theta_e, psi_e : float
        Steady pitch and yaw errors [rad].
    v_p, theta_r : float
        Reference speed [m/s] and pitch [rad] (:func:`reference_angles`).

    Returns
    -------
    y_e, z_e : float
        [m]; ``nan`` where a denominator is 0.
    """
    _, _, k_z, k_theta, k_psi, o = gains
    d_y = v_p * _cos(theta_r)
    y_e = -k_psi * _sin(psi_e) / d_y if d_y != 0.0 else math.nan
    s_te = _sin(theta_e)
    sign_s_te = 1.0 if s_te > 0.0 else (-1.0 if s_te < 0.0 else 0.0)
    z_e = math.nan
    for branch in (1.0, -1.0):      # |z_e| = branch * z_e
        d_z = v_p * _cos(psi_e) - branch * k_z * sign_s_te / (o + abs(s_te))
        if d_z != 0.0:
            z_e = k_theta * s_te / d_z
            if branch * z_e >= 0.0:
                break
    return y_e, z_e


def path_need(c, ref, times, current=(0.0, 0.0, 0.0)):
    """The steady surge force and pitch and yaw moments a reference path needs, from the
    model (3), in a constant irrotational current.

    Along the path the vehicle moves through the water with the relative velocity
    ``P_r' - v_c^n`` (earth frame; ``v_c^n = 0`` without current), and its body follows
    the direction of that velocity: :func:`reference_angles` of it give the speed through
    the water ``U`` (its rate ``U' = (P_r' - v_c^n) . P_r'' / U``), the pitch ``theta`` and
    the rates ``q = theta'``, ``r = psi' cos(theta)`` (kinematics (2)). The unactuated sway
    and heave settle and (3), in Fossen's relative-velocity form, needs the force and
    moments of :func:`auvmodel.vehicle.steady_need`; ``q'`` and ``r'`` are differences of
    ``q``, ``r`` over ``times`` (central inside, one-sided at the ends). Without current,
    the path's own speed and angles.

    Parameters
    ----------
    c : tuple of float
        :func:`auvmodel.vehicle.coefficients` of the vehicle.
    ref : callable
        ``ref(t) -> (x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)`` [m, m/s, m/s^2]
        (e.g. :data:`auvplant.trajectories.SHAPES`).
    times : sequence of float
        Equally spaced sample times [s], at least 2.
    current : tuple of 3 float
        Earth-frame current ``v_c^n`` [m/s] (:func:`auvmodel.vehicle.current_earth`).

    Returns
    -------
    dict of list of float
        Per sample: ``U`` [m/s] (through the water), ``theta`` [rad], ``q``, ``r`` [rad/s],
        ``v``, ``w`` (settled sway and heave, relative) [m/s], ``X`` [N], ``M``, ``N`` [N.m].
    """
    vx, vy, vz = current
    n = len(times)
    dt = (times[-1] - times[0]) / (n - 1)
    U, U_dot, theta, q, r = [], [], [], [], []
    for t in times:
        _, _, _, xd, yd, zd, xdd, ydd, zdd = ref(t)
        xd, yd, zd = xd - vx, yd - vy, zd - vz
        v_p, th, _, th_dot, ps_dot = reference_angles(xd, yd, zd, xdd, ydd, zdd)
        U.append(v_p)
        U_dot.append((xd * xdd + yd * ydd + zd * zdd) / v_p if v_p > 0.0 else 0.0)
        theta.append(th)
        q.append(th_dot)
        r.append(ps_dot * _cos(th))
    q_dot, r_dot = _differences(q, dt), _differences(r, dt)
    out = {k: [] for k in ("U", "theta", "q", "r", "v", "w", "X", "M", "N")}
    for i in range(n):
        X, M, N, v, w = steady_need(c, U[i], theta[i], q[i], r[i], U_dot[i], q_dot[i], r_dot[i])
        for k, x in zip(out, (U[i], theta[i], q[i], r[i], v, w, X, M, N)):
            out[k].append(x)
    return out


def _differences(f, dt):
    """Rate of the samples ``f`` (spacing ``dt``): central differences inside, one-sided
    at the two ends (as numpy.gradient)."""
    n = len(f)
    return ([(f[1] - f[0]) / dt] + [(f[i + 1] - f[i - 1]) / (2.0 * dt) for i in range(1, n - 1)]
            + [(f[-1] - f[-2]) / dt])


def feasible_rate_bounds(c_q, c_r, limits, margin, u, q_d_max, r_d_max):
    """Bounds of ``|q_d|``, ``|r_d|`` that the actuator limits can sustain at surge ``u``.

    A turn at the rate ``r`` held at speed ``u`` builds the sway
    ``v = -(m1/d2) u r`` (:func:`steady_flow_angles`); the yaw moment that holds it is,
    from (3), ``N = d5 r - (m1 - m2) u v = (d5 + (m1 - m2) m1 u^2/d2) r``. The
    destabilising Munk term grows with ``u^2``: at 2 m/s it is 9 times ``d5`` for
    ``benchmark``, so a rate command that is harmless at low speed asks at cruise for
    more than ``N_max``, the actuator saturates and the sway-yaw motion, open-loop
    unstable where ``m2 > m1``, departs (measured under +-20 % model error). The
    bounds keep the steady moment of the commanded rates within ``margin`` times the
    limit (pitch likewise with ``m3`` and ``d3, d4``):

    ``r_max = min(r_d_max, margin N_max / (d5 + |m2 - m1| m1 u^2/d2))``,
    ``q_max = min(q_d_max, margin M_max / (d4 + |m3 - m1| m1 u^2/d3))``,

    each only where its limit is set (> 0). The rest of the limit is left for the
    disturbance, the model error and the transients. This is a command governor on
    the virtual controls: it changes which commands (7) may ask for, not the
    Lyapunov argument that holds below the bounds (:func:`kinematic_law_bounded`).

    Parameters
    ----------
    c_q, c_r : tuple of float
        ``(d4, |m3 - m1| m1/d3)`` [N.m.s, kg.s] and ``(d5, |m2 - m1| m1/d2)`` of the
        controller's model.
    limits : tuple of float
        ``(X_max, M_max, N_max)`` [N, N.m, N.m], 0 = no limit.
    margin : float
        Fraction of the limit the steady rates may use, > 0.
    u : float
        Measured surge velocity [m/s].
    q_d_max, r_d_max : float
        The fixed bounds [rad/s].

    Returns
    -------
    q_max, r_max : float
        [rad/s], >= 0 (0 only where the limit itself underflows the quotient).
    """
    u2 = u * u
    q_max, r_max = q_d_max, r_d_max
    if limits[1] > 0.0:
        q = margin * limits[1] / (c_q[0] + c_q[1] * u2)
        q_max = q if q < q_max else q_max
    if limits[2] > 0.0:
        r = margin * limits[2] / (c_r[0] + c_r[1] * u2)
        r_max = r if r < r_max else r_max
    return q_max, r_max


def path_rate_bounds(c_q, c_r, limits, margin, u, q_d_max, r_d_max, q_path, r_path):
    """Rate bounds that follow the path (``rate_bound = 2``): those of
    :func:`feasible_rate_bounds`, raised where the path itself needs more and the
    actuator sustains it.

    :func:`feasible_rate_bounds` keeps the steady moment of the bound within
    ``margin`` of the limit whatever the path. Where the path's own rate ``q_path`` or
    ``r_path`` (the feed-forward of (7) at zero error) comes close to or above that
    bound, the commands are limited by :func:`soft_clip`, which is the identity only
    up to :data:`SOFT_CLIP_KNEE` of the bound: a bound of 0.104 rad/s for a path
    needing 0.1 rad/s (the 20 m helix at 2 m/s, ``benchmark``, ``rate_margin`` 0.5)
    bends the path's own rate and leaves almost no room for the feedback, so the
    vehicle settles on a circle of the right rate far from the path (6.9 m,
    measured). Here the bound is at least ``|rate_path| / SOFT_CLIP_KNEE`` (the path's
    rate passes unaltered, with a third of it above for the feedback), but never above
    the rate whose steady moment equals the whole limit,

    ``r_full = N_max / (d5 + |m2 - m1| m1 u^2/d2)``, ``q_full = M_max / (d4 + |m3 - m1| m1 u^2/d3)``:

    ``r_max = max(r_margin, min(r_full, |r_path| / SOFT_CLIP_KNEE))`` (``r_margin`` the
    bound of :func:`feasible_rate_bounds`, never lowered), likewise ``q_max``; the
    fixed bounds ``q_d_max``, ``r_d_max`` cap both. Between ``0.75 r_full`` and
    ``r_full`` the path's rate lies beyond the knee (the 40 m helix at 3 m/s needs 0.075
    rad/s, ``r_full`` is 0.098 rad/s at 3 m/s): raising the knee there to the path's rate
    changed nothing measurable (the loss on that helix is the cross-track loop's, SPEC 6.1),
    so the clip keeps its knee. Where ``|r_path| > r_full`` the
    steady moment of the path does not fit the limit at this speed (the path is not
    feasible there, :func:`path_need`) and the bound stays below the path's rate.

    Stability argument (SPEC 6.1): below the knees the commands of
    :func:`kinematic_law_bounded` are the unclipped ones, so its Lyapunov sketch holds along
    the path itself (at zero error nothing is clipped), which with :func:`feasible_rate_bounds`
    alone it does not wherever ``|r_path| > 0.75 r_margin``; and the steady moment of every
    command stays within the whole limit (from (3), sway settled). Not covered: transients
    beyond the knee, and turns at the whole limit, which leave nothing for disturbance and
    model error. Like :func:`feasible_rate_bounds` this is a command governor on the virtual
    controls (Bemporad, IEEE TAC 43(3), 1998), not a step of the Lyapunov argument.

    Parameters
    ----------
    c_q, c_r, limits, margin, u, q_d_max, r_d_max
        As :func:`feasible_rate_bounds`.
    q_path, r_path : float
        The rates the reference path itself needs [rad/s] (``theta_r'`` and the body
        yaw rate of the path).

    Returns
    -------
    q_max, r_max : float
        [rad/s].
    q_full, r_full : float
        The rates whose steady moment is the whole limit at ``u`` [rad/s] (the fixed
        bound where no limit is set).
    """
    q_max, r_max = feasible_rate_bounds(c_q, c_r, limits, margin, u, q_d_max, r_d_max)
    q_full, r_full = feasible_rate_bounds(c_q, c_r, limits, 1.0, u, q_d_max, r_d_max)
    q_want = abs(q_path) / SOFT_CLIP_KNEE
    r_want = abs(r_path) / SOFT_CLIP_KNEE
    q_p = q_want if q_want < q_full else q_full
    r_p = r_want if r_want < r_full else r_full
    return (q_p if q_p > q_max else q_max), (r_p if r_p > r_max else r_max), q_full, r_full


def body_current(c_hat, ct, st, cp, sp):
    """Body-frame components ``(u_c, v_c, w_c) = R^T c_hat`` [m/s] of an earth-frame
    current ``c_hat`` [m/s] (z down), with ``R = R(theta, psi)`` the body-to-earth rotation
    of (2) (no roll; R1 of (4) is ``R^T``), given ``cos``/``sin`` of ``theta`` and ``psi``."""
    cx, cy, cz = c_hat
    return (cp * ct * cx + sp * ct * cy - st * cz,
            -sp * cx + cp * cy,
            cp * st * cx + sp * st * cy + ct * cz)


def current_flow_angles(c_hat, theta, psi, u, beta_ss, alpha_ss):
    """Flow angles of the ground velocity from an earth-frame current estimate
    (``flow_estimate = 2``).

    The ground velocity in the body frame is the velocity through the water plus the
    current, ``nu = nu_r + R^T v_c^n`` (Fossen 2021, section 10.3; SPEC 6.3), with
    ``R = R(theta, psi)`` the body-to-earth rotation of (2). Through the water the body
    settles, along the reference, at the sway and heave of the steady turn,
    ``v_r = tan(beta_ss) u_r``, ``w_r = tan(alpha_ss) u_r`` (:func:`steady_flow_angles`, a
    feed-forward of the reference alone, no loop), with ``u_r = u - u_c`` the surge through
    the water. With the estimate ``c_hat`` of ``v_c^n``, ``(u_c, v_c, w_c) = R^T c_hat`` and

    the ground velocity of the steady motion along the reference is
    ``V = R (u, v_r + v_c, w_r + w_c)`` (``u`` and ``u_r`` replaced by :data:`U_MIN`
    below it), with course ``chi = atan2(V_y, V_x)`` and climb angle
    ``gamma = -atan2(V_z, |V_xy|)``, and the angles returned are

    ``beta_c = wrap(chi - psi)``, ``alpha_c = theta - gamma``,

    so that the compensated errors of :func:`kinematic_law_bounded`,
    ``psi_c = psi_e + beta_c = chi - psi_r`` and ``theta_c = theta_e - alpha_c = gamma -
    theta_r``, are exactly the direction errors of that ground velocity against the
    reference's (the planar forms ``atan2(v, u)``, ``atan2(w, u)`` of
    :func:`flow_angles` are these at ``theta = 0`` and at no sideslip, respectively).
    With ``c_hat = 0`` and ``theta = 0``: ``beta_ss``, and ``alpha_ss`` at ``beta_ss = 0``.

    Used with the estimate of :func:`current_estimate_advance`: where it is exact and the
    sway and heave have settled, ``psi_c = theta_c = 0`` is the ground velocity along the
    reference's, so the sway/heave residual of the sketch of :func:`kinematic_law_bounded`
    vanishes exactly, not only to first order (SPEC 6.1).

    Parameters
    ----------
    c_hat : sequence of 3 float
        Current estimate in the earth frame [m/s] (z down).
    theta, psi : float
        Measured pitch and yaw [rad].
    u : float
        Measured surge velocity (over ground) [m/s].
    beta_ss, alpha_ss : float
        :func:`steady_flow_angles` [rad].

    Returns
    -------
    beta_c, alpha_c : float
        [rad].
    """
    ct, st, cp, sp = _cos(theta), _sin(theta), _cos(psi), _sin(psi)
    u_c, v_c, w_c = body_current(c_hat, ct, st, cp, sp)
    u_r = u - u_c
    u_r = u_r if u_r > U_MIN else U_MIN
    u_g = u if u > U_MIN else U_MIN
    v_g, w_g = _tan(beta_ss) * u_r + v_c, _tan(alpha_ss) * u_r + w_c
    # the ground velocity R (u, v_g, w_g) in the earth frame, its course and climb angle
    vx = cp * ct * u_g - sp * v_g + cp * st * w_g
    vy = sp * ct * u_g + cp * v_g + sp * st * w_g
    vz = -st * u_g + ct * w_g
    return _wrap(_atan2(vy, vx) - psi), theta + _atan2(vz, _sqrt(vx * vx + vy * vy))


def current_estimate_advance(c_hat, vw_r, measurement, m1_d, decay, gain, c_max):
    """Earth-frame current observer (``flow_estimate = 2``), advanced over one step.

    States: the estimate ``c_hat`` of the current ``v_c^n`` (earth frame) and a
    prediction ``(v_r, w_r)`` of the sway and heave through the water by the model (3)
    in its relative form (Fossen 2021, section 10.3; SPEC 6.3), driven by the measured
    rates and the surge through the water ``u_r = u - u_c``:

    ``m2 v_r' = -m1 u_r r - d2 v_r``,  ``m3 w_r' = m1 u_r q - d3 w_r``.

    The measured ground sway and heave are ``v = v_r + v_c``, ``w = w_r + w_c`` with
    ``(u_c, v_c, w_c) = R^T v_c^n``; the innovation ``(0, v - v_r - v_c, w - w_r - w_c)``
    (body frame, ``P = diag(0, 1, 1)``), turned into the earth frame, where a constant
    current is constant, corrects the estimate:

    ``c_hat' = (1/T) R P (nu - nu_r - R^T c_hat)``

    (a body-frame low-pass of the measured angles lags a current whose body-frame
    projection turns with the vehicle; this does not). Only the components across the
    body axis are corrected; the one along it is not seen in sway and heave and becomes
    observable as the body turns. Because the prediction is driven by the measured
    rates, not by the commands, the innovation is that of the current whatever the
    commands do: saturated or not, the estimate integrates no tracking error and no
    command (nothing winds up); it is kept in the ball ``|c_hat| <= c_max`` by
    projection (Ioannou & Sun 1996, section 8.5.2: the projection onto a convex set
    that holds the true current never increases ``|c - c_hat|``).

    Discretisation, with the inputs held over the step: exact ZOH of the prediction,
    ``v_r,k+1 = v_ss + (v_r,k - v_ss) exp(-d2 h/m2)``, ``v_ss = -(m1/d2) u_r r``
    (``w_r`` likewise), and exact ZOH of the estimate with the innovation held: since
    ``R P R^T`` is a projection, ``c_hat_k+1 = c_hat_k + gain R P (innovation)``,
    ``gain = 1 - exp(-h/T)``; then the projection.

    Error dynamics (model exact, constant current ``c``, ``c~ = c - c_hat``): the
    prediction error ``e_v = v_r - v_r_hat`` obeys ``m2 e_v' = -d2 e_v + m1 r u_c~`` (the
    surge through the water is ``u - u_c_hat``), and ``c~' = -(1/T) R P (R^T c~ + e)``,
    so ``d|c~|^2/dt = -(2/T) |P R^T c~|^2 - (2/T) (P R^T c~) . e``: a cascade of the
    exponentially stable prediction error (time constants ``m2/d2``, ``m3/d3``) and a
    gradient estimator whose error never grows when ``e = 0``; it converges
    exponentially where ``R P R^T`` is persistently exciting (the body axis turns, any
    helix), and its component across the body axis does on a straight line.

    Stability argument, in full in SPEC 6.1. Assumptions: a constant irrotational current
    (Fossen 2021, section 10.3; the assumption of integral LOS, Børhaug, Caharija & Pettersen,
    IEEE CDC 2008, Caharija et al., IEEE TCST 24(5), 2016), the controller's sway/heave model
    exact, noise-free measurements, ``|v_c| <= c_max``. Proven: with ``e = 0`` the estimate
    error never grows (gradient estimator with projection, Ioannou & Sun 1996, sections 4.5,
    8.5.2) and converges exponentially under persistent excitation (ibid. 4.3.4); with the
    estimate exact, :func:`current_flow_angles` makes the compensated errors the direction
    errors of the ground velocity, and the cascade with the kinematic loop converges where
    that loop does (Panteley & Loría, Automatica 34(8), 1998). Not proven: the coupling
    through ``u_c~ r`` (shown only by tests and runs), the saturated region, model error.

    Parameters
    ----------
    c_hat : sequence of 3 float
        Estimate at ``t_k`` [m/s] (earth frame, z down).
    vw_r : sequence of 2 float
        Predicted sway and heave through the water at ``t_k`` [m/s].
    measurement : sequence of 10 float
        ``(x, y, z, theta, psi, u, v, w, q, r)`` at ``t_k``.
    m1_d : tuple of float
        ``(m1/d2, m1/d3)`` of the controller's model [s].
    decay : tuple of float
        ``(exp(-d2 h/m2), exp(-d3 h/m3))``.
    gain : float
        ``1 - exp(-h/T)``.
    c_max : float
        Radius of the ball the estimate is kept in [m/s].

    Returns
    -------
    c_hat, vw_r : tuple of float
        At ``t_k + h``.
    """
    _, _, _, theta, psi, u, v, w, q, r = measurement
    ct, st, cp, sp = _cos(theta), _sin(theta), _cos(psi), _sin(psi)
    u_c, v_c, w_c = body_current(c_hat, ct, st, cp, sp)
    cx, cy, cz = c_hat
    v_r, w_r = vw_r
    dv, dw = gain * (v - v_r - v_c), gain * (w - w_r - w_c)
    cx, cy, cz = (cx - sp * dv + cp * st * dw,        # + R (0, dv, dw)
                  cy + cp * dv + sp * st * dw,
                  cz + ct * dw)
    n2 = cx * cx + cy * cy + cz * cz
    if n2 > c_max * c_max:
        k = c_max / _sqrt(n2)
        cx, cy, cz = cx * k, cy * k, cz * k
    u_r = u - u_c
    v_ss, w_ss = -m1_d[0] * u_r * r, m1_d[1] * u_r * q
    return ((cx, cy, cz),
            (v_ss + (v_r - v_ss) * decay[0], w_ss + (w_r - w_ss) * decay[1]))


def kinematic_law_bounded(gains, bounds, literal_yaw, measurement, reference, angles,
                          ref_angles=None, ff_rates=None):
    """Flow-angle-compensated, bounded virtual velocities (``kinematic_law = 2``).

    Built on (5)-(8) of the paper with three changes:

    1. *Crab and attack angles.* With estimates ``beta_c`` of the sideslip and
       ``alpha_c`` of the angle of attack (the caller's, see below), the heading and
       pitch errors of the angular terms are those of the velocity vector, not of
       the body axis: ``psi_c = psi_e + beta_c`` (wrapped) and
       ``theta_c = theta_e - alpha_c``. From (2) (z down, pitch nose-up): at
       ``theta = 0`` the course is ``psi + atan2(v, u)``, and at ``psi = 0`` the climb
       angle of the velocity is ``theta - atan2(w, u)`` (``z' = -u sin theta + w cos
       theta``). Under (7) the heading error settles at ``-beta`` only through the
       position errors (a steady ``y_e``, ``z_e``: the 0.31 m of case 1); here the
       angle terms aim the velocity itself.
    2. *Bounded line-of-sight position feedback.* The position errors enter through
       ``g = e / sqrt(1 + |e|^2/Delta^2)`` (:func:`position_feedback`, ``Delta`` =
       ``Delta_los`` [m]), the gradient of ``Phi(e)``, and the Lyapunov function
       weighs ``Phi(e) / L`` (``L`` = ``L_los`` [m]) against the angle terms, so the
       cross-track terms of (7) become ``-(v_p/L) g_y cos(theta_r)`` and
       ``(v_p/L) g_z cos(psi_e)``. Their slope at ``e = 0`` is ``v_p/L`` rad/s per m
       (the paper's is ``v_p``, i.e. ``L`` = 1 m), their bound ``v_p Delta/L``; with
       ``v_p Delta/L < k_psi`` the heading has an equilibrium approach angle
       ``asin(v_p g_y/(L k_psi))`` for any ``y_e``, the line-of-sight steering of
       Breivik & Fossen (2005) with an equivalent lookahead distance
       ``L k_psi / v_p``. The paper's slope (a 1.5-m lookahead for ``benchmark``)
       is far shorter than the sway time constant ``m2/d2`` = 2.65 s times the speed
       allows: the lateral acceleration a yaw rate produces at once is only
       ``(1 - m1/m2) u r`` (0.19 u r for ``benchmark``, reversed where ``m1 > m2``),
       and under +-20 % model error the cross-track loop became a growing
       oscillation (measured); ``L`` = 2 m removed it.
    3. *Bounded commands.* Each command is limited by :func:`soft_clip` with the
       bounds ``u_d_max, q_max, r_max`` (the caller passes
       :func:`feasible_rate_bounds` when the actuator is limited), so
       ``|u_d| <= u_d_max``, ``|q_d| <= q_max``, ``|r_d| <= r_max`` for every finite
       input; and the position feedback of ``u_d`` (the catch-up speed) is limited
       to ``du_max``, because the yaw moment a turn along the path needs grows with
       the cube of the speed (``r = kappa u``, ``v ~ u r``, Munk moment ``~ u v``):
       with ``du_max`` 0.3 m/s or more the vehicle catching up departed in yaw on the
       +-20 % draws with the strongest Munk moment (measured).

    The laws, with ``sigma = soft_clip``:

    ``u_d = sigma(v_p sin(theta_r) sin(theta) + v_p cos(theta_r) cos(theta) cos(psi_e)
    + sigma(-k_x g_x - k_y |g_y| sign(g_x) / (o + |g_x|), du_max), u_d_max)``

    ``q_d = sigma(-k_theta sin(theta_c) + theta_r' + (v_p/L) g_z cos(psi_e)
    - k_z |g_z| sign(sin theta_c) / (o + |sin theta_c|), q_max)``

    ``r_d = sigma((-k_psi sin(psi_c) + psi_r_term - (v_p/L) g_y cos(theta_r)) cos(theta), r_max)``

    (the feed-forward of ``u_d`` keeps the true ``psi_e``, ``theta``: it is the exact
    cancellation of ``x_e'`` in (4)). With ``e = 0``, no flow angles, ``L`` = 1 m and
    commands below the knees this is (7) exactly.

    Stability sketch: with ``V = Phi(e)/L + (1 - cos psi_c) + (1 - cos theta_c)``
    and the unclipped commands tracked, ``V'`` is (8) with ``e -> g/L`` in the
    position terms and with the sway perturbation ``v y_e`` of (8) replaced by
    ``(g_y/L) (v - v_p cos(theta_r) cos(psi_c) sin(beta)) + O(g_y sin(psi_c) (1 - cos beta))``
    plus ``(g_y/L) v_p (sin(beta) - sin(beta_c))`` (up to the factor
    ``cos(theta_r) cos(psi_c)``), which are zero at the compensated point (the surge
    tracked, the estimate converged; likewise for heave with ``alpha``) and have no sign
    elsewhere: ``V'`` has no negative cross-track term, so ``V`` is not a Lyapunov
    function of the loop with sway (docs/STABILITY.md 1.3-1.4, written out). What holds
    is that the residual that (7) leaves with ``v, w != 0`` is removed at the
    compensated point. Above the bounds the commands are bounded and keep the sign of
    the unclipped ones (a transient, not covered).

    *The flow-angle estimates* (the caller, :class:`auvctl.controller.Controller`):
    ``beta_c = beta_ss + LPF(beta - beta_ss)``, ``alpha_c = alpha_ss + LPF(alpha -
    alpha_ss)``: the steady angles of the reference motion from the model
    (:func:`steady_flow_angles`, a feed-forward of the reference alone, so no loop),
    corrected by the measured angles (:func:`flow_angles`) through a first-order
    low-pass of time constant ``T_flow``. The measured angles must not enter fast:
    they respond to the commanded rates themselves (sway and heave of (3):
    ``beta' = -(m1/m2) r + ...``, ``alpha' = (m1/m3) q + ...``), so fed back at once
    they make the flight-path angle respond to ``q`` with the gain ``1 - m1/m3``,
    reversed where ``m1 > m3`` (measured: the pitch loop diverged in 27 % of the
    +-20 % Monte Carlo draws with ``alpha`` unfiltered). Through the low-pass the
    loop ``r -> beta -> r_d`` has the characteristic polynomial
    ``tau_s T s^3 + (tau_s + T + k tau_s T) s^2 + (1 + k (tau_s + T - m1/d2)) s + k``
    (``tau_s = m2/d2``, ``k = k_psi``, linearised, position terms left out); its roots
    lie in the left half-plane for both presets at every ``T`` from 0.1 to 50 s, and
    at the +-20 % corners of ``m1, m2, d2`` for ``T >= 0.42`` s: at the corner m1 +20 %,
    m2 -20 %, d2 -20 % it is unstable below 0.414 s (pitch: 0.511 s); ``T >= (m1 -
    m2)/d2`` suffices (docs/STABILITY.md 1.5; ``benchmark``, ``T = 5`` s: slowest root
    -0.20 1/s). The feed-forward carries the part of the
    angles the reference explains, so a slow ``T`` costs little accuracy. This
    follows the slowly adapted sideslip of integral LOS (Børhaug, Pavlov &
    Pettersen, IEEE CDC 2008; Fossen, Pettersen & Galeazzi, IEEE TCST 23(2), 2015).
    See Breivik & Fossen (2005), "Principles of guidance-based path following in 2D
    and 3D", IEEE CDC, and Fossen (2011), *Handbook of Marine Craft Hydrodynamics*,
    ch. 10.

    Parameters
    ----------
    gains : tuple of float
        ``(k_x, k_y, k_z, k_theta, k_psi, o)`` of (7) (see :func:`kinematic_law`).
    bounds : tuple of float
        ``(u_d_max, du_max, q_max, r_max, Delta_los, L_los)`` [m/s, m/s, rad/s, rad/s,
        m, m], > 0.
    angles : tuple of float
        ``(beta_c, alpha_c)`` [rad]: the flow-angle estimates compensated.
    literal_yaw : bool
        The reading of ``psi_r' / cos(theta_r)`` (:func:`kinematic_law`).
    measurement, reference : sequence of float
        As :func:`kinematic_law`.
    ref_angles : tuple of float, optional
        :func:`reference_angles` of ``reference``, when the caller has computed them
        (the controller needs them for the flow-angle estimates).
    ff_rates : tuple of float, optional
        ``(theta_r', psi_r')`` [rad/s] of the feed-forward of ``q_d`` and ``r_d`` in place
        of those of ``ref_angles``: with an estimate ``c_hat`` of the current
        (``flow_estimate = 2``), the rates of the path through the water,
        :func:`reference_angles` of ``P_r' - c_hat`` (the body turns with its velocity
        through the water; :func:`path_need` uses the same rates).

    Returns
    -------
    v_d : tuple of float
        ``(u_d, q_d, r_d)`` [m/s, rad/s, rad/s].
    errors : tuple of float
        ``(x_e, y_e, z_e, theta_e, psi_e)`` of (4) [m, m, m, rad, rad] (uncompensated).
    """
    k_x, k_y, k_z, k_theta, k_psi, o = gains
    u_d_max, du_max, q_max, r_max, delta, ell = bounds
    x_e, y_e, z_e, theta_e, psi_e, v_p, theta_r, theta_r_dot, psi_r_dot, ct, st = _errors(
        measurement, reference, ref_angles)
    if ff_rates is not None:
        theta_r_dot, psi_r_dot = ff_rates
    beta, alpha = angles
    psi_c = _wrap(psi_e + beta)          # heading error of the velocity
    theta_c = theta_e - alpha            # pitch error of the velocity
    g_x, g_y, g_z = position_feedback(x_e, y_e, z_e, delta)
    st_r, ct_r = _sin(theta_r), _cos(theta_r)
    c_pe = _cos(psi_e)
    s_tc = _sin(theta_c)
    v_l = v_p / ell
    sign_g_x = 1.0 if g_x > 0.0 else (-1.0 if g_x < 0.0 else 0.0)
    sign_s_tc = 1.0 if s_tc > 0.0 else (-1.0 if s_tc < 0.0 else 0.0)
    u_fb = -k_x * g_x - k_y * abs(g_y) * sign_g_x / (o + abs(g_x))
    u_d = v_p * st_r * st + v_p * ct_r * ct * c_pe + soft_clip(u_fb, du_max)
    q_d = (-k_theta * s_tc + theta_r_dot + v_l * g_z * c_pe
           - k_z * abs(g_z) * sign_s_tc / (o + abs(s_tc)))
    psi_r_term = psi_r_dot / ct_r if literal_yaw else psi_r_dot
    r_d = (-k_psi * _sin(psi_c) + psi_r_term - v_l * g_y * ct_r) * ct
    return ((soft_clip(u_d, u_d_max), soft_clip(q_d, q_max), soft_clip(r_d, r_max)),
            (x_e, y_e, z_e, theta_e, psi_e))
