"""A thin, named layer over fmpy's low-level ``FMU2Slave`` and ``FMU3Slave``.

:class:`Slave` loads an FMU once (extracted to a temporary folder, without what no
instance reads: documentation, reference results, other interpreters' bytecode), FMI 2.0 or
FMI 3.0 (as its model description says), keeps the value references by name, sets
variables by name with the right FMI type (Real, Integer or String; Float64, Int32 or
String),
collects the FMU's log messages, and can be reset and reused across runs.

This module imports fmpy only, never the project's ``auvctl``/``auvplant``
packages: in a Python host the FMUs must run the code they carry.

The project's FMUs need nothing special at process exit (their FMI layer
never finalises an interpreter); an exit hook still frees instances left
open, as a host should.
"""
import atexit
import shutil
import sys
import tempfile
import weakref

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free

__all__ = ["Slave", "FMUError"]

STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}

_OPEN = weakref.WeakSet()

#: Folders of an FMU no instance reads while it runs (FMI 2.0 section 2.3, FMI 3.0
#: section 2.5; ``extra/`` holds the layered standards' files, e.g. reference results)
_NOT_RUN = ("documentation/", "extra/", "sources/", "terminalsAndIcons/", "model.png")


def _runs(name):
    """Whether the member ``name`` of an FMU is extracted for an instance: everything but
    :data:`_NOT_RUN`, and of the bytecode the FMU's Python code carries
    (``__pycache__/*.pyc``, one per CPython version) only this interpreter's."""
    if name.startswith(_NOT_RUN):
        return False
    if "/__pycache__/" in name:
        return name.endswith(f".{sys.implementation.cache_tag}.pyc")
    return True

#: FMI function names (in messages) per version
_NAMES = {
    2: {"instantiate": "fmi2Instantiate", "exit_init": "fmi2ExitInitializationMode",
        "set_real": "fmi2SetReal", "set_int": "fmi2SetInteger", "set_str": "fmi2SetString",
        "get": "fmi2Get"},
    3: {"instantiate": "fmi3InstantiateCoSimulation", "exit_init": "fmi3ExitInitializationMode",
        "set_real": "fmi3SetFloat64", "set_int": "fmi3SetInt32", "set_str": "fmi3SetString",
        "get": "fmi3Get"},
}


@atexit.register
def _free_open_instances():
    for slave in list(_OPEN):
        slave.free()


class FMUError(RuntimeError):
    """An FMI call returned a status worse than warning; ``messages`` holds the
    FMU's log lines up to the failure."""

    def __init__(self, msg, messages=()):
        super().__init__(msg)
        self.messages = list(messages)


class Slave:
    """One co-simulation instance of an FMU file.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    name : str
        Instance name.
    fmi : int or None
        The FMI version the FMU must have (2 or 3); None: whichever it has.

    Attributes
    ----------
    md : fmpy.model_description.ModelDescription
    fmi : int
        The FMU's FMI version, 2 or 3.
    vr : dict
        Value reference by variable name.
    messages : list of (status, category, message)
        Log lines the FMU reported (all categories).
    """

    def __init__(self, path, name=None, fmi=None):
        self.path = str(path)
        self.md = read_model_description(self.path)
        self.fmi = 3 if self.md.fmiVersion.startswith("3") else 2
        self.name = name or self.md.modelName
        if fmi is not None and fmi != self.fmi:
            raise FMUError(f"{self.name}: {self.path} is an FMI {self.md.fmiVersion} FMU, not FMI "
                           f"{fmi}.0 (the FMI 3.0 FMUs are in build/fmi3/)")
        self._dir = extract(self.path, tempfile.mkdtemp(prefix="fmu_"), include=_runs)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.vars = {v.name: v for v in self.md.modelVariables}
        self._int = {v.name for v in self.md.modelVariables if v.type in ("Integer", "Int32")}
        self._str = {v.name for v in self.md.modelVariables if v.type == "String"}
        self.messages = []
        self._freed = False
        self._fn = _NAMES[self.fmi]
        try:
            if self.fmi == 2:
                self._callbacks = fmi2CallbackFunctions()
                self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
                self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
                self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
                self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir,
                                     modelIdentifier=self.md.coSimulation.modelIdentifier,
                                     instanceName=self.name)
                self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
                self.get_real, self.set_real = self.fmu.getReal, self.fmu.setReal
                self._get_int, self._set_int = self.fmu.getInteger, self.fmu.setInteger
            else:
                # older fmpy (0.3.21) reads the instantiation token into guid
                token = getattr(self.md, "instantiationToken", None) or self.md.guid
                self.fmu = FMU3Slave(guid=token, unzipDirectory=self._dir,
                                     modelIdentifier=self.md.coSimulation.modelIdentifier,
                                     instanceName=self.name)
                self.fmu.instantiate(loggingOn=True, logMessage=self._log3)
                self.get_real, self.set_real = self.fmu.getFloat64, self.fmu.setFloat64
                self._get_int, self._set_int = self.fmu.getInt32, self.fmu.setInt32
        except Exception as e:
            self._freed = True
            shutil.rmtree(self._dir, ignore_errors=True)
            raise FMUError(f"{self.name}: {self._fn['instantiate']} failed ({e}); FMU log: "
                           + " | ".join(m for _, _, m in self.messages), self.messages) from e
        _OPEN.add(self)

    def _log(self, env, instance, status, category, message):
        self.messages.append((STATUS.get(status, status), (category or b"").decode(),
                              (message or b"").decode(errors="replace")))

    def _log3(self, env, status, category, message):
        self._log(env, None, status, category, message)

    @property
    def unzip_directory(self):
        return self._dir

    # -- calls ---------------------------------------------------------------
    def _call(self, what, fn, *args):
        try:
            return fn(*args)
        except Exception as e:  # fmpy raises FMICallException for status > warning
            raise FMUError(f"{self.name}: {what} failed ({e}); FMU log: "
                           + " | ".join(m for _, _, m in self.messages[-3:]), self.messages) from e

    def setup(self, start_time=0.0, params=None):
        """``fmi2SetupExperiment`` and ``fmi2EnterInitializationMode`` (FMI 3.0:
        ``fmi3EnterInitializationMode``) and the parameters (``{name: value}``); the
        caller sets inputs, then calls :meth:`initialize`."""
        if self.fmi == 2:
            self._call("fmi2SetupExperiment", self.fmu.setupExperiment, None, start_time)
            self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)
        else:
            self._call("fmi3EnterInitializationMode", self.fmu.enterInitializationMode, None,
                       start_time)
        if params:
            self.set(params)

    def initialize(self):
        self._call(self._fn["exit_init"], self.fmu.exitInitializationMode)

    def set(self, values):
        """Set variables by name: ``{name: value}`` (a String variable takes a str)."""
        unknown = [n for n in values if n not in self.vr]
        if unknown:
            raise KeyError(f"{self.name} has no variable named {', '.join(unknown)}")
        reals = [(self.vr[n], float(v)) for n, v in values.items()
                 if n not in self._int and n not in self._str]
        ints = [(self.vr[n], int(v)) for n, v in values.items() if n in self._int]
        strs = [(self.vr[n], str(v)) for n, v in values.items() if n in self._str]
        if reals:
            self._call(self._fn["set_real"], self.set_real, *map(list, zip(*reals)))
        if ints:
            self._call(self._fn["set_int"], self._set_int, *map(list, zip(*ints)))
        if strs:
            self._call(self._fn["set_str"], self.fmu.setString, *map(list, zip(*strs)))

    def get(self, names):
        """Values of ``names`` (a list), in that order."""
        out = []
        for n in names:
            if n in self._str:
                value = self._call(self._fn["get"], self.fmu.getString, [self.vr[n]])[0]
                out.append(value.decode() if isinstance(value, bytes) else value)
                continue
            fn = self._get_int if n in self._int else self.get_real
            out.append(self._call(self._fn["get"], fn, [self.vr[n]])[0])
        return out

    def refs(self, names):
        """Value references of ``names`` (all Real), for the fast path of stepping."""
        return [self.vr[n] for n in names]

    def do_step(self, t, h):
        self._call(f"fmi{self.fmi}DoStep(t={t!r}, h={h!r})", self.fmu.doStep, t, h)

    def reset(self):
        self.messages.clear()
        self._call(f"fmi{self.fmi}Reset", self.fmu.reset)

    def terminate(self):
        self._call(f"fmi{self.fmi}Terminate", self.fmu.terminate)

    def free(self):
        """``fmi2FreeInstance`` (``fmi3FreeInstance``), unload the library and remove
        the extracted files."""
        if not self._freed:
            self._freed = True
            _OPEN.discard(self)
            if self.fmi == 2:
                self.fmu.fmi2FreeInstance(self.fmu.component)
            else:
                self.fmu.fmi3FreeInstance(self.fmu.component)
            self.fmu.freeLibrary()
            shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()
