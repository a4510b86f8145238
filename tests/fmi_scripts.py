"""Run a Python snippet in a fresh interpreter (for the FMU boundary and
endurance tests): the snippet gets ``ARGS`` (a dict) and the helpers below,
and prints its result as JSON on the last line of stdout. The process must
exit 0 within the timeout (a crash, abort or hang is a test failure)."""
import json
import os
import subprocess
import sys
import textwrap

PRELUDE = r'''
import ctypes, json, math, os, sys, tempfile
from pathlib import Path
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free
ARGS = json.loads(sys.argv[1])
LOG = []


def _logger(env, instance, status, category, message):
    LOG.append([status, (category or b"").decode(), (message or b"").decode(errors="replace")])


CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = fmi2CallbackLoggerTYPE(_logger)
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


def rss_kb():
    """Resident set size of this process [KiB]."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def load(path, unzip=None):
    """(FMU2Slave with the library loaded, model description, vr by name)."""
    md = read_model_description(path)
    unzip = unzip or extract(path, tempfile.mkdtemp(prefix="fmu_"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    return fmu, md, {v.name: v.valueReference for v in md.modelVariables}


def names(md, causality):
    return [v.name for v in sorted(md.modelVariables, key=lambda v: v.valueReference)
            if v.causality == causality]


class Raw:
    """One loaded FMU driven through its raw fmi2* functions, any number of
    instances (``inst``), ctypes arrays prepared once (``vrs``/``buf``)."""

    def __init__(self, path):
        self.fmu, self.md, self.vr = load(path)
        dll = self.dll = self.fmu.dll
        V, P = ctypes.c_void_p, ctypes.POINTER
        for name, argtypes in (
                ("fmi2Instantiate", [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                     ctypes.c_char_p, V, ctypes.c_int, ctypes.c_int]),
                ("fmi2FreeInstance", [V]), ("fmi2Reset", [V]),
                ("fmi2SetupExperiment", [V, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                         ctypes.c_int, ctypes.c_double]),
                ("fmi2EnterInitializationMode", [V]), ("fmi2ExitInitializationMode", [V]),
                ("fmi2SetReal", [V, P(ctypes.c_uint), ctypes.c_size_t, P(ctypes.c_double)]),
                ("fmi2GetReal", [V, P(ctypes.c_uint), ctypes.c_size_t, P(ctypes.c_double)]),
                ("fmi2SetInteger", [V, P(ctypes.c_uint), ctypes.c_size_t, P(ctypes.c_int)]),
                ("fmi2DoStep", [V, ctypes.c_double, ctypes.c_double, ctypes.c_int])):
            f = getattr(dll, name)
            f.argtypes = argtypes
            f.restype = V if name == "fmi2Instantiate" else (None if name == "fmi2FreeInstance"
                                                             else ctypes.c_int)
        dll.fmi2Instantiate.restype = V
        self.uri = Path(self.fmu.unzipDirectory, "resources").as_uri().encode()
        self.guid = self.md.guid.encode()

    def inst(self, name, logging_on=False):
        c = self.dll.fmi2Instantiate(name.encode(), 1, self.guid, self.uri,
                                     ctypes.addressof(CALLBACKS), 0, int(logging_on))
        assert c, f"fmi2Instantiate failed: {LOG}"
        return c

    def vrs(self, names_):
        return (ctypes.c_uint * len(names_))(*[self.vr[n] for n in names_])

    def init(self, c, ints=None, reals=None, t0=0.0):
        d = self.dll
        st = [d.fmi2SetupExperiment(c, 0, 0.0, t0, 0, 0.0), d.fmi2EnterInitializationMode(c)]
        for n, x in (ints or {}).items():
            st.append(d.fmi2SetInteger(c, self.vrs([n]), 1, (ctypes.c_int * 1)(x)))
        for n, x in (reals or {}).items():
            st.append(d.fmi2SetReal(c, self.vrs([n]), 1, (ctypes.c_double * 1)(x)))
        st.append(d.fmi2ExitInitializationMode(c))
        assert st == [0] * len(st), (st, LOG)


def buf(n):
    return (ctypes.c_double * n)()


def done(result):
    print(json.dumps(result))
'''


def run_script(code, args=None, timeout=300):
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    src = PRELUDE + textwrap.dedent(code)
    try:
        r = subprocess.run([sys.executable, "-c", src, json.dumps(args or {})],
                           capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"the script did not finish within {timeout} s (hang?)")
    assert r.returncode == 0, f"script exit {r.returncode}:\n{r.stderr[-4000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1])
