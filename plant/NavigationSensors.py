"""NavigationSensors.fmu: adapts :class:`auvsensors.sensors.Sensor` (the measured state,
white Gaussian noise per channel and a transport delay, SPEC section 6, NavigationSensors.fmu) to the
project's FMI layer (:mod:`fmislave`).

Sampled-data semantic (SPEC section 4, as the controller): after ``doStep(t_k, h)`` the
outputs ``x_m ... r_m`` are the measurement of step ``k`` computed from the inputs at
``t_k`` (delayed by ``D = delay / h`` steps), held over the step; in initialization mode,
the measurement of step 0 from the inputs at ``t0``. A master that steps the sensors
before the controller (the harness, the C whole-loop host) therefore feeds the
controller the measurement of ``t_k``; a Jacobi master that cannot propagate
feedthrough (libcosim) feeds it the measurement of ``t_{k-1}``: one communication step
of delay more.

The first ``doStep`` fixes ``h``: ``delay`` not a multiple of it, a later ``doStep`` with
another ``h`` or a non-finite input make ``doStep`` return ``fmi2Discard`` with an error
log line naming them (state kept). The delay line and ``h`` are part of the FMU state;
the noise of step ``k`` is a function of ``(seed, k, channel)``, so a restored state
continues with the same noise.
"""
from dataclasses import asdict
import math

from fmislave import Model, TableSlave
from auvsensors.interface import (SENSOR_INPUTS, SENSOR_OUTPUTS, SENSOR_PARAMETERS, SensorParams,
                                  validate_sensor_params)
from auvsensors.sensors import Sensor, delay_steps


def initial_outputs(inputs, params, t0=0.0):
    """Outputs in initialization mode: the measurement of step 0 from the inputs at ``t0``."""
    if not all(math.isfinite(v) for v in inputs):
        raise ValueError("the inputs are not finite")
    return Sensor(params, t0).measure(inputs, 0)


class _Stepper:
    def __init__(self, params, sensor):
        self.params = params
        self.sensor = sensor
        self.step = sensor.step

    def reconfigure(self, params):
        self.params = params     # every sensor parameter is fixed: nothing else changes

    def state(self):
        return {"params": asdict(self.params), **self.sensor.state()}


def _make(params, t0):
    return _Stepper(params, Sensor(params, t0))


def _restore(state, t0):
    params = SensorParams(**state["params"])
    problems = validate_sensor_params(params)
    if problems:
        raise ValueError("; ".join(problems))
    h, line = state["h"], state["line"]
    if h is not None:
        if not (isinstance(h, float) and math.isfinite(h) and h > 0.0):
            raise ValueError(f"the communication step h = {h!r} is not a finite float > 0")
        D = delay_steps(params.delay, h)
        if not (isinstance(line, list) and len(line) <= D + 1
                and all(isinstance(x, list) and len(x) == len(SENSOR_INPUTS)
                        and all(isinstance(a, float) and math.isfinite(a) for a in x)
                        for x in line)):
            raise ValueError(f"the delay line is not at most {D + 1} lists of "
                             f"{len(SENSOR_INPUTS)} finite floats")
    elif line:
        raise ValueError("a delay line without a communication step")
    return _Stepper(params, Sensor(params, t0, h, line))


MODEL = Model("NavigationSensors", SENSOR_INPUTS, SENSOR_OUTPUTS, SENSOR_PARAMETERS, SensorParams,
              validate_sensor_params, initial_outputs, _make, _restore)


def create_slave(instance_name, resource_dir, guid):
    """Entry point of the FMI layer (see :mod:`fmislave.slave`)."""
    return TableSlave(MODEL, instance_name, resource_dir, guid)
