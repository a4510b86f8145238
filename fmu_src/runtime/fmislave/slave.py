"""The run-time protocol between the C layer (``fmu_src/runtime/``) and a model.

The C layer implements FMI 2.0 and FMI 3.0 itself (state machine, argument
checks, value buffer, FMU states; one front-end per version over one bridge)
and calls Python only for what a model does. It creates
one :class:`TableSlave` per instance through the bundle's ``create_slave``,
gives it the value buffer of all variables (a memoryview of doubles, value
reference = index; Integer values are exact doubles) and calls:

================================  ==========================================
C call                            method (returns 0 ok, 1 warning, 2 discard,
                                  do_step also 5 terminal discard)
================================  ==========================================
fmi2SetupExperiment               :meth:`TableSlave.setup_experiment`
fmi2EnterInitializationMode       :meth:`TableSlave.enter_initialization_mode`
fmi2GetXXX in initialization      :meth:`TableSlave.refresh` (when a value was set)
fmi2ExitInitializationMode        :meth:`TableSlave.exit_initialization_mode`
fmi2DoStep                        :meth:`TableSlave.do_step`
fmi2Reset                         :meth:`TableSlave.reset`
fmi2Get/SetFMUstate               :meth:`TableSlave.get_state` / ``set_state``
fmi2SetString                     :meth:`TableSlave.set_string`
fmi2GetString (its copy)          :meth:`TableSlave.get_string` (after
                                  instantiation, reset and set_state)
fmi2FreeInstance                  :meth:`TableSlave.close`
================================  ==========================================

String parameters (kind ``"string"``) are not in the value buffer (their slot there
is unused): the slave holds their values, the C layer keeps a copy of each for
fmi2GetString, and the FMU state (:meth:`TableSlave.get_state`) carries them.

The FMI 3.0 front-end makes the same calls (``fmi3EnterInitializationMode``
both ``setup_experiment`` and ``enter_initialization_mode``); its statuses
are the same numbers (fmi3Error, fmi3Discard).

A :class:`ModelError` (invalid parameters, a corrupted state) reaches the host
as fmi2Error with its message; any other exception as fmi2Error with its
traceback; a step the model rejects (``ValueError``/``ArithmeticError`` from
the stepper, e.g. a NaN input) as fmi2Discard with its message, the model's
state and outputs kept. A :class:`CannotContinue` from the stepper (the model has
reached a state it cannot step from, e.g. the plant's pitch singularity) is a
terminal discard (:data:`TERMINAL_DISCARD`): fmi2Discard with
``fmi2GetBooleanStatus(fmi2Terminated)`` true, fmi3Discard with
``terminateSimulation = fmi3True``, state and outputs kept as well. Log lines are queued in :attr:`TableSlave.messages`
as ``(status, category, text)``; the C layer forwards them.
"""
from array import array
from dataclasses import dataclass
import json
import math
import struct

__all__ = ["Model", "TableSlave", "ModelError", "StepRejected", "CannotContinue", "OK", "WARNING",
           "DISCARD", "TERMINAL_DISCARD"]

OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
#: do_step only: a discard after which the model cannot continue (not an FMI status;
#: the C layer returns fmi2Discard / fmi3Discard and records the terminate request)
TERMINAL_DISCARD = 5
STATE_FORMAT = "auvfmu-model-state"
STATE_VERSION = 1

_TYPE = {"real": "r", "integer": "i", "string": "s"}


class ModelError(ValueError):
    """A user error the host should read as it is: fmi2Error and this message
    (no traceback)."""
    fmi_user_error = True


class StepRejected(ValueError):
    """The model cannot take this step (fmi2Discard); state and outputs are kept.
    The host may retry (e.g. a smaller step, other inputs)."""


class CannotContinue(StepRejected):
    """The model cannot take this step and cannot go on from its state (fmi2Discard
    with fmi2Terminated true, FMI 2.0 section 4.2.3; fmi3Discard with
    ``terminateSimulation`` true, FMI 3.0 ``fmi3DoStep``); state and outputs are kept."""


@dataclass(frozen=True)
class Model:
    """What a model gives the FMI layer.

    Attributes
    ----------
    name : str
        Model name (the FMU's model identifier).
    inputs, outputs, parameters : tuple of Variable
        The interface tables; value references are positions in that order.
    params_cls : type
        Dataclass with one field per parameter.
    validate : callable
        ``validate(params) -> list of str``: readable problems, [] if valid.
    initial_outputs : callable
        ``initial_outputs(u, params, t0) -> sequence of float``: the outputs
        in initialization mode (raise ``ValueError`` when they cannot be
        computed yet, e.g. NaN inputs).
    make : callable
        ``make(params, t0) -> stepper``: a stepper with ``step(u, t, h) ->
        outputs`` (raising ``ValueError``/``ArithmeticError`` to reject a
        step, its state unchanged; :class:`CannotContinue` when the model cannot
        go on from its state either), ``reconfigure(params)`` for a tunable
        change, and ``state() -> dict`` (JSON-serialisable).
    restore : callable
        ``restore(state_dict, t0) -> stepper``; raise ``ValueError`` for a
        corrupted state. A stepper with a method ``attach_log(warn)`` gets
        ``warn(text)``, which logs a warning for the current call (``fmi2DoStep``
        then returns fmi2Warning), after ``make`` and ``restore``.
    warnings : callable
        ``warnings(params) -> list of str`` logged at initialisation and after
        a tunable change.
    """
    name: str
    inputs: tuple
    outputs: tuple
    parameters: tuple
    params_cls: type
    validate: object
    initial_outputs: object
    make: object
    restore: object
    warnings: object = lambda params: []


def _table(model):
    out = bytearray()
    for v in model.inputs:
        out += b"ric"
    for v in model.outputs:
        out += b"roc"
    for v in model.parameters:
        out += (_TYPE[v.kind] + "p" + ("f" if v.variability == "fixed" else "t")).encode()
    return bytes(out)


#: Deepest nesting of arrays and objects in a state's JSON: the states of the project's
#: FMUs nest 3 or 4 deep (document, stepper, a list, the controller's lists in it); a
#: deeper one is refused before it is parsed,
#: since json.loads recurses once per level (100 000 levels overflow a 128 KB thread stack).
MAX_STATE_DEPTH = 16


def json_depth(text):
    """The deepest nesting of ``[`` and ``{`` in the JSON ``text``, outside its strings,
    counted without recursion."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
        elif ch in "]}":
            depth -= 1
    return deepest


class TableSlave:
    """One FMU instance on the Python side (see the module docstring).

    Parameters
    ----------
    model : Model
    instance_name, resource_dir, guid : str
        From fmi2Instantiate (the C layer has checked the GUID).
    """

    def __init__(self, model, instance_name, resource_dir, guid):
        self.model = model
        self.instance_name = instance_name
        self.resource_dir = resource_dir
        self.guid = guid
        self.messages = []
        self.table = _table(model)
        self._n_in = len(model.inputs)
        self._n_io = self._n_in + len(model.outputs)
        self._slots = tuple((self._n_io + j, v.name, v.kind)
                            for j, v in enumerate(model.parameters))
        self._start = ([float(v.start) for v in model.inputs] + [0.0] * len(model.outputs)
                       + [0.0 if v.kind == "string" else float(v.start)
                          for v in model.parameters])
        self._string_start = {vr: str(v.start) for vr, (_, _, kind), v
                              in zip(range(self._n_io, self._n_io + len(model.parameters)),
                                     self._slots, model.parameters) if kind == "string"}
        self._string_names = {vr: name for vr, name, kind in self._slots if kind == "string"}
        self._strings = dict(self._string_start)
        self._values = None
        self._raw = None
        self._inputs = struct.Struct(f"{self._n_in}d")
        self._outputs = struct.Struct(f"{len(model.outputs)}d")
        self._out_offset = 8 * self._n_in
        self._t0 = 0.0
        self._stepper = None
        self._warned = False

    # -- plumbing -----------------------------------------------------------
    def attach(self, raw):
        """Take the value buffer (a writable memoryview of 8 n bytes)."""
        self._raw = raw
        self._values = raw.cast("d")
        self._values[:] = array("d", self._start)

    def close(self):
        if self._values is not None:
            self._values.release()
            self._values = None
        self._raw = None         # the C layer releases the raw view itself
        self._stepper = None

    def log(self, status, text, category=None):
        category = category or {WARNING: "logStatusWarning", DISCARD: "logStatusDiscard",
                                ERROR: "logStatusError"}.get(status, "logAll")
        self.messages.append((status, category, f"{self.model.name} ({self.instance_name}): {text}"))
        if status == WARNING:
            self._warned = True

    def _attached(self, stepper):
        attach = getattr(stepper, "attach_log", None)
        if attach is not None:
            attach(self._warning)
        return stepper

    def _warning(self, text):
        self.log(WARNING, text)

    def params(self):
        """The parameter values now in the buffer, as the model's dataclass."""
        v, strings = self._values, self._strings
        return self.model.params_cls(**{name: (v[vr] if kind == "real" else int(v[vr])
                                               if kind == "integer" else strings[vr])
                                        for vr, name, kind in self._slots})

    def set_string(self, vr, value):
        """fmi2SetString of String parameter ``vr`` (the C layer has checked it)."""
        if vr not in self._strings or not isinstance(value, str):
            raise ModelError(f"{self.model.name}: value reference {vr!r} is not a String "
                             "parameter")
        self._strings[vr] = value
        return OK

    def get_string(self, vr):
        """The value of String parameter ``vr`` (the C layer copies it)."""
        return self._strings[vr]

    def inputs(self):
        return self._inputs.unpack_from(self._raw, 0)

    def _write_outputs(self, y):
        self._outputs.pack_into(self._raw, self._out_offset, *y)

    def _status(self):
        warned, self._warned = self._warned, False
        return WARNING if warned else OK

    # -- FMI calls ----------------------------------------------------------
    def setup_experiment(self, start_time, stop_time):
        self._t0 = float(start_time)
        return OK

    def enter_initialization_mode(self):
        return OK

    def refresh(self):
        """Initialization mode: outputs from the current inputs and parameters
        (left as they are while the parameters are invalid or the inputs not
        yet usable: exitInitializationMode reports it)."""
        p = self.params()
        if not self.model.validate(p):
            try:
                self._write_outputs(self.model.initial_outputs(self.inputs(), p, self._t0))
            except (ValueError, ArithmeticError):
                pass
        return OK

    def exit_initialization_mode(self):
        p = self.params()
        problems = self.model.validate(p)
        if problems:
            raise ModelError(f"{self.model.name}: invalid parameter(s): " + "; ".join(problems))
        self._stepper = self._attached(self.model.make(p, self._t0))
        for w in self.model.warnings(p):
            self.log(WARNING, w)
        try:
            self._write_outputs(self.model.initial_outputs(self.inputs(), p, self._t0))
        except (ValueError, ArithmeticError) as e:
            self.log(ERROR, f"initial outputs not computed (the first doStep will report it): {e}")
        return self._status()

    def do_step(self, t, h, params_changed):
        # warnings belong to the call that logs them: a step rejected after a
        # warning must not turn the next successful step into fmi2Warning
        self._warned = False
        stepper = self._stepper
        if params_changed:
            p = self.params()
            problems = self.model.validate(p)
            if problems:
                self.log(ERROR, f"doStep at t = {t!r} rejected, outputs and state kept: invalid "
                                "tunable parameter(s): " + "; ".join(problems))
                return DISCARD
            stepper.reconfigure(p)
            for w in self.model.warnings(p):
                self.log(WARNING, w)
        try:
            y = stepper.step(self._inputs.unpack_from(self._raw, 0), t, h)
        except CannotContinue as e:
            self.log(ERROR, f"doStep at t = {t!r} with h = {h!r} rejected, outputs and state kept; "
                            f"the simulation cannot continue: {e}")
            return TERMINAL_DISCARD
        except (ValueError, ArithmeticError) as e:
            self.log(ERROR, f"doStep at t = {t!r} with h = {h!r} rejected, outputs and state kept: {e}")
            return DISCARD
        self._outputs.pack_into(self._raw, self._out_offset, *y)
        if self._warned:
            return self._status()
        return OK

    def reset(self):
        self._values[:] = array("d", self._start)
        self._strings = dict(self._string_start)
        self._t0 = 0.0
        self._stepper = None
        return OK

    def terminate(self):
        return OK

    # -- FMU state ----------------------------------------------------------
    def get_state(self):
        doc = {"format": STATE_FORMAT, "version": STATE_VERSION, "model": self.model.name,
               "guid": self.guid, "t0": self._t0,
               "strings": {self._string_names[vr]: v for vr, v in self._strings.items()},
               "stepper": None if self._stepper is None else self._stepper.state()}
        return json.dumps(doc, separators=(",", ":"), allow_nan=True).encode()

    def set_state(self, data):
        try:
            text = bytes(data).decode()
            depth = json_depth(text)
            if depth > MAX_STATE_DEPTH:
                raise ValueError(f"nested {depth} deep, more than the {MAX_STATE_DEPTH} a state "
                                 "of this FMU has")
            doc = json.loads(text)
        except (UnicodeDecodeError, ValueError) as e:
            raise ModelError(f"{self.model.name}: the FMU state is corrupted ({e})") from None
        if not isinstance(doc, dict) or doc.get("format") != STATE_FORMAT:
            raise ModelError(f"{self.model.name}: the data is not an FMU state of this project")
        if doc.get("version") != STATE_VERSION:
            raise ModelError(f"{self.model.name}: FMU state format version {doc.get('version')!r}, "
                             f"expected {STATE_VERSION}")
        if doc.get("model") != self.model.name or doc.get("guid") != self.guid:
            raise ModelError(f"{self.model.name}: the FMU state belongs to {doc.get('model')!r} "
                             f"with GUID {doc.get('guid')!r}")
        t0 = doc.get("t0")
        if not (isinstance(t0, (int, float)) and math.isfinite(t0)):
            raise ModelError(f"{self.model.name}: the FMU state is corrupted (t0 = {t0!r})")
        strings = doc.get("strings", {})
        if not (isinstance(strings, dict) and set(strings) == set(self._string_names.values())
                and all(isinstance(x, str) for x in strings.values())):
            raise ModelError(f"{self.model.name}: the FMU state is corrupted (its String "
                             "parameters)")
        stepper = None
        if doc.get("stepper") is not None:
            try:
                stepper = self.model.restore(doc["stepper"], float(t0))
            except (ValueError, TypeError, KeyError, AttributeError) as e:
                raise ModelError(f"{self.model.name}: the FMU state is corrupted "
                                 f"({type(e).__name__}: {e})") from None
        self._t0 = float(t0)
        self._stepper = None if stepper is None else self._attached(stepper)
        self._strings = {vr: strings[name] for vr, name in self._string_names.items()}
        return OK
