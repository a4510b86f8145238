"""The paper's simulation cases (SPEC section 5), methods and vehicle presets,
as plain data the master turns into FMU parameters.

Every model fact here is read from the FMU-side packages, never typed again:
selector names and values from :data:`auvctl.params.SELECTORS`,
:data:`auvplant.interface.SCENARIO_CHOICES` and
:data:`auvplant.interface.SHAPE_CHOICES`; vehicle presets from
:data:`auvmodel.vehicle.PRESETS`; the state names from
:data:`auvmodel.vehicle.STATE_NAMES`; the cases' initial states from
:data:`auvplant.interface.CASE_INITIAL_STATES`; the disturbance switching
instants from :data:`auvplant.disturbances.SCENARIOS`; parameter rules from the
FMUs' own checks (:data:`PARAMETER_CHECKS`). ``tests/test_consistency.py``
checks the built FMUs, their documentation, the README, the CLI and the study
files against these tables.
"""
import math
from dataclasses import asdict, dataclass, field

from auvctl import params as _ctl
from auvmodel import vehicle as _vehicle
from auvplant import interface as _plant
from auvplant.disturbances import SCENARIOS as _SCENARIOS
from auvsensors import interface as _sensors

__all__ = ["Case", "CASES", "CHANNELS", "METHODS", "METHOD_LABELS", "NOISE_LEVELS",
           "PARAMETER_CHECKS", "PRESETS", "REDUCED_LIMITS", "SCENARIOS", "Scenario", "SELECTORS",
           "SENSOR_PARAMETER_NAMES", "SWITCH_TIMES", "STATE_NAMES", "method_name",
           "parameter_problem", "run_name", "selector_value", "survey_setup"]

STATE_NAMES = _vehicle.STATE_NAMES
#: Controller channels (surge, pitch, yaw) of the per-channel gains and estimates.
CHANNELS = _ctl.CHANNELS

#: Controller ``method`` values (SPEC section 3): name -> FMI Integer value.
METHODS = dict(_ctl.METHODS)
METHOD_LABELS = {"BSMC": "Method 1 (BSMC)", "BDSC_ESO": "Method 2 (BDSC-ESO)",
                 "NTSMC": "Method 3 (NTSMC)", "Proposed": "Method 4 (Proposed)"}


def _names(choices):
    return {name: value for value, name, _ in choices}


#: Value names of every selector parameter, per FMU (SPEC sections 3 and 6): the FMUs'
#: own choice tables, as ``{fmu: {selector: {name: value}}}``. Selectors are FMI Integers.
SELECTORS = {
    "controller": {name: _names(choices) for name, choices in _ctl.SELECTORS.items()},
    "plant": {"scenario": _names(_plant.SCENARIO_CHOICES)},
    "trajectory": {"shape": _names(_plant.SHAPE_CHOICES)},
    "sensors": {},
}

#: The rule an FMU applies to one parameter value: ``check(name, value)`` returns the
#: FMU's own message for a bad value, None for a good one (or a name it has no rule for).
PARAMETER_CHECKS = {"controller": _ctl.parameter_problem,
                    "plant": _plant.plant_parameter_problem,
                    "trajectory": _plant.trajectory_parameter_problem,
                    "sensors": _sensors.sensor_parameter_problem}
#: The navigation sensors' parameters (``NavigationSensors.fmu``, SPEC section 6).
SENSOR_PARAMETER_NAMES = tuple(v.name for v in _sensors.SENSOR_PARAMETERS)


def parameter_problem(fmu, name, value):
    """What ``fmu`` (``controller``, ``plant``, ``trajectory``, ``sensors``) says about ``name = value``
    at initialisation (None if it accepts it); see :data:`PARAMETER_CHECKS`."""
    return PARAMETER_CHECKS[fmu](name, value)


def selector_value(fmu, name, value):
    """The integer of selector ``name`` of ``fmu`` (``controller``, ``plant`` or
    ``trajectory``) given by its name (``"BSMC"``) or its number (``1``, ``"1"``).

    Raises
    ------
    ValueError
        naming the variable, the value and the valid choices.
    """
    table = SELECTORS[fmu][name]
    if isinstance(value, str):
        text = value.strip()
        if text in table:
            return table[text]
        try:
            number = int(text)
        except ValueError:
            number = None
    elif isinstance(value, bool):
        number = None
    elif isinstance(value, int) or (isinstance(value, float) and value.is_integer()):
        number = int(value)
    else:
        number = None
    if number not in table.values():
        raise ValueError(f"bad value {value!r} for {name}: choose one of "
                         + ", ".join(f"{n} ({v})" for n, v in table.items()))
    return number


def method_name(value):
    """``"BSMC"`` for ``1``, ``"1"`` or ``"BSMC"`` (the controller's ``method``)."""
    number = selector_value("controller", "method", value)
    return next(n for n, v in METHODS.items() if v == number)


#: Vehicle presets (SPEC section 1), :data:`auvmodel.vehicle.PRESETS` as ``{name: {m1: ...}}``;
#: the same values go to the plant and to the controller model.
PRESETS = {name: asdict(p) for name, p in _vehicle.PRESETS.items()}

#: Disturbance switching instants of both scenarios [s] (the plant's breakpoints).
SWITCH_TIMES = _SCENARIOS[1].breakpoints


@dataclass(frozen=True)
class Case:
    """One simulation case: trajectory shape, disturbance scenario, initial state."""
    number: int
    title: str
    shape: int
    scenario: int
    x0: tuple
    T: float = 150.0
    switches: tuple = field(default=SWITCH_TIMES)

    def plant_params(self):
        return {**{n + "0": v for n, v in zip(STATE_NAMES, self.x0)}, "scenario": self.scenario}


_SHAPE, _SCENARIO = SELECTORS["trajectory"]["shape"], SELECTORS["plant"]["scenario"]
CASES = {
    1: Case(1, "Case 1: variable-pitch spiral (44), small disturbance (45) on 50-100 s",
            shape=_SHAPE["spiral_44"], scenario=_SCENARIO["case1"], x0=_plant.CASE_INITIAL_STATES[1],
            switches=_SCENARIOS[_SCENARIO["case1"]].breakpoints),
    2: Case(2, "Case 2: helix (46), persistent multi-frequency disturbance (47)",
            shape=_SHAPE["helix_46"], scenario=_SCENARIO["case2"], x0=_plant.CASE_INITIAL_STATES[2],
            switches=_SCENARIOS[_SCENARIO["case2"]].breakpoints),
}


def run_name(case, method, preset="benchmark", tag=""):
    """File stem of a run, e.g. ``case1_Proposed_benchmark``."""
    return f"case{case}_{method}_{preset}" + (f"_{tag}" if tag else "")


# -- named scenarios beyond the paper (the sea and the mission) -------------------------
#: Navigation-sensor noise levels, ``(sigma_position [m], sigma_attitude [rad],
#: sigma_velocity [m/s], sigma_rate [rad/s])``: ``mid`` is a USBL/INS position, a
#: fibre-optic gyro's attitude, a DVL's velocity and a gyro's rates at survey quality
#: (0.2 m / 0.01 rad / 0.03 m/s / 0.005 rad/s); ``low`` half of it, ``high`` twice.
NOISE_LEVELS = {
    "off": (0.0, 0.0, 0.0, 0.0),
    "low": (0.1, 0.005, 0.015, 0.0025),
    "mid": (0.2, 0.01, 0.03, 0.005),
    "high": (0.4, 0.02, 0.06, 0.01),
}
#: Reduced actuator limits per preset [N, N.m, N.m]: ``benchmark`` 300 N / 60 N.m (60 % of
#: its :data:`auvmodel.vehicle.REALISTIC_LIMITS`), ``remus100`` the same 60 %.
REDUCED_LIMITS = {name: {k: 0.6 * v for k, v in lim.items()}
                  for name, lim in _vehicle.REALISTIC_LIMITS.items()}
#: Horizontal speed [m/s] and turn radius [m] of the named survey (REMUS 100 cruise speed
#: 1.5 m/s; 10 m turns fit the 40 m line spacing, at most 14.12 m does).
SURVEY_U, SURVEY_R_TURN = 1.5, 10.0


def noise_parameters(level, seed=1):
    """The sensors' parameters of a :data:`NOISE_LEVELS` level (and ``seed``)."""
    sp, sa, sv, sr = NOISE_LEVELS[level]
    return {"sigma_position": sp, "sigma_attitude": sa, "sigma_velocity": sv, "sigma_rate": sr,
            "seed": seed}


def survey_setup(waypoints=_plant.LAWNMOWER, U_path=SURVEY_U, R_turn=SURVEY_R_TURN):
    """The plant and trajectory parameters and the end time [s] of a waypoint survey
    (shape 4) whose vehicle starts on the path: at the first waypoint, heading along the
    first leg at ``U_path``, without the paper's disturbance; the run ends 10-20 s after
    the last waypoint. Returns ``(plant, trajectory, T)``."""
    from auvplant.trajectories import WaypointPath
    path = WaypointPath(waypoints, U_path, R_turn)
    x0, y0, z0 = path.points[0][:3]
    x1, y1 = path.points[1][:2]
    plant = {"scenario": 0, "x0": x0, "y0": y0, "z0": z0, "theta0": 0.0,
             "psi0": math.atan2(y1 - y0, x1 - x0), "u0": float(U_path), "v0": 0.0, "w0": 0.0,
             "q0": 0.0, "r0": 0.0}
    trajectory = {"shape": SELECTORS["trajectory"]["shape"]["waypoints"], "waypoints": waypoints,
                  "U_path": float(U_path), "R_turn": float(R_turn)}
    return plant, trajectory, 10.0 * math.ceil(path.duration / 10.0 + 1.0)


@dataclass(frozen=True)
class Scenario:
    """A named run beyond the paper: the FMU parameters it sets on top of a paper case.

    ``case`` is the paper case it starts from (its initial state, disturbance and path
    unless the scenario sets them); ``T`` None keeps the case's end time; ``sensors``
    None runs without the sensor FMU. A user's ``--set`` values override these.
    """
    name: str
    title: str
    case: int = 1
    controller: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    trajectory: dict = field(default_factory=dict)
    sensors: dict = None
    T: float = None


def _survey():
    plant, trajectory, T = survey_setup()
    return Scenario("survey", f"lawnmower survey (4 lines of 200 m, 40 m apart, 20 m deep) at "
                              f"{SURVEY_U:g} m/s, turns of {SURVEY_R_TURN:g} m, no disturbance",
                    plant=plant, trajectory=trajectory, T=T)


#: The named scenarios (``auv-harness run --scenario NAME``, the scenario benchmark):
#: each changes one thing of a paper case (default case 1), or flies the survey.
SCENARIOS = {s.name: s for s in (
    Scenario("current", "a 0.5 m/s current across the start heading (beta_c = pi/2, "
                        "horizontal), unknown to the controller",
             plant={"V_c": 0.5, "beta_c": 1.5707963267948966}),
    Scenario("noise", "navigation-sensor noise 'mid' (0.2 m, 0.01 rad, 0.03 m/s, "
                      "0.005 rad/s), seed 1", sensors=noise_parameters("mid")),
    Scenario("delay", "a 0.2 s measurement delay (the sensors' transport delay)",
             sensors={"delay": 0.2}),
    _survey(),
)}
