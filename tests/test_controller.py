"""The composed controller against an independent numpy implementation of
SPEC section 4, and its parameter checks."""
import copy
import itertools
import math

import numpy as np
import pytest

from auvctl.controller import Controller, ControllerState
from auvctl.params import (OUTPUT_NAMES, PARAMETERS, ControllerParams, levant_warnings,
                           validate_params)
from auvplant.trajectories import helix_46, spiral_44
from reference_impl import ReferenceController

COMBOS = [(1, 2, 1), (2, 2, 1), (3, 2, 1), (4, 2, 1), (4, 1, 1), (4, 2, 2), (1, 2, 2)]


def random_sequence(rng, n, traj):
    """Inputs near a trajectory, with random pose offsets and velocities."""
    t0 = rng.uniform(0, 100)
    seq = []
    base = np.array([0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0])
    for k in range(n):
        ref = traj(t0 + 0.01 * k)
        meas = base + rng.normal(0, [2, 2, 1, 0.3, 1.0, 0.5, 0.2, 0.2, 0.2, 0.2])
        meas[:3] += ref[:3]
        seq.append((tuple(meas), ref))
    return seq


def random_params(rng, method, sto, yaw):
    p = ControllerParams(method=method, sto_discretization=sto, yaw_reference_term=yaw)
    for v in PARAMETERS:
        if v.kind == "real" and v.start and v.name not in ("delta_bar",):
            f = rng.uniform(0.9, 1.1) if v.start < 1 else rng.uniform(0.5, 1.5)
            setattr(p, v.name, v.start * f)
    p.X_max = rng.choice([0.0, 400.0])
    return p


@pytest.mark.parametrize("method,sto,yaw", COMBOS)
@pytest.mark.parametrize("seed", range(3))
def test_matches_independent_reference(method, sto, yaw, seed):
    rng = np.random.default_rng(100 * method + 10 * sto + yaw + seed)
    p = random_params(rng, method, sto, yaw)
    ctl, ref = Controller(p), ReferenceController(copy.deepcopy(p))
    traj = spiral_44 if seed % 2 else helix_46
    for k, (meas, r) in enumerate(random_sequence(rng, 120, traj)):
        h = 0.01 if seed != 2 else rng.choice([0.005, 0.01, 0.02])
        got = np.array(ctl.step(meas, r, h))
        want = ref.step(meas, r, h)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9,
                                   err_msg=f"step {k}: " + str(dict(zip(OUTPUT_NAMES, got - want))))


@pytest.mark.parametrize("method", [1, 2, 3, 4])
def test_initialization_output_equals_first_step(method):
    ctl = Controller(ControllerParams(method=method))
    meas, ref = (-5, 45, 3, 0, 0, 0.15, 0, 0, 0, 0), spiral_44(0.0)
    before = ctl.state.to_dict()
    init = ctl.evaluate(meas, ref)
    assert ctl.state.to_dict() == before        # no state advanced
    assert ctl.step(meas, ref, 0.01) == init     # the first doStep recomputes tau_0


def test_non_finite_input_is_rejected_and_state_kept():
    ctl = Controller()
    meas, ref = [-5, 45, 3, 0, 0, 0.15, 0, 0, 0, 0], spiral_44(0.0)
    ctl.step(meas, ref, 0.01)
    before = ctl.state.to_dict()
    meas[8] = math.nan
    with pytest.raises(ValueError, match=r"input q = nan"):
        ctl.step(meas, ref, 0.01)
    with pytest.raises(ValueError, match=r"input zdd_r = inf"):
        ctl.step(meas[:8] + [0, 0], ref[:8] + (math.inf,), 0.01)
    with pytest.raises(ValueError, match=r"h = 0"):
        ctl.step(meas[:8] + [0, 0], ref, 0)
    assert ctl.state.to_dict() == before


@pytest.mark.parametrize("method", [1, 2, 3, 4])
def test_non_finite_output_is_named_and_state_kept(method):
    """Finite inputs whose products overflow (v r = 1e400 in the surge drift of (3)):
    the step is refused with the output named, the inputs listed, the state kept."""
    ctl = Controller(ControllerParams(method=method))
    meas, ref = [-5, 45, 3, 0, 0, 0.15, 0, 0, 0, 0], spiral_44(0.0)
    ctl.step(meas, ref, 0.01)
    before = ctl.state.to_dict()
    meas[6] = meas[9] = 1e200
    with pytest.raises(ValueError, match=r"^output X = -inf is not finite \(inputs \{'x': -5, "):
        ctl.step(meas, ref, 0.01)
    with pytest.raises(ValueError, match=r"^output X = -inf is not finite"):
        ctl.evaluate(meas, ref)
    assert ctl.state.to_dict() == before


@pytest.mark.parametrize("name,value,match", [
    ("NTSMC_p", 1.0, r"NTSMC_p = 1.0 must lie in the open interval \(0, 1\)"),
    ("Proposed_q", 0.0, r"Proposed_q = 0.0 must lie"),
    ("Proposed_k1_q", -5.0, r"Proposed_k1_q = -5.0 must be > 0"),
    ("BSMC_k2_r", 0.0, r"BSMC_k2_r = 0.0 must be > 0"),
    ("T_r", 0.0, r"T_r = 0.0 must be > 0"),
    ("k_theta", math.nan, r"k_theta = nan is not a finite number"),
    ("m4", -80.0, r"m4 = -80.0 must be > 0"),
    ("d2", -1.0, r"d2 = -1.0 must be >= 0"),
    ("method", 7, r"method = 7 is not one of 1=BSMC, 2=BDSC_ESO, 3=NTSMC, 4=Proposed"),
    ("sto_discretization", 0, r"sto_discretization = 0 is not one of 1=explicit, 2=implicit"),
    ("X_max", -1.0, r"X_max = -1.0 must be >= 0"),
])
def test_invalid_parameters_are_named(name, value, match):
    p = ControllerParams(**{name: value})
    assert len(validate_params(p)) == 1
    with pytest.raises(ValueError, match=match):
        Controller(p)


def test_levant_warning():
    assert levant_warnings(ControllerParams()) == []
    w = levant_warnings(ControllerParams(Proposed_lambda2_q=0.05))
    assert len(w) == 1 and "Proposed_lambda2_q = 0.05" in w[0] and "(24)" in w[0]
    assert levant_warnings(ControllerParams(Proposed_lambda2_q=0.05, delta_bar=0.0)) == []


def test_switching_method_alone_selects_paper_gains():
    p = ControllerParams(method=3)
    ctl = Controller(p)
    assert ctl._k1 == (20.0, 20.0, 20.0) and ctl._k2 == (13.0,) * 3
    p.method = 2
    ctl.configure()
    assert ctl._k1 == (10.0,) * 3 and ctl._lambda1 == (2.0, 2.5, 2.0)


def test_state_round_trip_continues_identically():
    rng = np.random.default_rng(7)
    seq = random_sequence(rng, 60, spiral_44)
    a = Controller()
    for meas, r in seq[:30]:
        a.step(meas, r, 0.01)
    saved = ControllerState.from_dict(a.state.to_dict())
    first = [a.step(m, r, 0.01) for m, r in seq[30:]]
    b = Controller()
    b.state = saved
    assert [b.step(m, r, 0.01) for m, r in seq[30:]] == first


@pytest.mark.parametrize("method,sto", [(2, 2), (4, 1), (4, 2)])   # NTSMC: only filters, exact ZOH stays finite
def test_a_step_whose_state_would_not_be_finite_is_refused_and_changes_nothing(method, sto):
    """h = 1e308 keeps the outputs finite (they are computed before the advance)
    but overflows the observers/filters: ValueError, state as before."""
    ctl = Controller(ControllerParams(method=method, sto_discretization=sto))
    meas = [-5.0, 45.0, 3.0, 0.1, 0.2, 0.15, 0.01, 0.0, 0.02, 0.01]
    ref = [0.0, 40.0, 0.0, 2.0, 0.0, 1.0, 0.0, -0.1, 0.0]
    for _ in range(3):
        ctl.step(meas, ref, 0.01)
    before = ctl.state.to_dict()
    with pytest.raises(ValueError, match="not be finite"):
        ctl.step(meas, ref, 1e308)
    assert ctl.state.to_dict() == before
    ctl.step(meas, ref, 0.01)          # and it goes on
