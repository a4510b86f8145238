"""The field configuration: the controller parameters a user at sea sets (SPEC 6.4).

:data:`FIELD` holds every controller parameter whose field value differs from
the FMU's start value (the paper's law); everything not in it keeps its start
value. It is the single source of

* the SSP parameter set ``field`` (``resources/field.ssv`` in ``AUVClosedLoop.ssp``),
* the harness preset ``auv-harness run --field``,
* the table "Field configuration" in the controller FMU's documentation.

The actuator limits ``X_max M_max N_max`` and the controller's vehicle model are
not part of it: they belong to the vehicle (set them to its own values; the
FMU documentation lists the presets' realistic limits). :data:`FIELD_BASIS` says
how the values were chosen.
"""
import math

from .params import PARAMETERS, parameter_problem
from auvmodel.vehicle import VEHICLE_PARAMETER_NAMES

__all__ = ["FIELD", "FIELD_BASIS", "VEHICLE_SPECIFIC", "field_problems", "field_rows"]

#: Controller parameter -> field value (only those that differ from the start value).
FIELD = {
    "T_q": 0.3,
    "T_r": 0.5,
    "kinematic_law": 2,
    "rate_bound": 2,
    "flow_estimate": 2,
    "saturation_handling": 2,
    "observer_force": 2,
    "phi_layer": 0.05,
    "measurement_filter": 2,
    "L_position": 1.24,
    "L_attitude": 2.64,
    "L_rate": 1.68,
    "L_los": 2.45,
    "Proposed_k1_u": 2.96,
    "Proposed_k1_q": 2.96,
    "Proposed_k1_r": 2.96,
    "Proposed_k2_u": 8.29,
    "Proposed_k2_q": 8.29,
    "Proposed_k2_r": 8.29,
}

#: How :data:`FIELD` was chosen (shown with the table in the FMU documentation).
FIELD_BASIS = ("the selectors, phi_layer, T_q and T_r by hand (the extensions of SPEC 6.1 with "
               "the path-following rate bound, the current estimate, the measurement filter and "
               "the boundary layer); L_position, L_attitude, L_rate, L_los and Proposed's k1 and "
               "k2 (each for u, q, r) by the robust tuning over the scenario suite "
               "(harness.studies.field_tune, studies/field_tuning_Proposed.json): the best of 32 "
               "Sobol candidates, the initial population of differential evolution (its "
               "generations were not run), each on a tuning set of 49 runs (current, noise, "
               "delay, limits, lag on the nominal plant and 2 plant draws, a helix), objective "
               "23.9 m for the hand values and 1.74 m tuned; on a holdout set of 72 runs (other "
               "currents and draws, Jacobi, the 0.2 s delay, the 40 m helix, the survey) 6.87 m "
               "and 0.67 m; rounded to 3 digits")

#: Parameters a field configuration leaves to the vehicle.
VEHICLE_SPECIFIC = frozenset(VEHICLE_PARAMETER_NAMES) | {"X_max", "M_max", "N_max"}

_BY_NAME = {v.name: v for v in PARAMETERS}


def field_problems(field=None):
    """Readable problems of a field configuration (empty if valid): each name is a
    controller parameter that is not vehicle-specific (:data:`VEHICLE_SPECIFIC`), its
    value is valid (:func:`auvctl.params.parameter_problem`) and differs from the
    start value."""
    field = FIELD if field is None else field
    out = []
    for name, value in field.items():
        v = _BY_NAME.get(name)
        if v is None:
            out.append(f"field: {name} is not a controller parameter")
            continue
        if name in VEHICLE_SPECIFIC:
            out.append(f"field: {name} = {value!r} belongs to the vehicle, not the field configuration")
            continue
        problem = parameter_problem(name, value)
        if problem:
            out.append("field: " + problem)
        elif v.kind == "real" and math.isclose(float(value), float(v.start), rel_tol=0.0, abs_tol=0.0):
            out.append(f"field: {name} = {value!r} is its start value; leave it out")
        elif v.kind != "real" and int(value) == int(v.start):
            out.append(f"field: {name} = {value!r} is its start value; leave it out")
    return out


def field_rows(field=None):
    """``(name, start value, field value, unit, description)`` per field parameter, in
    the order of :data:`auvctl.params.PARAMETERS`."""
    field = FIELD if field is None else field
    return [(v.name, v.start, field[v.name], v.unit, v.description)
            for v in PARAMETERS if v.name in field]
