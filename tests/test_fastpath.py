"""The fast paths of Controller.step and Plant.step are bit-identical to the
readable composition of the laws they write out.

``Controller`` and ``Plant.step`` inline the one-line laws of kinematic.py,
dsc.py, observers.py, laws.py and vehicle.py for speed. The
readable compositions below call those functions exactly as the code did
before the speed-up; every output, every state and every error message must be
identical: floats are compared by ``repr`` (exact, including the sign of zero),
not approximately.
"""
import math
import random

import pytest

from auvctl import dsc, laws, observers
from auvctl.controller import (BDSC_ESO, BSMC, NTSMC, PROPOSED, Controller, ControllerOutput,
                               ControllerState)
from auvctl.kinematic import kinematic_law, reference_angles, tracking_errors
from auvctl.params import INPUT_NAMES, OUTPUT_NAMES, PARAMETERS, ControllerParams
from auvplant.disturbances import SCENARIOS
from auvplant.plant import Plant, rk4
from auvplant.trajectories import helix_46, spiral_44
from auvmodel.vehicle import PRESETS, VehicleParams, derivatives, drift


class ReadableController(Controller):
    """The controller as the plain composition of the law functions (SPEC 4)."""

    def step(self, measurement, reference, h):
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"communication step h = {h!r} must be finite and > 0")
        out, work = self._evaluate(measurement, reference)
        self._advance(work, h)
        return out

    def evaluate(self, measurement, reference):
        return self._evaluate(measurement, reference)[0]

    def _evaluate(self, measurement, reference):
        for name, value in zip(INPUT_NAMES, (*measurement, *reference)):
            if not math.isfinite(value):
                raise ValueError(f"input {name} = {value!r} is not finite")
        x, y, z, theta, psi, u, v, w, q, r = measurement
        x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r = reference
        st = self.state
        first = st.k == 0
        method = self._method
        v_p, theta_r, psi_r, theta_r_dot, psi_r_dot = reference_angles(
            xd_r, yd_r, zd_r, xdd_r, ydd_r, zdd_r)
        x_e, y_e, z_e, theta_e, psi_e = tracking_errors(
            x, y, z, theta, psi, x_r, y_r, z_r, theta_r, psi_r)
        psi_term = psi_r_dot / math.cos(theta_r) if self._literal_yaw else psi_r_dot
        k_x, k_y, k_z, k_theta, k_psi, o = self._kin
        v_d = kinematic_law(k_x, k_y, k_z, k_theta, k_psi, o, x_e, y_e, z_e, theta_e, psi_e,
                            theta, v_p, theta_r, theta_r_dot, psi_term)
        fu, _, _, fq, fr = drift(self._vehicle, u, v, w, q, r, theta)
        f = (fu, fq, fr)
        nu = (u, q, r)
        tau, est, v_ref, s, obs = [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [None] * 3
        for i in range(3):
            if method == PROPOSED:
                if first:
                    obs[i] = (nu[i], 0.0)
                elif self._implicit:
                    obs[i] = observers.sto_correct_implicit(
                        st.pred[i], nu[i], st.D[i], st.h_prev, self._lambda1[i], self._lambda2[i])
                else:
                    obs[i] = (st.nu_hat[i], st.D[i])
                est[i] = obs[i][1]
            elif method == BDSC_ESO:
                obs[i] = (nu[i], 0.0) if first else (st.z1[i], st.z2[i])
                est[i] = obs[i][1]
            if method == BSMC:
                v_ref[i] = v_d[i]
                v_ref_dot = 0.0 if first else (v_d[i] - st.v_d_prev[i]) / st.h_prev
            else:
                v_ref[i] = v_d[i] if first else st.v_df[i]
                v_ref_dot = dsc.filter_rate(v_d[i], v_ref[i], self._T[i])
            v_e = nu[i] - v_ref[i]
            if method == PROPOSED:
                s[i], a = laws.proposed(v_e, v_ref_dot, self._k_v[i], self._p, self._k1[i],
                                        self._k2[i], self._q, est[i])
            elif method == NTSMC:
                s[i], a = laws.ntsmc(v_e, v_ref_dot, self._k_v[i], self._p, self._k1[i],
                                     self._k2[i], self._q)
            elif method == BDSC_ESO:
                s[i], a = laws.bdsc_eso(v_e, v_ref_dot, self._k1[i], self._k2[i], est[i])
            else:
                s[i], a = laws.bsmc(v_e, v_ref_dot, self._k1[i], self._k2[i])
            t = self._mass[i] * (a - f[i])
            lim = self._limits[i]
            if lim > 0.0:
                t = -lim if t < -lim else (lim if t > lim else t)
            tau[i] = t
        m1, m4, m5 = self._mass
        out = ControllerOutput(
            tau[0], tau[1], tau[2], m1 * est[0], m4 * est[1], m5 * est[2],
            v_d[0], v_d[1], v_d[2], v_ref[0], v_ref[1], v_ref[2],
            x_e, y_e, z_e, theta_e, psi_e, s[0], s[1], s[2])
        for name, value in zip(OUTPUT_NAMES, out):
            if not math.isfinite(value):
                raise ValueError(f"output {name} = {value!r} is not finite "
                                 f"(inputs {dict(zip(INPUT_NAMES, (*measurement, *reference)))})")
        return out, (v_d, v_ref, nu, f, tau, obs)

    def _advance(self, work, h):
        v_d, v_ref, nu, f, tau, obs = work
        st = self.state
        for i in range(3):
            if self._method == BSMC:
                st.v_d_prev[i] = v_d[i]
            else:
                st.v_df[i] = dsc.filter_advance(v_d[i], v_ref[i], self._T[i], h)
            b = tau[i] / self._mass[i]
            if self._method == BDSC_ESO:
                st.z1[i], st.z2[i] = observers.eso_advance(
                    obs[i][0], obs[i][1], nu[i], f[i], b, h, self._lambda1[i], self._lambda2[i])
            elif self._method == PROPOSED:
                nu_hat, D = obs[i]
                if self._implicit:
                    st.nu_hat[i], st.D[i] = nu_hat, D
                    st.pred[i] = observers.sto_predict(nu_hat, f[i], b, D, h)
                else:
                    st.nu_hat[i], st.D[i] = observers.sto_advance_explicit(
                        nu_hat, nu[i], f[i], b, D, h, self._lambda1[i], self._lambda2[i])
        st.h_prev = h
        st.k += 1


def readable_plant_step(plant, X, M, N, h, tau_ext=(0.0, 0.0, 0.0, 0.0, 0.0)):
    """Plant.step as rk4() of vehicle.derivatives, split at the switching instants."""
    t0, t1 = plant.t, plant.t + h
    eps = 1e-9 * h
    cuts = [t0] + [b for b in plant.scenario.breakpoints if t0 + eps < b < t1 - eps] + [t1]
    p, value, segment = plant.vehicle, plant.scenario.value, plant.scenario.segment
    y = plant.state
    for a, b in zip(cuts[:-1], cuts[1:]):
        seg = segment(0.5 * (a + b))

        def fun(t, s, seg=seg):
            d = value(t, seg)
            return derivatives(p, s, X, M, N, tuple(di + ei for di, ei in zip(d, tau_ext)))

        n = plant.n_substeps
        hs = (b - a) / n
        for j in range(n):
            y = rk4(fun, a + j * hs, y, hs)
    plant.state = y
    plant.t = t1
    return y


def exact(x):
    """Exact text of nested floats (``repr`` tells -0.0 from 0.0)."""
    return repr(x)


def random_inputs(rng, t, traj):
    ref = list(traj(t))
    meas = [rng.gauss(0, s) for s in (3, 3, 2, 0.4, 2.5, 0.6, 0.3, 0.3, 0.3, 0.3)]
    meas[5] += 1.0
    for i in range(3):
        meas[i] += ref[i]
    u = rng.random()
    if u < 0.06:                                   # exact zeros: sign(0), v_e = 0
        for i in rng.sample(range(10), 5):
            meas[i] = rng.choice([0.0, -0.0])
    elif u < 0.10:                                 # vertical or zero reference velocity
        ref[3] = ref[4] = 0.0
        if rng.random() < 0.5:
            ref[5] = 0.0
    elif u < 0.12:                                 # on the reference
        meas[:3] = ref[:3]
    elif u < 0.14:                                 # angle wrap at +-pi
        meas[4] = math.atan2(ref[4], ref[3]) + rng.choice([math.pi, -math.pi])
    elif u < 0.16:                                 # non-finite input
        (meas if rng.random() < 0.5 else ref)[rng.randrange(9)] = rng.choice(
            [math.nan, math.inf, -math.inf])
    elif u < 0.18:                                 # overflow to a non-finite output
        (meas if rng.random() < 0.5 else ref)[rng.randrange(9)] = rng.choice(
            [1e200, -1e300, 1e155])
    return meas, ref


def random_params(rng, method, sto, yaw):
    p = ControllerParams(method=method, sto_discretization=sto, yaw_reference_term=yaw)
    for v in PARAMETERS:
        if v.kind == "real" and v.start and v.name != "delta_bar":
            setattr(p, v.name, v.start * (rng.uniform(0.9, 1.1) if v.start < 1
                                          else rng.uniform(0.5, 1.5)))
    if rng.random() < 0.5:
        p.X_max, p.M_max, p.N_max = (rng.choice([0.0, rng.uniform(5, 300)]) for _ in range(3))
    return p


def random_state(rng):
    tri = lambda s: [rng.gauss(0, s) for _ in range(3)]  # noqa: E731
    return ControllerState(k=rng.randrange(1, 1000), h_prev=rng.choice([0.01, 0.05,
                                                                         rng.uniform(1e-3, 0.2)]),
                           v_d_prev=tri(1), v_df=tri(1), z1=tri(1), z2=tri(1), nu_hat=tri(1),
                           D=tri(0.5), pred=tri(1))


def outcome(fn, *args):
    try:
        return exact(tuple(fn(*args)))
    except ValueError as e:
        return "ValueError: " + str(e)


COMBOS = [(m, sto, yaw) for m in (1, 2, 3, 4) for sto in (1, 2) for yaw in (1, 2)
          if m == 4 or sto == 2]


@pytest.mark.parametrize("method,sto,yaw", COMBOS)
def test_controller_fast_path_is_bit_identical(method, sto, yaw):
    rng = random.Random(1000 * method + 10 * sto + yaw)
    n_zero_sign = 0
    for case in range(40):
        p = random_params(rng, method, sto, yaw)
        fast, slow = Controller(p), ReadableController(p)
        if case % 2:  # start from a random state, not only from k = 0
            st = random_state(rng)
            fast.state = ControllerState.from_dict(st.to_dict())
            slow.state = ControllerState.from_dict(st.to_dict())
        traj = spiral_44 if case % 3 else helix_46
        t = rng.uniform(0, 150)
        for k in range(60):
            meas, ref = random_inputs(rng, t + 0.05 * k, traj)
            n_zero_sign += meas.count(0.0) > 0
            if rng.random() < 0.1:
                assert outcome(fast.evaluate, meas, ref) == outcome(slow.evaluate, meas, ref)
            h = rng.choice([0.05, 0.05, 0.01, rng.uniform(1e-4, 0.2)])
            if rng.random() < 0.02:
                h = rng.choice([0.0, -0.01, math.nan, math.inf])
            got, want = outcome(fast.step, meas, ref, h), outcome(slow.step, meas, ref, h)
            assert got == want, f"case {case} step {k}"
            assert exact(fast.state.to_dict()) == exact(slow.state.to_dict()), f"case {case} {k}"
            if any(abs(a) > 1e6 for a in fast.state.v_df + fast.state.D + fast.state.z2):
                fast.reset()
                slow.reset()
    assert n_zero_sign > 50   # the corner cases were exercised


def test_implicit_sto_both_branches_are_exercised_and_identical():
    """The implicit correction has two branches (|w| <= h^2 lambda2 or not)."""
    rng = random.Random(7)
    seen = set()
    p = ControllerParams()
    for _ in range(3000):
        st = random_state(rng)
        meas, ref = random_inputs(rng, rng.uniform(0, 150), spiral_44)
        if not all(map(math.isfinite, meas + ref)):
            continue
        meas[5], meas[8], meas[9] = (st.pred[i] + rng.choice([0.0, 1e-5, -1e-4, 0.3])
                                     for i in range(3))
        fast, slow = Controller(p), ReadableController(p)
        fast.state = ControllerState.from_dict(st.to_dict())
        slow.state = ControllerState.from_dict(st.to_dict())
        w = meas[5] - st.pred[0]
        seen.add(abs(w) <= st.h_prev ** 2 * p.Proposed_lambda2_u)
        assert outcome(fast.step, meas, ref, 0.05) == outcome(slow.step, meas, ref, 0.05)
        assert exact(fast.state.to_dict()) == exact(slow.state.to_dict())
    assert seen == {True, False}


def test_kinematic_level_equals_the_law_functions():
    rng = random.Random(3)
    ctl = Controller(ControllerParams(yaw_reference_term=2))
    for _ in range(5000):
        meas, ref = random_inputs(rng, rng.uniform(0, 200), rng.choice([spiral_44, helix_46]))
        if not all(map(math.isfinite, meas + ref)) or max(map(abs, meas + ref)) > 1e100:
            continue
        x, y, z, theta, psi, u, v, w, q, r = meas
        v_p, th_r, ps_r, th_r_dot, ps_r_dot = reference_angles(*ref[3:])
        errors = tracking_errors(x, y, z, theta, psi, *ref[:3], th_r, ps_r)
        v_d = kinematic_law(0.6, 0.5, 0.45, 5.0, 3.0, 1.0, *errors, theta, v_p, th_r, th_r_dot,
                            ps_r_dot / math.cos(th_r))
        fu, _, _, fq, fr = drift(VehicleParams(), u, v, w, q, r, theta)
        assert exact(ctl._kinematic_level(meas, ref)) == exact((v_d, errors, (u, q, r),
                                                                (fu, fq, fr)))


def random_vehicle(rng):
    base = rng.choice(list(PRESETS.values()))
    return VehicleParams(**{n: getattr(base, n) * rng.uniform(0.5, 2.0)
                            for n in VehicleParams.__dataclass_fields__})


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
@pytest.mark.parametrize("n_substeps", [1, 2, 3])
def test_plant_fast_path_is_bit_identical(scenario, n_substeps):
    rng = random.Random(100 * scenario + n_substeps)
    steps = errors = cached = 0
    for case in range(30):
        x0 = [rng.gauss(0, s) for s in (30, 30, 10, 0.5, 3, 1, 0.3, 0.3, 0.3, 0.3)]
        args = dict(vehicle=random_vehicle(rng), x0=x0, scenario=scenario,
                    n_substeps=n_substeps, t0=rng.choice([0.0, 49.9, 99.95, rng.uniform(0, 150)]))
        fast, slow = Plant(**args), Plant(**args)
        for k in range(25):
            X, M, N = rng.gauss(0, 100), rng.gauss(0, 20), rng.gauss(0, 20)
            ext = rng.choice([None, (0.0,) * 5, [rng.gauss(0, 5) for _ in range(5)],
                              tuple(rng.choice([0.0, -0.0, 1.5]) for _ in range(5))])
            h = rng.choice([0.05, 0.01, 0.037, rng.uniform(1e-3, 0.5)])
            if k % 8 == 0:  # steps onto and across the switching instants
                fast.t = slow.t = rng.choice([49.97, 50.0, 99.99, 100.0, 49.999999999,
                                              50.0 - 0.5 * h])
            more = () if ext is None else (ext,)
            got = plant_outcome(fast.step, X, M, N, h, *more)
            want = plant_outcome(readable_plant_step, slow, X, M, N, h, *more)
            assert got == want, f"case {case} step {k}"
            if got.startswith(("ValueError", "OverflowError")) or not all(
                    map(math.isfinite, fast.state)):
                errors += 1
                break  # the random state diverged (both alike): next case
            # disturbance() reuses the last RK4 stage's value when it is the same instant
            cached += fast._last_value[0] == fast.t
            assert exact((fast.t, fast.state, fast.disturbance())) == \
                exact((slow.t, slow.state, slow.disturbance()))
            steps += 1
    assert steps > 300 and cached > 100


def plant_outcome(fn, *args):
    try:
        return exact(fn(*args))
    except (ArithmeticError, ValueError) as e:
        return f"{type(e).__name__}: {e}"
