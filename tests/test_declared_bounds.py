"""The min and max each FMU declares for a Real parameter agree with what the FMU accepts:
a value below a declared min (above a max) is refused, and a value the
FMU refuses as too small (too large) in every configuration lies at or below the declared
min (at or above the max), so a host that reads modelDescription.xml knows the bounds.

The FMUs' own checks decide (``validate_*`` of each interface table, with the other
parameters at their start values); the trajectory is probed with each shape, since the path
parameters are read only by the shapes that use them. Strict bounds (``T_c > 0``) are
declared as the inclusive min FMI has.
"""
import dataclasses
import math

import pytest

from auvctl import params as ctl
from auvplant import interface as plant_if
from auvsensors import interface as sensors_if

PROBES = (-1e6, -10.0, -2.0, -1.0, -1e-6, 0.0, 1e-6, 1.0, 2.0, 10.0, 1e6)


def _tables():
    return {
        "controller": (ctl.PARAMETERS, ctl.ControllerParams, ctl.validate_params, [{}]),
        "plant": (plant_if.PLANT_PARAMETERS, plant_if.PlantParams,
                  plant_if.validate_plant_params, [{}]),
        "trajectory": (plant_if.TRAJECTORY_PARAMETERS, plant_if.TrajectoryParams,
                       plant_if.validate_trajectory_params,
                       [{"shape": s} for s in (1, 2, 3, 4)]),
        "sensors": (sensors_if.SENSOR_PARAMETERS, sensors_if.SensorParams,
                    sensors_if.validate_sensor_params, [{}]),
    }


def _cases():
    for fmu, (table, cls, validate, contexts) in _tables().items():
        for v in table:
            if v.kind == "real" and v.variability != "continuous":
                yield pytest.param(fmu, v, cls, validate, contexts, id=f"{fmu}.{v.name}")


def _accepts(cls, validate, context, name, value):
    p = dataclasses.replace(cls(), **context, **{name: value})
    return not validate(p)


@pytest.mark.parametrize("fmu, v, cls, validate, contexts", list(_cases()))
def test_declared_bounds_are_what_the_fmu_accepts(fmu, v, cls, validate, contexts):
    lo = -math.inf if v.min is None else float(v.min)
    hi = math.inf if v.max is None else float(v.max)
    probes = sorted(set(PROBES) | {x for b in (lo, hi) if math.isfinite(b)
                                   for x in (b - 1e-6 * max(1.0, abs(b)), b)})
    ok = {x: [_accepts(cls, validate, c, v.name, x) for c in contexts] for x in probes}
    # below a declared min / above a declared max: refused where the parameter is read
    for x in probes:
        if x < lo or x > hi:
            assert not all(ok[x]), f"{fmu}.{v.name} = {x!r} lies outside [{lo}, {hi}] but is accepted"
    # refused in every configuration as too small (a larger probe accepted): at or below min
    accepted = [x for x in probes if any(ok[x])]
    assert accepted, f"{fmu}.{v.name}: no probe value accepted"
    for x in probes:
        if not any(ok[x]) and x < min(accepted):
            assert x <= lo, (f"{fmu}.{v.name} refuses {x!r} (it accepts {min(accepted)!r}) but "
                             f"declares min = {v.min!r}")
        if not any(ok[x]) and x > max(accepted):
            assert x >= hi, (f"{fmu}.{v.name} refuses {x!r} (it accepts {max(accepted)!r}) but "
                             f"declares max = {v.max!r}")
