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
    "L_position": 0.5,
    "L_attitude": 1.0,
}

#: How :data:`FIELD` was chosen (shown with the table in the FMU documentation).
FIELD_BASIS = ("by hand, the best of three candidates on the field targets of SPEC 6.4 "
               "(harness.studies.targets, 58 runs each): the extensions of SPEC 6.1 with the "
               "path-following rate bound, the current estimate, the boundary layer and slower "
               "pitch and yaw DSC filters; the measurement filter is left out, because with it "
               "the current estimate no longer compensates a current (0.4-1.8 m). Not yet the "
               "robust tuning over the suite (harness.studies.field_tune)")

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
