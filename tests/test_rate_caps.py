"""The controller says when its rate bound caps the path: with
``kinematic_law = 2``, a bound ``q_max`` / ``r_max`` below the rate the reference path
itself asks for gives one warning per run and channel through the FMI logger
(``fmi2Warning`` on that step), naming the channel, the time, the rate asked and the rate
allowed; a run the bound does not cap, and every run with ``kinematic_law = 1``, log none.

Independent source of the path's rate: the case 2 helix's yaw rate from the reference
velocity and acceleration, ``psi_r' = (x' y'' - y' x'') / (x'^2 + y'^2)``, times
``cos(theta_r)`` (eq. (2), body yaw rate at the path's pitch)."""
import ctypes
import math
import re
from pathlib import Path

import pytest

from auvctl.controller import Controller
from auvctl.params import METHODS, ControllerParams
from harness.cosim.fmu import Slave
from harness.cosim.master import COLUMNS, REF_NAMES, CoSimulation, RunSpec

BUILD = Path(__file__).resolve().parents[1] / "build"
_DO_STEP2 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.c_int)


def _helix_rate(ref):
    """Body yaw rate [rad/s] of a path from its velocity and acceleration."""
    xd, yd, zd, xdd, ydd, _ = ref[3:]
    psi_dot = (xd * ydd - yd * xdd) / (xd * xd + yd * yd)
    return psi_dot * math.cos(math.atan2(-zd, math.hypot(xd, yd)))


def _warnings(result):
    return [m for name, st, _, m in result.messages if name == "controller" and st == "warning"]


def _asked(text):
    m = re.search(r"the path asks (\w+) = ([-0-9.e]+) rad/s, above the bound ([-0-9.e]+) rad/s", text)
    return m.group(1), float(m.group(2)), float(m.group(3))


def test_the_case2_helix_capped_by_r_d_max_logs_once_naming_both_rates(fmus):
    with CoSimulation() as sim:
        r = sim.run(RunSpec(case=2, method="Proposed", T=30.0,
                            controller={"kinematic_law": 2, "r_d_max": 0.04}))
    assert r.status == "ok"
    w = _warnings(r)
    assert len(w) == 1, w
    channel, asked, allowed = _asked(w[0])
    ref = r.data[0, [COLUMNS.index(n) for n in REF_NAMES]]
    assert channel == "r_d" and allowed == 0.04
    assert asked == pytest.approx(_helix_rate(ref), rel=1e-5) and abs(asked) > 0.04
    assert "at t = 0 s" in w[0] and "(r_d_max = 0.04 rad/s)" in w[0]


def test_an_actuator_rate_bound_names_the_actuator(fmus):
    """N_max = 5 N.m: r_max = rate_margin N_max / (d5 + |m2 - m1| m1 u^2/d2) < the path's."""
    with CoSimulation() as sim:
        r = sim.run(RunSpec(case=2, method="Proposed", T=5.0,
                            controller={"kinematic_law": 2, "N_max": 5.0}))
    w = _warnings(r)
    assert len(w) == 1
    channel, asked, allowed = _asked(w[0])
    assert channel == "r_d" and allowed < abs(asked) < 0.05
    assert "the actuator's rate_margin N_max / (d5 + |m2 - m1| m1 u^2/d2) at u = 0.5 m/s" in w[0]


@pytest.mark.parametrize("controller", [{"kinematic_law": 2}, {"kinematic_law": 2, "N_max": 50.0},
                                        {"kinematic_law": 1, "r_d_max": 0.04}])
def test_an_uncapped_run_and_the_paper_law_log_nothing(fmus, controller):
    with CoSimulation() as sim:
        r = sim.run(RunSpec(case=2, method="Proposed", T=30.0, controller=controller))
    assert r.status == "ok" and _warnings(r) == []


def test_the_warning_is_the_status_of_that_step_only(fmus):
    """Through raw fmi2DoStep: the first step returns fmi2Warning (1), the next ones fmi2OK."""
    with CoSimulation() as sim:
        ref = sim.run(RunSpec(case=2, method="Proposed", T=0.05))
    row = ref.data[0]
    meas = [row[1 + i] for i in range(10)]
    reference = list(row[[COLUMNS.index(n) for n in REF_NAMES]])
    s = Slave(BUILD / "AUVController.fmu", "controller", 2)
    try:
        s.setup(0.0, {"method": METHODS["Proposed"], "kinematic_law": 2, "r_d_max": 0.04})
        s.set(dict(zip(("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"), meas)))
        s.set(dict(zip(REF_NAMES, reference)))
        s.initialize()
        comp = s.fmu.component
        comp = comp.value if isinstance(comp, ctypes.c_void_p) else comp
        step = _DO_STEP2(ctypes.cast(s.fmu.dll.fmi2DoStep, ctypes.c_void_p).value)
        statuses = [step(comp, k * 0.01, 0.01, 1) for k in range(5)]
        assert statuses == [1, 0, 0, 0, 0]
        warned = [m for st, _, m in s.messages if st == "warning"]
        assert len(warned) == 1 and "r_d" in warned[0]
    finally:
        s.free()


def test_controller_records_each_channel_once_per_run():
    """The law without FMI: a pitch-up path (theta_r' from a climbing turn) and a tight
    q_d_max cap both channels; each is recorded once, reset starts again."""
    p = ControllerParams(method=METHODS["Proposed"], kinematic_law=2, q_d_max=1e-3, r_d_max=1e-3)
    c = Controller(p)
    meas = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    # velocity (1, 0, 0), acceleration (0, 0.1, -0.1): yaw rate 0.1 rad/s, climbing at 0.1 rad/s
    ref = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1, -0.1)
    c.evaluate(meas, ref)                      # initialization mode records nothing
    assert c.rate_caps == []
    for _ in range(3):
        c.step(meas, ref, 0.01)
    caps = {ch: (asked, allowed) for ch, asked, allowed, _ in c.rate_caps}
    assert len(c.rate_caps) == 2 and set(caps) == {"q_d", "r_d"}
    assert caps["r_d"][0] == pytest.approx(_helix_rate(ref)) and caps["r_d"][1] == 1e-3
    assert abs(caps["q_d"][0]) == pytest.approx(0.1) and caps["q_d"][1] == 1e-3
    c.rate_caps.clear()
    c.step(meas, ref, 0.01)
    assert c.rate_caps == []                   # once per run
    c.reset()
    c.step(meas, ref, 0.01)
    assert len(c.rate_caps) == 2
