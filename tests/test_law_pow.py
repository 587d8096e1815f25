"""The compiled NFTSM law's powers (engine.c ``sr_law_pow``): x^y = exp(y ln x) against libm's pow.

The law's |e|^(g1-1), |ed|^(g2-1), |s|^r1, |s|^r2 (theory.md eqs. (23), (30)) take one log and one exp
per power, |s|^r1 and |s|^r2 sharing the log.  The difference to ``pow`` comes from the rounding of
y ln x alone, so it is bounded by (|y ln x| + 2) 2^-52 relative; zero, NaN and infinity behave as pow.
"""
import numpy as np
import pytest

from spacerobot.sim import _engine

EPS = np.finfo(float).eps  # 2^-52
PAPER_EXPONENTS = (5.0 / 3.0 - 1.0, 11.0 / 9.0 - 1.0, 5.0 / 3.0, 0.6)  # g1 - 1, g2 - 1, r1, r2 (theory.md §9)


@pytest.mark.parametrize("y", PAPER_EXPONENTS + (1e-3, 1.0, 2.5))
def test_within_the_rounding_of_y_ln_x(y):
    rng = np.random.default_rng(20)
    x = np.r_[np.exp(rng.uniform(np.log(1e-300), np.log(1e300), 50_000)), np.exp(rng.uniform(-30.0, 3.0, 50_000)),
              1.0, 2.0, 0.5, np.nextafter(1.0, 2.0), np.nextafter(1.0, 0.0)]
    with np.errstate(over="ignore", under="ignore"):
        ref = x ** y
    ok = (ref > 1e-290) & (ref < 1e290)
    got = _engine.law_pow(x[ok], y)
    rel = np.abs(got - ref[ok]) / ref[ok]
    bound = (np.abs(y * np.log(x[ok])) + 2.0) * EPS
    assert (rel <= bound).all(), (rel / bound).max()
    if y in PAPER_EXPONENTS:  # and it is not pow itself: the rounding of y ln x shows at large |y ln x| (the bound is not vacuous)
        assert rel.max() > 10 * EPS


def test_paper_range_is_a_few_ulp():
    """|e|, |ed|, |s| of the paper case lie in about 1e-9..1: there the difference is below 40 ulp (31 at most, for r1 at 1e-9)."""
    x = np.exp(np.random.default_rng(3).uniform(np.log(1e-9), 0.0, 100_000))
    for y in PAPER_EXPONENTS:
        ref = x ** y
        assert (np.abs(_engine.law_pow(x, y) - ref) <= 40 * np.spacing(ref)).all(), y


@pytest.mark.parametrize("y", PAPER_EXPONENTS)
def test_zero_nan_inf_as_pow(y):
    x = np.array([0.0, -0.0, np.inf, np.nan])
    got, ref = _engine.law_pow(x, y), x ** y
    assert np.array_equal(got, ref, equal_nan=True)
    assert got[0] == 0.0 and np.isnan(got[-1]) and got[-2] == np.inf
