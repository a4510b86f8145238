"""Interface tables of ``NavigationSensors.fmu`` (SPEC section 6, NavigationSensors.fmu), written in the
:data:`fmislave.variables.Variable` record every FMU's table uses.

The channels are the vehicle state of the plant (SPEC section 6.2), in its order; the
sensor measures each under the same name with the suffix ``_m``. They are written out
here rather than imported from :mod:`auvmodel.vehicle` so that the sensor FMU ships no
vehicle model; ``tests/test_sensors.py`` checks they equal
``auvmodel.vehicle.STATE_NAMES`` and ``STATE_UNITS``.
"""
import math

from fmislave.variables import Variable, params_class

__all__ = ["CHANNELS", "CHANNEL_UNITS", "GROUPS", "SIGMA_OF_CHANNEL", "MEASURED_NAMES",
           "SENSOR_INPUTS", "SENSOR_OUTPUTS", "SENSOR_PARAMETERS", "SensorParams",
           "MAX_DELAY_STEPS", "SEED_MIN", "SEED_MAX", "sensor_parameter_problem",
           "validate_sensor_params"]

#: The measured channels: the plant's state (SPEC 6.2), in its order.
CHANNELS = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
CHANNEL_UNITS = ("m", "m", "m", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s")
_CHANNEL_DOC = ("position x (earth frame)", "position y", "depth z (positive down)",
                "pitch (positive nose-up)", "yaw", "surge velocity", "sway velocity",
                "heave velocity", "pitch rate", "yaw rate")
#: The noise parameter of each group of channels.
GROUPS = (("sigma_position", ("x", "y", "z"), "m"),
          ("sigma_attitude", ("theta", "psi"), "rad"),
          ("sigma_velocity", ("u", "v", "w"), "m/s"),
          ("sigma_rate", ("q", "r"), "rad/s"))
#: channel -> its standard-deviation parameter
SIGMA_OF_CHANNEL = {c: s for s, chans, _ in GROUPS for c in chans}
MEASURED_NAMES = tuple(c + "_m" for c in CHANNELS)
#: Largest delay in communication steps (the delay line is part of the FMU state).
MAX_DELAY_STEPS = 100_000
#: Range of ``seed`` (an FMI Integer, int32).
SEED_MIN, SEED_MAX = -2 ** 31, 2 ** 31 - 1

SENSOR_INPUTS = tuple(Variable(c, 0.0, u, "true " + d) for c, u, d in
                      zip(CHANNELS, CHANNEL_UNITS, _CHANNEL_DOC))
SENSOR_OUTPUTS = tuple(Variable(c + "_m", None, u, "measured " + d) for c, u, d in
                       zip(CHANNELS, CHANNEL_UNITS, _CHANNEL_DOC))
SENSOR_PARAMETERS = (
    *(Variable(s, 0.0, unit, f"standard deviation of the white Gaussian noise on "
               f"{' '.join(chans)} (each channel its own); 0 = none", "fixed", "real", 0.0)
      for s, chans, unit in GROUPS),
    Variable("delay", 0.0, "s", "transport delay, a multiple of the communication step "
             "(checked at the first doStep); 0 = none", "fixed", "real", 0.0),
    Variable("seed", 0, "", "seed of the noise: the noise of step k and channel i is a "
             "function of (seed, k, i) only", "fixed", "integer", SEED_MIN, SEED_MAX),
)

SensorParams = params_class("SensorParams", SENSOR_PARAMETERS,
                            "Parameters of NavigationSensors.fmu (see SENSOR_PARAMETERS).")


def sensor_parameter_problem(name, value):
    """The problem with one sensor parameter ``name = value`` (None if valid, or if
    ``name`` is not a sensor parameter); the message names both.

    Rules: the four ``sigma_*`` [m, rad, m/s, rad/s] and ``delay`` [s] are finite and
    ``>= 0``; ``seed`` is an integer in ``SEED_MIN..SEED_MAX`` (int32). That ``delay``
    is a multiple of the communication step is checked at the first doStep
    (:func:`auvsensors.sensors.delay_steps`), when the step is known.
    """
    if name in SIGMA_OF_CHANNEL.values() or name == "delay":
        if not math.isfinite(value):
            return f"{name} = {value!r} is not a finite number"
        if value < 0.0:
            return f"{name} = {value!r} must be >= 0 (0 = {'no delay' if name == 'delay' else 'no noise'})"
    elif name == "seed":
        if value != int(value) or not SEED_MIN <= value <= SEED_MAX:
            return f"seed = {value!r} must be an integer in {SEED_MIN}..{SEED_MAX}"
    return None


def validate_sensor_params(p):
    """Readable problems with the sensor parameters ``p`` (empty list if valid)."""
    problems = (sensor_parameter_problem(v.name, getattr(p, v.name)) for v in SENSOR_PARAMETERS)
    return [m for m in problems if m]
