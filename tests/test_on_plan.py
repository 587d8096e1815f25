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
    res = run_case(case).result  # compiled: the compiled planner's rate, equal to B xi to rounding
    assert np.array_equal(res.qd[0], initial_velocity(case, robot, planner, compiled=True))
    np.testing.assert_allclose(res.qd[0], qd0, rtol=0, atol=1e-15 * np.abs(qd0).max())
    assert np.array_equal(res.qd[0][3:], res.qd_md[0])  # zero tracking error at t = 0, exactly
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


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_the_spatial_run_starts_exactly_on_the_plan_its_loop_follows(tmp_path, engine):
    """examples/spatial_rns.toml on the plan: in either loop e(0) = edot(0) = 0 exactly, so sigma(0) = 0 and the ADC's
    switching term -sgn(sigma) dhat is 0 at the first step (the loops' planners agree only to rounding: started on the
    other loop's rate, sgn takes the rounding's sign and kicks the joints by dhat for one step)."""
    from pathlib import Path

    from spacerobot.study.config import load

    root = Path(__file__).resolve().parents[1] / "examples"
    text = (root / "spatial_rns.toml").read_text().replace('urdf = "seven_dof_satellite.urdf"',
                                                          f'urdf = "{root / "seven_dof_satellite.urdf"}"')
    cfg = tmp_path / "rns.toml"
    cfg.write_text(text.replace("T = 66.0", f'T = 0.05\nengine = "{engine}"'))
    case = load(cfg).cases[0]
    assert case.initial.on_plan and case.controller.adc
    res = run_case(case).result
    n = res.q_md.shape[1]
    assert np.array_equal(res.qd[0][-n:], res.qd_md[0]) and np.array_equal(res.q[0][-n:], res.q_md[0])
    assert np.all(res.parts[0, 1] == 0.0)  # u2 = -sgn(sigma) dhat
