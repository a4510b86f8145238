"""The plant's actuator model (saturation X_max M_max N_max, first-order lag T_thruster,
outputs X_applied M_applied N_applied): the library against independent formulations
(scipy integration of the lag and of the vehicle with the lag as extra states), the
plant FMU's new parameters and outputs, and closed loops through the real FMUs with
limits set under both stepping orders, libcosim included."""
import math
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description
from scipy.integrate import solve_ivp

from auvmodel.vehicle import LIMIT_SOURCES, PRESETS, REALISTIC_LIMITS, VehicleParams, coefficients
from auvplant.dynamics import derivatives
from auvplant.disturbances import SCENARIOS
from auvplant.interface import CASE_INITIAL_STATES, PLANT_INPUTS, PlantParams, validate_plant_params
from auvplant.plant import Actuator, Plant, saturate
from fmu_helpers import run_job

P = VehicleParams()
NAMES = [v.name for v in PLANT_INPUTS]


def lag_reference(s, a0, T, h):
    """a(h) and the mean of a over [0, h] for a' = (s - a) / T, by scipy (LSODA at
    tight tolerances) on the pair (a, integral of a)."""
    sol = solve_ivp(lambda t, y: [(s - y[0]) / T, y[0]], (0.0, h), [a0, 0.0], method="LSODA",
                    rtol=1e-12, atol=1e-12)
    return sol.y[0, -1], sol.y[1, -1] / h


@pytest.mark.parametrize("T,h", [(0.2, 0.01), (0.05, 0.3), (3.0, 1.0), (1e-3, 0.01)])
def test_lag_closed_form_against_integration(T, h):
    rng = np.random.default_rng(int(T * 1000 + h * 100))
    for _ in range(5):
        cmd = rng.normal(0.0, 300.0, 3)
        a0 = tuple(rng.normal(0.0, 100.0, 3))
        act = Actuator((0.0, 0.0, 0.0), T, a0)
        act.begin(*cmd, 7.0)
        mid = act.at(7.0 + 0.37 * h)
        act.end(7.0 + h)
        for i in range(3):
            a_end, mean = lag_reference(cmd[i], a0[i], T, h)
            assert act.applied[i] == pytest.approx(a_end, rel=1e-8, abs=1e-8)
            assert act.mean[i] == pytest.approx(mean, rel=1e-8, abs=1e-8)
            a_mid, _ = lag_reference(cmd[i], a0[i], T, 0.37 * h)
            assert mid[i] == pytest.approx(a_mid, rel=1e-8, abs=1e-8)


def test_saturation_holds_for_any_command():
    rng = np.random.default_rng(3)
    limits = (500.0, 100.0, 6.0)
    for T in (0.0, 0.3):
        act = Actuator(limits, T)
        for k in range(300):
            cmd = rng.normal(0.0, 1.0, 3) * 10.0 ** rng.uniform(-2, 8, 3)
            act.begin(*cmd, 0.01 * k)
            stage = act.at(0.01 * k + 0.005)
            act.end(0.01 * (k + 1))
            for i, lim in enumerate(limits):
                for value in (act.applied[i], act.mean[i], stage[i]):
                    assert abs(value) <= lim * (1 + 1e-15)
                if T == 0.0:      # no lag: exactly the clipped command
                    assert act.mean[i] == min(max(cmd[i], -lim), lim)
    assert saturate(1e300, 0.0) == 1e300 and saturate(-7.0, 5.0) == -5.0
    # a zero limit means "no limit", the rest are symmetric clips
    act = Actuator((0.0, 2.0, 0.0))
    assert act.command(-1e9, -3.0, 4e9) == (-1e9, -2.0, 4e9)


def _augmented(p, scenario, T, limits, cmd, tau_ext):
    """The vehicle (2)-(3) with the actuator as three more states, an independent
    formulation of the plant with a lag: y = (state, a_X, a_M, a_N)."""
    c = coefficients(p)
    sc = SCENARIOS[scenario]
    s = [min(max(x, -lim), lim) if lim > 0 else x for x, lim in zip(cmd, limits)]

    def f(t, y):
        d = sc.value(t, sc.segment(t))
        aX, aM, aN = y[10:]
        _, _, _, th, ps, u, v, w, q, r = y[:10]
        dy = derivatives(c, th, ps, u, v, w, q, r, aX + d[0] + tau_ext[0], d[1] + tau_ext[1],
                         d[2] + tau_ext[2], aM + d[3] + tau_ext[3], aN + d[4] + tau_ext[4])
        return list(dy) + [(si - ai) / T for si, ai in zip(s, (aX, aM, aN))]
    return f


def test_plant_with_lag_matches_augmented_integration():
    """The closed-form lag at every RK4 stage = integrating the lag as states."""
    x0 = CASE_INITIAL_STATES[2]
    T, limits, h = 0.15, (150.0, 20.0, 20.0), 0.05
    rng = np.random.default_rng(11)
    plant = Plant(P, x0, 2, 4, t0=0.0, actuator=Actuator(limits, T))
    y = list(x0) + [0.0, 0.0, 0.0]
    t = 0.0
    for k in range(40):
        cmd = tuple(rng.normal(0.0, [300.0, 40.0, 40.0]))
        ext = tuple(rng.normal(0.0, 2.0, 5))
        plant.step(*cmd, h, ext)
        sol = solve_ivp(_augmented(P, 2, T, limits, cmd, ext), (t, t + h), y, method="DOP853",
                        rtol=1e-11, atol=1e-11)
        y = list(sol.y[:, -1])
        t += h
        assert np.max(np.abs(np.array(plant.state) - y[:10])) < 1e-7
        assert np.max(np.abs(np.array(plant.actuator.applied) - y[10:])) < 1e-9


def test_default_actuator_leaves_the_plant_bit_for_bit():
    x0 = CASE_INITIAL_STATES[1]
    a = Plant(P, x0, 1, 2)
    b = Plant(P, x0, 1, 2, actuator=Actuator((0.0, 0.0, 0.0), 0.0, (1.0, 2.0, 3.0)))
    for k in range(60):
        cmd = (300.0 * math.sin(0.3 * k), 40.0 * math.cos(k), -25.0)
        assert a.step(*cmd, 1.0) == b.step(*cmd, 1.0)     # crosses the switch at 50 s
        assert a.actuator.mean == cmd and b.actuator.mean == cmd


def test_realistic_limits_table():
    assert set(REALISTIC_LIMITS) == set(PRESETS) == set(LIMIT_SOURCES)
    # the remus100 fin moment: 6.15 kg/rad x (2 m/s)^2 x 13.6 deg stall, rounded to 6 N.m
    assert 6.15 * 4 * math.radians(13.6) == pytest.approx(REALISTIC_LIMITS["remus100"]["M_max"],
                                                         rel=0.05)
    # the harness reads the same table
    from harness.studies import tune
    assert tune.REALISTIC_LIMITS is REALISTIC_LIMITS and tune.LIMIT_SOURCES is LIMIT_SOURCES


def test_plant_parameter_rules():
    assert validate_plant_params(PlantParams()) == []
    for name in ("X_max", "M_max", "N_max", "T_thruster"):
        assert validate_plant_params(PlantParams(**{name: 12.5})) == []
        for bad, fragment in ((-1.0, f"{name} = -1.0 must be >= 0"),
                              (math.nan, f"{name} = nan is not a finite number"),
                              (math.inf, f"{name} = inf is not a finite number")):
            assert any(fragment in m for m in validate_plant_params(PlantParams(**{name: bad})))


# ---------------------------------------------------------------------------
# the plant FMU
# ---------------------------------------------------------------------------
def test_plant_fmu_declares_actuator_variables(fmus):
    md = read_model_description(str(fmus["AUVPlant"]))
    v = {x.name: x for x in md.modelVariables}
    for name, unit in (("X_max", "N"), ("M_max", "N.m"), ("N_max", "N.m"), ("T_thruster", "s")):
        assert v[name].causality == "parameter" and v[name].variability == "fixed"
        assert v[name].type == "Real" and float(v[name].start) == 0.0
        assert v[name].unit == unit
    for name, unit in (("X_applied", "N"), ("M_applied", "N.m"), ("N_applied", "N.m")):
        assert v[name].causality == "output" and v[name].unit == unit
        assert v[name].initial == "calculated" or v[name].start is None


@pytest.mark.parametrize("name", ["X_max", "M_max", "N_max", "T_thruster"])
def test_plant_fmu_rejects_bad_actuator_parameters(fmus, name):
    for bad, fragment in ((-2.0, f"{name} = -2.0 must be >= 0"),
                          (math.nan, f"{name} = nan is not a finite number")):
        res = run_job(op="run", fmu=str(fmus["AUVPlant"]), params={name: bad}, inputs=NAMES,
                      steps=[[1.0] + [0.0] * 7], h=0.01)
        assert res["init_error"], (name, bad)
        assert fragment in " ".join(m for _, _, m in res["messages"]), (name, bad)


@pytest.mark.parametrize("T", [0.0, 0.25])
def test_plant_fmu_actuator_matches_library(fmus, T):
    rng = np.random.default_rng(17)
    x0 = CASE_INITIAL_STATES[1]
    limits = (300.0, 25.0, 40.0)
    params = {"scenario": 1, "X_max": limits[0], "M_max": limits[1], "N_max": limits[2],
              "T_thruster": T, **{n + "0": v for n, v in zip("x y z theta psi u v w q r".split(), x0)}}
    steps = [[float(a) for a in rng.normal(0, [500, 50, 50, 2, 1, 1, 2, 2])] for _ in range(100)]
    res = run_job(op="run", fmu=str(fmus["AUVPlant"]), params=params, inputs=NAMES, steps=steps,
                  h=0.02)
    assert res["status"] == ["ok"] * 100
    plant = Plant(P, x0, 1, 1, actuator=Actuator(limits, T))
    want = []
    for u in steps:
        plant.step(u[0], u[1], u[2], 0.02, u[3:])
        want.append(list(plant.state) + list(plant.actuator.mean))
    out = np.array(res["outputs"])
    np.testing.assert_allclose(out[:, list(range(10)) + [15, 16, 17]], want, rtol=1e-12, atol=1e-12)
    assert np.all(np.abs(out[:, 15:18]) <= np.array(limits))
    # initialization mode: the applied force at t0 (no lag: the clipped command; lag: at rest)
    init = res["init_outputs"][15:]
    if T == 0.0:
        assert init == [max(min(x, lim), -lim) for x, lim in zip(steps[0][:3], limits)]
    else:
        assert init == [0.0, 0.0, 0.0]


def test_plant_fmu_state_keeps_the_lag(fmus):
    steps = [[400.0 * math.sin(0.2 * k), 30.0, -50.0, 0, 0, 0, 0, 0] for k in range(60)]
    res = run_job(op="state", fmu=str(fmus["AUVPlant"]),
                  params={"T_thruster": 0.5, "X_max": 250.0, "M_max": 20.0}, inputs=NAMES,
                  steps=steps, h=0.05, k=30)
    assert res["rerun"] == res["full"]
    assert res["restored"] == res["full"][30:] and res["deserialized"] == res["full"][30:]


# ---------------------------------------------------------------------------
# closed loops through the real FMUs with limits set, and the harness connection
# ---------------------------------------------------------------------------
LIMITS = REALISTIC_LIMITS["benchmark"]


@pytest.fixture(scope="module")
def sim(fmus):
    from harness.cosim.master import CoSimulation
    with CoSimulation(Path(fmus["AUVPlant"]).parent) as s:
        yield s


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_closed_loop_with_plant_limits(sim, scheme):
    from harness.cosim.master import RunSpec
    res = sim.run(RunSpec(case=1, method="Proposed", T=3.0, scheme=scheme, plant=dict(LIMITS)))
    assert res.status == "ok"
    X, M, N = res.columns(("X", "M", "N")).T
    app = res.columns(("X_applied", "M_applied", "N_applied"))
    lim = np.array([LIMITS["X_max"], LIMITS["M_max"], LIMITS["N_max"]])
    cmd = np.column_stack([X, M, N])
    # row k + 1 holds the force applied over [t_k, t_k+1]: the clipped command of t_k
    # (Gauss-Seidel) or of t_{k-1} (Jacobi; the initialization command first)
    if scheme == "gauss-seidel":
        np.testing.assert_array_equal(app[1:], np.clip(cmd[:-1], -lim, lim))
    else:
        np.testing.assert_array_equal(app[2:], np.clip(cmd[:-2], -lim, lim))
    assert np.all(np.abs(app) <= lim)
    assert np.max(np.abs(cmd[:, 0])) > lim[0]      # the limit is active in this run


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_closed_loop_with_thruster_lag(sim, scheme):
    from harness.cosim.master import RunSpec
    T, h = 0.3, 0.01
    res = sim.run(RunSpec(case=1, method="BSMC", T=2.0, h=h, scheme=scheme,
                          plant={**LIMITS, "T_thruster": T}))
    assert res.status == "ok"
    lim = np.array([LIMITS["X_max"], LIMITS["M_max"], LIMITS["N_max"]])
    cmd = np.clip(res.columns(("X", "M", "N")), -lim, lim)
    app = res.columns(("X_applied", "M_applied", "N_applied"))
    assert np.all(app[0] == 0.0)       # thrusters at rest at t0
    # replay the lag a' = (s - a) / T from rest with the held (clipped) commands: the mean
    # over each step is s + (a_k - s) (T/h)(1 - exp(-h/T)), a_k+1 = s + (a_k - s) exp(-h/T)
    w, f = -math.expm1(-h / T) * T / h, math.exp(-h / T)
    if scheme == "gauss-seidel":
        held = cmd[:-1]
    else:          # the first step applies the initialization-mode command, read back
        held = np.vstack([app[1] / (1.0 - w), cmd[:-2]])
    a = np.zeros(3)
    for k in range(1, len(app)):
        s = held[k - 1]
        np.testing.assert_allclose(app[k], s + (a - s) * w, rtol=1e-9, atol=1e-9)
        a = s + (a - s) * f
    assert np.all(np.abs(app) <= lim)


def test_applied_connection_rules(fmus):
    from harness.cosim.master import APPLIED_NAMES, applied_connected
    from harness.cosim.osp import APPLIED_CONNECTIONS, _types, applied_connections, system_structure
    from harness.cosim.ssp import _connections

    class V:
        def __init__(self, causality):
            self.causality = causality
    plant = {n: V("output") for n in APPLIED_NAMES}
    assert applied_connected({n: V("input") for n in APPLIED_NAMES}, plant)
    assert not applied_connected({}, plant)
    assert not applied_connected({n: V("output") for n in APPLIED_NAMES}, plant)
    # OSP: VariableConnections of the applied force exactly when both FMUs have it
    types = _types(Path(fmus["AUVPlant"]).parent)
    both = {**types, "controller": {**types["controller"], **{n: "Real" for n in APPLIED_NAMES}}}
    none = {**types, "controller": {k: v for k, v in types["controller"].items()
                                    if k not in APPLIED_NAMES}}
    sources = {i: f"{i}.fmu" for i in types}
    for t, expected in ((both, 3), (none, 0)):
        xml = ET.fromstring(system_structure({}, sources, t))
        conns = [c for c in xml.iter() if c.tag.endswith("}VariableConnection")]
        assert len(conns) == expected and applied_connections(t) == bool(expected)
        for c, (a, out, b, inp) in zip(conns, APPLIED_CONNECTIONS):
            ends = [(v.get("simulator"), v.get("name")) for v in c]
            assert ends == [(a, out), (b, inp)]
    # SSP: the same rule on model descriptions
    mds = {i: read_model_description(str(fmus[m])) for i, m in
           {"trajectory": "ReferenceTrajectory", "controller": "AUVController",
            "plant": "AUVPlant"}.items()}
    has = all(any(v.name == n and v.causality == "input" for v in mds["controller"].modelVariables)
              for n in APPLIED_NAMES)
    assert (set(APPLIED_CONNECTIONS) <= set(_connections(mds))) == has


def test_libcosim_with_plant_limits(fmus):
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed")
    from harness.cosim.master import RunSpec
    from harness.cosim.osp import run_libcosim
    spec = RunSpec(case=1, method="Proposed", T=1.0, scheme="jacobi", plant=dict(LIMITS))
    res = run_libcosim(spec, Path(fmus["AUVPlant"]).parent)
    lim = np.array([LIMITS["X_max"], LIMITS["M_max"], LIMITS["N_max"]])
    app = res.columns(("X_applied", "M_applied", "N_applied"))
    cmd = res.columns(("X", "M", "N"))
    assert res.status == "ok" and np.all(np.abs(app) <= lim)
    np.testing.assert_array_equal(app[2:], np.clip(cmd[:-2], -lim, lim))


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_applied_force_reaches_the_controller(sim, scheme):
    """The built controller has the inputs, so the harness connects them; the controller
    reads them only with observer_force = 2 (with the default the connection is inert:
    the golden traces, run with it, are unchanged). Under Gauss-Seidel, with the same
    limits in plant and controller and no lag, the applied force is the controller's own
    clipped command: the two settings agree exactly; a lag or Jacobi stepping separates
    them."""
    from harness.cosim.master import RunSpec
    assert sim.applied_connected
    for plant, same in ((dict(LIMITS), scheme == "gauss-seidel"),
                        ({**LIMITS, "T_thruster": 0.3}, False)):
        base = RunSpec(case=1, method="Proposed", T=2.0, scheme=scheme, plant=plant,
                       controller=dict(LIMITS))
        own = sim.run(base)
        applied = sim.run(base.with_(controller={**LIMITS, "observer_force": 2}))
        assert own.status == applied.status == "ok"
        a, b = own.column("tau_du_hat"), applied.column("tau_du_hat")
        assert np.array_equal(a, b) == same, (plant, scheme)
