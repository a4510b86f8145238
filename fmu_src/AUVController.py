"""PythonFMU slave of AUVController.fmu: adapts :class:`auvctl.controller.Controller`
to FMI 2.0 co-simulation (SPEC sections 4 and 6). No control law lives here.

Error handling (PythonFMU 0.7 maps a Python exception to ``fmi2Fatal`` and
``do_step() -> False`` to ``fmi2Discard``):

* non-finite input, non-finite result, or an invalid tunable parameter set
  during the run: ``fmi2DoStep`` returns ``fmi2Discard`` with a log line at
  ``logStatusError`` naming the variable and value; the state and outputs
  keep their last valid values, so the step can be retried.
* invalid parameters at ``fmi2ExitInitializationMode``: initialisation fails
  (status ``fmi2Fatal`` from PythonFMU) with a message naming each parameter
  and value.
* STO gains violating Levant's condition (24) for ``delta_bar``: a warning.
"""
from pythonfmu import Fmi2Slave

from auvplant.bundle import check_bundled
from auvplant.slaveio import SlaveIO, table_io
from auvctl.controller import Controller, ControllerState
from auvctl.params import (INPUTS, OUTPUTS, PARAMETERS, ControllerParams, levant_warnings,
                           validate_params)

N_MEAS = 10


def initial_outputs(inputs, params):
    """Outputs in initialization mode: ``tau_0`` from the initial inputs,
    no state advanced (SPEC section 4)."""
    return tuple(Controller(params).evaluate(inputs[:N_MEAS], inputs[N_MEAS:]))


@table_io
class AUVController(Fmi2Slave):
    author = "AUV STO-NTSMC project"
    description = ("3-D trajectory-tracking controller for underactuated AUVs: backstepping "
                   "kinematic law, DSC filters, non-singular terminal sliding mode and "
                   "super-twisting disturbance observer (Yuan et al., Machines 2026, 14(3), 354), "
                   "with the BSMC, BDSC-ESO and NTSMC baselines")
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        problems = check_bundled(self.resources, ("auvplant", "auvctl"))
        if problems:
            raise RuntimeError("; ".join(problems))
        self.params = ControllerParams()
        self._io = SlaveIO(self, self.params, PARAMETERS, INPUTS, OUTPUTS)
        self._ctl = None

    # -- initialization ---------------------------------------------------
    def enter_initialization_mode(self):
        self._io.before_get = self._refresh_initial_outputs

    def _refresh_initial_outputs(self):
        io = self._io
        if not (io.inputs_changed or io.params_changed) or validate_params(self.params):
            return
        try:
            io.y[:] = initial_outputs(io.u, self.params)
            io.inputs_changed = io.params_changed = False
        except ValueError:
            pass  # reported by exit_initialization_mode / the first doStep

    def exit_initialization_mode(self):
        io = self._io
        io.before_get = None
        problems = validate_params(self.params)
        if problems:
            raise ValueError("AUVController: invalid parameter(s): " + "; ".join(problems))
        self._ctl = Controller(self.params)
        for w in levant_warnings(self.params):
            io.log_warning(w)
        try:
            io.y[:] = self._ctl.evaluate(io.u[:N_MEAS], io.u[N_MEAS:])
        except ValueError as e:
            io.log_error(f"initial outputs not computed: {e}")
        io.initialized = True
        io.params_changed = io.inputs_changed = False

    # -- stepping ---------------------------------------------------------
    def do_step(self, current_time, step_size):
        io = self._io
        if self._ctl is None:
            io.log_error("doStep called before exitInitializationMode")
            return False
        try:
            if io.params_changed:
                self._ctl.configure()
                io.params_changed = False
                for w in levant_warnings(self.params):
                    io.log_warning(w)
            out = self._ctl.step(io.u[:N_MEAS], io.u[N_MEAS:], step_size)
        except ValueError as e:
            io.log_error(f"doStep at t = {current_time!r} rejected, outputs and state kept: {e}")
            return False
        except Exception as e:  # never let an exception reach the host as fmi2Fatal
            io.log_error(f"doStep at t = {current_time!r} failed: {type(e).__name__}: {e}")
            return False
        io.y[:] = out
        return True

    def _get_fmu_state(self):
        ctl = None if self._ctl is None else self._ctl.state.to_dict()
        return self._io.get_state(controller=ctl, in_init=self._io.before_get is not None)

    def _set_fmu_state(self, state):
        io = self._io
        io.set_state(state)
        io.before_get = self._refresh_initial_outputs if state["in_init"] else None
        if state["controller"] is None:
            self._ctl = None
            return
        try:
            self._ctl = Controller(self.params)
        except ValueError:
            # the state was saved after an invalid tunable value was set: keep a
            # controller for the state and let the next doStep report the parameter
            self._ctl = Controller(ControllerParams())
            self._ctl.params = self.params
            io.params_changed = True
        self._ctl.state = ControllerState.from_dict(state["controller"])
