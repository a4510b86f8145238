"""Interface tables of the plant and reference-trajectory FMUs (SPEC section 6),
written in the :data:`fmislave.variables.Variable` record every FMU's table uses.

The FMU slaves register their variables from these tables and check their
parameters with the rules here (:func:`validate_plant_params`,
:func:`validate_trajectory_params`); the build (``fmubuild``) takes units, bounds,
selector values and documentation from them.
"""
import math

from fmislave.variables import Variable, params_class, selector

from auvmodel.vehicle import (LIMIT_SOURCES, REALISTIC_LIMITS,  # noqa: F401
                             STATE_NAMES, STATE_DOC, STATE_UNITS, VEHICLE_DOC,
                             VEHICLE_PARAMETER_NAMES, VehicleParams, validate_vehicle,
                             vehicle_problem)

from .current import DEFAULT_T_C, OceanCurrent
from .disturbances import SCENARIOS
from .plant import Actuator
from .trajectories import PATH_SHAPES, SHAPES, parse_waypoints, path_problem

__all__ = ["Variable", "SCENARIO_CHOICES", "MAX_SUBSTEPS", "ACTUATOR_PARAMETERS", "ACTUATOR_NAMES",
           "APPLIED_NAMES", "REALISTIC_LIMITS", "LIMIT_SOURCES", "PLANT_PARAMETERS", "PLANT_INPUTS",
           "PLANT_OUTPUTS", "SHAPE_CHOICES", "LAWNMOWER", "PATH_PARAMETERS", "PATH_NAMES",
           "TRAJECTORY_PARAMETERS",
           "TRAJECTORY_OUTPUTS", "STATE_NAMES", "VEHICLE_DOC", "CASE_INITIAL_STATES",
           "params_class", "PlantParams", "TrajectoryParams", "plant_parameter_problem",
           "trajectory_parameter_problem", "validate_plant_params", "validate_trajectory_params",
           "SHAPE_READS", "trajectory_warnings",
           "vehicle_of", "actuator_of", "PITCH_LIMIT", "CURRENT_PARAMETERS", "CURRENT_NAMES",
           "current_of"]

#: The plant stops at the pitch singularity of the kinematics (2): a step whose
#: end state has ``|theta| >= PITCH_LIMIT`` [rad] is rejected and the FMU cannot
#: continue (SPEC section 6). The margin 1e-3 rad below pi/2 is where
#: ``1 / cos(theta)`` in (2) reaches 1000: the yaw and depth kinematics are then
#: no longer resolved by the plant's RK4 step. It is the harness's stopping rule
#: too (``harness.cosim.master.MAX_PITCH`` is this value), so a run the harness
#: stops ends at the same step with or without the plant's own check.
PITCH_LIMIT = 0.5 * math.pi - 1e-3

#: Initial states of SPEC section 5 (case -> state in STATE_NAMES order).
CASE_INITIAL_STATES = {
    1: (-5.0, 45.0, 3.0, 0.0, 0.0, 0.15, 0.0, 0.0, 0.0, 0.0),
    2: (45.0, 5.0, 0.0, 0.0, 0.0, 0.5, 0.2, 0.2, 0.0, 0.0),
}

#: Values of the plant's ``scenario`` selector (an FMI Integer, SPEC section 6).
SCENARIO_CHOICES = ((0, "none", "no disturbance"),
                    (1, "case1", "eq. (45), on for 50 <= t <= 100 s"),
                    (2, "case2", "eq. (47), piecewise, always on"))
#: Upper bound of ``n_substeps`` (a step costs n_substeps RK4 steps).
MAX_SUBSTEPS = 1000

#: The actuator model's parameters (:class:`auvplant.plant.Actuator`); every default
#: leaves the command as it is.
ACTUATOR_PARAMETERS = (
    Variable("X_max", 0.0, "N", "actuator limit |X_applied| <= X_max; 0 = no limit", "fixed",
             "real", 0.0),
    Variable("M_max", 0.0, "N.m", "actuator limit |M_applied| <= M_max; 0 = no limit",
             "fixed", "real", 0.0),
    Variable("N_max", 0.0, "N.m", "actuator limit |N_applied| <= N_max; 0 = no limit",
             "fixed", "real", 0.0),
    Variable("T_thruster", 0.0, "s", "first-order actuator lag a' = (sat(cmd) - a) / T; "
             "0 = no lag", "fixed", "real", 0.0),
)
ACTUATOR_NAMES = tuple(v.name for v in ACTUATOR_PARAMETERS)
#: The plant's applied-force outputs (the mean over the last step, after the actuator).
APPLIED_NAMES = ("X_applied", "M_applied", "N_applied")

#: The ocean current's parameters (:mod:`auvplant.current`, SPEC section 6.3); the defaults
#: (``V_c = sigma_c = 0``) are no current, the plant of (2)-(3) bit for bit.
CURRENT_PARAMETERS = (
    Variable("V_c", 0.0, "m/s", "ocean current speed (its mean with sigma_c > 0); 0 = no current",
             "fixed", "real", 0.0),
    Variable("beta_c", 0.0, "rad", "current direction in the horizontal plane (Fossen: "
             "v_c^n = V_c (cos alpha_c cos beta_c, sin beta_c, sin alpha_c cos beta_c))", "fixed"),
    Variable("alpha_c", 0.0, "rad", "current vertical angle (positive: downwards, z down)",
             "fixed", "real", -0.5 * math.pi, 0.5 * math.pi),
    Variable("T_c", DEFAULT_T_C, "s", "time constant of the Gauss-Markov current speed (> 0)",
             "fixed", "real", 0.0),
    Variable("sigma_c", 0.0, "m/s", "stationary standard deviation of the Gauss-Markov current "
             "speed; 0 = constant speed V_c", "fixed", "real", 0.0),
    Variable("seed_c", 0, "", "seed of the current speed's noise (same seed, same sequence)",
             "fixed", "integer", 0, 2147483647),
)
CURRENT_NAMES = tuple(v.name for v in CURRENT_PARAMETERS)

PLANT_PARAMETERS = (
    *(Variable(n, float(getattr(VehicleParams(), n)), unit, what, "fixed", "real", 0.0)
      for n, (unit, what) in VEHICLE_DOC.items()),
    *(Variable(n + "0", float(x0), unit, "initial " + doc, "fixed", "real",
               *((-0.5 * math.pi, 0.5 * math.pi) if n == "theta" else (None, None)))
      for n, x0, unit, doc in zip(STATE_NAMES, CASE_INITIAL_STATES[1], STATE_UNITS, STATE_DOC)),
    selector("scenario", 0, "disturbance scenario (selects the disturbance only)",
             SCENARIO_CHOICES),
    Variable("n_substeps", 1, "", "Runge-Kutta-4 steps per communication step", "fixed",
             "integer", 1, MAX_SUBSTEPS),
    *ACTUATOR_PARAMETERS,
    *CURRENT_PARAMETERS,
)

PLANT_INPUTS = (
    Variable("X", 0.0, "N", "surge force"),
    Variable("M", 0.0, "N.m", "pitch moment"),
    Variable("N", 0.0, "N.m", "yaw moment"),
    Variable("tau_du_ext", 0.0, "N", "additive surge disturbance"),
    Variable("tau_dv_ext", 0.0, "N", "additive sway disturbance"),
    Variable("tau_dw_ext", 0.0, "N", "additive heave disturbance"),
    Variable("tau_dq_ext", 0.0, "N.m", "additive pitch disturbance"),
    Variable("tau_dr_ext", 0.0, "N.m", "additive yaw disturbance"),
)

PLANT_OUTPUTS = (
    *(Variable(n, None, unit, doc) for n, unit, doc in zip(STATE_NAMES, STATE_UNITS, STATE_DOC)),
    Variable("tau_du", None, "N", "true lumped surge disturbance (scenario + external)"),
    Variable("tau_dv", None, "N", "true lumped sway disturbance"),
    Variable("tau_dw", None, "N", "true lumped heave disturbance"),
    Variable("tau_dq", None, "N.m", "true lumped pitch disturbance"),
    Variable("tau_dr", None, "N.m", "true lumped yaw disturbance"),
    Variable("X_applied", None, "N", "surge force applied over the last step, after the "
             "actuator model (its mean: impulse / h)"),
    Variable("M_applied", None, "N.m", "pitch moment applied over the last step (mean)"),
    Variable("N_applied", None, "N.m", "yaw moment applied over the last step (mean)"),
)

#: Values of the trajectory's ``shape`` selector (an FMI Integer).
SHAPE_CHOICES = ((1, "spiral_44", "variable-pitch spiral, eq. (44)"),
                 (2, "helix_46", "helix, eq. (46)"),
                 (3, "helix", "helix of R_path, U_path, vz_path, z0_path"),
                 (4, "waypoints", "survey path through waypoints at U_path, turns of R_turn"))

#: Default ``waypoints``: a lawnmower survey, 4 lines of 200 m, 40 m apart, at 20 m depth.
LAWNMOWER = ("0,0,20; 200,0,20; 200,40,20; 0,40,20; "
             "0,80,20; 200,80,20; 200,120,20; 0,120,20")

#: The path parameters (shapes 3 and 4, :func:`auvplant.trajectories.reference_of`).
PATH_PARAMETERS = (
    Variable("R_path", 40.0, "m", "helix radius (shape 3), > 0", "fixed", "real", 0.0),
    Variable("U_path", 2.0, "m/s", "speed along the path: 3-D for the helix (shape 3), "
             "horizontal for the waypoints (shape 4), > 0", "fixed", "real", 0.0),
    Variable("vz_path", -0.2, "m/s", "vertical speed of the helix, z down (shape 3), "
             "|vz_path| < U_path", "fixed"),
    Variable("z0_path", -2.0, "m", "depth of the helix at t = 0 (shape 3)", "fixed"),
    Variable("waypoints", LAWNMOWER, "", "waypoints \"x,y,z; x,y,z; ...\" [m], earth frame, "
             "at least 2 (shape 4)", "fixed", "string"),
    Variable("R_turn", 10.0, "m", "radius of the turns at the waypoints (shape 4), > 0", "fixed",
             "real", 0.0),
)
PATH_NAMES = tuple(v.name for v in PATH_PARAMETERS)

TRAJECTORY_PARAMETERS = (
    selector("shape", 1, "reference trajectory", SHAPE_CHOICES),
    *PATH_PARAMETERS,
)

TRAJECTORY_OUTPUTS = (
    Variable("x_r", None, "m", "reference position x_r"),
    Variable("y_r", None, "m", "reference position y_r"),
    Variable("z_r", None, "m", "reference position z_r"),
    Variable("xd_r", None, "m/s", "reference velocity x_r'"),
    Variable("yd_r", None, "m/s", "reference velocity y_r'"),
    Variable("zd_r", None, "m/s", "reference velocity z_r'"),
    Variable("xdd_r", None, "m/s2", "reference acceleration x_r''"),
    Variable("ydd_r", None, "m/s2", "reference acceleration y_r''"),
    Variable("zdd_r", None, "m/s2", "reference acceleration z_r''"),
)

PlantParams = params_class("PlantParams", PLANT_PARAMETERS,
                           "Parameters of AUVPlant.fmu (see PLANT_PARAMETERS).")
TrajectoryParams = params_class("TrajectoryParams", TRAJECTORY_PARAMETERS,
                                "Parameters of ReferenceTrajectory.fmu.")


_INITIAL_STATE = {n + "0" for n in STATE_NAMES}


def plant_parameter_problem(name, value):
    """The problem with one plant parameter ``name = value`` (None if valid, or if
    ``name`` is not a plant parameter); the message names both.

    Rules: the vehicle follows :func:`auvmodel.vehicle.vehicle_problem`; the
    initial state is finite, with ``|theta0| < pi/2`` (eq. (2)); ``scenario`` is
    one of :data:`SCENARIO_CHOICES`; ``1 <= n_substeps <=`` :data:`MAX_SUBSTEPS`;
    the actuator's ``X_max M_max N_max T_thruster`` are finite and ``>= 0`` (0 = no limit,
    no lag); the current's ``V_c``, ``sigma_c`` are finite and ``>= 0``, ``beta_c`` finite,
    ``|alpha_c| <= pi/2``, ``T_c`` finite and ``> 0``, ``0 <= seed_c <= 2^31 - 1``.
    """
    if name in VEHICLE_PARAMETER_NAMES:
        return vehicle_problem(name, value)
    if name in _INITIAL_STATE:
        if not math.isfinite(value):
            return f"{name} = {value!r} is not a finite number"
        if name == "theta0" and not abs(value) < 0.5 * math.pi:
            return f"theta0 = {value!r} must satisfy |theta0| < pi/2 (eq. (2))"
    elif name == "scenario":
        if value not in SCENARIOS:
            allowed = ", ".join(f"{v}={n}" for v, n, _ in SCENARIO_CHOICES)
            return f"scenario = {value!r} is not one of {allowed}"
    elif name == "n_substeps":
        if not 1 <= value <= MAX_SUBSTEPS:
            return f"n_substeps = {value!r} must lie in 1..{MAX_SUBSTEPS}"
    elif name in ACTUATOR_NAMES:
        if not math.isfinite(value):
            return f"{name} = {value!r} is not a finite number"
        if value < 0.0:
            what = "no lag" if name == "T_thruster" else "no limit"
            return f"{name} = {value!r} must be >= 0 (0 = {what})"
    elif name in CURRENT_NAMES:
        if name == "seed_c":
            if not 0 <= value <= 2147483647:
                return f"seed_c = {value!r} must lie in 0..2147483647"
            return None
        if not math.isfinite(value):
            return f"{name} = {value!r} is not a finite number"
        if name in ("V_c", "sigma_c") and value < 0.0:
            return f"{name} = {value!r} must be >= 0 (m/s)"
        if name == "T_c" and not value > 0.0:
            return f"T_c = {value!r} must be > 0 (s)"
        if name == "alpha_c" and not abs(value) <= 0.5 * math.pi:
            return f"alpha_c = {value!r} must satisfy |alpha_c| <= pi/2"
    return None


def vehicle_of(p):
    """The plant's vehicle as :class:`auvmodel.vehicle.VehicleParams`."""
    return VehicleParams(**{n: getattr(p, n) for n in VEHICLE_PARAMETER_NAMES})


def actuator_of(p, applied=(0.0, 0.0, 0.0)):
    """The plant's actuator model (:class:`auvplant.plant.Actuator`) from parameters ``p``,
    with the applied force ``applied`` now (the lag's state; thrusters at rest by default)."""
    return Actuator((p.X_max, p.M_max, p.N_max), p.T_thruster, applied)


def current_of(p, state=None):
    """The plant's ocean current (:class:`auvplant.current.OceanCurrent`) from parameters
    ``p``, or None when there is none (``V_c = 0`` and ``sigma_c = 0``: the plant is then
    exactly (2)-(3)); ``state`` = ``[k, V]`` continues a saved one."""
    if p.V_c == 0.0 and p.sigma_c == 0.0:
        return None
    k, V = (0, None) if state is None else state
    return OceanCurrent(p.V_c, p.beta_c, p.alpha_c, p.T_c, p.sigma_c, p.seed_c, k, V)


def validate_plant_params(p):
    """Readable problems with plant parameters ``p`` (empty list if valid): the
    vehicle's first, then :func:`plant_parameter_problem` of the others."""
    problems = validate_vehicle(vehicle_of(p))
    for v in PLANT_PARAMETERS:
        if v.name not in VEHICLE_PARAMETER_NAMES:
            m = plant_parameter_problem(v.name, getattr(p, v.name))
            if m:
                problems.append(m)
    return problems


_POSITIVE = {"R_path": "helix radius, m", "U_path": "speed along the path, m/s",
             "R_turn": "turn radius, m"}


def trajectory_parameter_problem(name, value):
    """The problem with one trajectory parameter (None if valid or not a parameter).

    Rules: ``shape`` is one of :data:`SHAPE_CHOICES`; ``R_path U_path R_turn`` are
    finite and > 0, ``vz_path z0_path`` finite; ``waypoints`` is ``"x,y,z; ..."``
    with at least 2 points of finite numbers
    (:func:`auvplant.trajectories.parse_waypoints`). These hold whatever the shape;
    :func:`validate_trajectory_params` adds the rules between parameters of the
    selected path.
    """
    if name == "shape":
        if value not in SHAPES and value not in PATH_SHAPES:
            allowed = ", ".join(f"{v}={n}" for v, n, _ in SHAPE_CHOICES)
            return f"shape = {value!r} is not one of {allowed}"
    elif name == "waypoints":
        try:
            parse_waypoints(value)
        except ValueError as e:
            return str(e)
    elif name in PATH_NAMES:
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            return f"{name} = {value!r} is not a finite number"
        if name in _POSITIVE and not value > 0.0:
            return f"{name} = {value!r} must be > 0 ({_POSITIVE[name]})"
    return None


#: The path parameters each shape reads (the others it ignores).
SHAPE_READS = {1: (), 2: (), 3: ("R_path", "U_path", "vz_path", "z0_path"),
               4: ("waypoints", "U_path", "R_turn")}


def trajectory_warnings(p):
    """Warnings at initialisation (valid parameters ``p``): path parameters set away from
    their start values that the selected ``shape`` does not read (:data:`SHAPE_READS`),
    e.g. ``waypoints`` with ``shape = 1``."""
    unused = [v.name for v in PATH_PARAMETERS
              if v.name not in SHAPE_READS.get(p.shape, ()) and getattr(p, v.name) != v.start]
    if not unused:
        return []
    name = next((n for v, n, _ in SHAPE_CHOICES if v == p.shape), p.shape)
    return [f"{', '.join(unused)} set, but shape = {p.shape} ({name}) does not read "
            f"{'them' if len(unused) > 1 else 'it'}"]


def validate_trajectory_params(p):
    """Readable problems with the trajectory parameters (empty list if valid):
    :func:`trajectory_parameter_problem` of each, then, for shapes 3 and 4, the
    path's own (:func:`auvplant.trajectories.path_problem`: ``|vz_path| < U_path``;
    legs with a horizontal length, no turn back, turns of ``R_turn`` that fit on
    the legs)."""
    problems = [m for m in (trajectory_parameter_problem(v.name, getattr(p, v.name))
                            for v in TRAJECTORY_PARAMETERS) if m]
    if not problems and p.shape in PATH_SHAPES:
        m = path_problem(p)
        if m:
            problems.append(m)
    return problems
