"""The engine's four-lane exp, log and sincos (spacerobot/sim/vmath.h) against scalar libm.

With libmvec (``_engine.LIBMVEC``, setup.py's probe) the primitives are glibc's 4-lane AVX2 functions: here
within a few ulp of libm's ``math.exp``/``math.log``/``math.sin``/``math.cos`` over a sweep of arguments
(measured here: exp 2, log 1, sin and cos 3 ulp of libm's result at most; different bits in about 40 %, 10 % and
55 % of the arguments), with
libm's special values exactly (0, -0, +-inf, NaN, subnormals, negatives, |x| up to 1e300 for sincos).
Without it (``SPACEROBOT_NO_LIBMVEC=1`` at build time) they are libm itself, bit for bit.  Either way a value
is the same number whichever lane computes it (the plant's pose and the planner's cos/sin are mixed in
``ee_range_row``), and the NFTSM law keeps its special cases e = 0, ed = 0 and NaN.
"""
import math
import platform
from pathlib import Path

import numpy as np
import pytest

from spacerobot.sim import _engine

ULP = {"exp": 2, "log": 1, "sin": 3, "cos": 3}
"""The bounds held, |vmath - libm| <= ULP spacing(libm) (glibc documents <= 4 ulp of the exact value for libmvec)."""
TINY = 5e-324  # the smallest subnormal
RNG = np.random.default_rng(20)


def libm(op, x):
    """Scalar libm through Python's math module (which is glibc's exp, log, sin, cos), NaN where math raises."""
    def one(v):
        try:
            return getattr(math, op)(v)
        except (ValueError, OverflowError):
            if op == "log":
                return -math.inf if v == 0 else math.nan
            return math.inf if op == "exp" else math.nan
    return np.array([one(float(v)) for v in x])


def within(got, ref, ulp):
    """Equal where ref is not finite (same special value), else within ulp spacings of ref."""
    got, ref = np.asarray(got), np.asarray(ref)
    fin = np.isfinite(ref)
    assert np.array_equal(got[~fin], ref[~fin], equal_nan=True)
    err = np.abs(got[fin] - ref[fin]) / np.spacing(np.abs(ref[fin]))
    assert (err <= ulp).all(), (err.max(), got[fin][err.argmax()], ref[fin][err.argmax()])
    return err


def exact_or_within(op, got, ref):
    """libm's own bits without libmvec; within ULP[op] with it."""
    if not _engine.LIBMVEC:
        assert np.array_equal(got, ref, equal_nan=True)
    return within(got, ref, ULP[op])


EXP_X = np.r_[RNG.uniform(-745.0, 709.7, 20_000), RNG.uniform(-1.0, 1.0, 5_000), RNG.uniform(-40.0, 5.0, 5_000),
              # the law's arguments y ln x: y in (0, 2), x in 1e-12..1 (|e|, |ed|, |s|)
              RNG.uniform(0.1, 2.0, 5_000) * np.log(10 ** RNG.uniform(-12, 0, 5_000))]
LOG_X = np.r_[np.exp(RNG.uniform(np.log(1e-307), np.log(1e307), 20_000)), 10 ** RNG.uniform(-12, 0, 10_000),
              RNG.uniform(0.5, 2.0, 5_000), 1.0, np.nextafter(1.0, 2.0), np.nextafter(1.0, 0.0),
              np.float64(2.0 ** -1074) * RNG.integers(1, 2 ** 52, 500)]  # subnormals
TRIG_X = np.r_[RNG.uniform(-4.0, 4.0, 20_000), RNG.uniform(-100.0, 100.0, 5_000),
               10 ** RNG.uniform(-300, 300, 3_000) * RNG.choice([-1, 1], 3_000),
               np.pi, -np.pi, np.pi / 2, 3 * np.pi / 2, 1e22, 1e300, -1e300, 1.7e308]


def test_exp_within_two_ulp_of_libm():
    err = exact_or_within("exp", _engine.vmath("exp", EXP_X), libm("exp", EXP_X))
    assert err.size > 30_000


def test_log_within_an_ulp_of_libm():
    exact_or_within("log", _engine.vmath("log", LOG_X), libm("log", LOG_X))


@pytest.mark.parametrize("part", [0, 1], ids=["sin", "cos"])
def test_sincos_within_three_ulp_of_libm(part):
    op = ("sin", "cos")[part]
    exact_or_within(op, _engine.vmath("sincos", TRIG_X)[part], libm(op, TRIG_X))


def test_special_values_are_libm_s():
    inf, nan = math.inf, math.nan
    x = np.array([0.0, -0.0, inf, -inf, nan, TINY, -TINY, 2.2250738585072014e-308, 709.8, -745.2, -746.0, 1e-300])
    got = _engine.vmath("exp", x)
    assert np.array_equal(got, libm("exp", x), equal_nan=True)
    assert list(got[:4]) == [1.0, 1.0, inf, 0.0] and np.isnan(got[4]) and got[8] == inf and got[10] == 0.0
    x = np.array([0.0, -0.0, inf, -inf, nan, TINY, -TINY, -1.0, -1e-300, 1.0, 2.2250738585072014e-308])
    got = _engine.vmath("log", x)
    assert np.array_equal(got, libm("log", x), equal_nan=True)
    assert got[0] == got[1] == -inf and got[2] == inf and np.isnan(got[[3, 4, 6, 7, 8]]).all() and got[9] == 0.0
    assert got[5] == math.log(TINY) and np.isfinite(got[5])
    x = np.array([0.0, -0.0, inf, -inf, nan, TINY, -TINY, 1e-300, 1e300, -1e300, 1.7976931348623157e308])
    s, c = _engine.vmath("sincos", x)
    assert np.array_equal(s, libm("sin", x), equal_nan=True) and np.array_equal(c, libm("cos", x), equal_nan=True)
    assert np.signbit(s[1]) and not np.signbit(s[0]) and s[5] == TINY and s[6] == -TINY and (c[[0, 1, 5, 6, 7]] == 1).all()
    assert np.isnan(s[2:5]).all() and np.isnan(c[2:5]).all()


@pytest.mark.parametrize("op", ["exp", "log", "sincos"])
def test_a_value_is_the_same_in_every_lane(op):
    """Shifted by 1..3 places (every other lane and call), with special values among them: the same bits."""
    x = np.r_[{"exp": EXP_X, "log": LOG_X, "sincos": TRIG_X}[op][:4001], 0.0, np.nan, np.inf, -1.0, TINY, 1e300]
    ref = np.asarray(_engine.vmath(op, x))
    for shift in (1, 2, 3):
        got = np.asarray(_engine.vmath(op, np.r_[np.full(shift, 0.5), x]))[..., shift:]
        assert np.array_equal(got, ref, equal_nan=True), shift
    one = np.array([np.asarray(_engine.vmath(op, x[k:k + 1]))[..., 0] for k in range(0, x.size, 97)])
    assert np.array_equal(one.T, ref[..., ::97], equal_nan=True)


def test_law_pow_is_the_primitives_composition():
    """sr_law_pow = exp(y log x) of vmath's exp and log, bit for bit (the law's powers, engine.c)."""
    x = 10 ** RNG.uniform(-12, 1, 1001)
    for y in (2.0 / 3.0, 2.0 / 9.0, 5.0 / 3.0, 0.6):
        assert np.array_equal(_engine.law_pow(x, y), _engine.vmath("exp", y * _engine.vmath("log", x)))


def test_libmvec_is_used_where_the_build_has_it():
    """An x86-64 AVX2 build on glibc with libmvec links it (setup.py's probe does not fail there), unless the
    build was asked not to try (SPACEROBOT_NO_LIBMVEC=1 or SPACEROBOT_PORTABLE=1)."""
    assert _engine.LIBMVEC == (_engine.LIBMVEC_PROBE == "linked")
    flags = next((ln for ln in Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("flags")), "") \
        if Path("/proc/cpuinfo").exists() else ""
    have = platform.machine() == "x86_64" and " avx2" in flags and \
        any(Path(d, "libmvec.so.1").exists() for d in ("/lib/x86_64-linux-gnu", "/usr/lib/x86_64-linux-gnu", "/lib64"))
    if not have:
        pytest.skip("no AVX2 or no libmvec here")
    assert _engine.LIBMVEC_PROBE != "failed"


# ------------------------------------------------------------------ the law's special cases through the primitives

def law_case():
    from test_controller_spec import PAPER_GAINS, controllers
    from spacerobot import Robot
    robot = Robot()
    return robot, controllers(robot, True, 0.0, PAPER_GAINS, (1.0, 1.0, 1.0))


def test_law_at_zero_errors_and_nan():
    """e = 0 and ed = 0 joint by joint (ln 0 = -inf -> exp -> 0, the 0 / 0 quotient's limit 0) match the spec
    transcription; a NaN rate error gives NaN torques, not a number."""
    from test_controller_spec import H, STATES, close, spec_law
    robot, (g, ctrl, case) = law_case()
    q, qd, q_md, qd_md, qdd_md, dhat = STATES[3]
    for j in range(3):
        for zero_e, zero_ed in ((True, False), (False, True), (True, True)):
            qm, qdm = q_md.copy(), qd_md.copy()
            if zero_e:
                qm[j] = q[3 + j]
            if zero_ed:
                qdm[j] = qd[3 + j]
            u, *_, dn = spec_law(robot, g, (1, 1, 1), q, qd, qm, qdm, qdd_md, dhat, H)
            c_u, c_next = _engine.control_law(case, q, qd, qm, qdm, qdd_md, dhat)
            assert np.isfinite(c_u).all()
            close(c_u, u)
            close(c_next, dn)
    qdm = qd_md.copy()
    qdm[1] = np.nan
    c_u, c_next = _engine.control_law(case, q, qd, q_md, qdm, qdd_md, dhat)
    assert np.isnan(c_u).all() and np.isnan(c_next[1])
