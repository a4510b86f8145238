"""The plant's ocean current (SPEC 6.2): Fossen's relative-velocity equations against an
independent matrix computation, zero current = the plant of (2)-(3) bit for bit, the drift
of an unpowered vehicle at the current's velocity, the Gauss-Markov speed's statistics and
its reproducibility (seed, FMU state), the parameter checks, and a closed loop in a current."""
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from auvmodel.vehicle import PRESETS, coefficients, current_earth
from auvplant.dynamics import derivatives, derivatives_in_current
from auvplant.current import OceanCurrent, normal
from auvplant.interface import CASE_INITIAL_STATES, PLANT_INPUTS, PlantParams, current_of
from auvplant.plant import Plant
from fmu_helpers import run_job

NAMES = [v.name for v in PLANT_INPUTS]


# -- an independent computation: Fossen's matrix form ---------------------------------------
def _rot(theta, psi):
    """R = Rz(psi) Ry(theta): body -> earth, the zyx Euler rotation with no roll."""
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    Rz = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
    return Rz @ Ry


def _fossen_current(V, beta, alpha):
    """Fossen (2021) section 10.3: the current (V, 0, 0) of its flow axes rotated to the earth
    frame, v_c^n = R_y(alpha)^T R_z(beta) (V, 0, 0)^T."""
    Rz = np.array([[np.cos(beta), -np.sin(beta), 0], [np.sin(beta), np.cos(beta), 0], [0, 0, 1]])
    ca, sa = np.cos(alpha), np.sin(alpha)
    Ry = np.array([[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]])
    return Ry.T @ Rz @ np.array([V, 0.0, 0.0])


def _relative_rhs(p, state, tau, vc_n):
    """M nu_r' + C(nu_r) nu_r + D nu_r + g(eta) = tau, nu' = nu_r' + d(nu_c)/dt and
    eta' = J(eta) nu, with the paper's lumped diagonal M and D, the skew-symmetric C of (3)
    and d(nu_c)/dt by a central difference of R^T v_c^n along theta' = q, psi' = r/cos(theta)."""
    x, y, z, th, ps, u, v, w, q, r = state
    R = _rot(th, ps)
    nu = np.array([u, v, w, q, r])
    nu_c = np.concatenate([R.T @ vc_n, [0.0, 0.0]])
    ur, vr, wr, qr, rr = nu - nu_c
    M = np.diag([p.m1, p.m2, p.m3, p.m4, p.m5])
    C = np.array([[0, 0, 0, p.m3 * wr, -p.m2 * vr],
                  [0, 0, 0, 0, p.m1 * ur],
                  [0, 0, 0, -p.m1 * ur, 0],
                  [-p.m3 * wr, 0, p.m1 * ur, 0, 0],
                  [p.m2 * vr, -p.m1 * ur, 0, 0, 0]])
    assert np.allclose(C, -C.T)
    D = np.diag([p.d1, p.d2, p.d3, p.d4, p.d5])
    g = np.array([0, 0, 0, p.W_GML * np.sin(th), 0])
    nu_r = nu - nu_c
    nu_r_dot = np.linalg.solve(M, np.asarray(tau) - C @ nu_r - D @ nu_r - g)
    eps = 1e-6
    body = [_rot(th + s * q, ps + s * r / np.cos(th)).T @ vc_n for s in (eps, -eps)]
    nu_c_dot = np.concatenate([(body[0] - body[1]) / (2 * eps), [0.0, 0.0]])
    return np.concatenate([R @ nu[:3], [q, r / np.cos(th)], nu_r_dot + nu_c_dot])


def test_current_direction_is_fossens():
    for V, beta, alpha in ((0.5, 0.0, 0.0), (0.7, 1.2, 0.0), (0.3, -2.0, 0.4), (1.0, 0.5, -1.2)):
        np.testing.assert_allclose(current_earth(V, beta, alpha), _fossen_current(V, beta, alpha),
                                   rtol=0, atol=1e-15)
        assert math.hypot(*current_earth(V, beta, alpha)) == pytest.approx(V, rel=1e-14)


STATES = [(1.0, -2.0, 3.0, 0.3, 0.8, 1.5, 0.2, -0.1, 0.05, -0.08),
          (0.0, 0.0, 0.0, -0.6, -2.5, 0.4, -0.3, 0.25, -0.2, 0.3),
          (5.0, 5.0, 5.0, 1.2, 3.0, -0.5, 0.6, 0.1, 0.1, 0.15)]


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("current", [(0.5, 0.0, 0.0), (0.8, 2.0, 0.3), (1.2, -0.7, -0.5)])
def test_relative_velocity_dynamics_against_matrix_form(preset, state, current):
    p = PRESETS[preset]
    tau = (40.0, -3.0, 5.0, 2.0, -4.0)
    vc = current_earth(*current)
    got = derivatives_in_current((coefficients(p), vc), state[3], state[4], *state[5:], *tau)
    want = _relative_rhs(p, state, tau, np.array(vc))
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-8)
    # and the current matters: without it the right-hand side is another one
    plain = derivatives(coefficients(p), state[3], state[4], *state[5:], *tau)
    assert np.max(np.abs(np.subtract(got, plain))) > 1e-2


@pytest.mark.parametrize("state", STATES)
def test_zero_current_is_the_plain_model_bit_for_bit(state):
    c = coefficients(PRESETS["benchmark"])
    tau = (40.0, -3.0, 5.0, 2.0, -4.0)
    assert (derivatives_in_current((c, (0.0, 0.0, 0.0)), state[3], state[4], *state[5:], *tau)
            == derivatives(c, state[3], state[4], *state[5:], *tau))
    # a stepped trajectory (scenario 2, several pieces, actuator lag) with a zero-speed
    # current object equals the plant without current exactly
    from auvplant.plant import Actuator
    a = Plant(PRESETS["benchmark"], CASE_INITIAL_STATES[2], 2, 2, t0=45.0,
              actuator=Actuator((300.0, 50.0, 50.0), 0.2))
    b = Plant(PRESETS["benchmark"], CASE_INITIAL_STATES[2], 2, 2, t0=45.0,
              actuator=Actuator((300.0, 50.0, 50.0), 0.2), current=OceanCurrent(0.0, 0.4, 0.2))
    for k in range(1000):
        cmd = (200.0 * math.sin(0.05 * k), 20.0 * math.cos(0.03 * k), 10.0)
        assert a.step(*cmd, 0.01) == b.step(*cmd, 0.01)


def test_default_parameters_have_no_current():
    assert current_of(PlantParams()) is None
    assert current_of(replace(PlantParams(), V_c=0.3)) is not None
    assert current_of(replace(PlantParams(), sigma_c=0.1)) is not None


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_unpowered_vehicle_drifts_with_the_current(preset):
    """No thrust, start at rest: the vehicle ends at rest relative to the water, so its
    ground velocity (the kinematics (2) of the ground velocity, here the difference of the
    positions) is the current's and its body velocity is R^T v_c^n."""
    current = (0.6, 2.2, 0.15)
    vc = _fossen_current(*current)
    plant = Plant(PRESETS[preset], (0.0, 0.0, 10.0, 0.1, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0),
                  current=OceanCurrent(*current))
    h = 0.05
    for _ in range(int(300 / h)):         # remus100: surge time constant m1/d1 = 13 s
        plant.step(0.0, 0.0, 0.0, h)
    p0 = np.array(plant.state[:3])
    plant.step(0.0, 0.0, 0.0, h)
    ground = (np.array(plant.state[:3]) - p0) / h
    np.testing.assert_allclose(ground, vc, atol=1e-6)
    th, ps = plant.state[3], plant.state[4]
    np.testing.assert_allclose(plant.state[5:8], _rot(th, ps).T @ vc, atol=1e-6)
    assert abs(th) < 1e-6 and abs(plant.state[8]) < 1e-6 and abs(plant.state[9]) < 1e-6


# -- the Gauss-Markov speed ---------------------------------------------------------------
def test_normal_samples_are_standard_normal():
    x = np.array([normal(7, k) for k in range(50_000)])
    assert abs(x.mean()) < 4 / math.sqrt(x.size)
    assert abs(x.var() - 1.0) < 4 * math.sqrt(2 / x.size)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 4 / math.sqrt(x.size)
    assert normal(7, 3) == normal(7, 3) and normal(7, 3) != normal(8, 3)


def test_gauss_markov_statistics():
    """Across 4000 seeds: V_k has mean V_c and standard deviation sigma_c at every k (the
    start is a stationary draw) and the lag-one correlation is exp(-h / T_c)."""
    V_c, sigma, T_c, h, k_end = 0.5, 0.1, 20.0, 1.0, 30
    n = 4000
    first, before, last = [], [], []
    for seed in range(n):
        cur = OceanCurrent(V_c, 0.3, 0.0, T_c, sigma, seed)
        first.append(cur.V)
        for _ in range(k_end - 1):
            cur.advance(h)
        before.append(cur.V)                # V_{k_end - 1}
        cur.advance(h)
        last.append(cur.V)                  # V_{k_end}
    phi = math.exp(-h / T_c)
    for x in (np.array(first), np.array(last)):
        assert abs(x.mean() - V_c) < 4 * sigma / math.sqrt(n)
        assert abs(x.std() - sigma) < 4 * sigma / math.sqrt(2 * n)
    rho = np.corrcoef(before, last)[0, 1]
    assert abs(rho - phi) < 4 * (1 - phi ** 2) / math.sqrt(n)


def test_gauss_markov_is_a_function_of_seed_and_step():
    a, b = OceanCurrent(0.5, 0.0, 0.0, 50.0, 0.2, 11), OceanCurrent(0.5, 0.0, 0.0, 50.0, 0.2, 11)
    seq_a, seq_b = [], []
    for _ in range(200):
        a.advance(0.1)
        seq_a.append(a.V)
    for _ in range(120):
        b.advance(0.1)
    resumed = OceanCurrent(0.5, 0.0, 0.0, 50.0, 0.2, 11, *b.state())   # the saved state
    for _ in range(80):
        resumed.advance(0.1)
        seq_b.append(resumed.V)
    assert seq_a[120:] == seq_b
    other = OceanCurrent(0.5, 0.0, 0.0, 50.0, 0.2, 12)
    other.advance(0.1)
    assert other.V != seq_a[0]
    still = OceanCurrent(0.5, 0.0, 0.0, 50.0, 0.0, 11)      # sigma_c = 0: constant
    still.advance(0.1)
    assert still.V == 0.5 and still.k == 0


# -- the FMU ---------------------------------------------------------------------------------
def test_fmu_current_matches_library_and_drifts(fmus):
    params = {"V_c": 0.6, "beta_c": 2.2, "alpha_c": 0.15, "x0": 0.0, "y0": 0.0, "z0": 10.0,
              "u0": 0.0}
    steps = [[0.0] * 8] * 1200
    res = run_job(op="run", fmu=str(fmus["AUVPlant"]), params=params, inputs=NAMES, steps=steps,
                  h=0.1)
    assert res["status"] == ["ok"] * 1200
    x0 = (0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    plant = Plant(PRESETS["benchmark"], x0, current=OceanCurrent(0.6, 2.2, 0.15))
    for k in range(1200):
        plant.step(0.0, 0.0, 0.0, 0.1)
    np.testing.assert_allclose(res["outputs"][-1][:10], plant.state, rtol=1e-12, atol=1e-12)
    ground = (np.array(res["outputs"][-1][:3]) - np.array(res["outputs"][-2][:3])) / 0.1
    np.testing.assert_allclose(ground, _fossen_current(0.6, 2.2, 0.15), atol=1e-6)


def test_fmu_state_holds_the_gauss_markov_state(fmus):
    params = {"V_c": 0.4, "beta_c": 1.0, "sigma_c": 0.2, "T_c": 5.0, "seed_c": 123, "scenario": 1}
    steps = [[100.0 * math.sin(0.1 * k), 5.0, -3.0, 0, 0, 0, 0, 0] for k in range(120)]
    res = run_job(op="state", fmu=str(fmus["AUVPlant"]), params=params, inputs=NAMES,
                  steps=steps, h=0.5, k=50)
    assert res["rerun"] == res["full"]
    assert res["restored"] == res["full"][50:] and res["deserialized"] == res["full"][50:]
    # the same seed gives the same run; another seed another one; sigma_c = 0 a third
    again = run_job(op="run", fmu=str(fmus["AUVPlant"]), params=params, inputs=NAMES,
                    steps=steps, h=0.5)
    assert again["outputs"] == res["full"]
    other = run_job(op="run", fmu=str(fmus["AUVPlant"]), params={**params, "seed_c": 124},
                    inputs=NAMES, steps=steps, h=0.5)
    assert other["outputs"][-1][:3] != res["full"][-1][:3]
    # the library with the same seed: the FMU runs this code
    plant = Plant(PRESETS["benchmark"], CASE_INITIAL_STATES[1], 1,
                  current=OceanCurrent(0.4, 1.0, 0.0, 5.0, 0.2, 123))
    for u in steps:
        plant.step(u[0], u[1], u[2], 0.5, u[3:])
    np.testing.assert_allclose(res["full"][-1][:10], plant.state, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("params, fragment", [
    ({"V_c": -0.5}, "V_c = -0.5 must be >= 0"),
    ({"sigma_c": -0.1}, "sigma_c = -0.1 must be >= 0"),
    ({"T_c": 0.0}, "T_c = 0.0 must be > 0"),
    ({"alpha_c": 2.0}, "alpha_c = 2.0 must satisfy |alpha_c| <= pi/2"),
    ({"seed_c": -3}, "seed_c = -3 must lie in 0..2147483647"),
])
def test_fmu_refuses_bad_current_parameters(fmus, params, fragment):
    res = run_job(op="run", fmu=str(fmus["AUVPlant"]), params=params, inputs=NAMES,
                  steps=[[0.0] * 8], h=0.01)
    assert res["init_error"] and fragment in " ".join(m for _, _, m in res["messages"]), params


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_closed_loop_in_a_current(fmus, scheme):
    """Case 2 with the Proposed law (which does not know the current) for 40 s, under both
    stepping orders: a 0.3 m/s cross current (with a Gauss-Markov speed) moves the ground
    track; the run stays ok and finite, and the same seed repeats it exactly."""
    from harness.cosim.master import CoSimulation, RunSpec
    current = {"V_c": 0.3, "beta_c": 0.5 * math.pi, "sigma_c": 0.05, "T_c": 10.0, "seed_c": 9}
    with CoSimulation(Path(fmus["AUVPlant"]).parent) as sim:
        calm = sim.run(RunSpec(case=2, method="Proposed", T=40.0, scheme=scheme))
        sea = sim.run(RunSpec(case=2, method="Proposed", T=40.0, scheme=scheme, plant=current))
        again = sim.run(RunSpec(case=2, method="Proposed", T=40.0, scheme=scheme, plant=current))
    assert np.array_equal(sea.column("x"), again.column("x"))
    assert calm.status == "ok" and sea.status == "ok"
    d = np.hypot(sea.column("x") - calm.column("x"), sea.column("y") - calm.column("y"))
    assert np.all(np.isfinite(d)) and d.max() > 0.1
    # the start is the same state: the current acts through the dynamics, not a jump
    assert d[0] == 0.0
