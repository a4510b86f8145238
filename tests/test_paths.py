"""Survey paths of the trajectory FMU (SPEC section 6): shape 3 (helix) and shape 4
(waypoints with clothoid-arc-clothoid turns), checked numerically: continuity of
position, velocity and acceleration at every join, the analytic derivatives against
finite differences, the turn radius, the speed along the path, the helix against the
paper's eq. (46), the clothoid against scipy's Fresnel integrals, and the refusals."""
import math

import numpy as np
import pytest
from scipy.special import fresnel

from auvplant.interface import (LAWNMOWER, TrajectoryParams, trajectory_parameter_problem,
                                validate_trajectory_params)
from auvplant.trajectories import (WaypointPath, _segment_point, helix, helix_46,
                                   parse_waypoints, reference_of)

U, R = 1.5, 10.0


def lawnmower():
    return WaypointPath(LAWNMOWER, U, R)


def joins(path):
    """The times of every join of two pieces (line, clothoid, arc) of ``path``."""
    return [g[0] / path.U for g in path._segs[1:]] + [path.duration]


def jumps(f, t, eps=1e-6):
    """``|f(t + eps) - f(t - eps)|`` of position, velocity and acceleration (3 norms)."""
    a, b = np.array(f(t - eps)), np.array(f(t + eps))
    d = np.abs(b - a)
    return np.linalg.norm(d[0:3]), np.linalg.norm(d[3:6]), np.linalg.norm(d[6:9])


def line_then_arc(t):
    """A control: a line joined to a circle of radius R at t = 0 (velocity continuous,
    acceleration jumps from 0 to U^2 / R), which the join check must flag."""
    if t < 0.0:
        return (U * t, 0.0, 0.0, U, 0.0, 0.0, 0.0, 0.0, 0.0)
    w = U / R
    return (R * math.sin(w * t), R - R * math.cos(w * t), 0.0,
            U * math.cos(w * t), U * math.sin(w * t), 0.0,
            -U * w * math.sin(w * t), U * w * math.cos(w * t), 0.0)


def test_join_check_can_fail():
    _, dv, da = jumps(line_then_arc, 0.0)
    assert dv < 1e-5 and da == pytest.approx(U * U / R, rel=1e-4)
    # the shrinking-jump check of test_random_paths_are_refused_or_smooth flags it too
    assert not jumps(line_then_arc, 0.0, 1e-6)[2] < 0.2 * jumps(line_then_arc, 0.0, 1e-5)[2]


@pytest.mark.parametrize("path", [
    lawnmower(),
    WaypointPath("0,0,5; 100,0,25; 100,100,10; 30,160,10; 60,230,40", 2.0, 15.0),
    WaypointPath("0,0,0; 80,10,3; 160,-10,3; 240,0,0", 1.0, 40.0),      # gentle turns
    WaypointPath("0,0,10; 50,0,10; 50,50,10", 1.0, 50.0 / (2 * 1.4164)),   # no straight left
], ids=["lawnmower", "depth_changes", "gentle", "tight"])
def test_position_velocity_acceleration_continuous_at_every_join(path):
    ts = joins(path)
    assert len(ts) >= 2
    for t in ts:
        dp, dv, da = jumps(path, t)
        # 2 eps times the bound of the next derivative: speed, U^2/R, jerk U^3/(R Ls)
        assert dp < 2e-6 * 1.1 * path.U * 2, t
        assert dv < 2e-6 * 2 * path.U ** 2 / path.R, t
        assert da < 1e-5, (t, da)


@pytest.mark.parametrize("path", [lawnmower(), WaypointPath(
    "0,0,5; 100,0,25; 100,100,10; 30,160,10; 60,230,40", 2.0, 15.0)], ids=["lawnmower", "depth"])
def test_derivatives_are_the_finite_differences(path):
    """Velocity and acceleration are the derivatives of position and velocity, also
    across joins: central differences with h = 1e-3 s."""
    h = 1e-3
    ts = np.concatenate([np.linspace(-5.0, path.duration + 5.0, 1500),
                         np.array(joins(path)) + 1e-4])
    for t in ts:
        a, b, m = np.array(path(t - h)), np.array(path(t + h)), np.array(path(t))
        assert np.allclose((b[0:3] - a[0:3]) / (2 * h), m[3:6], atol=2e-6), t
        assert np.allclose((b[3:6] - a[3:6]) / (2 * h), m[6:9], atol=5e-5), t


def test_lawnmower_geometry_turn_radius_and_speed():
    path = lawnmower()
    pts = parse_waypoints(LAWNMOWER)
    assert len(pts) == 8 and all(p[2] == 20.0 for p in pts)
    # starts at the first waypoint, ends at the last, at depth 20 all the way
    assert path(0.0)[:3] == pytest.approx(pts[0], abs=1e-12)
    assert path(path.duration)[:3] == pytest.approx(pts[-1], abs=1e-9)
    # 6 turns of 90 degrees, alternating sides in pairs (a lawnmower)
    assert [round(math.degrees(d)) for _, d, _ in path.turns] == [90, 90, -90, -90, 90, 90]
    t = np.linspace(-10.0, path.duration + 10.0, 4000)
    ref = np.array([path(ti) for ti in t])
    assert np.allclose(np.hypot(ref[:, 3], ref[:, 4]), U, rtol=0, atol=1e-12)
    assert np.all(ref[:, 2] == 20.0) and np.all(ref[:, 5] == 0.0) and np.all(ref[:, 8] == 0.0)
    # on the middle of each arc the curvature |v x a| / |v|^3 is 1 / R_turn
    arcs = [g for g in path._segs if g[6] == 0.0 and g[5] != 0.0]
    assert len(arcs) == 6
    for g in arcs:
        for f in (0.1, 0.5, 0.9):
            y = np.array(path((g[0] + f * g[1]) / U))
            v, a = y[3:6], y[6:9]
            assert np.linalg.norm(np.cross(v, a)) / np.linalg.norm(v) ** 3 == pytest.approx(1 / R)
    # the curvature never exceeds 1 / R_turn, and the straight parts lie on the legs
    kappa = np.abs(ref[:, 3] * ref[:, 7] - ref[:, 4] * ref[:, 6]) / U ** 3
    assert kappa.max() == pytest.approx(1 / R, rel=1e-12)
    lines = [g for g in path._segs if g[5] == 0.0 and g[6] == 0.0]
    for g in lines:
        x, y = path((g[0] + 0.5 * g[1]) / U)[:2]
        assert min(abs(y - yy) for yy in (0, 40, 80, 120)) < 1e-9 or min(
            abs(x - xx) for xx in (0, 200)) < 1e-9


def test_depth_changes_are_smooth_and_reach_each_waypoint():
    text = "0,0,5; 100,0,25; 100,100,10; 30,160,10; 60,230,40"
    path = WaypointPath(text, 2.0, 15.0)
    pts = parse_waypoints(text)
    # the waypoint's depth at its station (start, middle of each turn, end)
    for s, p in zip(path._stations, pts):
        x, y, z = path(s / path.U)[:3]
        assert z == pytest.approx(p[2], abs=1e-12)
        assert math.hypot(x - p[0], y - p[1]) < 15.0      # the turn passes inside the corner
    # z' and z'' zero at the stations, and the steepest slope 15/8 dz/ds
    for s in path._stations:
        z, z1, z2 = path.depth(s)
        assert abs(z1) < 1e-12 and abs(z2) < 1e-12
    S = path._stations
    slope = max(abs(path.depth(S[0] + 0.5 * (S[1] - S[0]))[1]), 0)
    assert slope == pytest.approx(15 / 8 * 20 / (S[1] - S[0]))
    # the horizontal speed is U_path, the vertical one U dz/ds
    y = path(0.5 * (S[0] + S[1]) / path.U)
    assert math.hypot(y[3], y[4]) == pytest.approx(2.0) and y[5] == pytest.approx(2.0 * slope)


def test_before_the_start_and_after_the_end_straight_on():
    path = lawnmower()
    y = path(-10.0)
    assert y == pytest.approx((-15.0, 0.0, 20.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-12)
    y = path(path.duration + 10.0)
    assert y == pytest.approx((-15.0, 120.0, 20.0, -1.5, 0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-9)


def test_clothoid_is_the_fresnel_integral():
    """The 16-point Gauss-Legendre clothoid against scipy's Fresnel integrals:
    ``x = a C(s / a)``, ``y = a S(s / a)`` with ``a = sqrt(pi R Ls)``."""
    Rc, Ls = 12.0, 9.0
    a = math.sqrt(math.pi * Rc * Ls)
    for s in np.linspace(0.0, Ls, 17):
        S, C = fresnel(s / a)
        x, y = _segment_point((0.0, Ls, 0.0, 0.0, 0.0, 0.0, 1.0 / (Rc * Ls)), s)
        assert x == pytest.approx(a * C, abs=1e-12) and y == pytest.approx(a * S, abs=1e-12)


def test_helix_shape3_is_eq46():
    """Shape 3 with R = 40, U = |(2, 0.2)|, vz = -0.2, z0 = -2 is eq. (46)."""
    f = reference_of(TrajectoryParams(shape=3, R_path=40.0, U_path=math.hypot(2.0, 0.2),
                                      vz_path=-0.2, z0_path=-2.0))
    for t in np.linspace(0.0, 300.0, 301):
        assert f(t) == pytest.approx(helix_46(t), abs=1e-12)


@pytest.mark.parametrize("R_path, U_path, vz", [(40.0, 2.0, -0.2), (7.5, 1.2, 0.5)])
def test_helix_speed_radius_and_derivatives(R_path, U_path, vz):
    f = helix(R_path, U_path, vz, 3.0)
    h = 1e-4
    for t in np.linspace(0.0, 200.0, 41):
        y = np.array(f(t))
        v, a = y[3:6], y[6:9]
        assert np.linalg.norm(v) == pytest.approx(U_path)
        assert math.hypot(y[0], y[1]) == pytest.approx(R_path) and y[5] == vz
        assert math.hypot(a[0], a[1]) == pytest.approx((U_path ** 2 - vz ** 2) / R_path)
        d = (np.array(f(t + h)) - np.array(f(t - h))) / (2 * h)
        assert np.allclose(d[0:6], y[3:9], atol=1e-7)
    assert f(0.0)[:3] == (R_path, 0.0, 3.0)


@pytest.mark.parametrize("changes, words", [
    ({"R_path": 0.0}, "R_path = 0.0 must be > 0"),
    ({"U_path": -1.0}, "U_path = -1.0 must be > 0"),
    ({"vz_path": 2.0}, "vz_path = 2.0 must satisfy |vz_path| < U_path = 2.0"),
    ({"vz_path": float("nan")}, "vz_path = nan is not a finite number"),
])
def test_helix_refused(changes, words):
    p = TrajectoryParams(shape=3, **changes)
    problems = validate_trajectory_params(p)
    assert len(problems) == 1 and words in problems[0], problems


@pytest.mark.parametrize("text, words", [
    ("", "0 point(s), a path needs at least 2"),
    ("0,0,20", "1 point(s), a path needs at least 2"),
    ("0,0,20; 200,0", "point 2 = '200,0' is not three numbers"),
    ("0,0,20; a,b,c", "point 2 = 'a,b,c' is not three numbers"),
    ("0,0,20;; 10,0,20", "point 2 = '' is not three numbers"),
    ("0,0,20; 1,2,3,4", "point 2 = '1,2,3,4' is not three numbers"),
    ("nan,0,20; 100,0,20", "point 1 = 'nan,0,20' is not finite"),
    ("0,0,20; inf,0,20", "point 2 = 'inf,0,20' is not finite"),
])
def test_bad_strings_refused(text, words):
    m = trajectory_parameter_problem("waypoints", text)
    assert m and m.startswith(f"waypoints = {text!r}") and words in m, m
    # whatever the shape: a bad string is refused at initialisation
    assert validate_trajectory_params(TrajectoryParams(shape=1, waypoints=text)) == [m]


@pytest.mark.parametrize("text, R_turn, words", [
    (LAWNMOWER, 15.0, "the turns at waypoints 2 and 3 with R_turn = 15.0 m need 42.4"),
    ("0,0,0; 100,0,0; 110,10,0", 30.0, "the turn at waypoint 2 with R_turn = 30.0 m needs"),
    ("0,0,0; 0,0,5; 100,0,5", 5.0, "waypoints 1 and 2 have the same x, y"),
    ("0,0,0; 100,0,0; 0,0,0", 5.0, "turns back on itself at waypoint 2"),
])
def test_impossible_paths_refused(text, R_turn, words):
    problems = validate_trajectory_params(TrajectoryParams(shape=4, waypoints=text, R_turn=R_turn))
    assert len(problems) == 1 and words in problems[0], problems


def test_tightest_turn_that_fits_is_accepted():
    """The message's largest R_turn fits (the leg is used up to its end), 1 % more does not."""
    m = validate_trajectory_params(TrajectoryParams(shape=4, R_turn=15.0))[0]
    fits = float(m.split("R_turn <= ")[1].split(" m")[0])
    assert fits == pytest.approx(14.1218, abs=1e-4)
    path = WaypointPath(LAWNMOWER, U, fits * (1 - 1e-7))
    for t in joins(path):
        assert jumps(path, t)[2] < 1e-5
    assert validate_trajectory_params(TrajectoryParams(shape=4, R_turn=fits * 1.01))


def test_defaults_valid_and_shapes_1_2_unchanged():
    assert validate_trajectory_params(TrajectoryParams()) == []
    for shape in (1, 2, 3, 4):
        assert validate_trajectory_params(TrajectoryParams(shape=shape)) == []
    from auvplant.trajectories import SHAPES, spiral_44
    assert reference_of(TrajectoryParams(shape=1)) is spiral_44 is SHAPES[1]
    assert reference_of(TrajectoryParams(shape=2)) is helix_46 is SHAPES[2]


# -- through the FMUs (FMI 2.0 and 3.0) ------------------------------------------------------
SURVEY = "0,0,5; 100,0,25; 100,100,10; 30,160,10"
OUTS = ["x_r", "y_r", "z_r", "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r"]


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def trajectory_fmu(request, fmus, fmus3):
    from harness.cosim.fmu import Slave
    path = (fmus if request.param == 2 else fmus3)["ReferenceTrajectory"]
    s = Slave(path)
    yield s
    s.free()


def _state(s, what, *args):
    """fmpy's FMU-state call ``what`` (get, set, free, serialize, deserialize), FMI 2 or 3."""
    return getattr(s.fmu, f"{what}FMUState")(*args)


@pytest.mark.parametrize("params", [
    {"shape": 4, "waypoints": SURVEY, "U_path": 2.0, "R_turn": 15.0},
    {"shape": 4},                                   # the default lawnmower
    {"shape": 3, "R_path": 25.0, "U_path": 1.2, "vz_path": 0.1, "z0_path": 4.0},
], ids=["survey", "lawnmower", "helix"])
def test_fmu_outputs_are_the_path(trajectory_fmu, params):
    """The FMU's outputs at every communication point are reference_of(params) there."""
    s = trajectory_fmu
    s.setup(0.0, params)
    s.initialize()
    f = reference_of(TrajectoryParams(**params))
    h, t = 0.5, 0.0
    assert s.get(OUTS) == list(f(0.0))
    for _ in range(400):
        s.do_step(t, h)
        t += h
        assert s.get(OUTS) == list(f(t)), t


@pytest.mark.parametrize("params", [
    {"shape": 4, "waypoints": "0,0,20; 200,0"},
    {"shape": 1, "waypoints": "0,0,20"},
    {"shape": 4, "waypoints": "0,0,20; nan,0,20"},
    {"shape": 4, "R_turn": 15.0},
    {"shape": 4, "waypoints": "0,0,0; 100,0,0; 0,0,0"},
    {"shape": 3, "vz_path": -2.5},
], ids=["syntax", "one_point", "nan", "too_tight", "turn_back", "helix_vz"])
def test_fmu_refuses_bad_paths_at_initialisation(trajectory_fmu, params):
    from harness.cosim.fmu import FMUError
    s = trajectory_fmu
    (problem,) = validate_trajectory_params(TrajectoryParams(**params))
    s.setup(0.0, params)
    with pytest.raises(FMUError):
        s.initialize()
    errors = [m for status, _, m in s.messages if status == "error"]
    fn = f"fmi{s.fmi}ExitInitializationMode"
    assert any(fn in m and problem in m for m in errors), (problem, errors)
    # the instance is usable again after a reset
    s.reset()
    s.setup(0.0, {"shape": 4})
    s.initialize()


def test_fmu_string_round_trip_reset_and_states(trajectory_fmu):
    from harness.cosim.fmu import FMUError
    s = trajectory_fmu
    s.setup(0.0, {"shape": 4, "waypoints": SURVEY, "R_turn": 15.0})
    assert s.get(["waypoints"]) == [SURVEY]
    s.initialize()
    s.do_step(0.0, 10.0)
    y10 = s.get(OUTS)
    state = _state(s, "get")
    blob = _state(s, "serialize", state)
    # a fixed parameter: refused after initialisation, the value kept
    with pytest.raises(FMUError):
        s.set({"waypoints": LAWNMOWER})
    assert s.get(["waypoints"]) == [SURVEY]
    # reset: the start value (the lawnmower)
    s.reset()
    s.setup(0.0, {})
    assert s.get(["waypoints"]) == [LAWNMOWER]
    # the FMU state brings the string back, and with it the path
    _state(s, "set", state)
    assert s.get(["waypoints"]) == [SURVEY]
    s.do_step(10.0, 10.0)
    y20 = s.get(OUTS)
    f = WaypointPath(SURVEY, 2.0, 15.0)
    assert y10 == list(f(10.0)) and y20 == list(f(20.0))
    # and so does its serialised copy, in a fresh instance's state machine
    s.reset()
    s.setup(0.0, {"waypoints": "0,0,0; 1,0,0"})
    restored = _state(s, "deserialize", blob)
    _state(s, "set", restored)
    assert s.get(["waypoints"]) == [SURVEY]
    for st in (state, restored):
        _state(s, "free", st)


def test_fmi2_set_string_null_and_bytes_as_given(fmus):
    """fmi2SetString with a NULL string is an error with a log line, nothing set; bytes
    that are not UTF-8 come back as they were and are refused at initialisation."""
    from ctypes import c_char_p, c_uint
    from harness.cosim.fmu import Slave
    s = Slave(fmus["ReferenceTrajectory"])
    try:
        s.setup(0.0, {"shape": 4})
        vr = (c_uint * 1)(s.vr["waypoints"])
        raw = s.fmu.dll.fmi2SetString
        assert raw(s.fmu.component, vr, 1, (c_char_p * 1)(None)) == 3
        assert any("fmi2SetString: value[0]" in m and "is NULL" in m for _, _, m in s.messages)
        assert s.get(["waypoints"]) == [LAWNMOWER]
        assert raw(s.fmu.component, vr, 1, (c_char_p * 1)(b"0,0,\xff; 1,2,3")) == 0
        out = (c_char_p * 1)()
        assert s.fmu.dll.fmi2GetString(s.fmu.component, vr, 1, out) == 0
        assert out[0] == b"0,0,\xff; 1,2,3"
        with pytest.raises(Exception):
            s.initialize()
        assert any("waypoints = '0,0,\\udcff; 1,2,3': point 1" in m for _, _, m in s.messages)
    finally:
        s.free()


# -- the survey example and study ------------------------------------------------------------
def test_survey_study_file_parses(fmus):
    from pathlib import Path
    from harness.studies.study import load_study
    root = Path(__file__).resolve().parents[1]
    s = load_study(root / "studies" / "survey_lawnmower.toml", root / "build")
    assert s.fixed["trajectory.shape"] == 4 and s.fixed["trajectory.waypoints"] == LAWNMOWER
    assert s.fixed["plant.scenario"] == 0 and len(s.methods) == 4
    # long enough for the whole survey at its speed and the largest R_turn of its grid
    assert s.T >= WaypointPath(LAWNMOWER, s.fixed["trajectory.U_path"], 14.0).duration


def test_survey_example_runs_from_elsewhere(fmus, tmp_path):
    """examples/survey.py from another folder, shortened to 40 s: on line 1 from a start on
    the path the error stays below 1 mm."""
    import os
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).resolve().parents[1] / "examples" / "survey.py"
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300, env={**os.environ, "AUV_EXAMPLE_T": "40"})
    assert p.returncode == 0, p.stderr[-3000:]
    line1 = next(ln for ln in p.stdout.splitlines() if ln.startswith("line 1"))
    rms, worst = (float(x) for x in line1.split()[4:6])
    assert rms < 1e-3 and worst < 1e-3, p.stdout
    assert (tmp_path / "results/examples/survey.csv").is_file()


def test_random_paths_are_refused_or_smooth():
    """Random waypoint sets (seeded; steep depth changes included): each is refused with
    a ValueError naming a waypoint, or is continuous at every join, with horizontal
    acceleration <= U_path^2 / R_turn and the horizontal speed U_path."""
    rng = np.random.default_rng(20)
    built = refused = 0
    for _ in range(60):
        n = int(rng.integers(2, 7))
        pts = np.cumsum(rng.uniform(-60.0, 60.0, (n, 3)), axis=0)
        text = "; ".join(",".join(f"{c:.3f}" for c in p) for p in pts)
        R_turn, U_path = float(rng.uniform(1.0, 30.0)), float(rng.uniform(0.3, 3.0))
        try:
            path = WaypointPath(text, U_path, R_turn)
        except ValueError as e:
            assert "waypoint" in str(e), str(e)
            refused += 1
            continue
        built += 1
        for t in joins(path):
            # a continuous quantity's jump shrinks with the gap (10 times here), a
            # discontinuity's does not (the floors: rounding of the values)
            wide, narrow = jumps(path, t, 1e-5), jumps(path, t, 1e-6)
            for w, n_, floor in zip(wide, narrow, (1e-9, 1e-10, 1e-10)):
                assert n_ < 0.2 * w + floor, (t, wide, narrow)
        for t in np.linspace(0.0, path.duration, 200):
            y = path(t)
            assert math.hypot(y[3], y[4]) == pytest.approx(U_path, rel=1e-12)
            assert math.hypot(y[6], y[7]) <= U_path ** 2 / R_turn * (1 + 1e-9)
        assert path(path.duration)[:3] == pytest.approx(parse_waypoints(text)[-1], abs=1e-6)
    assert built > 20 and refused > 5, (built, refused)


def test_cli_sets_waypoints_and_refuses_a_bad_string_in_one_line(fmus, tmp_path):
    """``auv-harness run --set trajectory.waypoints="..."``: the string reaches the FMU (the
    CSV's reference starts at its first waypoint); a bad one stops the run with one line
    naming the value (exit 2)."""
    import subprocess
    import sys
    from pathlib import Path
    from harness import read_csv
    exe = Path(sys.executable).with_name("auv-harness")
    ok = subprocess.run([str(exe), "run", "--T", "1", "--out", str(tmp_path), "--set",
                         "trajectory.shape=4", "--set", "trajectory.waypoints=-5,45,3; 95,45,3"],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    (csv,) = tmp_path.glob("*.csv")
    ref = read_csv(csv).columns(["x_r", "y_r", "z_r", "xd_r"])
    assert ref[0].tolist() == [-5.0, 45.0, 3.0, 2.0]
    bad = subprocess.run([str(exe), "run", "--T", "1", "--out", str(tmp_path), "--set",
                          "trajectory.shape=4", "--set", "trajectory.waypoints=0,0,20; 200,0"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2, (bad.stdout, bad.stderr)
    (line,) = bad.stderr.strip().splitlines()
    assert line.startswith("harness: error: ") and \
        "waypoints = '0,0,20; 200,0': point 2 = '200,0' is not three numbers" in line, line


def test_path_parameters_the_shape_does_not_read_warn():
    from auvplant.interface import trajectory_warnings
    assert trajectory_warnings(TrajectoryParams()) == []
    assert trajectory_warnings(TrajectoryParams(shape=4, R_turn=12.0, U_path=1.0)) == []
    assert trajectory_warnings(TrajectoryParams(shape=1, waypoints="0,0,0; 1,0,0")) == [
        "waypoints set, but shape = 1 (spiral_44) does not read it"]
    assert trajectory_warnings(TrajectoryParams(shape=4, R_path=10.0, z0_path=1.0)) == [
        "R_path, z0_path set, but shape = 4 (waypoints) does not read them"]


def test_fmu_warns_of_waypoints_the_shape_does_not_read(trajectory_fmu):
    s = trajectory_fmu
    s.setup(0.0, {"shape": 2, "waypoints": "0,0,0; 1,0,0"})
    s.initialize()
    assert any(status == "warning" and "waypoints set, but shape = 2 (helix_46) does not read it"
               in m for status, _, m in s.messages), s.messages
    assert s.get(OUTS) == list(helix_46(0.0))
