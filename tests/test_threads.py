"""The FMUs in threaded hosts: instantiations that race, concurrent steps, and
instances freed (and libraries unloaded) while other threads step.

Two hosts, each run in fresh processes (the first instantiation of a process
is the one that races: it loads libpython, starts CPython and imports the
bundle):

* ``tests/c_host/thread_host.c``: plain C, pthreads, no libpython linked, no
  ``LD_PRELOAD``; every thread dlopens its FMU binary, all meet at one
  barrier and call ``fmi2Instantiate`` at once, then take 1000 steps;
* ``tests/thread_worker.py``: fmpy's ``FMU2Slave`` from Python threads, the
  same barrier before ``instantiate``.

Variants: N threads x the same FMU from one folder (one binary), N threads x
the same FMU each from its own folder (N copies of the binary, as fmpy
extracts them; the short ones free and dlclose while the others step), and
4 threads x the four different FMUs. The reference is the same work run
serially in a fresh process; every threaded run must equal it bit for bit
(a hash over every output of every step). ``AUV_THREAD_REPEATS`` sets the
fresh processes per variant (default 20).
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
import pytest
from fmpy import read_model_description

HERE = Path(__file__).resolve().parent
C_SOURCE = HERE / "c_host" / "thread_host.c"
PY_WORKER = HERE / "thread_worker.py"
FMI_HEADERS = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
REPEATS = int(os.environ.get("AUV_THREAD_REPEATS", "20"))
#: valgrind suppressions (a false report inside the dynamic loader, see the file)
SUPPRESSIONS = HERE / "valgrind.supp"
TIMEOUT = 120
#: Every FMU of the project, one per thread in the "different FMUs" variants.
ALL_FMUS = ("AUVController", "AUVPlant", "ReferenceTrajectory", "NavigationSensors")


def clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD")}
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def thread_exe(tmp_path_factory):
    gcc = shutil.which("gcc")
    assert gcc, "gcc not found on PATH: the threaded C host cannot be compiled"
    exe = tmp_path_factory.mktemp("thread_host") / "thread_host"
    cmd = [gcc, "-std=c99", "-D_DEFAULT_SOURCE", "-O1", "-g", "-pthread", "-Wall", "-Wextra",
           "-Werror", "-I", FMI_HEADERS, str(C_SOURCE), "-o", str(exe), "-ldl", "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, f"compiling {C_SOURCE.name} failed:\n{r.stderr}"
    return exe


@pytest.fixture(scope="module")
def copies(fmus, tmp_path_factory):
    """``{model: [folder, ...]}``: four extracted copies of each FMU."""
    root = tmp_path_factory.mktemp("fmu_copies")
    out = {}
    for model, path in fmus.items():
        out[model] = []
        for k in range(4):
            d = root / f"{model}_{k}"
            with zipfile.ZipFile(path) as z:
                z.extractall(d)
            out[model].append(d)
    return out


def job(fmus, model, folder, steps=1000, unload=False):
    """One thread's block of the C host's config (inputs from their start values)."""
    md = read_model_description(str(fmus[model]))
    ins = [v for v in md.modelVariables if v.causality == "input"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    lib = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    lines = [f"fmu {lib} {md.guid} {(folder / 'resources').resolve().as_uri()}",
             f"steps {steps}", f"unload {int(unload)}",
             "inputs %d %s" % (len(ins), " ".join(f"{v.valueReference} {float(v.start)!r}"
                                                  for v in ins)),
             "outputs %d %s" % (len(outs), " ".join(map(str, outs))), "end"]
    return "\n".join(lines)


def variants(fmus, copies):
    ctl = "AUVController"
    return {
        "4 threads x AUVController, one binary": [job(fmus, ctl, copies[ctl][0])] * 4,
        "4 threads x AUVController, 4 copies, freed and unloaded while others step": [
            job(fmus, ctl, copies[ctl][k], steps, unload=True)
            for k, steps in enumerate((1000, 1000, 600, 300))],
        "4 threads x the four FMUs": [job(fmus, m, copies[m][1]) for m in ALL_FMUS],
    }


def run_c(exe, config, mode):
    r = subprocess.run([str(exe), str(config), mode], capture_output=True, text=True,
                       timeout=TIMEOUT, env=clean_env())
    return r.returncode, r.stdout, r.stderr


def _repeat(fn, n):
    """``fn()`` n times, two fresh processes at a time (the machine has two cores)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(lambda _: fn(), range(n)))


def check_runs(label, reference, runs):
    failures = [(rc, err[-800:]) for rc, out, err in runs if rc != 0 or out != reference]
    print(f"{label}: {len(runs)} fresh processes, {len(failures)} failures")
    assert not failures, f"{label}: {len(failures)} of {len(runs)} runs differ or fail; " \
                         f"first: exit {failures[0][0]}\n{failures[0][1]}"


@pytest.mark.parametrize("variant", range(3))
def test_c_host_threads(fmus, copies, thread_exe, tmp_path, variant):
    label, blocks = list(variants(fmus, copies).items())[variant]
    config = tmp_path / "threads.cfg"
    config.write_text("\n".join(blocks) + "\n")
    rc, reference, err = run_c(thread_exe, config, "serial")
    assert rc == 0, f"serial run failed (exit {rc}):\n{err[-3000:]}"
    lines = reference.splitlines()
    assert len(lines) == len(blocks) and all(re.match(r"thread \d+ steps \d+ hash [0-9a-f]{16} last ", ln)
                                             for ln in lines), reference
    if variant == 0:   # the same FMU and inputs in every thread: the same results
        assert len({ln.split(" hash ")[1] for ln in lines}) == 1, reference
    check_runs(label, reference, _repeat(lambda: run_c(thread_exe, config, "parallel"), REPEATS))


def run_py(jobs, mode):
    r = subprocess.run([sys.executable, str(PY_WORKER), mode], input=json.dumps(jobs), text=True,
                       capture_output=True, timeout=TIMEOUT, env=clean_env())
    return r.returncode, r.stdout, r.stderr


@pytest.mark.parametrize("variant", ["same", "different"])
def test_fmpy_threads(fmus, variant):
    if variant == "same":    # fmpy extracts each instance's FMU into a folder of its own
        jobs = [str(fmus["AUVController"])] * 4
    else:
        jobs = [str(fmus[m]) for m in ALL_FMUS]
    rc, reference, err = run_py(jobs, "serial")
    assert rc == 0, f"serial run failed (exit {rc}):\n{err[-3000:]}"
    assert len(json.loads(reference)) == len(jobs)
    check_runs(f"fmpy, {len(jobs)} threads, {variant} FMU(s)", reference,
               _repeat(lambda: run_py(jobs, "parallel"), REPEATS))


@pytest.mark.skipif(shutil.which("valgrind") is None,
                    reason="valgrind is not installed (apt-get install valgrind)")
def test_c_host_threads_under_valgrind(fmus, copies, thread_exe, tmp_path):
    """The four FMUs instantiated at once from four threads, 50 steps each,
    under memcheck: no error (``PYTHONMALLOC=malloc`` lets valgrind track
    CPython's allocations)."""
    blocks = [job(fmus, m, copies[m][2], steps=50, unload=True)
              for m in ALL_FMUS]
    config = tmp_path / "threads.cfg"
    config.write_text("\n".join(blocks) + "\n")
    r = subprocess.run(["valgrind", "--error-exitcode=99", f"--suppressions={SUPPRESSIONS}",
                        str(thread_exe), str(config),
                        "parallel"], capture_output=True, text=True, timeout=900,
                       env=clean_env(PYTHONMALLOC="malloc"))
    summary = re.findall(r"ERROR SUMMARY: (\d+) errors", r.stderr)
    print(f"valgrind, {len(ALL_FMUS)} threads: exit {r.returncode}, {summary[-1] if summary else '?'} errors")
    assert summary and summary[-1] == "0", r.stderr[-6000:]
    assert r.returncode == 0, r.stderr[-3000:]
    assert len(r.stdout.splitlines()) == len(ALL_FMUS), r.stdout


OUR_CODE = ("auvfmu_python_bridge.so", "AUVController.so", "AUVPlant.so", "ReferenceTrajectory.so",
            "NavigationSensors.so",
            "libauvfmu_process_lock.so.1", "thread_host.c", "thread_common.h")


@pytest.mark.skipif(shutil.which("valgrind") is None,
                    reason="valgrind is not installed (apt-get install valgrind)")
def test_c_host_threads_under_helgrind(fmus, copies, thread_exe, tmp_path):
    """helgrind over the four FMUs instantiated at once: no race or lock-order
    report whose accessing code is the host's, the layer's or the bridge's.
    helgrind does report races inside CPython itself (the GIL's and the thread
    states' lock-free reads, which it cannot see as atomic); those are counted
    and printed, not failed."""
    blocks = [job(fmus, m, copies[m][0], steps=20, unload=True)
              for m in ALL_FMUS]
    config = tmp_path / "threads.cfg"
    config.write_text("\n".join(blocks) + "\n")
    r = subprocess.run(["valgrind", "--tool=helgrind", str(thread_exe), str(config), "parallel"],
                       capture_output=True, text=True, timeout=900,
                       env=clean_env(PYTHONMALLOC="malloc"))
    assert r.returncode == 0, r.stderr[-3000:]
    summary = re.findall(r"ERROR SUMMARY: (\d+) errors from (\d+) contexts", r.stderr)
    assert summary, r.stderr[-3000:]
    reports = [b for b in re.split(r"\n==\d+== -{10,}\n", r.stderr)
               if re.search(r"==\d+== (Possible data race|Thread #\d+: lock order|Thread #\d+ "
                            r"unlocked|Thread #\d+:)", b)]
    # every error context of the summary is one report parsed here
    assert len(reports) >= int(summary[-1][1]), (summary, r.stderr[-3000:])
    tops = [[ln for ln in b.splitlines() if re.search(r"==\s+at 0x", ln)] for b in reports]
    ours = [b for b, t in zip(reports, tops) if any(o in ln for ln in t for o in OUR_CODE)]
    print(f"helgrind, 3 threads: {summary[-1][0]} errors, {len(reports)} reports, all accesses "
          f"in CPython: "
          f"{len(reports) - len(ours)}; accesses in the host, layer or bridge: {len(ours)}")
    assert not ours, ours[0][-4000:]
