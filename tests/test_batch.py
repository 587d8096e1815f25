"""Batch runs equal one-by-one runs in any order and thread count."""
import pytest

from spacerobot.study.batch import run_batch
from spacerobot.study.config import parse
from spacerobot.study.case import run_case


@pytest.fixture(scope="module")
def cases():
    out = []
    for i, (dp, xi, adc) in enumerate([(35.0, 0.03, True), (20.0, 0.02, True), (35.0, 0.03, False), (50.0, 0.04, True), (10.0, 0.01, False)]):
        cfg = {"sim": {"T": 10.0}, "deadzone": {"d_plus": [dp, 45.0, 15.0]}, "planner": {"xi": [xi, 0.02, 0.02]},
               "controller": {"adc": adc}, "cases": {f"c{i}": {}}}
        out.append(parse(cfg).cases[0])
    return out


KEYS = ("max_abs_joint_error", "final_delta_hat", "peak_abs_u", "momentum_max_drift", "base_attitude_max_deviation")


def test_batch_equals_serial_in_any_order_and_thread_count(cases):
    serial = {c.name: run_case(c).summary for c in cases}
    for threads, order in ((1, cases), (2, cases[::-1]), (3, cases[1:] + cases[:1])):
        results = run_batch(order, threads=threads, keep_timeseries=True)
        assert [r.name for r in results] == [c.name for c in order]
        for r in results:
            for key in KEYS:
                assert r.summary[key] == serial[r.name][key], (threads, r.name, key)
            assert r.result is not None and r.result.steps == 1000
    assert len({tuple(s["final_delta_hat"]) for s in serial.values()}) > 2  # the cases really differ


def test_bad_thread_count(cases):
    with pytest.raises(ValueError, match="threads: must be >= 1"):
        run_batch(cases, threads=0)
