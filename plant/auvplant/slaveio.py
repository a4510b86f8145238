"""Table-driven variables for the project's PythonFMU slaves.

:class:`SlaveIO` registers a slave's inputs, outputs and parameters from
:data:`auvplant.interface.Variable` tables (value references in that order:
inputs, outputs, parameters) and gives the slave fast ``get/set`` and a
complete FMU-state snapshot. Slaves compose it (PythonFMU requires each slave
class to derive from ``Fmi2Slave`` directly).
"""
import math

from pythonfmu import Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

__all__ = ["SlaveIO", "table_io"]


def table_io(cls):
    """Class decorator: route a slave's ``get/set_real`` and ``get/set_integer``
    through its :class:`SlaveIO` ``self._io`` (PythonFMU finds the slave by the
    line ``class Name(Fmi2Slave):``, so the methods cannot come from a base class)."""
    def get_real(self, vrs):
        return self._io.get(vrs)

    def get_integer(self, vrs):
        return [int(x) for x in self._io.get(vrs)]

    def set_real(self, vrs, values):
        self._io.set(vrs, values, integer=False)

    def set_integer(self, vrs, values):
        self._io.set(vrs, values, integer=True)

    cls.get_real, cls.get_integer = get_real, get_integer
    cls.set_real, cls.set_integer = set_real, set_integer
    return cls


class SlaveIO:
    """Inputs, outputs and parameters of one slave instance.

    Attributes
    ----------
    u : list of float
        Input values, in table order.
    y : list of float
        Output values, in table order.
    params : dataclass instance
        Parameter values by name.
    initialized : bool
        True after ``exitInitializationMode``: fixed parameters are then frozen.
    params_changed : bool
        A parameter was set since the slave last consumed the flag.
    inputs_changed : bool
        An input was set since the slave last consumed the flag.
    """

    def __init__(self, slave, params, parameters, inputs, outputs):
        self.slave = slave
        self.params = params
        self.u = [float(v.start) for v in inputs]
        self.y = [0.0] * len(outputs)
        self.n_in = len(inputs)
        self.n_io = len(inputs) + len(outputs)
        self.input_names = tuple(v.name for v in inputs)
        self.output_names = tuple(v.name for v in outputs)
        self.param_names = tuple(v.name for v in parameters)
        self._fixed = tuple(v.variability == "fixed" for v in parameters)
        self._integer = tuple(v.kind != "real" for v in parameters)
        self.initialized = False
        self.params_changed = True
        self.inputs_changed = True
        self.before_get = None
        for i, v in enumerate(inputs):
            slave.register_variable(Real(
                v.name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                description=v.description, start=v.start,
                getter=lambda i=i: self.u[i], setter=lambda x, i=i: self.u.__setitem__(i, x)))
        for i, v in enumerate(outputs):
            slave.register_variable(Real(
                v.name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated, description=v.description,
                getter=lambda i=i: self.y[i]))
        for v in parameters:
            cls = Real if v.kind == "real" else Integer
            slave.register_variable(cls(
                v.name, causality=Fmi2Causality.parameter, initial=Fmi2Initial.exact,
                variability=Fmi2Variability[v.variability], description=v.description,
                start=v.start, getter=lambda n=v.name: getattr(self.params, n),
                setter=lambda x, n=v.name: setattr(self.params, n, x)))

    # -- get/set ---------------------------------------------------------
    def get(self, vrs):
        if self.before_get is not None:
            self.before_get()
        u, y, n_in, n_io, p, names = self.u, self.y, self.n_in, self.n_io, self.params, self.param_names
        out = []
        for vr in vrs:
            if vr < n_in:
                out.append(u[vr])
            elif vr < n_io:
                out.append(y[vr - n_in])
            else:
                out.append(getattr(p, names[vr - n_io]))
        return out

    def set(self, vrs, values, integer=False):
        """Set variables from ``fmi2SetReal`` (``integer=False``) or
        ``fmi2SetInteger``/enumerations (``integer=True``). A call of the wrong
        type, on an output, or on a fixed parameter after initialisation is
        logged as an error and the value ignored (PythonFMU 0.7 can only return
        ``fmi2Fatal`` from a setter, which would end the simulation)."""
        n_in, n_io = self.n_in, self.n_io
        for vr, x in zip(vrs, values):
            if vr < n_in:
                if integer:
                    self.log_error(f"{self.input_names[vr]} is a Real input: use fmi2SetReal; "
                                   f"value {x!r} ignored")
                    continue
                self.u[vr] = x
                self.inputs_changed = True
            elif vr < n_io:
                self.log_error(f"{self.output_names[vr - n_in]} is an output and cannot be set; "
                               f"value {x!r} ignored")
            else:
                j = vr - n_io
                name = self.param_names[j]
                if integer != self._integer[j]:
                    kind = "an Integer/Enumeration" if self._integer[j] else "a Real"
                    call = "fmi2SetInteger" if self._integer[j] else "fmi2SetReal"
                    self.log_error(f"{name} is {kind} parameter: use {call}; value {x!r} ignored")
                    continue
                if self.initialized and self._fixed[j]:
                    self.log_error(f"{name} has variability 'fixed' and cannot change after "
                                   f"initialization; value {x!r} ignored "
                                   f"(kept {getattr(self.params, name)!r})")
                    continue
                setattr(self.params, name, x)
                self.params_changed = True

    def log_error(self, msg):
        self.slave.log(msg, Fmi2Status.error)

    def log_warning(self, msg):
        self.slave.log(msg, Fmi2Status.warning)

    def non_finite_inputs(self):
        """Readable ``name = value`` list of inputs that are NaN or infinite."""
        return [f"{n} = {x!r}" for n, x in zip(self.input_names, self.u) if not math.isfinite(x)]

    # -- FMU state -------------------------------------------------------
    def get_state(self, **extra):
        """A self-contained, JSON-serialisable copy of every value."""
        return {"u": list(self.u), "y": list(self.y),
                "params": {n: getattr(self.params, n) for n in self.param_names},
                "initialized": self.initialized, "params_changed": self.params_changed,
                "inputs_changed": self.inputs_changed, **extra}

    def set_state(self, state):
        self.u[:] = state["u"]
        self.y[:] = state["y"]
        for n, x in state["params"].items():
            setattr(self.params, n, x)
        self.initialized = state["initialized"]
        self.params_changed = state["params_changed"]
        self.inputs_changed = state["inputs_changed"]
