"""Reference trajectories with analytic velocity and acceleration: the paper's (44)
and (46), a helix of given radius and speeds, and a survey path through waypoints.

Each trajectory is a function of time ``t`` [s] returning ``(x_r, y_r, z_r, xd_r,
yd_r, zd_r, xdd_r, ydd_r, zdd_r)`` [m, m/s, m/s^2] (earth frame, x north, y east,
z positive down). :func:`reference_of` gives the one the trajectory FMU's
parameters select (``shape`` 1 to 4, SPEC section 6).

Shape 4 (:class:`WaypointPath`) is a horizontal path of straight legs joined by
symmetric clothoid-arc-clothoid turns (the transition curves of road and rail
design: Meek & Walton, "A note on finding clothoids", J. Comput. Appl. Math. 170
(2004); Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed.
2021, section 12.4 on path generation), so that the curvature, and with it the
acceleration, is continuous: a straight line joined to a circular arc would make the
acceleration jump from 0 to U^2/R. The depth is a quintic smoothstep of the
horizontal arc length between the waypoints, with zero slope and curvature at each
waypoint, so z, z' and z'' are continuous too.
"""
import bisect
import math

__all__ = ["spiral_44", "helix_46", "SHAPES", "PATH_SHAPES", "helix", "parse_waypoints",
           "WaypointPath", "reference_of", "path_problem"]


def spiral_44(t):
    """Variable-pitch spiral of eq. (44) (case 1):
    ``x_r = 40 sin(0.05 t)``, ``y_r = 40 cos(0.05 t)``, ``z_r = 10 sin(0.1 t)``."""
    s, c = math.sin(0.05 * t), math.cos(0.05 * t)
    s2, c2 = math.sin(0.1 * t), math.cos(0.1 * t)
    return (40.0 * s, 40.0 * c, 10.0 * s2,
            2.0 * c, -2.0 * s, c2,
            -0.1 * s, -0.1 * c, -0.1 * s2)


def helix_46(t):
    """Helix of eq. (46) (case 2):
    ``x_r = 40 cos(0.05 t)``, ``y_r = 40 sin(0.05 t)``, ``z_r = -2 - 0.2 t``."""
    s, c = math.sin(0.05 * t), math.cos(0.05 * t)
    return (40.0 * c, 40.0 * s, -2.0 - 0.2 * t,
            -2.0 * s, 2.0 * c, -0.2,
            -0.1 * c, -0.1 * s, 0.0)


#: ``shape`` parameter of ReferenceTrajectory.fmu -> trajectory function, for the
#: shapes without parameters (the paper's trajectories).
SHAPES = {1: spiral_44, 2: helix_46}
#: The shapes built from the trajectory FMU's path parameters (:func:`reference_of`):
#: 3 = helix (:func:`helix`), 4 = waypoints (:class:`WaypointPath`).
PATH_SHAPES = (3, 4)


# ---------------------------------------------------------------------------
# shape 3: helix
# ---------------------------------------------------------------------------
def _finite(name, value):
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ValueError(f"{name} = {value!r} is not a finite number")


def helix(R_path, U_path, vz_path, z0_path=0.0):
    """A helix about the vertical axis through the earth-frame origin, flown at
    ``U_path`` along the path (shape 3; eq. (46) generalised).

    ``x_r = R cos(w t)``, ``y_r = R sin(w t)``, ``z_r = z0 + vz t`` with the
    horizontal angular rate ``w = sqrt(U^2 - vz^2) / R`` [rad/s]: the start
    (``t = 0``) is ``(R, 0, z0)``, the turn is from x towards y (counter-clockwise
    in the x-y plane, as (46)), and the speed along the 3-D path is ``U``. With
    ``R = 40``, ``U = sqrt(2^2 + 0.2^2)``, ``vz = -0.2``, ``z0 = -2`` it is (46).

    Parameters
    ----------
    R_path : float
        Radius [m], > 0.
    U_path : float
        Speed along the path [m/s], > 0.
    vz_path : float
        Vertical speed [m/s] (z down: negative climbs), ``|vz| < U``.
    z0_path : float
        Depth at ``t = 0`` [m].

    Returns
    -------
    callable
        ``t -> (x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)``.

    Raises
    ------
    ValueError
        Naming the parameter and its value.
    """
    for name, value in (("R_path", R_path), ("U_path", U_path), ("vz_path", vz_path),
                        ("z0_path", z0_path)):
        _finite(name, value)
    if R_path <= 0.0:
        raise ValueError(f"R_path = {R_path!r} must be > 0 (helix radius, m)")
    if U_path <= 0.0:
        raise ValueError(f"U_path = {U_path!r} must be > 0 (speed along the path, m/s)")
    if not abs(vz_path) < U_path:
        raise ValueError(f"vz_path = {vz_path!r} must satisfy |vz_path| < U_path = {U_path!r} "
                         "(the vertical speed is part of the speed along the path)")
    R, vz, z0 = float(R_path), float(vz_path), float(z0_path)
    w = math.sqrt(U_path * U_path - vz * vz) / R
    Rw, Rw2 = R * w, R * w * w

    def helix_path(t):
        s, c = math.sin(w * t), math.cos(w * t)
        return (R * c, R * s, z0 + vz * t,
                -Rw * s, Rw * c, vz,
                -Rw2 * c, -Rw2 * s, 0.0)

    helix_path.rate = w
    return helix_path


# ---------------------------------------------------------------------------
# shape 4: waypoints
# ---------------------------------------------------------------------------
def parse_waypoints(text):
    """The points of a ``waypoints`` string ``"x,y,z; x,y,z; ..."`` (earth frame, m).

    Points are separated by ``;``, coordinates by ``,``; spaces are ignored and a
    trailing ``;`` is allowed.

    Returns
    -------
    list of (float, float, float)

    Raises
    ------
    ValueError
        Naming the string and the point (counted from 1) that is not three finite
        numbers, or fewer than 2 points.
    """
    if not isinstance(text, str):
        raise ValueError(f"waypoints = {text!r} is not a string")
    items = text.split(";")
    if items and not items[-1].strip():
        items = items[:-1]
    points = []
    for k, item in enumerate(items, 1):
        parts = item.split(",")
        try:
            if len(parts) != 3:
                raise ValueError
            p = tuple(float(x) for x in parts)
        except ValueError:
            raise ValueError(f"waypoints = {text!r}: point {k} = {item.strip()!r} is not three "
                             "numbers x,y,z (points are separated by ';', coordinates by ',')"
                             ) from None
        if not all(math.isfinite(x) for x in p):
            raise ValueError(f"waypoints = {text!r}: point {k} = {item.strip()!r} is not finite")
        points.append(p)
    if len(points) < 2:
        raise ValueError(f"waypoints = {text!r}: {len(points)} point(s), a path needs at least 2")
    return points


def _gauss_legendre(n):
    """Nodes and weights of the n-point Gauss-Legendre rule on [-1, 1] (Newton's
    iteration on the Legendre polynomial; Abramowitz & Stegun 25.4.29)."""
    nodes, weights = [], []
    for i in range(1, n + 1):
        x = math.cos(math.pi * (i - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for k in range(2, n + 1):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            dp = n * (x * p1 - p0) / (x * x - 1.0)
            dx = p1 / dp
            x -= dx
            if abs(dx) < 1e-16:
                break
        nodes.append(x)
        weights.append(2.0 / ((1.0 - x * x) * dp * dp))
    return tuple(nodes), tuple(weights)


#: 16 points: exact to rounding for the clothoids here (heading change <= pi/4 each).
_GL_NODES, _GL_WEIGHTS = _gauss_legendre(16)


def _segment_point(seg, u):
    """Position ``(x, y)`` at arc length ``u`` along a segment of linear curvature
    ``k(u) = k0 + k1 u`` from ``(x0, y0)`` with heading ``th0``: lines and arcs in
    closed form, clothoids by 16-point Gauss-Legendre quadrature of
    ``exp(i th(u))`` (a Fresnel integral)."""
    x0, y0, th0, k0, k1 = seg[2], seg[3], seg[4], seg[5], seg[6]
    if k1 == 0.0:
        if k0 == 0.0:
            return x0 + u * math.cos(th0), y0 + u * math.sin(th0)
        th = th0 + k0 * u
        return (x0 + (math.sin(th) - math.sin(th0)) / k0,
                y0 - (math.cos(th) - math.cos(th0)) / k0)
    h = 0.5 * u
    sx = sy = 0.0
    for xi, wi in zip(_GL_NODES, _GL_WEIGHTS):
        w = h * (xi + 1.0)
        th = th0 + w * (k0 + 0.5 * k1 * w)
        sx += wi * math.cos(th)
        sy += wi * math.sin(th)
    return x0 + h * sx, y0 + h * sy


def _wrap(a):
    """Angle ``a`` [rad] in (-pi, pi]."""
    a = math.fmod(a, 2.0 * math.pi)
    if a <= -math.pi:
        a += 2.0 * math.pi
    elif a > math.pi:
        a -= 2.0 * math.pi
    return a


def _turn_shape(delta, R):
    """The symmetric clothoid-arc-clothoid turn of deflection ``delta`` [rad] and arc
    radius ``R`` [m]: ``(Ls, La, T)``, the length of each clothoid, of the arc and the
    tangent length (vertex to the start of the first clothoid), with
    ``T = k + (R + p) tan(|delta|/2)``, ``p`` the shift of the arc and ``k`` the
    abscissa of its centre (Fossen 2021, section 12.4; the road-design clothoid).

    Each clothoid turns the heading by ``|delta|/4`` (``Ls = R |delta| / 2``) and the
    arc by ``|delta|/2``: every turn holds curvature ``1/R`` on its arc."""
    a = abs(delta)
    th_s = 0.25 * a
    Ls = 2.0 * R * th_s
    La = R * (a - 2.0 * th_s)
    xs, ys = _segment_point((0.0, Ls, 0.0, 0.0, 0.0, 0.0, 1.0 / (R * Ls)), Ls)
    p = ys - R * (1.0 - math.cos(th_s))
    k = xs - R * math.sin(th_s)
    return Ls, La, k + (R + p) * math.tan(0.5 * a)


def _smoothstep5(u):
    """Quintic smoothstep ``10u^3 - 15u^4 + 6u^5`` and its first two derivatives
    (zero slope and curvature at u = 0 and 1)."""
    u2 = u * u
    return (u2 * u * (10.0 + u * (-15.0 + 6.0 * u)),
            30.0 * u2 * (1.0 - u) * (1.0 - u),
            60.0 * u * (1.0 + u * (-3.0 + 2.0 * u)))


class WaypointPath:
    """Shape 4: a survey path through waypoints at horizontal speed ``U_path``.

    Geometry (earth frame, z down):

    * the horizontal path starts at the first waypoint at ``t = 0``, runs along
      straight legs between the waypoints' ``(x, y)``, and turns at each interior
      waypoint by a symmetric clothoid - circular arc (radius ``R_turn``) -
      clothoid curve that starts and ends on the two legs (it cuts the corner:
      the path passes inside the waypoint); each clothoid takes a quarter of the
      turn, the arc half, so the curvature rises linearly from 0 to ``1/R_turn``
      and back: heading, curvature, hence velocity and acceleration, are
      continuous;
    * ``U_path`` is the horizontal speed: the horizontal arc length is
      ``s = U_path t``; the speed along the 3-D path is
      ``U_path sqrt(1 + (dz/ds)^2)``, ``U_path`` on level legs;
    * the depth is a function of ``s``: at the waypoints' stations (the start,
      the middle of each turn, the end of the last leg) it is the waypoint's ``z``,
      and between two stations it follows the quintic smoothstep
      ``z_i + (z_{i+1} - z_i) (10u^3 - 15u^4 + 6u^5)``, ``u`` the fraction of the
      way, so ``dz/ds`` and ``d^2z/ds^2`` are zero at the stations; its steepest
      slope is ``15/8 |dz| / ds`` half-way;
    * before ``t = 0`` the path is the first leg extended backwards, after the
      last waypoint (``t >= duration``) the last leg extended straight on at the
      last depth: a controller never sees the reference stop.

    Parameters
    ----------
    waypoints : str or sequence of (x, y, z)
        ``"x,y,z; x,y,z; ..."`` [m] (:func:`parse_waypoints`), at least 2 points,
        consecutive points apart horizontally, no turn back (180 degrees).
    U_path : float
        Horizontal speed [m/s], > 0.
    R_turn : float
        Radius of the turns' arcs [m], > 0; each turn needs the tangent length
        ``T = R_turn f(delta)`` of both its legs, and two turns must fit on the
        leg between them.

    Raises
    ------
    ValueError
        Naming the value: a bad string, fewer than 2 points, a leg without
        horizontal length, a turn back, or turns too tight for the legs
        (naming the waypoint, ``R_turn`` and the largest ``R_turn`` that fits).
    """

    def __init__(self, waypoints, U_path, R_turn):
        text = waypoints if isinstance(waypoints, str) else "; ".join(
            ",".join(repr(float(c)) for c in p) for p in waypoints)
        pts = parse_waypoints(text)
        _finite("U_path", U_path)
        _finite("R_turn", R_turn)
        if U_path <= 0.0:
            raise ValueError(f"U_path = {U_path!r} must be > 0 (horizontal speed, m/s)")
        if R_turn <= 0.0:
            raise ValueError(f"R_turn = {R_turn!r} must be > 0 (turn radius, m)")
        self.points, self.U, self.R = pts, float(U_path), float(R_turn)
        n = len(pts)
        legs, heads = [], []
        for i in range(n - 1):
            dx, dy = pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1]
            L = math.hypot(dx, dy)
            if not L > 1e-6:
                raise ValueError(f"waypoints = {text!r}: waypoints {i + 1} and {i + 2} have the "
                                 "same x, y (each leg needs a horizontal length > 0)")
            legs.append(L)
            heads.append(math.atan2(dy, dx))
        turns = [(0.0, 0.0, 0.0, 0.0)]        # (delta, Ls, La, T) per waypoint
        for i in range(1, n - 1):
            delta = _wrap(heads[i] - heads[i - 1])
            if abs(delta) > math.pi - 1e-6:
                raise ValueError(f"waypoints = {text!r}: the path turns back on itself at "
                                 f"waypoint {i + 1} (turn of 180 degrees)")
            if abs(delta) < 1e-12:
                turns.append((0.0, 0.0, 0.0, 0.0))
            else:
                turns.append((delta, *_turn_shape(delta, self.R)))
        turns.append((0.0, 0.0, 0.0, 0.0))
        for i, L in enumerate(legs):
            need = turns[i][3] + turns[i + 1][3]
            if need > L * (1.0 + 1e-12):
                who = [str(j + 1) for j in (i, i + 1) if turns[j][3] > 0.0]
                fits = self.R * L / need
                two = len(who) > 1
                raise ValueError(
                    f"waypoints: the turn{'s' if two else ''} at waypoint{'s' if two else ''} "
                    f"{' and '.join(who)} with R_turn = {R_turn!r} m need{'' if two else 's'} "
                    f"{need:.6g} m of the {L:.6g} m leg from waypoint {i + 1} to {i + 2}: "
                    f"R_turn <= {fits:.6g} m fits there (or move the waypoints apart)")
        # segments: (s_start, length, x0, y0, th0, k0, k1)
        segs = []
        s = 0.0
        x, y = pts[0][0], pts[0][1]
        stations = [0.0]

        def add(length, th0, k0, k1):
            nonlocal s, x, y
            if length <= 0.0:
                return
            seg = (s, length, x, y, th0, k0, k1)
            segs.append(seg)
            x, y = _segment_point(seg, length)
            s += length

        for i, L in enumerate(legs):
            h = heads[i]
            add(L - turns[i][3] - turns[i + 1][3], h, 0.0, 0.0)
            if i + 1 < n - 1:
                delta, Ls, La, _ = turns[i + 1]
                if delta == 0.0:
                    stations.append(s)
                    continue
                sg = 1.0 if delta > 0.0 else -1.0
                kap, c = sg / self.R, sg / (self.R * Ls)
                add(Ls, h, 0.0, c)
                stations.append(s + 0.5 * La)
                add(La, h + 0.5 * kap * Ls, kap, 0.0)
                add(Ls, h + kap * (0.5 * Ls + La), kap, -c)
        stations.append(s)
        self._segs = segs
        self._starts = [g[0] for g in segs]
        self._end = (x, y, heads[-1])
        self._stations = stations
        self._depths = [p[2] for p in pts]
        #: Horizontal length of the path from the first to the last waypoint [m].
        self.length = s
        #: Time at the last waypoint [s] (``length / U_path``).
        self.duration = s / self.U
        #: Per interior waypoint (counted from 1): ``(waypoint, turn angle [rad],
        #: tangent length [m])``.
        self.turns = [(i + 1, t[0], t[3]) for i, t in enumerate(turns) if t[0] != 0.0]

    def horizontal(self, s):
        """``(x, y, heading, curvature)`` at horizontal arc length ``s`` [m]."""
        if s <= 0.0:
            g = self._segs[0]
            return (g[2] + s * math.cos(g[4]), g[3] + s * math.sin(g[4]), g[4], 0.0)
        if s >= self.length:
            x, y, th = self._end
            u = s - self.length
            return x + u * math.cos(th), y + u * math.sin(th), th, 0.0
        g = self._segs[bisect.bisect_right(self._starts, s) - 1]
        u = s - g[0]
        x, y = _segment_point(g, u)
        return x, y, g[4] + u * (g[5] + 0.5 * g[6] * u), g[5] + g[6] * u

    def depth(self, s):
        """``(z, dz/ds, d^2z/ds^2)`` at horizontal arc length ``s`` [m, -, 1/m]."""
        S, Z = self._stations, self._depths
        if s <= S[0]:
            return Z[0], 0.0, 0.0
        if s >= S[-1]:
            return Z[-1], 0.0, 0.0
        k = bisect.bisect_right(S, s) - 1
        ds, dz = S[k + 1] - S[k], Z[k + 1] - Z[k]
        f, f1, f2 = _smoothstep5((s - S[k]) / ds)
        return Z[k] + dz * f, dz * f1 / ds, dz * f2 / (ds * ds)

    def __call__(self, t):
        U = self.U
        s = U * t
        x, y, th, kap = self.horizontal(s)
        z, z1, z2 = self.depth(s)
        c, sn = math.cos(th), math.sin(th)
        a = U * U * kap
        return (x, y, z, U * c, U * sn, U * z1, -a * sn, a * c, U * U * z2)


def _get(params, name):
    return params[name] if isinstance(params, dict) else getattr(params, name)


def reference_of(params):
    """The reference trajectory that the trajectory FMU's parameters select.

    Parameters
    ----------
    params : TrajectoryParams or dict
        ``shape`` (1 = (44), 2 = (46), 3 = :func:`helix` from ``R_path U_path
        vz_path z0_path``, 4 = :class:`WaypointPath` from ``waypoints U_path
        R_turn``); the path parameters are read only for shapes 3 and 4.

    Returns
    -------
    callable
        ``t -> (x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)``; for shapes
        1 and 2 the functions :data:`SHAPES` holds.

    Raises
    ------
    ValueError
        An unknown shape, or the path parameters' problem (naming the value).
    """
    shape = _get(params, "shape")
    if shape in SHAPES:
        return SHAPES[shape]
    if shape == 3:
        return helix(_get(params, "R_path"), _get(params, "U_path"), _get(params, "vz_path"),
                     _get(params, "z0_path"))
    if shape == 4:
        return WaypointPath(_get(params, "waypoints"), _get(params, "U_path"),
                            _get(params, "R_turn"))
    raise ValueError(f"shape = {shape!r} is not one of 1, 2, {', '.join(map(str, PATH_SHAPES))}")


def path_problem(params):
    """The problem with the path parameters of ``params`` (None if the selected
    shape's path can be built); the message names the value."""
    try:
        reference_of(params)
    except ValueError as e:
        return str(e)
    return None
