"""AUVPlant.fmu: adapts :class:`auvplant.plant.Plant` (eqs. (2)-(3), disturbances
(45)/(47)) to the project's FMI layer (:mod:`fmislave`).

Each ``doStep(t, h)`` integrates [t, t + h] with the inputs held and the
scenario disturbance evaluated inside the step (classic RK4, ``n_substeps``
per step, split at switching instants). The command passes the actuator model
(:class:`auvplant.plant.Actuator`: saturation at ``X_max M_max N_max`` and the
first-order lag ``T_thruster``, evaluated exactly at every Runge-Kutta stage);
``X_applied M_applied N_applied`` are the mean force it applied over the step
(the impulse / h). In initialization mode they are the force applied at ``t0``:
the saturated command input without lag; with a lag, its state at ``t0``, 0
(thrusters at rest). The lag's state ``a(t_k)`` is part of the FMU state. An ocean current
(``V_c``, ``beta_c``, ``alpha_c``, Gauss-Markov ``T_c``, ``sigma_c``, ``seed_c``;
:mod:`auvplant.current`) enters the hydrodynamics through the relative velocity
(:func:`auvplant.dynamics.derivatives_in_current`); the outputs stay ground-referenced and
the Gauss-Markov state ``(k, V_k)`` is part of the FMU state. A non-finite input or a Runge-Kutta
step above :data:`H_MAX_SUBSTEP` makes ``doStep`` return ``fmi2Discard`` with an
error log line naming it (state kept; the master may retry). A step whose end
state is not finite or has ``|theta| >=`` :data:`auvplant.interface.PITCH_LIMIT`
(the pitch singularity of (2), ``pi/2 - 1e-3``) is rejected as well, state kept,
and the plant cannot continue: ``fmi2Discard`` with
``fmi2GetBooleanStatus(fmi2Terminated)`` true (FMI 3.0: ``fmi3Discard`` with
``terminateSimulation`` true) and an error log line naming the step's time, the
pitch or the non-finite components it reached and the state kept. Invalid parameters
fail ``fmi2ExitInitializationMode`` (``fmi2Error``)
with a message naming them.
"""
from dataclasses import asdict
import math

from fmislave import CannotContinue, Model, StepRejected, TableSlave
from auvplant.interface import (PITCH_LIMIT, PLANT_INPUTS, PLANT_OUTPUTS, PLANT_PARAMETERS,
                                STATE_NAMES, PlantParams, actuator_of, current_of,
                                validate_plant_params,
                                vehicle_of)
from auvplant.plant import Plant

#: Largest Runge-Kutta step h / n_substeps [s] (well inside RK4's stability
#: region for both vehicle presets, whose fastest linear mode is ~0.65 1/s).
H_MAX_SUBSTEP = 1.0


def _plant(p, state, t, applied=(0.0, 0.0, 0.0), current=None):
    return Plant(vehicle_of(p), state, p.scenario, p.n_substeps, t, actuator_of(p, applied),
                 current_of(p, current))


def initial_outputs(inputs, params, t0=0.0):
    """Outputs in initialization mode: the initial state, ``tau_d(t0)`` and the force
    applied at ``t0`` (the saturated command input; with a lag, its initial state 0)."""
    plant = _plant(params, [getattr(params, n + "0") for n in STATE_NAMES], t0)
    d = plant.disturbance()
    act = plant.actuator
    applied = act.applied if act.T > 0.0 else act.command(*inputs[:3])
    if not math.isfinite(sum(applied)):
        raise ValueError("the command inputs are not finite")
    return (tuple(plant.state) + tuple(a + b for a, b in zip(d, inputs[3:]))
            + tuple(applied))


class _Stepper:
    def __init__(self, params, plant):
        self.params = params
        self.plant = plant

    def step(self, u, t, h):
        X, M, N, e1, e2, e3, e4, e5 = u
        if not math.isfinite(X + M + N + e1 + e2 + e3 + e4 + e5):   # fast path: all finite
            bad = ", ".join(f"{v.name} = {x!r}" for v, x in zip(PLANT_INPUTS, u)
                            if not math.isfinite(x))
            if bad:
                raise StepRejected(f"input(s) not finite: {bad}")
        plant = self.plant
        if not h <= H_MAX_SUBSTEP * plant.n_substeps:
            raise StepRejected(f"h = {h!r} s gives Runge-Kutta steps above {H_MAX_SUBSTEP} s: "
                               f"use a smaller step or more n_substeps (now {plant.n_substeps})")
        act = plant.actuator
        old = plant.t, plant.state, act.applied, act.mean
        cur = plant.current
        old_current = None if cur is None else (cur.k, cur.V)
        try:
            plant.t = t
            state = plant.step(X, M, N, h, (e1, e2, e3, e4, e5))
            usable = math.isfinite(sum(state)) and abs(state[3]) < PITCH_LIMIT
        except (ArithmeticError, ValueError):
            state, usable = None, False
        if not usable:
            plant.t, plant.state, act.applied, act.mean = old
            if cur is not None:
                cur.k, cur.V = old_current
            raise CannotContinue(_stop_reason(state, old[1], t, h, (X, M, N)))
        d = plant.disturbance()
        return (*state, d[0] + e1, d[1] + e2, d[2] + e3, d[3] + e4, d[4] + e5,
                *plant.actuator.mean)

    def reconfigure(self, params):
        self.params = params     # every plant parameter is fixed: nothing else changes

    def state(self):
        cur = self.plant.current
        return {"params": asdict(self.params), "t": self.plant.t, "state": list(self.plant.state),
                "applied": list(self.plant.actuator.applied),
                "current": None if cur is None else cur.state()}


def _state_text(state):
    return ", ".join(f"{n} = {x:.6g}" for n, x in zip(STATE_NAMES, state))


def _stop_reason(reached, kept, t, h, command):
    """The log text of a step the plant cannot take: what the end state ``reached``
    (None: the integration failed) has, and the state ``kept`` at ``t``."""
    X, M, N = command
    if reached is not None and all(math.isfinite(x) for x in reached):
        what = (f"pitch reached the singularity abs(theta) = pi/2 of (2): theta = "
                f"{reached[3]:.7f} rad at t = {t + h:.6g} s, abs(theta) >= pi/2 - 1e-3 = "
                f"{PITCH_LIMIT:.7f} rad")
    else:
        bad = ("" if reached is None else " (" + ", ".join(
            f"{n} = {x!r}" for n, x in zip(STATE_NAMES, reached) if not math.isfinite(x)) + ")")
        what = f"the vehicle state became non-finite at t = {t + h:.6g} s{bad}"
    return (f"{what}; inputs X = {X!r}, M = {M!r}, N = {N!r}; state at t = {t:.6g} s kept: "
            f"{_state_text(kept)}")


def _make(params, t0):
    return _Stepper(params, _plant(params, [getattr(params, n + "0") for n in STATE_NAMES], t0))


def _restore(state, t0):
    params = PlantParams(**state["params"])
    problems = validate_plant_params(params)
    if problems:
        raise ValueError("; ".join(problems))
    x, t, applied = state["state"], state["t"], state["applied"]
    if not (isinstance(x, list) and len(x) == 10 and all(isinstance(a, float) and math.isfinite(a)
                                                         for a in x)
            and isinstance(t, float) and math.isfinite(t)):
        raise ValueError("the plant state is not 10 finite floats at a finite time")
    if not (isinstance(applied, list) and len(applied) == 3
            and all(isinstance(a, float) and math.isfinite(a) for a in applied)):
        raise ValueError("the actuator state (applied force) is not 3 finite floats")
    current = state.get("current")
    if current is not None and not (
            isinstance(current, list) and len(current) == 2 and isinstance(current[0], int)
            and current[0] >= 0 and isinstance(current[1], float) and math.isfinite(current[1])):
        raise ValueError("the current state is not [k >= 0, finite speed]")
    return _Stepper(params, _plant(params, x, t, applied, current))


MODEL = Model("AUVPlant", PLANT_INPUTS, PLANT_OUTPUTS, PLANT_PARAMETERS, PlantParams,
              validate_plant_params, initial_outputs, _make, _restore)


def create_slave(instance_name, resource_dir, guid):
    """Entry point of the FMI layer (see :mod:`fmislave.slave`)."""
    return TableSlave(MODEL, instance_name, resource_dir, guid)
