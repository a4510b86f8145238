"""``python -m harness bench``: what a communication step costs, printed (never a test).

Four figures, each the median and the spread (min-max) over repeats:

1. the law alone, in-process: :meth:`auvctl.controller.Controller.step`,
   :meth:`auvplant.plant.Plant.step` and a trajectory function;
2. each FMU through the FMI boundary: ``fmi2SetReal`` (inputs) +
   ``fmi2DoStep`` + ``fmi2GetReal`` (outputs) with preallocated ctypes arrays;
3. the floor: the same loop on trivial FMUs with the same interfaces and a
   model that does nothing (``python -m fmubuild --floor``, built into a temporary
   folder), i.e. the cost of the boundary itself;
4. one whole 150 s case (case 1, Proposed, h = 0.01 s) through the harness's
   master and the three FMUs;
5. what a run costs outside the stepping loop: loading the three FMUs in a fresh
   interpreter (extraction, instantiation, the import of their Python code, from the
   bytecode they ship where it matches this interpreter), writing the case's CSV, and
   ``auv-harness run --case 1`` as a whole process.

Per-call figures are process CPU time (``time.process_time``), which a busy
machine disturbs less than wall time; the whole case is given as both. The
load average at the start and the end is printed with the figures.
"""
import ctypes
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["law_costs", "fmu_costs", "whole_case", "process_costs", "bench"]

from auvctl import params as _ctl
from auvplant import interface as _plant
from auvplant.trajectories import spiral_44 as _spiral_44
from auvsensors import interface as _sensors

from .facts import FMU_NAMES

#: Case 1's initial state and the reference (44) at t = 0.
STATE0 = _plant.CASE_INITIAL_STATES[1]
REF0 = tuple(_spiral_44(0.0))
#: (inputs, outputs) of each FMU.
SHAPES = {FMU_NAMES["controller"]: (len(_ctl.INPUTS), len(_ctl.OUTPUTS)),
          FMU_NAMES["plant"]: (len(_plant.PLANT_INPUTS), len(_plant.PLANT_OUTPUTS)),
          FMU_NAMES["trajectory"]: (0, len(_plant.TRAJECTORY_OUTPUTS)),
          FMU_NAMES["sensors"]: (len(_sensors.SENSOR_INPUTS), len(_sensors.SENSOR_OUTPUTS))}


def _stats(samples):
    return statistics.median(samples), min(samples), max(samples)


def _per_call(fn, n, repeats):
    out = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        out.append(1e6 * (time.process_time() - t0) / n)
    return _stats(out)


def law_costs(n=2000, repeats=7):
    """In-process cost [us] of one step of each model, by name."""
    from auvctl.controller import Controller
    from auvctl.params import ControllerParams
    from auvplant.plant import Plant
    from auvplant.trajectories import spiral_44
    out = {}
    for method in _ctl.METHODS.values():
        ctl = Controller(ControllerParams(method=method))
        meas, ref = list(STATE0), list(REF0)
        out[f"Controller.step (method {method})"] = _per_call(lambda: ctl.step(meas, ref, 0.01), n, repeats)
    plant = Plant(None, STATE0, 1, 1, 60.0)

    def plant_step():
        plant.t = 60.0
        plant.step(10.0, 1.0, -1.0, 0.01, (0.0, 0.0, 0.0, 0.0, 0.0))
        plant.state = STATE0
    out["Plant.step (scenario 1)"] = _per_call(plant_step, n, repeats)
    out["spiral_44"] = _per_call(lambda: spiral_44(12.3), n, repeats)
    return out


def fmu_costs(fmu_dir, names=tuple(SHAPES), prefix="", n=2000, repeats=7):
    """Cost [us] of set + doStep + get per FMU of ``fmu_dir`` (``prefix`` + name)."""
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference
    from .cosim.fmu import Slave
    out = {}
    for name in names:
        n_in, n_out = SHAPES[name]
        s = Slave(Path(fmu_dir) / f"{prefix}{name}.fmu", "bench")
        try:
            s.setup(0.0)
            u = (fmi2Real * max(1, n_in))(*((STATE0 + REF0) if n_in == len(STATE0 + REF0) else [1.0] * n_in))
            s.initialize()
            dll, c = s.fmu.dll, s.fmu.component
            vin = (fmi2ValueReference * max(1, n_in))(*range(n_in))
            vout = (fmi2ValueReference * n_out)(*range(n_in, n_in + n_out))
            y = (fmi2Real * n_out)()
            set_real, get_real, do_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
            clock = [0.0]

            def step():
                if n_in:
                    set_real(c, vin, n_in, u)
                if do_step(c, fmi2Real(clock[0]), fmi2Real(0.01), 1) != 0:
                    raise RuntimeError(f"{name}: fmi2DoStep failed: {s.messages[-3:]}")
                get_real(c, vout, n_out, y)
                clock[0] += 0.01
            out[prefix + name] = _per_call(step, n, repeats)
        finally:
            s.free()
    return out


def whole_case(fmu_dir, repeats=3):
    """Wall and CPU time [s] (median, min, max) of case 1, Proposed, 150 s at h = 0.01 s
    through the master, and the last run's :class:`harness.cosim.master.RunResult`."""
    from .cosim.master import CoSimulation, RunSpec
    wall, cpu = [], []
    with CoSimulation(fmu_dir) as sim:
        for _ in range(repeats):
            c0 = time.process_time()
            res = sim.run(RunSpec(case=1, method="Proposed"))
            cpu.append(time.process_time() - c0)
            wall.append(res.wall_time)
    return _stats(wall), _stats(cpu), res


#: Run in a fresh interpreter: load the three FMUs and print the wall time [s] and how many
#: of their modules were compiled from source (none where their bytecode matches).
_LOAD = r"""
import importlib._bootstrap_external as ext, json, sys, time
from harness.cosim.master import CoSimulation
compiled = []
original = ext.SourceLoader.source_to_code
def source_to_code(self, data, path, *a, **k):
    compiled.append(path)
    return original(self, data, path, *a, **k)
ext.SourceLoader.source_to_code = source_to_code
t0 = time.perf_counter()
sim = CoSimulation(sys.argv[1])
t = time.perf_counter() - t0
sim.close()
print(json.dumps({"load": t, "compiled": len(compiled)}))
"""


def process_costs(fmu_dir, repeats=3, result=None):
    """What a run costs outside the stepping loop [s]: loading the three FMUs in a fresh
    interpreter (median, min, max; and the modules compiled from source), writing the CSV
    of ``result`` (a :class:`harness.cosim.master.RunResult`), and the wall time of
    ``auv-harness run --case 1`` as a whole process."""
    import json
    import os
    loads, compiled = [], 0
    for _ in range(repeats):
        r = subprocess.run([sys.executable, "-c", _LOAD, str(fmu_dir)], capture_output=True,
                           text=True)
        if r.returncode != 0:
            raise RuntimeError(f"loading the FMUs failed:\n{r.stderr}")
        got = json.loads(r.stdout.strip().splitlines()[-1])
        loads.append(got["load"])
        compiled = got["compiled"]
    out = {"load": _stats(loads), "compiled": compiled}
    with tempfile.TemporaryDirectory() as tmp:
        if result is not None:
            csv = []
            for i in range(repeats):
                t0 = time.perf_counter()
                result.write_csv(Path(tmp) / f"case{i}.csv")
                csv.append(time.perf_counter() - t0)
            out["csv"] = _stats(csv)
        walls = []
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
        for i in range(repeats):
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "harness", "--fmus", str(fmu_dir), "run",
                                "--case", "1", "--out", str(Path(tmp) / f"run{i}")],
                               capture_output=True, text=True, env=env)
            walls.append(time.perf_counter() - t0)
            if r.returncode != 0:
                raise RuntimeError(f"auv-harness run --case 1 failed:\n{r.stderr}")
        out["process"] = _stats(walls)
    return out


def _floor_fmus(folder):
    r = subprocess.run([sys.executable, "-m", "fmubuild", "--floor", "--out", str(folder)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"building the floor FMUs failed:\n{r.stderr}")


def _load():
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "?"


def bench(fmu_dir="build", n=2000, repeats=7, out=print):
    """Run and print all five figures; returns them as a dict."""
    load0 = _load()
    res = {"law": law_costs(n, repeats), "fmu": fmu_costs(fmu_dir, n=n, repeats=repeats)}
    with tempfile.TemporaryDirectory() as tmp:
        _floor_fmus(tmp)
        res["floor"] = fmu_costs(tmp, prefix="Floor", n=n, repeats=repeats)
    res["case"], res["case_cpu"], case = whole_case(fmu_dir)
    steps = len(case.data)
    res["process"] = process_costs(fmu_dir, result=case)
    out(f"per communication step [us of CPU time], median (min-max) over {repeats} repeats of "
        f"{n}; load average {load0} at the start, {_load()} at the end:")
    for group, title in (("law", "law in-process"), ("fmu", "through the FMI boundary "
                                                             "(set inputs + doStep + get outputs)"),
                         ("floor", "floor: same interface, trivial model")):
        out(f"  {title}:")
        for name, (med, lo, hi) in res[group].items():
            out(f"    {name:34s} {med:7.1f}  ({lo:.1f}-{hi:.1f})")
    (med, lo, hi), (cmed, clo, chi) = res["case"], res["case_cpu"]
    out(f"  whole case 1 (Proposed, 150 s, h = 0.01 s, {steps} steps, 3 FMUs + master): "
        f"wall {med:.3f} s ({lo:.3f}-{hi:.3f}), CPU {cmed:.3f} s ({clo:.3f}-{chi:.3f}) = "
        f"{1e6 * cmed / steps:.1f} us CPU per step")
    pc = res["process"]
    (lmed, llo, lhi), (cmed, clo, chi), (wmed, wlo, whi) = pc["load"], pc["csv"], pc["process"]
    from sys import implementation
    out(f"  per run outside the loop [ms wall], median (min-max) of 3: loading the three FMUs in "
        f"a fresh interpreter {1e3 * lmed:.0f} ({1e3 * llo:.0f}-{1e3 * lhi:.0f}; "
        f"{pc['compiled']} modules compiled from source, the others read from the bytecode the "
        f"FMUs ship for {implementation.cache_tag}), writing the case's CSV "
        f"{1e3 * cmed:.0f} ({1e3 * clo:.0f}-{1e3 * chi:.0f})")
    out(f"  auv-harness run --case 1 as a whole process: {wmed:.2f} s wall ({wlo:.2f}-{whi:.2f}), "
        f"median of 3")
    return res
