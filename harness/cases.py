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
from dataclasses import asdict, dataclass, field

from auvctl import params as _ctl
from auvmodel import vehicle as _vehicle
from auvplant import interface as _plant
from auvplant.disturbances import SCENARIOS as _SCENARIOS
from auvsensors import interface as _sensors

__all__ = ["Case", "CASES", "CHANNELS", "METHODS", "METHOD_LABELS", "PARAMETER_CHECKS", "PRESETS",
           "SELECTORS", "SENSOR_PARAMETER_NAMES", "SWITCH_TIMES", "STATE_NAMES", "method_name", "parameter_problem",
           "run_name", "selector_value"]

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
