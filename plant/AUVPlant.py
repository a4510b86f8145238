"""PythonFMU slave of AUVPlant.fmu: adapts :class:`auvplant.plant.Plant`
(eqs. (2)-(3), disturbances (45)/(47)) to FMI 2.0 co-simulation.

Each ``doStep(t, h)`` integrates [t, t + h] with the inputs held and the
scenario disturbance evaluated inside the step (classic RK4, ``n_substeps``
per step, split at switching instants). Errors: a non-finite input or a
non-finite state after the step makes ``doStep`` return ``fmi2Discard`` with
an error log line naming it (state kept); invalid parameters fail
``fmi2ExitInitializationMode`` with a message naming them.
"""
import math

from pythonfmu import Fmi2Slave

from auvplant.bundle import check_bundled
from auvplant.disturbances import SCENARIOS
from auvplant.interface import (PLANT_INPUTS, PLANT_OUTPUTS, PLANT_PARAMETERS, STATE_NAMES,
                                PlantParams)
from auvplant.plant import Plant
from auvplant.slaveio import SlaveIO, table_io
from auvplant.vehicle import VEHICLE_PARAMETER_NAMES, VehicleParams, validate_vehicle


def validate_plant_params(p):
    """Readable problems with plant parameters ``p`` (empty list if valid)."""
    problems = validate_vehicle(vehicle_of(p))
    for n in STATE_NAMES:
        x = getattr(p, n + "0")
        if not math.isfinite(x):
            problems.append(f"{n}0 = {x!r} is not a finite number")
    if math.isfinite(p.theta0) and not abs(p.theta0) < 0.5 * math.pi:
        problems.append(f"theta0 = {p.theta0!r} must satisfy |theta0| < pi/2 (eq. (2))")
    if p.scenario not in SCENARIOS:
        problems.append(f"scenario = {p.scenario!r} is not one of 0=none, 1=case1, 2=case2")
    if p.n_substeps < 1:
        problems.append(f"n_substeps = {p.n_substeps!r} must be >= 1")
    return problems


def vehicle_of(p):
    return VehicleParams(**{n: getattr(p, n) for n in VEHICLE_PARAMETER_NAMES})


def initial_outputs(inputs, params, t0=0.0):
    """Outputs in initialization mode: the initial state and ``tau_d(t0)``."""
    plant = Plant(vehicle_of(params), [getattr(params, n + "0") for n in STATE_NAMES],
                  params.scenario, params.n_substeps, t0)
    d = plant.disturbance()
    return tuple(plant.state) + tuple(a + b for a, b in zip(d, inputs[3:]))


@table_io
class AUVPlant(Fmi2Slave):
    author = "AUV STO-NTSMC project"
    description = ("5-DOF underactuated AUV, eqs. (2)-(3) of Yuan et al. (Machines 2026), with "
                   "the disturbance scenarios (45) and (47)")
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        problems = check_bundled(self.resources, ("auvplant",))
        if problems:
            raise RuntimeError("; ".join(problems))
        self.params = PlantParams()
        self._io = SlaveIO(self, self.params, PLANT_PARAMETERS, PLANT_INPUTS, PLANT_OUTPUTS)
        self._plant = None
        self._t0 = 0.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = float(start_time)

    def enter_initialization_mode(self):
        self._io.before_get = self._refresh_initial_outputs

    def _refresh_initial_outputs(self):
        io = self._io
        if (io.inputs_changed or io.params_changed) and not validate_plant_params(self.params):
            io.y[:] = initial_outputs(io.u, self.params, self._t0)
            io.inputs_changed = io.params_changed = False

    def exit_initialization_mode(self):
        io = self._io
        io.before_get = None
        problems = validate_plant_params(self.params)
        if problems:
            raise ValueError("AUVPlant: invalid parameter(s): " + "; ".join(problems))
        p = self.params
        self._plant = Plant(vehicle_of(p), [getattr(p, n + "0") for n in STATE_NAMES],
                            p.scenario, p.n_substeps, self._t0)
        io.y[:] = initial_outputs(io.u, p, self._t0)
        bad = io.non_finite_inputs()
        if bad:
            io.log_error("initial inputs are not finite (the first doStep will reject them): "
                         + ", ".join(bad))
        io.initialized = True
        io.params_changed = io.inputs_changed = False

    def do_step(self, current_time, step_size):
        io, plant = self._io, self._plant
        if plant is None:
            io.log_error("doStep called before exitInitializationMode")
            return False
        bad = io.non_finite_inputs()
        if bad or not (step_size > 0.0 and math.isfinite(step_size)):
            io.log_error(f"doStep at t = {current_time!r} rejected, state kept: "
                         + ", ".join(bad or [f"step size h = {step_size!r} must be > 0"]))
            return False
        X, M, N, *ext = io.u
        old = plant.t, plant.state
        try:
            plant.t = current_time
            state = plant.step(X, M, N, step_size, ext)
        except (ArithmeticError, ValueError) as e:
            state = (math.nan,)
            err = f"{type(e).__name__}: {e}"
        else:
            err = ""
        if not all(math.isfinite(a) for a in state):
            plant.t, plant.state = old
            io.log_error(f"doStep at t = {current_time!r} rejected, state kept: the vehicle "
                         f"state became non-finite (inputs X = {X!r}, M = {M!r}, N = {N!r}) {err}")
            return False
        d = plant.disturbance()
        io.y[:] = tuple(state) + tuple(a + b for a, b in zip(d, ext))
        return True

    def _get_fmu_state(self):
        plant = None if self._plant is None else {"t": self._plant.t,
                                                  "state": list(self._plant.state)}
        return self._io.get_state(plant=plant, t0=self._t0,
                                  in_init=self._io.before_get is not None)

    def _set_fmu_state(self, state):
        self._io.set_state(state)
        self._t0 = state["t0"]
        self._io.before_get = self._refresh_initial_outputs if state["in_init"] else None
        if state["plant"] is None:
            self._plant = None
            return
        p = self.params
        self._plant = Plant(vehicle_of(p), state["plant"]["state"], p.scenario, p.n_substeps,
                            state["plant"]["t"])
