"""The FMI 3.0 co-simulation FMUs (``build/fmi3/``): the same Python models as the FMI 2.0
FMUs through the FMI 3.0 front-end (fmu_src/runtime/fmi3/fmi3_layer.c), equal to them
bit for bit.

* fmpy's ``validate_fmu`` (its schema and rule checks, an independent source) with no
  findings; the interface equal to the FMI 2.0 FMU's, variable for variable, plus the
  independent variable ``time``;
* ``fmpy.simulate_fmu`` on each FMI 3.0 FMU equals it on the FMI 2.0 FMU, bit for bit;
* the harness's closed loop of FMI 3.0 FMUs equals the FMI 2.0 loop, bit for bit, under
  Gauss-Seidel and Jacobi (the FMI 2.0 loop is pinned to tests/golden/ by test_golden.py);
* the FMI 3.0 layer's state machine, argument checks and FMU states through raw ctypes
  calls (tests/fmi3_probe.py): illegal calls get fmi3Error and a log line, never fmi3Fatal;
* a plain C host over fmpy's FMI 3.0 headers, no libpython linked, no LD_PRELOAD
  (tests/c_host/fmi3_thread_host.c): the three FMI 3.0 FMUs instantiated at once from
  threads behind a barrier equal the serial run, and the FMI 2.0 FMUs in the FMI 2.0 C
  host (tests/c_host/thread_host.c) on the same inputs, hash for hash.
"""
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FMI_HEADERS = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
MODELS = ("AUVController", "AUVPlant", "ReferenceTrajectory", "NavigationSensors")
TIMEOUT = 180
REPEATS = int(os.environ.get("AUV_THREAD_REPEATS", "20"))


def clean_env():
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD")}


# ---------------------------------------------------------------------------
# model description
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validation_has_no_findings(fmus3, model):
    assert validate_fmu(str(fmus3[model])) == []


@pytest.mark.parametrize("model", MODELS)
def test_interface_equals_fmi2(fmus, fmus3, model):
    md2, md3 = read_model_description(str(fmus[model])), read_model_description(str(fmus3[model]))
    assert md2.fmiVersion == "2.0" and md3.fmiVersion == "3.0"
    assert md3.modelName == md2.modelName == model
    assert md3.coSimulation.modelIdentifier == model and md3.modelExchange is None
    assert md3.scheduledExecution is None
    assert re.fullmatch(r"\{[0-9a-f]{8}(-[0-9a-f]{4}){3}-[0-9a-f]{12}\}", md3.instantiationToken)
    assert md3.instantiationToken != md2.guid
    cs = md3.coSimulation
    # the sensors count their delay in steps of the first doStep's h
    assert cs.canHandleVariableCommunicationStepSize == (model != "NavigationSensors")
    assert cs.fixedInternalStepSize is None
    assert cs.canHandleVariableCommunicationStepSize == \
        md2.coSimulation.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate   # fmpy's attribute names
    assert not cs.hasEventMode and not cs.providesIntermediateUpdate
    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables}
    assert set(v3) == set(v2) | {"time"}
    t = v3["time"]
    assert (t.causality, t.variability, t.type, t.unit) == ("independent", "continuous", "Float64", "s")
    assert t.valueReference == len(v2)                      # after the last variable
    for name, a in v2.items():
        b = v3[name]
        assert b.type == {"Real": "Float64", "Integer": "Int32", "String": "String"}[a.type], name
        for attr in ("valueReference", "causality", "variability", "initial", "description",
                     "unit", "displayUnit", "min", "max"):
            assert getattr(b, attr) == getattr(a, attr), (name, attr)
        assert (b.start is None) == (a.start is None), name
        if a.type == "String":
            assert b.start == a.start, name
        elif a.start is not None:
            assert float(b.start) == float(a.start), name
        if b.type == "Int32":                              # selectors: bounded Int32
            assert b.min is not None and b.max is not None and \
                int(b.min) <= int(b.start) <= int(b.max), name
    def units(md):
        base = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")
        return {u.name: ([getattr(u.baseUnit, k) for k in base],
                         [(d.name, d.factor) for d in u.displayUnits]) for u in md.unitDefinitions}
    units2, units3 = units(md2), units(md3)
    assert {k: v for k, v in units3.items() if k in units2} == units2
    # ModelStructure: the same unknowns with the same dependencies (by name)
    for kind in ("outputs", "initialUnknowns"):
        s2 = {u.variable.name: sorted(d.name for d in (u.dependencies or []))
              for u in getattr(md2, kind)}
        s3 = {u.variable.name: sorted(d.name for d in (u.dependencies or []))
              for u in getattr(md3, kind)}
        assert s3 == s2, kind
    assert any(s2.values())
    d2, d3 = md2.defaultExperiment, md3.defaultExperiment
    assert (d3.startTime, d3.stopTime, d3.stepSize) == (d2.startTime, d2.stopTime, d2.stepSize)


@pytest.mark.parametrize("model", MODELS)
def test_fmu_files(fmus3, model):
    """The FMI 3.0 layout: binaries/x86_64-linux exporting only fmi3 functions, the icon,
    documentation naming the FMI 3.0 functions and none of FMI 2.0."""
    with zipfile.ZipFile(fmus3[model]) as z:
        names = set(z.namelist())
        doc = z.read("documentation/index.html").decode()
        deps = z.read("documentation/externalDependencies.txt").decode()
        lib = z.read(f"binaries/x86_64-linux/{model}.so")
    assert {"binaries/x86_64-linux/auvfmu_python_bridge.so",
            "binaries/x86_64-linux/libauvfmu_process_lock.so.1", "terminalsAndIcons/icon.png",
            "resources/python/__init__.py"} <= names
    assert not any(n.startswith("binaries/linux64/") for n in names)
    for text in (doc, deps):
        assert "fmi2" not in text and "FMI 2.0" not in text.replace("FMI 2.0 FMU", "")
        assert "fmi3InstantiateCoSimulation" in text and "x86_64-linux" in text
        assert "libcosimpy" not in text and "PyFMI" not in text      # FMI 2.0 importers only
    assert "Int32" in doc and "fmi3DoStep" in doc and "lastSuccessfulTime" in doc
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not installed: the exported symbols cannot be listed")
    so = Path(os.environ.get("TMPDIR", "/tmp")) / f"fmi3_{os.getpid()}_{model}.so"
    so.write_bytes(lib)
    try:
        r = subprocess.run([nm, "-D", "--defined-only", str(so)], capture_output=True, text=True)
    finally:
        so.unlink()
    exported = {ln.split()[-1] for ln in r.stdout.splitlines() if ln.split()[1] in "TDBR"}
    assert "fmi3DoStep" in exported and "fmi3InstantiateCoSimulation" in exported
    assert all(s.startswith("fmi3") for s in exported), exported


# ---------------------------------------------------------------------------
# fmpy.simulate_fmu and the harness's closed loop, FMI 3.0 against FMI 2.0
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_simulate_fmu_equals_fmi2(fmus, fmus3, model):
    kw = dict(stop_time=3.0, output_interval=0.01)
    if model == "NavigationSensors":          # noisy and delayed, so that the outputs move
        kw["start_values"] = {"sigma_position": 0.5, "sigma_rate": 0.1, "delay": 0.05, "seed": 3}
    r2 = simulate_fmu(str(fmus[model]), **kw)
    r3 = simulate_fmu(str(fmus3[model]), fmi_type="CoSimulation", **kw)
    assert r3.dtype.names == r2.dtype.names and len(r3) == len(r2) == 301
    for n in r2.dtype.names:
        assert np.array_equal(r3[n].view(np.uint64), r2[n].view(np.uint64)), n
    assert any(np.ptp(r3[n]) > 0.01 for n in r3.dtype.names if n != "time")


LOOP = r"""
import json, sys
import numpy as np
from harness.cosim.master import CoSimulation, RunSpec
runs = [RunSpec(case=c, method=m, T=10.0, scheme=s)
        for c, m in ((1, "Proposed"), (2, "NTSMC")) for s in ("gauss-seidel", "jacobi")]
out = {}
for fmi in (2, 3):
    with CoSimulation("build", fmi=fmi) as sim:
        out[fmi] = {"folder": str(sim.fmu_dir), "versions": [s.md.fmiVersion for s in
                                                             (sim.ctl, sim.plant, sim.traj)],
                    "runs": [sim.run(r) for r in runs]}
res = []
for spec, a, b in zip(runs, out[2]["runs"], out[3]["runs"]):
    same = a.data.shape == b.data.shape and bool(np.array_equal(a.data.view(np.uint64),
                                                                b.data.view(np.uint64)))
    res.append({"case": spec.case, "method": spec.method, "scheme": spec.scheme,
                "status": [a.status, b.status], "message": [a.message, b.message],
                "steps": [len(a.data), len(b.data)], "bitwise_equal": same,
                "max_abs_diff": float(np.max(np.abs(a.data - b.data))) if a.data.shape == b.data.shape
                else None})
gs, ja = out[3]["runs"][0], out[3]["runs"][1]
print(json.dumps({"folders": [out[2]["folder"], out[3]["folder"]],
                  "versions": [out[2]["versions"], out[3]["versions"]], "runs": res,
                  "schemes_differ": float(np.max(np.abs(gs.data - ja.data)))}))
"""


@pytest.fixture(scope="module")
def loops(fmus, fmus3):
    p = subprocess.run([sys.executable, "-c", LOOP], cwd=ROOT, capture_output=True, text=True,
                       timeout=TIMEOUT)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout)


def test_closed_loop_runs_each_version(loops):
    assert (ROOT / loops["folders"][1]).resolve() == (ROOT / "build" / "fmi3").resolve()
    assert loops["versions"] == [["2.0"] * 3, ["3.0"] * 3]
    assert loops["schemes_differ"] > 0          # the two orders are two different loops


@pytest.mark.parametrize("run", range(4))
def test_closed_loop_fmi3_equals_fmi2_bit_for_bit(loops, run):
    r = loops["runs"][run]
    print(f"case {r['case']} {r['method']} {r['scheme']}: {r['steps']} steps, status {r['status']}, "
          f"max abs difference FMI 3.0 - FMI 2.0 = {r['max_abs_diff']}")
    assert r["status"][0] == r["status"][1] and r["message"][0] == r["message"][1]
    assert r["steps"][0] == r["steps"][1] > 100
    assert r["bitwise_equal"], r


def test_cli_run_fmi3(fmus3, tmp_path):
    """``auv-harness run --fmi 3`` runs the FMI 3.0 FMUs and writes the same series as
    ``--fmi 2``."""
    outs = {}
    for fmi in ("2", "3"):
        d = tmp_path / fmi
        p = subprocess.run([sys.executable, "-m", "harness", "run", "--case", "1", "--method",
                            "NTSMC", "--T", "2", "--fmi", fmi, "--out", str(d)], cwd=ROOT,
                           capture_output=True, text=True, timeout=TIMEOUT)
        assert p.returncode == 0, p.stderr[-2000:]
        csv = next(d.glob("case1_NTSMC_*.csv"))
        assert csv.stem.endswith("_fmi3") == (fmi == "3"), csv.name
        outs[fmi] = csv.read_bytes()
    assert outs["2"] == outs["3"] and len(outs["3"]) > 1000
    p = subprocess.run([sys.executable, "-m", "harness", "run", "--fmi", "4"], cwd=ROOT,
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert p.returncode != 0 and "--fmi" in p.stderr


# ---------------------------------------------------------------------------
# the FMI 3.0 layer through raw calls
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def probes(fmus3):
    out = {}
    for model in MODELS:
        p = subprocess.run([sys.executable, str(HERE / "fmi3_probe.py"), str(fmus3[model])],
                           capture_output=True, text=True, timeout=TIMEOUT, env=clean_env())
        assert p.returncode == 0, p.stderr[-3000:]
        out[model] = json.loads(p.stdout)
    return out


ERRORS = {   # probe: a word the log line must contain
    "step_before_init": "illegal call sequence", "get_in_instantiated": "illegal call sequence",
    "set_output": "output", "set_time": "independent variable time", "bad_vr": "does not exist",
    "n_values": "nValues", "int_of_float": "Float64", "float32_one": "does not exist",
    "event_mode_call": "hasEventMode", "step_mode_call": "not provided",
    "wrong_point": "steps must follow", "bad_step": "finite", "deserialize_corrupt": "token",
    "step_after_terminate": "illegal call sequence",
    **{f"null_{n}": "output argument is NULL" for n in ("eventHandlingNeeded",
                                                         "terminateSimulation", "earlyReturn",
                                                         "lastSuccessfulTime")},
}


@pytest.mark.parametrize("model", MODELS)
def test_layer_refuses_illegal_calls_with_a_log_line(probes, model):
    r = probes[model]
    for what in ("model_exchange", "scheduled", "wrong_token", "event_mode", "null_token"):
        assert r[what]["null"] and r[what]["logged"], what
    assert "co-simulation only" in r["model_exchange"]["logged"][0]
    for what, word in ERRORS.items():
        assert r[what]["status"] == 3, what
        assert any(word in m for m in r[what]["logged"]), (what, r[what]["logged"])
    if "set_fixed_after_init" in r:
        assert r["set_fixed_after_init"]["status"] == 3
    assert r["float32_none"]["status"] == 0
    assert not r["fatal"] and r["errors_without_log"] == []


@pytest.mark.parametrize("model", MODELS)
def test_layer_steps_states_and_discard(probes, model):
    r = probes[model]
    assert r["get_time"]["value"] == 0.0 and r["time_after_steps"] == pytest.approx(0.3)
    assert r["step"]["status"] == 0 and r["step"]["flags"] == [False, False, False]
    assert r["wrong_point"]["last"] == pytest.approx(0.3)     # an error leaves the time
    assert r["get_time_restored"]["value"] == pytest.approx(0.3)
    assert r["state_replay_equal"] and r["serialized_replay_equal"] and r["outputs_move"]
    if model != "ReferenceTrajectory":        # a NaN input: fmi3Discard, then StepDiscarded
        assert r["discard"]["status"] == 2 and r["discard"]["flags"] == [False, False, False]
        assert r["discard"]["last"] == pytest.approx(0.5)
        assert any("nan" in m for m in r["discard"]["logged"])
        assert r["step_after_discard"]["status"] == 3
        assert "StepDiscarded" in r["step_after_discard"]["logged"][0]
        assert r["terminate_after_discard"]["status"] == 0
    assert r["reset"]["status"] == r["exit_init_again"]["status"] == 0
    assert r["step_after_reset"]["status"] == 0 and r["step_after_reset"]["last"] == 0.01


# ---------------------------------------------------------------------------
# a C host over the FMI 3.0 headers, threads
# ---------------------------------------------------------------------------
def _compile(tmp_path_factory, source, name):
    gcc = shutil.which("gcc")
    assert gcc, "gcc not found on PATH: the C hosts cannot be compiled"
    exe = tmp_path_factory.mktemp(name) / name
    cmd = [gcc, "-std=c99", "-D_DEFAULT_SOURCE", "-O1", "-g", "-pthread", "-Wall", "-Wextra",
           "-Werror", "-I", FMI_HEADERS, str(HERE / "c_host" / source), "-o", str(exe),
           "-ldl", "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, f"compiling {source} failed:\n{r.stderr}"
    return exe


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    return {2: _compile(tmp_path_factory, "thread_host.c", "thread_host"),
            3: _compile(tmp_path_factory, "fmi3_thread_host.c", "fmi3_thread_host")}


def _config(paths, fmi, root):
    """The four FMUs, extracted, one block each (inputs from their start values, selectors
    of case 2: the NTSMC law, scenario (47), trajectory (46); the sensors' seed)."""
    selectors = {"AUVController": {"method": 3}, "AUVPlant": {"scenario": 2},
                 "ReferenceTrajectory": {"shape": 2}, "NavigationSensors": {"seed": 5}}
    blocks = []
    for model in MODELS:
        folder = root / f"fmi{fmi}_{model}"
        with zipfile.ZipFile(paths[model]) as z:
            z.extractall(folder)
        md = read_model_description(str(paths[model]))
        byname = {v.name: v for v in md.modelVariables}
        ins = [v for v in md.modelVariables if v.causality == "input"]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        if fmi == 2:
            lib = folder / "binaries" / "linux64" / f"{model}.so"
            head = f"fmu {lib} {md.guid} {(folder / 'resources').resolve().as_uri()}"
        else:
            lib = folder / "binaries" / "x86_64-linux" / f"{model}.so"
            head = f"fmu {lib} {md.instantiationToken} {(folder / 'resources').resolve()}/"
        lines = [head, "steps 600",
                 "inputs %d %s" % (len(ins), " ".join(f"{v.valueReference} {float(v.start)!r}"
                                                      for v in ins)),
                 "outputs %d %s" % (len(outs), " ".join(map(str, outs)))]
        lines += [f"integer {byname[n].valueReference} {x}" for n, x in selectors[model].items()]
        blocks.append("\n".join(lines + ["end"]))
    cfg = root / f"fmi{fmi}.cfg"
    cfg.write_text("\n".join(blocks) + "\n")
    return cfg


def _run(exe, cfg, mode):
    r = subprocess.run([str(exe), str(cfg), mode], capture_output=True, text=True,
                       timeout=TIMEOUT, env=clean_env())
    return r.returncode, r.stdout, r.stderr


def test_c_host_has_no_libpython(hosts):
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("readelf (binutils) is not installed")
    r = subprocess.run([readelf, "-d", str(hosts[3])], capture_output=True, text=True)
    needed = re.findall(r"\(NEEDED\).*\[(.+)\]", r.stdout)
    assert needed and not any("python" in n for n in needed), needed


def test_c_host_threads_fmi3_equal_serial_and_fmi2(fmus, fmus3, hosts, tmp_path):
    cfg2, cfg3 = _config(fmus, 2, tmp_path), _config(fmus3, 3, tmp_path)
    rc, ref2, err = _run(hosts[2], cfg2, "serial")
    assert rc == 0, err[-3000:]
    rc, ref3, err = _run(hosts[3], cfg3, "serial")
    assert rc == 0, err[-3000:]
    lines = ref3.splitlines()
    assert len(lines) == len(MODELS) and all(re.match(r"thread \d steps 600 hash [0-9a-f]{16} last ", ln)
                                   for ln in lines), ref3
    assert ref3 == ref2, f"FMI 3.0 C host:\n{ref3}\nFMI 2.0 C host:\n{ref2}"
    assert len({ln.split(" hash ")[1] for ln in lines}) == len(MODELS)
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(lambda _: _run(hosts[3], cfg3, "parallel"), range(REPEATS)))
    bad = [(rc, err[-800:]) for rc, out, err in runs if rc != 0 or out != ref3]
    print(f"FMI 3.0 C host, {len(MODELS)} threads x the {len(MODELS)} FMUs behind a barrier: {len(runs)} fresh "
          f"processes, {len(bad)} differ from the serial run")
    assert not bad, bad[0]


@pytest.mark.skipif(shutil.which("valgrind") is None,
                    reason="valgrind is not installed (apt-get install valgrind)")
def test_c_host_threads_fmi3_under_valgrind(fmus3, hosts, tmp_path):
    """The four FMI 3.0 FMUs instantiated at once from four threads, 50 steps each,
    under memcheck: no error (``PYTHONMALLOC=malloc`` lets valgrind track CPython's
    allocations; the suppressions of tests/valgrind.supp)."""
    cfg = _config(fmus3, 3, tmp_path)
    cfg.write_text(cfg.read_text().replace("steps 600", "steps 50"))
    env = clean_env()
    env["PYTHONMALLOC"] = "malloc"
    r = subprocess.run(["valgrind", "--error-exitcode=99",
                        f"--suppressions={HERE / 'valgrind.supp'}", str(hosts[3]), str(cfg),
                        "parallel"], capture_output=True, text=True, timeout=900, env=env)
    summary = re.findall(r"ERROR SUMMARY: (\d+) errors", r.stderr)
    print(f"valgrind, FMI 3.0, {len(MODELS)} threads: exit {r.returncode}, "
          f"{summary[-1] if summary else '?'} errors")
    assert summary and summary[-1] == "0", r.stderr[-6000:]
    assert r.returncode == 0 and len(r.stdout.splitlines()) == len(MODELS), r.stderr[-3000:]
