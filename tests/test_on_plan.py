"""initial.on_plan: the run starts moving on the RNS plan with zero momentum (planar here; spatial in
tests/test_spatial_examples.py)."""
import numpy as np
import pytest

from spacerobot.study.case import build, initial_velocity, run_case
from spacerobot.study.config import parse
from spacerobot.study.schema import ConfigError


def test_the_paper_case_started_on_its_plan():
    case = parse({"initial": {"on_plan": True}, "planner": {"mode": "exact"}, "sim": {"T": 0.5}}).cases[0]
    robot, _, planner, _ = build(case)
    q0 = np.array(case.initial.q)
    qd0 = np.array(initial_velocity(case, robot, planner))
    # the joints at the plan's rate B xi, the base at its reaction: zero momentum
    np.testing.assert_array_equal(qd0[3:], planner.rate(q0[3:]))
    assert np.abs(robot.momentum(q0, qd0)).max() < 1e-12
    assert np.abs(qd0[:3]).max() > 1e-6  # the base does react
    res = run_case(case).result
    assert np.array_equal(res.qd[0], qd0)
    # no start-up transient: the tracking error stays at the scale the dead zone leaves, far below the rest start's
    # (small dead bands, so that the dead zone's own transient does not hide the start's)
    small = {"deadzone": {"d_plus": 0.01}, "controller": {"delta_hat0": 0.0105}, "planner": {"mode": "exact"}, "sim": {"T": 0.5}}
    on = run_case(parse({**small, "initial": {"on_plan": True}}).cases[0]).result
    rest = run_case(parse(small).cases[0]).result
    e_on, e_rest = np.abs(on.q[:, 3:] - on.q_md).max(), np.abs(rest.q[:, 3:] - rest.q_md).max()
    assert e_on < 0.1 * e_rest, (e_on, e_rest)


def test_on_plan_needs_a_zero_qd_and_an_rns_planner():
    with pytest.raises(ConfigError, match=r"^initial\.on_plan: qd\(0\) is then the plan's, so initial\.qd must be zero"):
        parse({"initial": {"on_plan": True, "qd": [0, 0, 0.01, 0, 0, 0]}})
    with pytest.raises(ConfigError, match=r"^initial\.on_plan: starts on an RNS plan; the capture planner starts at rest"):
        parse({"initial": {"on_plan": True}, "planner": {"mode": "capture"}})
    with pytest.raises(ConfigError, match=r"^initial\.on_plan: expected true or false, got 1$"):
        parse({"initial": {"on_plan": 1}})
