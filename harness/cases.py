"""The paper's simulation cases (SPEC section 5), methods and vehicle presets,
as plain data the master turns into FMU parameters."""
from dataclasses import dataclass, field

__all__ = ["Case", "CASES", "METHODS", "METHOD_LABELS", "PRESETS", "SELECTORS", "SWITCH_TIMES",
           "STATE_NAMES", "method_name", "run_name", "selector_value"]

STATE_NAMES = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")

#: Controller ``method`` enumeration values (SPEC section 3).
METHODS = {"BSMC": 1, "BDSC_ESO": 2, "NTSMC": 3, "Proposed": 4}
METHOD_LABELS = {"BSMC": "Method 1 (BSMC)", "BDSC_ESO": "Method 2 (BDSC-ESO)",
                 "NTSMC": "Method 3 (NTSMC)", "Proposed": "Method 4 (Proposed)"}

#: Value names of every selector parameter, per FMU (SPEC sections 3 and 6). The FMUs
#: type a selector as an FMI Integer (or, in older builds, an Enumeration); the names
#: are a convenience of the harness, so they live here and work with both.
SELECTORS = {
    "controller": {
        "method": METHODS,
        "sto_discretization": {"explicit": 1, "implicit": 2},
        "yaw_reference_term": {"derivative": 1, "paper_literal": 2},
    },
    "plant": {"scenario": {"none": 0, "case1": 1, "case2": 2}},
    "trajectory": {"shape": {"spiral_44": 1, "helix_46": 2}},
}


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


#: Vehicle presets (SPEC section 1); the same names go to the plant and to the
#: controller model. ``remus100``: Prestero (2001), see plant/REMUS100.md.
PRESETS = {
    "benchmark": dict(m1=215.0, m2=265.0, m3=265.0, m4=80.0, m5=80.0, d1=70.0, d2=100.0,
                      d3=100.0, d4=50.0, d5=50.0, W_GML=36.26),
    "remus100": dict(m1=31.41, m2=65.98, m3=65.98, m4=8.33, m5=8.33, d1=2.43, d2=42.9,
                     d3=42.9, d4=3.0, d5=3.0, W_GML=5.86),
}

#: Disturbance switching instants of both scenarios [s].
SWITCH_TIMES = (50.0, 100.0)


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


CASES = {
    1: Case(1, "Case 1: variable-pitch spiral (44), small disturbance (45) on 50-100 s",
            shape=1, scenario=1, x0=(-5.0, 45.0, 3.0, 0.0, 0.0, 0.15, 0.0, 0.0, 0.0, 0.0)),
    2: Case(2, "Case 2: helix (46), persistent multi-frequency disturbance (47)",
            shape=2, scenario=2, x0=(45.0, 5.0, 0.0, 0.0, 0.0, 0.5, 0.2, 0.2, 0.0, 0.0)),
}


def run_name(case, method, preset="benchmark", tag=""):
    """File stem of a run, e.g. ``case1_Proposed_benchmark``."""
    return f"case{case}_{method}_{preset}" + (f"_{tag}" if tag else "")
