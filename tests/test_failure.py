"""A failed run reports itself: the plant rejects a step that ends at
the pitch singularity of (2) (``|theta| >= PITCH_LIMIT = pi/2 - 1e-3``) or in a
non-finite state, keeps its state and asks to terminate: fmi2Discard with
``fmi2GetBooleanStatus(fmi2Terminated)`` true (FMI 2.0 section 4.2.3), fmi3Discard with
``terminateSimulation`` true (FMI 3.0 ``fmi3DoStep``), and a log line naming the time,
the pitch reached and the state kept. A discard the master can retry (a step too large)
asks for nothing. Checked on the FMUs through raw calls, in the harness, in libcosim and
in ecos (both in subprocesses: a crash there must not end pytest)."""
import ctypes
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auvplant.interface import PITCH_LIMIT
from fmu_helpers import read_ecos_csv
from harness.cosim.fmu import Slave
from harness.cosim.master import COLUMNS, CoSimulation, RunSpec

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"
FMI2_TERMINATED, FMI2_LAST_SUCCESSFUL_TIME = 3, 2
_DO_STEP3 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.c_bool, ctypes.POINTER(ctypes.c_bool),
                             ctypes.POINTER(ctypes.c_bool), ctypes.POINTER(ctypes.c_bool),
                             ctypes.POINTER(ctypes.c_double))
_DO_STEP2 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.c_int)


def _plant(fmi, **params):
    """An initialised plant (thrusters off) with the given parameters."""
    path = BUILD / ("AUVPlant.fmu" if fmi == 2 else "fmi3/AUVPlant.fmu")
    s = Slave(path, "plant", fmi)
    s.setup(0.0, params)
    s.initialize()
    return s


def _raw_step(s, t, h):
    """fmi2DoStep / fmi3DoStep as returned (fmpy raises on a discard); FMI 3.0 also
    returns (terminateSimulation, lastSuccessfulTime)."""
    comp = s.fmu.component
    comp = comp.value if isinstance(comp, ctypes.c_void_p) else comp
    if s.fmi == 2:
        fn = _DO_STEP2(ctypes.cast(s.fmu.dll.fmi2DoStep, ctypes.c_void_p).value)
        return fn(comp, t, h, 1), None, None
    flags = [ctypes.c_bool(True) for _ in range(3)]
    last = ctypes.c_double(-1.0)
    fn = _DO_STEP3(ctypes.cast(s.fmu.dll.fmi3DoStep, ctypes.c_void_p).value)
    st = fn(comp, t, h, True, *(ctypes.byref(f) for f in flags), ctypes.byref(last))
    return st, flags[1].value, last.value


#: nose-up at 1.5 rad with q = 1 rad/s: theta passes PITCH_LIMIT within 0.1 s (theta' = q,
#: phi = 0, eq. (2)), and stays below it for 0.02 s (1.52 rad)
SINGULAR = {"theta0": 1.5, "q0": 1.0}


@pytest.mark.parametrize("fmi", [2, 3])
def test_plant_rejects_the_step_into_the_singularity_and_asks_to_stop(fmus, fmi):
    s = _plant(fmi, **SINGULAR)
    try:
        st, terminate, last = _raw_step(s, 0.0, 0.02)       # 1.52 rad: a step it takes
        assert st == 0 and (fmi == 2 or terminate is False)
        theta = s.get(["theta"])[0]
        assert theta == pytest.approx(1.52, abs=2e-3) and theta < PITCH_LIMIT
        before = s.get(["x", "theta", "q"])
        st, terminate, last = _raw_step(s, 0.02, 0.1)       # would end near 1.62 rad
        assert st == 2                                     # fmi2Discard / fmi3Discard
        if fmi == 2:
            assert s.fmu.getBooleanStatus(FMI2_TERMINATED) is True
            assert s.fmu.getRealStatus(FMI2_LAST_SUCCESSFUL_TIME) == pytest.approx(0.02)
        else:
            assert terminate is True and last == pytest.approx(0.02)
        assert s.get(["x", "theta", "q"]) == before          # state and outputs kept
        line = [m for st_, _, m in s.messages if st_ == "error"][-1]
        assert "doStep at t = 0.02 with h = 0.1" in line and "cannot continue" in line
        assert "pitch reached the singularity" in line and "at t = 0.12 s" in line
        reached = float(line.split("theta = ")[1].split(" rad")[0])
        assert PITCH_LIMIT <= reached < 1.7
        assert f"state at t = 0.02 s kept: x = {before[0]:.6g}" in line
        assert f"theta = {before[1]:.6g}" in line.split("kept:")[1]
    finally:
        s.free()


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_retryable_discard_does_not_ask_to_stop(fmus, fmi):
    """A step above n_substeps * 1 s is rejected but the master may retry (smaller h)."""
    s = _plant(fmi, n_substeps=1)
    try:
        st, terminate, _ = _raw_step(s, 0.0, 2.0)
        assert st == 2
        assert (s.fmu.getBooleanStatus(FMI2_TERMINATED) if fmi == 2 else terminate) is False
        assert "cannot continue" not in s.messages[-1][2]
    finally:
        s.free()


def test_fmi2_state_restore_clears_the_terminate_request(fmus):
    s = _plant(2, **SINGULAR)
    try:
        state = s.fmu.getFMUstate()
        assert _raw_step(s, 0.0, 0.1)[0] == 2 and s.fmu.getBooleanStatus(FMI2_TERMINATED)
        s.fmu.setFMUstate(state)
        assert s.fmu.getBooleanStatus(FMI2_TERMINATED) is False
        assert _raw_step(s, 0.0, 0.02)[0] == 0             # steps again from the state
        s.fmu.freeFMUstate(state)
    finally:
        s.free()


def test_non_finite_state_is_a_terminal_discard(fmus):
    """A command the vehicle cannot integrate ends the run the same way, naming the
    non-finite components: 1e300 N while turning (r = 0.1 rad/s) overflows the
    Coriolis and Munk terms of (3) within the step."""
    s = _plant(2, r0=0.1)
    try:
        s.set({"X": 1e300})
        before = s.get(["u", "r"])
        assert _raw_step(s, 0.0, 0.1)[0] == 2
        assert s.fmu.getBooleanStatus(FMI2_TERMINATED) is True and s.get(["u", "r"]) == before
        line = s.messages[-1][2]
        assert "the vehicle state became non-finite at t = 0.1 s (x = nan" in line
        assert "X = 1e+300" in line and "state at t = 0 s kept" in line and "r = 0.1" in line
    finally:
        s.free()


@pytest.mark.parametrize("fmi", [2, 3])
def test_harness_reads_the_plants_stop_as_diverged(fmus, fmi):
    """Case 2 NTSMC under Jacobi: the plant rejects the step to t = 1.82 s; the harness
    stops at the step its own pitch check stopped it at before (182 rows, as the golden
    trace), with the plant's reason; the plant's log line is in the run's messages."""
    with CoSimulation(fmi=fmi) as sim:
        r = sim.run(RunSpec(case=2, method="NTSMC", scheme="jacobi", T=3.0))
    assert r.status == "diverged" and len(r.data) == 182
    assert r.message.startswith("pitch reached the singularity abs(theta) = pi/2 of (2): theta = ")
    assert "(plant rejected the step from t = 1.81 s and stopped)" in r.message
    assert np.all(np.abs(r.data[:, COLUMNS.index("theta")]) < PITCH_LIMIT)
    lines = [m for name, st, _, m in r.messages if name == "plant" and st == "error"]
    assert len(lines) == 1 and "doStep at t = 1.81" in lines[0] and "state at t = 1.81 s kept" in lines[0]


def test_libcosim_stops_with_the_plants_message(fmus, tmp_path):
    """libcosim (Jacobi) ends the run at the plant's fmi2Discard ("Step not complete");
    the CLI reports it as diverged (exit 1) with the plant's reason, and the plant's log
    line (time, pitch, state kept) is in libcosim's output."""
    pytest.importorskip("libcosimpy")
    p = subprocess.run([sys.executable, "-m", "harness", "--fmus", str(BUILD), "run", "--master",
                        "libcosim", "--case", "2", "--method", "NTSMC", "--scheme", "jacobi",
                        "--T", "5", "--out", str(tmp_path)], capture_output=True, text=True,
                       cwd=ROOT, timeout=600)
    out = p.stdout + p.stderr
    assert p.returncode == 1, out
    assert "diverged: pitch reached the singularity" in p.stdout
    assert "AUVPlant (plant): doStep at t = 1.81 with h = 0.01" in out
    line = next(x for x in out.splitlines() if "AUVPlant (plant): doStep at t = 1.81" in x)
    assert "cannot continue: pitch reached the singularity" in line
    assert "at t = 1.82 s" in line and "state at t = 1.81 s kept: x = " in line


def test_ecos_reports_the_plants_stop(fmus, tmp_path):
    """ecos 0.7.2 ignores fmi2Discard (and the fmi2Error of every later call, as it
    ignores an fmi2Error at initialisation) and runs to the end, exit 0; but the plant's
    log line is in its log (``-l debug``), and the plant never reports a state at the
    singularity: its state stays the one kept. (Before, the plant stepped past the
    singularity: 40 rows with |theta| >= pi/2 - 1e-3 and |X| up to 25 kN, no message.)"""
    from harness.cosim.ssp import SSP_NAME, _import_ecospy, ecos_command, ecos_environment
    try:
        _import_ecospy()
    except (ImportError, OSError) as e:
        pytest.skip(f"ecos (ecospy) cannot load here: {e}")
    h = 2.0 ** -7
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    p = subprocess.run([*ecos_command(), "simulate", "--path", str(BUILD / SSP_NAME), "--stepSize",
                        repr(h), "--stopTime", "2.5", "--parameterSet", "case2_NTSMC", "-l",
                        "debug"], capture_output=True, text=True, cwd=tmp_path, timeout=600,
                       env={**ecos_environment(), "TMPDIR": str(scratch)})
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    lines = [x for x in out.splitlines() if "cannot continue: pitch reached the singularity" in x]
    assert len(lines) == 1 and "doStep at t = 1.578125 with h = 0.0078125" in lines[0]
    assert "state at t = 1.57812 s kept" in lines[0]
    header, data = read_ecos_csv(tmp_path / "AUVClosedLoop.csv")   # numeric columns
    theta = data[:, header.index("plant::theta[REAL]")]
    assert np.all(np.abs(theta) < PITCH_LIMIT) and len(theta) == 321
    k = int(round(1.578125 / h))           # the step the plant rejected starts at row k
    assert np.all(theta[k:] == theta[k]) and theta[k - 1] != theta[k]
    assert math.isclose(theta[k], float(lines[0].split("kept:")[1].split("theta = ")[1].split(",")[0]),
                        rel_tol=1e-5)
