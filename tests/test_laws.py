"""Dynamic-level laws (A1), (A4), (31)-(33) and elementary functions."""
import math
import warnings

import numpy as np
import pytest

from auvctl import laws
from auvctl.signals import sig, sign


def test_sign_of_zero_is_zero():
    assert sign(0.0) == 0.0 and sign(-0.0) == 0.0
    assert sign(3.2) == 1.0 and sign(-1e-300) == -1.0
    assert sig(0.0, 5 / 7) == 0.0
    assert sig(-8.0, 1 / 3) == pytest.approx(-2.0)


def test_ntsmc_fraction_limit_at_zero_velocity_error():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s, a = laws.ntsmc(0.0, 0.7, 0.5, 5 / 7, 20.0, 13.0, 5 / 7)
        frac = laws.ntsmc_fraction(0.0, 0.3, 0.5, 5 / 7, 20.0, 13.0, 5 / 7)
    assert s == 0.0
    assert a == 0.7          # the fraction is 0, only v_df' remains
    assert frac == 0.0       # limit of num / (1 + k_v p |v_e|^(p-1)) as v_e -> 0
    # continuity: tiny v_e gives a tiny fraction, never NaN
    tiny = laws.ntsmc_fraction(1e-300, 1e-300, 0.5, 5 / 7, 20.0, 13.0, 5 / 7)
    assert math.isfinite(tiny) and abs(tiny) < 1e-80


@pytest.mark.parametrize("seed", range(20))
def test_ntsmc_fraction_equals_printed_form(seed):
    rng = np.random.default_rng(seed)
    v_e = rng.choice([-1, 1]) * 10 ** rng.uniform(-6, 1)
    k_v, p, k1, k2, q = rng.uniform(0.1, 2), rng.uniform(0.05, 0.95), rng.uniform(1, 30), \
        rng.uniform(1, 20), rng.uniform(0.05, 0.95)
    s = v_e + k_v * abs(v_e) ** p * np.sign(v_e)
    printed = (-k1 * s - k2 * abs(s) ** q * np.sign(s)) / (1 + k_v * p * abs(v_e) ** (p - 1))
    assert laws.ntsmc_fraction(v_e, s, k_v, p, k1, k2, q) == pytest.approx(printed, rel=1e-12)
    assert laws.ntsmc(v_e, 0.25, k_v, p, k1, k2, q) == pytest.approx((s, printed + 0.25), rel=1e-12)


def test_bsmc_and_bdsc_eso_hand_values():
    # s = v_e = 0.2: a = -10*0.2 - 9*1 + 0.5 = -10.5
    assert laws.bsmc(0.2, 0.5, 10.0, 9.0) == pytest.approx((0.2, -10.5))
    assert laws.bsmc(0.0, 0.5, 10.0, 9.0) == (0.0, 0.5)
    # ESO estimate z2 = 0.3 fed forward: -10.5 - 0.3
    assert laws.bdsc_eso(0.2, 0.5, 10.0, 9.0, 0.3) == pytest.approx((0.2, -10.8))


def test_proposed_subtracts_the_estimate():
    s, a = laws.ntsmc(-0.4, 0.1, 0.5, 5 / 7, 5.0, 3.0, 5 / 7)
    assert laws.proposed(-0.4, 0.1, 0.5, 5 / 7, 5.0, 3.0, 5 / 7, 0.25) == pytest.approx((s, a - 0.25))
