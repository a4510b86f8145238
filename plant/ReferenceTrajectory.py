"""PythonFMU slave of ReferenceTrajectory.fmu: the reference trajectories (44)
and (46) with analytic velocity and acceleration (:mod:`auvplant.trajectories`).

Outputs at a communication point ``t`` are the reference at ``t``.
"""
from pythonfmu import Fmi2Slave

from auvplant.bundle import check_bundled
from auvplant.interface import TRAJECTORY_OUTPUTS, TRAJECTORY_PARAMETERS, TrajectoryParams
from auvplant.slaveio import SlaveIO, table_io
from auvplant.trajectories import SHAPES


def initial_outputs(inputs, params, t0=0.0):
    """Outputs in initialization mode: the reference at the start time."""
    return SHAPES[params.shape](t0)


@table_io
class ReferenceTrajectory(Fmi2Slave):
    author = "AUV STO-NTSMC project"
    description = "Reference trajectories (44) and (46) of Yuan et al. (Machines 2026)"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        problems = check_bundled(self.resources, ("auvplant",))
        if problems:
            raise RuntimeError("; ".join(problems))
        self.params = TrajectoryParams()
        self._io = SlaveIO(self, self.params, TRAJECTORY_PARAMETERS, (), TRAJECTORY_OUTPUTS)
        self._t0 = 0.0
        self._fun = None

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = float(start_time)

    def enter_initialization_mode(self):
        self._io.before_get = self._refresh_initial_outputs

    def _refresh_initial_outputs(self):
        if self.params.shape in SHAPES:
            self._io.y[:] = initial_outputs((), self.params, self._t0)

    def exit_initialization_mode(self):
        io = self._io
        io.before_get = None
        if self.params.shape not in SHAPES:
            raise ValueError(f"ReferenceTrajectory: invalid parameter: shape = "
                             f"{self.params.shape!r} is not one of 1=spiral_44, 2=helix_46")
        self._fun = SHAPES[self.params.shape]
        io.y[:] = self._fun(self._t0)
        io.initialized = True

    def do_step(self, current_time, step_size):
        if self._fun is None:
            self._io.log_error("doStep called before exitInitializationMode")
            return False
        self._io.y[:] = self._fun(current_time + step_size)
        return True

    def _get_fmu_state(self):
        return self._io.get_state(t0=self._t0, in_init=self._io.before_get is not None)

    def _set_fmu_state(self, state):
        self._io.set_state(state)
        self._t0 = state["t0"]
        self._io.before_get = self._refresh_initial_outputs if state["in_init"] else None
        self._fun = SHAPES.get(self.params.shape) if self._io.initialized else None
