"""AUVController.fmu in a plain C host (dlopen/dlsym, FMI 2.0 headers of fmpy)
versus fmpy's ``FMU2Slave`` in a fresh interpreter.

The C program ``tests/c_host/fmu_host.c`` is compiled with gcc against the FMI 2
headers that fmpy ships and run WITHOUT ``LD_PRELOAD`` and without libpython
anywhere in its environment: the FMU's FMI layer loads libpython itself.
It must run the whole life cycle (instantiate ... free, dlclose) with every FMI
call returning ``fmi2OK``, exit with status 0 (no crash at interpreter
finalisation) and print no error. Its outputs must equal those of the same
sequence run through ``fmpy.fmi2.FMU2Slave`` in a separate ``python -I``
process that never imports the project's source packages.

Value references and the guid are read from the FMU's ``modelDescription.xml``
with ``fmpy.read_model_description``; nothing is hard-coded.
"""
import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
C_SOURCE = HERE / "c_host" / "fmu_host.c"
FMI_HEADERS = os.path.join(os.path.dirname(fmpy.__file__), "c-code")

N_STEPS = 50
STEP = 0.01
TOL = 1e-12
TIMEOUT = 60

#: parameters per case: FMI Integer (selectors) and Real values, by name
CASES = {
    "Proposed": {"integer": {"method": 4, "sto_discretization": 2},
                 "real": {"k_x": 0.65, "Proposed_k1_u": 5.5, "Proposed_lambda2_r": 5.5}},
    "BSMC": {"integer": {"method": 1},
             "real": {"k_x": 0.65, "BSMC_k1_u": 11.0, "BSMC_k2_q": 8.5}},
    "BDSC_ESO": {"integer": {"method": 2},
                 "real": {"k_psi": 3.2, "BDSC_ESO_k1_q": 10.5, "T_q": 0.12}},
    "NTSMC": {"integer": {"method": 3},
              "real": {"k_theta": 4.5, "NTSMC_k1_r": 21.0}},
}


# ---------------------------------------------------------------------------
# inputs: case-1 start state with small deterministic perturbations, reference (44)
# ---------------------------------------------------------------------------
def reference(t):
    """Eq. (44): x_r = 40 sin(0.05 t), y_r = 40 cos(0.05 t), z_r = 10 sin(0.1 t),
    with analytic first and second derivatives."""
    return {
        "x_r": 40.0 * math.sin(0.05 * t), "y_r": 40.0 * math.cos(0.05 * t),
        "z_r": 10.0 * math.sin(0.1 * t),
        "xd_r": 2.0 * math.cos(0.05 * t), "yd_r": -2.0 * math.sin(0.05 * t),
        "zd_r": 1.0 * math.cos(0.1 * t),
        "xdd_r": -0.1 * math.sin(0.05 * t), "ydd_r": -0.1 * math.cos(0.05 * t),
        "zdd_r": -0.1 * math.sin(0.1 * t),
    }


START = {"x": -5.0, "y": 45.0, "z": 3.0, "theta": 0.0, "psi": 0.0,
         "u": 0.15, "v": 0.0, "w": 0.0, "q": 0.0, "r": 0.0}
AMPLITUDE = {"x": 0.02, "y": 0.02, "z": 0.02, "theta": 0.005, "psi": 0.005,
             "u": 0.005, "v": 0.002, "w": 0.002, "q": 0.003, "r": 0.003}


def measured(k, t):
    """Measured state at step ``k``: the start state, the surge drift u t, and
    a small deterministic perturbation per channel."""
    out = {}
    for j, (name, x0) in enumerate(START.items()):
        out[name] = x0 + AMPLITUDE[name] * math.sin(0.37 * (k + 1) * (j + 1) + 0.1 * j)
    out["x"] += START["u"] * t
    return out


def input_vector(input_names, k, t):
    values = {**measured(k, t), **reference(t),   # the applied force: the previous command's scale
              "X_applied": 100.0, "M_applied": -5.0, "N_applied": 3.0}
    missing = set(input_names) - set(values)
    assert not missing, f"FMU has inputs this test does not drive: {sorted(missing)}"
    return [values[n] for n in input_names]


def sequence(input_names):
    """(initial inputs, [(t, h, inputs), ...]) for N_STEPS steps from t = 0."""
    steps = []
    for k in range(N_STEPS):
        t = k * STEP
        steps.append((t, STEP, input_vector(input_names, k, t)))
    return steps[0][2], steps


# ---------------------------------------------------------------------------
# fixtures: unzipped FMU, interface from modelDescription.xml, compiled host
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    target = tmp_path_factory.mktemp("AUVController_fmu")
    with zipfile.ZipFile(fmus["AUVController"]) as z:
        z.extractall(target)
    return target


@pytest.fixture(scope="module")
def interface(fmus):
    md = read_model_description(str(fmus["AUVController"]))
    by_causality = {}
    for v in md.modelVariables:
        by_causality.setdefault(v.causality, []).append(v)
    inputs = sorted(by_causality.get("input", []), key=lambda v: v.valueReference)
    outputs = sorted(by_causality.get("output", []), key=lambda v: v.valueReference)
    assert len(inputs) == 22, [v.name for v in inputs]
    assert len(outputs) == 20, [v.name for v in outputs]
    assert all(v.type == "Real" for v in inputs + outputs)
    params = {v.name: v for v in by_causality.get("parameter", [])}
    return {"guid": md.guid,
            "model_identifier": md.coSimulation.modelIdentifier,
            "inputs": [(v.name, v.valueReference) for v in inputs],
            "outputs": [(v.name, v.valueReference) for v in outputs],
            "params": params}


@pytest.fixture(scope="module")
def host_exe(tmp_path_factory):
    gcc = shutil.which("gcc")
    assert gcc, "gcc not found on PATH: the C host cannot be compiled"
    assert os.path.isfile(os.path.join(FMI_HEADERS, "fmi2Functions.h")), \
        f"fmpy ships no FMI 2 headers in {FMI_HEADERS}"
    exe = tmp_path_factory.mktemp("c_host") / "fmu_host"
    cmd = [gcc, "-std=c99", "-D_DEFAULT_SOURCE", "-O1", "-Wall", "-Wextra", "-Werror",
           "-I", FMI_HEADERS, str(C_SOURCE), "-o", str(exe), "-ldl"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, f"compiling {C_SOURCE.name} failed:\n{' '.join(cmd)}\n{r.stderr}"
    return exe


def clean_env(**extra):
    """Environment for the child processes: no PYTHONPATH (nothing of the
    project's sources may be importable), plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD")}
    env.update(extra)
    return env


def parameter_values(interface, case):
    params = interface["params"]
    ints, reals = [], []
    for name, value in CASES[case]["integer"].items():
        assert params[name].type == "Integer", (name, params[name].type)
        ints.append((params[name].valueReference, value))
    for name, value in CASES[case]["real"].items():
        assert params[name].type == "Real", (name, params[name].type)
        reals.append((params[name].valueReference, value))
    return ints, reals


# ---------------------------------------------------------------------------
# the two hosts
# ---------------------------------------------------------------------------
def run_c_host(exe, fmu_dir, interface, ints, reals, init_u, steps, work):
    lib = fmu_dir / "binaries" / "linux64" / f"{interface['model_identifier']}.so"
    assert lib.is_file(), f"no Linux binary in the FMU: {lib}"
    config = work / "c_host.cfg"
    lines = ["instance c_host", "logging_on 1", "start_time 0.0", f"steps {len(steps)}",
             "inputs %d %s" % (len(interface["inputs"]),
                               " ".join(str(vr) for _, vr in interface["inputs"])),
             "outputs %d %s" % (len(interface["outputs"]),
                                " ".join(str(vr) for _, vr in interface["outputs"]))]
    lines += [f"integer {vr} {int(x)}" for vr, x in ints]
    lines += [f"real {vr} {float(x)!r}" for vr, x in reals]
    config.write_text("\n".join(lines) + "\n")
    inputs = work / "c_host_inputs.txt"
    rows = [" ".join(repr(float(x)) for x in init_u)]
    rows += [" ".join(repr(float(x)) for x in (t, h, *u)) for t, h, u in steps]
    inputs.write_text("\n".join(rows) + "\n")

    resources = (fmu_dir / "resources").resolve().as_uri()
    cmd = [str(exe), str(lib), interface["guid"], resources, str(config), str(inputs)]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, cwd=work,
                           env=clean_env())
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"C host did not finish within {TIMEOUT} s\nstderr:\n{e.stderr}")
    return r


def parse_c_output(stdout, n_out):
    lines = stdout.splitlines()
    assert lines and lines[-1] == "done", f"C host did not reach its end:\n{stdout[-2000:]}"
    assert lines[0].startswith("init "), lines[0]
    init = [float(x) for x in lines[0].split()[1:]]
    assert len(init) == n_out
    steps = []
    for k, line in enumerate(lines[1:-1]):
        f = line.split()
        assert f[0] == "step" and int(f[1]) == k and len(f) == 3 + n_out, line
        steps.append([float(x) for x in f[2:]])
    return init, steps


FMPY_SCRIPT = r'''
"""Run AUVController.fmu through fmpy.fmi2.FMU2Slave (spawned by test_c_host.py)."""
import json
import sys
from ctypes import byref

args = json.load(open(sys.argv[1]))
project = args["project_root"]
# the source folders must not be on sys.path (the editable install's finder comes
# after the path entries the FMU inserts; the origin check below confirms it)
for src in ("fmu_src/controller", "fmu_src/model", "fmu_src/runtime", "plant"):
    assert not any(p and p.rstrip("/").endswith(project.rstrip("/") + "/" + src) for p in sys.path), sys.path
for pkg in ("auvctl", "auvmodel", "auvplant", "AUVController"):
    assert pkg not in sys.modules, pkg

from fmpy import calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

log = []
calls_not_ok = []


def logger(env, instance, status, category, message):
    log.append([status, (category or b"").decode(), (message or b"").decode()])


def call_logger(message):
    # fmpy logs "fmi2Xxx(...) -> OK" for every function returning a status
    if message.rsplit(" -> ", 1)[-1] in ("WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"):
        calls_not_ok.append(message)


callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(logger)
callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(callbacks))

slave = FMU2Slave(guid=args["guid"], unzipDirectory=args["unzip_dir"],
                  modelIdentifier=args["model_identifier"], instanceName="fmpy_host",
                  fmiCallLogger=call_logger)
vr_in, vr_out = args["vr_in"], args["vr_out"]
slave.instantiate(callbacks=callbacks, loggingOn=True)
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
if args["ints"]:
    slave.setInteger([vr for vr, _ in args["ints"]], [x for _, x in args["ints"]])
if args["reals"]:
    slave.setReal([vr for vr, _ in args["reals"]], [x for _, x in args["reals"]])
slave.setReal(vr_in, args["init_u"])
slave.exitInitializationMode()
init = slave.getReal(vr_out)
steps = []
for t, h, u in args["steps"]:
    slave.setReal(vr_in, u)
    slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    steps.append([t] + slave.getReal(vr_out))
slave.terminate()
slave.fmi2FreeInstance(slave.component)
slave.freeLibrary()
modules = {n.split(".")[1]: getattr(m, "__file__", None) for n, m in list(sys.modules.items())
           if n.startswith("_auvfmu_") and n.count(".") == 1 and n.split(".")[1] in ("auvctl", "auvmodel", "auvplant")}
assert "auvctl" not in sys.modules and "auvmodel" not in sys.modules
with open(args["result"], "w") as f:
    json.dump({"init": init, "steps": steps, "log": log, "calls_not_ok": calls_not_ok,
               "modules": modules}, f)
'''


def run_fmpy(fmu_dir, interface, ints, reals, init_u, steps, work):
    script = work / "run_fmpy.py"
    script.write_text(FMPY_SCRIPT)
    result = work / "fmpy_result.json"
    args = work / "fmpy_args.json"
    args.write_text(json.dumps({
        "project_root": str(ROOT), "unzip_dir": str(fmu_dir), "guid": interface["guid"],
        "model_identifier": interface["model_identifier"],
        "vr_in": [vr for _, vr in interface["inputs"]],
        "vr_out": [vr for _, vr in interface["outputs"]],
        "ints": ints, "reals": reals, "init_u": init_u,
        "steps": [[t, h, u] for t, h, u in steps], "result": str(result)}))
    try:
        r = subprocess.run([sys.executable, "-I", str(script), str(args)], capture_output=True,
                           text=True, timeout=TIMEOUT, cwd=work, env=clean_env())
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"fmpy run did not finish within {TIMEOUT} s\nstderr:\n{e.stderr}")
    assert r.returncode == 0, (f"fmpy run failed (exit status {r.returncode}):\n"
                               f"stdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}")
    return json.loads(result.read_text())


def close(a, b):
    d = abs(a - b)
    return d <= TOL or d <= TOL * max(abs(a), abs(b))


# ---------------------------------------------------------------------------
@pytest.mark.parametrize("case", list(CASES))
def test_c_host_matches_fmpy(case, host_exe, fmu_dir, interface, tmp_path):
    ints, reals = parameter_values(interface, case)
    input_names = [n for n, _ in interface["inputs"]]
    output_names = [n for n, _ in interface["outputs"]]
    init_u, steps = sequence(input_names)

    # -- the C host -------------------------------------------------------
    r = run_c_host(host_exe, fmu_dir, interface, ints, reals, init_u, steps, tmp_path)
    assert r.returncode == 0, (
        f"C host exited with status {r.returncode}"
        + (" (SIGABRT: crash, e.g. heap corruption at interpreter finalisation)"
           if r.returncode in (134, -6) else "")
        + f"\nstderr:\n{r.stderr[-4000:]}\nstdout (tail):\n{r.stdout[-1000:]}")
    # every line on stderr would be a log message of the FMU or a host error;
    # only messages of status fmi2OK are acceptable
    bad = [line for line in r.stderr.splitlines() if not line.startswith("[c_host] fmi2OK ")]
    assert not bad, "C host printed on stderr:\n" + r.stderr[-4000:]
    c_init, c_steps = parse_c_output(r.stdout, len(output_names))
    assert len(c_steps) == N_STEPS

    # -- fmpy in a fresh interpreter ---------------------------------------
    ref = run_fmpy(fmu_dir, interface, ints, reals, init_u, steps, tmp_path)
    assert not ref["calls_not_ok"], "fmpy: FMI calls not OK:\n" + "\n".join(ref["calls_not_ok"])
    assert not [m for m in ref["log"] if m[0] != 0], f"fmpy: FMU logged {ref['log']}"
    assert set(ref["modules"]) == {"auvctl", "auvmodel"}, ref["modules"]   # no plant code
    for pkg, path in ref["modules"].items():
        assert path and Path(path).resolve().is_relative_to(fmu_dir.resolve()), \
            f"fmpy run imported {pkg} from {path}, not from the FMU's resources"

    # -- compare ------------------------------------------------------------
    rows = [("init", c_init, ref["init"])]
    rows += [(f"step {k} (t = {s[0]!r})", c[1:], s[1:])
             for k, (c, s) in enumerate(zip(c_steps, ref["steps"]))]
    for k, (c, s) in enumerate(zip(c_steps, ref["steps"])):
        assert c[0] == s[0], f"step {k}: C host time {c[0]!r} != fmpy time {s[0]!r}"
    assert len(ref["steps"]) == N_STEPS
    max_abs = 0.0
    mismatches = []
    for label, c, s in rows:
        for name, a, b in zip(output_names, c, s):
            assert math.isfinite(a) and math.isfinite(b), f"{label}: {name} = {a!r} / {b!r}"
            max_abs = max(max_abs, abs(a - b))
            if not close(a, b):
                mismatches.append(f"{label}: {name}: C host {a!r}, fmpy {b!r}")
    assert not mismatches, (f"{len(mismatches)} output values differ by more than {TOL}:\n"
                            + "\n".join(mismatches[:20]))
    # the sequence must exercise the controller (no vacuous comparison)
    X = [c[1 + output_names.index("X")] for c in c_steps]
    assert max(X) - min(X) > 1e-6, f"surge force X constant over the run: {X[0]!r}"
    print(f"{case}: {len(rows)} x {len(output_names)} outputs, "
          f"max |C host - fmpy| = {max_abs!r}")
