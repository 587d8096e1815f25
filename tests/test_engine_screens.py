"""The compiled loop's divergence screens (engine.c screen_sum, check_channel_limited).

The engine tests a group of channels with one sum and scans entry by entry
only when the sum is not finite.  What a person sees must not change: a bad
value is reported with the channel, index and value the Python reference loop
names, and good values whose sum overflows are no divergence at all.
"""
import numpy as np
import pytest

from spacerobot.sim.engine import simulate_compiled
from spacerobot.sim.reference import simulate
from spacerobot.study.case import build
from spacerobot.study.config import parse


def _runs(q0, qd0, T=0.05, **sim):
    case = parse({"sim": {"T": T, **sim}}).cases[0]
    args = (*build(case), np.asarray(q0, float), np.asarray(qd0, float), case.sim.h, case.sim.n_steps)
    kw = {"rate_limit": sim["rate_limit"]} if "rate_limit" in sim else {}
    return simulate_compiled(*args, **kw), simulate(*args, **kw)


Q0 = [0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65]


@pytest.mark.parametrize("channel,index,bad", [("q", 4, np.nan), ("q", 0, np.inf), ("qd", 5, np.nan),
                                               ("qd", 3, -np.inf)])
def test_a_non_finite_initial_state_entry_is_named_as_the_reference_names_it(channel, index, bad):
    q0, qd0 = list(Q0), [0.0] * 6
    (q0 if channel == "q" else qd0)[index] = bad
    fast, ref = _runs(q0, qd0)
    for res in (fast, ref):
        dv = res.diverged_values
        assert res.status == "diverged" and res.diverged_at == 0.0 and res.t.size == 0
        assert (dv["channel"], dv["index"], dv["reason"]) == (channel, index, "non-finite")
    assert fast.diverged_values["value"] == ref.diverged_values["value"]


def test_a_nan_rate_is_caught_by_the_rate_limited_check():
    """qd's check with a rate limit is one comparison, !(|v| <= limit): NaN fails it as a large rate does."""
    qd0 = [0.0, 0.0, 0.0, 0.0, np.nan, 0.0]
    fast, ref = _runs(Q0, qd0, rate_limit=10.0)
    for res in (fast, ref):
        assert res.status == "diverged" and res.t.size == 0
        assert (res.diverged_values["channel"], res.diverged_values["index"]) == ("qd", 4)
        assert res.diverged_values["reason"] == "non-finite"


def test_good_entries_whose_sum_overflows_are_no_divergence():
    """x0 = y0 = 1e308: the screen's sum of q is inf, the per-entry scan finds every entry finite and the
    run goes on.  The base position enters neither the dynamics nor the law, so the joints, rates and
    commands are those of the run from x0 = y0 = 0 bit for bit."""
    far, _ = _runs([1e308, 1e308, *Q0[2:]], [0.0] * 6, T=0.05)
    near, _ = _runs(Q0, [0.0] * 6, T=0.05)
    assert far.status == near.status == "ok" and far.t.size == near.t.size == 6
    assert np.all(far.q[:, :2] == 1e308)
    assert np.array_equal(far.q[:, 2:], near.q[:, 2:]) and np.array_equal(far.qd, near.qd)
    assert np.array_equal(far.u, near.u) and np.array_equal(far.tau, near.tau)
