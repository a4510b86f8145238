"""ReferenceTrajectory.fmu: the reference trajectories (44) and (46), the helix and
the waypoint survey path, with analytic velocity and acceleration
(:mod:`auvplant.trajectories`, :func:`~auvplant.trajectories.reference_of`), adapted
to the project's FMI layer (:mod:`fmislave`).

Outputs at a communication point ``t`` are the reference at ``t``; after
``doStep(t, h)``, the reference at ``t + h``.
"""
from dataclasses import asdict

from fmislave import Model, TableSlave
from auvplant.interface import (TRAJECTORY_OUTPUTS, TRAJECTORY_PARAMETERS, TrajectoryParams,
                                trajectory_warnings, validate_trajectory_params)
from auvplant.trajectories import reference_of


def initial_outputs(inputs, params, t0=0.0):
    """Outputs in initialization mode: the reference at the start time."""
    return reference_of(params)(t0)


class _Stepper:
    def __init__(self, params):
        self.params = params
        self.fun = reference_of(params)

    def step(self, u, t, h):
        return self.fun(t + h)

    def reconfigure(self, params):
        self.params = params

    def state(self):
        return {"params": asdict(self.params)}


def _make(params, t0):
    return _Stepper(params)


def _restore(state, t0):
    params = TrajectoryParams(**state["params"])
    problems = validate_trajectory_params(params)
    if problems:
        raise ValueError("; ".join(problems))
    return _Stepper(params)


MODEL = Model("ReferenceTrajectory", (), TRAJECTORY_OUTPUTS, TRAJECTORY_PARAMETERS,
              TrajectoryParams, validate_trajectory_params, initial_outputs, _make, _restore,
              trajectory_warnings)


def create_slave(instance_name, resource_dir, guid):
    """Entry point of the FMI layer (see :mod:`fmislave.slave`)."""
    return TableSlave(MODEL, instance_name, resource_dir, guid)
