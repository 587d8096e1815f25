"""The planned end-effector speed's range accumulated by the compiled loop as it runs.

``simulate_compiled(..., ee_speed_range=True)`` has the loop update the range at each kept row
(engine_chain.h ``ee_range_row``), reusing the cos/sin of the plan's joints (``plan_reference``'s
``sc_p``; the speed does not depend on the base pose, so D_b, D_bm and J are taken at th0 = 0 by the
hoisted kernels), instead of the summary's second pass over the rows (``sr_planned_ee_speed``).  Here it is held, bit for bit, against that pass and against min
and max of the speed array, on the runs the summary takes it from: every chain length (1 to 6), the capture
planner, measurement noise with a model error, saturation, a run that diverges, a workspace reused
for another run; and it is absent where it would not be the rows' range (a run cut at a joint
limit, spatial, not asked for, a result whose rows were replaced).
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from spacerobot.model.robot import Robot
from spacerobot.sim.engine import Workspace, simulate_compiled
from spacerobot.study import metrics
from spacerobot.study.case import build, initial_velocity, run_case
from spacerobot.study.config import parse
from test_summary_c import CASES, example

NOISY = lambda: parse({"sim": {"T": 8.0}, "sensor": {"q_noise_std": [1e-4] * 3, "qd_noise_std": [1e-4] * 3, "seed": 3},
                       "model": {"masses": [1500.0, 33.0, 24.0, 20.0]}}).cases[0]  # noqa: E731
SIX = lambda: parse({"robot": {"lengths": [0.5] + [0.4] * 6, "masses": [200.0] + [5.0] * 6,  # noqa: E731
                               "inertias": [90.0] + [0.2] * 6},
                     "deadzone": {"d_plus": [3.0] * 6}, "planner": {"mode": "paper", "xi": [0.01] * 6},
                     "controller": {"delta_hat0": [3.5] * 6, "beta": 5.0},
                     "initial": {"q": [0.0, 0.0, 0.1] + [0.3] * 6}, "sim": {"T": 3.0}}).cases[0]
RUNS = {**{k: CASES[k] for k in ("paper adc on", "paper exact", "saturated", "n = 1 (pairwise sums)", "n = 2",
                                 "n = 4", "n = 5", "capture")},
        "n = 6": SIX, "noise and model error": NOISY}


def run(case, **kw):
    """The compiled run of ``case`` with the loop's range, and its plant."""
    robot, dz, planner, law = build(case)
    qd0 = initial_velocity(case, robot, planner, compiled=True)
    extra = dict(actuator=case.actuator, noise=case.sensor.draw(case.sim.n_steps + 1) if case.sensor.active else None)
    return robot, simulate_compiled(robot, dz, planner, law, case.initial.q, qd0, case.sim.h, case.sim.n_steps,
                                    ee_speed_range=True, **extra, **kw)


def rows_range(robot, res):
    """The second pass over the recorded rows, and min and max of the speed array."""
    speed = metrics.planned_ee_speed(robot, res)
    return metrics.planned_ee_speed_range(robot, res), (float(speed.min()), float(speed.max()))


@pytest.mark.parametrize("name", sorted(RUNS))
def test_loop_range_is_the_rows_range_bit_for_bit(name):
    robot, res = run(RUNS[name]())
    assert res.status == "ok"
    rng, minmax = rows_range(robot, res)
    assert res.ee_speed_range == rng == minmax
    if robot.n_joints == 1:  # one joint has no reaction null space: the RNS plan stands still
        assert res.ee_speed_range == (0.0, 0.0)
    else:
        assert 0 <= res.ee_speed_range[0] < res.ee_speed_range[1]  # the speed varies along the plan


def test_summary_takes_the_loop_range():
    """run_case asks the loop for the range; the summary holds it, x 1e3, equal to the NumPy path's."""
    case = CASES["paper adc on"]()
    r = run_case(case, warn=False)
    assert r.result.ee_speed_range is not None
    lo, hi = r.result.ee_speed_range
    assert r.summary["ee_speed_min_max_mm_s"] == [lo * 1e3, hi * 1e3]
    ref = metrics.summarize(r.robot, r.result, case.metrics.settle_after, compiled=False)
    assert ref["ee_speed_min_max_mm_s"] == r.summary["ee_speed_min_max_mm_s"]


def test_diverged_run_ranges_over_the_kept_rows_only():
    """A run stopped by the rate limit: the range is over its kept rows (the bad row is not one of them)."""
    robot, res = run(CASES["saturated"](), rate_limit=0.02)  # its rates grow past 0.02 rad/s after a few s
    assert res.status == "diverged" and 100 < res.t.size < 2000
    rng, minmax = rows_range(robot, res)
    assert res.ee_speed_range == rng == minmax


def test_reused_workspace_gives_each_run_its_own_range():
    """The wrapper starts the range afresh: a short run after a long one on the same workspace ranges over its own rows."""
    long_case, short_case = CASES["paper adc on"](), parse({"sim": {"T": 0.5}}).cases[0]
    ws = Workspace(long_case.sim.n_steps, 3)
    (robot, a), (_, b) = run(long_case, workspace=ws), run(short_case, workspace=ws)
    assert b.ee_speed_range == rows_range(robot, b)[0]
    assert b.ee_speed_range[0] > a.ee_speed_range[0]  # the long run's minimum is not carried over


def test_not_computed_at_a_joint_limit_spatial_or_unasked():
    case = CASES["paper adc on"]()
    robot, dz, planner, law = build(case)
    q0, h, n = case.initial.q, case.sim.h, case.sim.n_steps
    qd0 = initial_velocity(case, robot, planner, compiled=True)
    assert simulate_compiled(robot, dz, planner, law, q0, qd0, h, n).ee_speed_range is None
    # joint 1 runs from 0.8 rad down towards 0.44: a lower limit at 0.7 ends the rows mid-run
    tight = Robot(replace(robot.params, joint_lower=(0.7, -math.inf, -math.inf)))
    res = simulate_compiled(tight, dz, planner, law, q0, qd0, h, n, ee_speed_range=True)
    assert res.status == "limit" and 100 < res.t.size < n
    assert res.ee_speed_range is None
    s = metrics.summarize(tight, res, case.metrics.settle_after)
    ref = metrics.summarize(tight, res, case.metrics.settle_after, compiled=False)
    assert s["ee_speed_min_max_mm_s"] == ref["ee_speed_min_max_mm_s"]
    sp = example("spatial_rns", "adc_on", sim={"T": 0.2})
    r = run_case(sp, warn=False)
    assert r.result.ee_speed_range is None


def test_the_loop_range_needs_rows_the_loop_kept():
    """No row recorded (the initial state already bad): NaN in the workspace, None in the result."""
    case = CASES["paper adc on"]()
    robot, dz, planner, law = build(case)
    ws = Workspace(10, 3)
    res = simulate_compiled(robot, dz, planner, law, case.initial.q, [0.0, 0.0, 0.0, 0.0, 0.0, np.nan], 0.01, 10,
                            workspace=ws, ee_speed_range=True)
    assert res.t.size == 0 and res.ee_speed_range is None
    assert np.isnan(ws.ee_speed_range).all()


def test_replaced_rows_drop_the_loop_range():
    """A result with other plan rows (dataclasses.replace) has no loop range; other channels replaced keep it."""
    case = CASES["paper adc on"]()
    robot, res = run(case)
    assert res.loop_ee_speed_range() == res.ee_speed_range
    assert replace(res, u=res.u * 2).loop_ee_speed_range() == res.ee_speed_range
    for key in ("q", "q_md", "qd_md"):
        other = replace(res, **{key: getattr(res, key) * 1.001})
        assert other.loop_ee_speed_range() is None, key
        s = metrics.summarize(robot, other, case.metrics.settle_after)
        ref = metrics.summarize(robot, other, case.metrics.settle_after, compiled=False)
        assert s["ee_speed_min_max_mm_s"] == ref["ee_speed_min_max_mm_s"]
        if key == "q":  # the base pose (all q reads) does not enter the speed: the same numbers bit for bit
            assert s["ee_speed_min_max_mm_s"] == [v * 1e3 for v in res.ee_speed_range]
        else:  # the plan does
            assert s["ee_speed_min_max_mm_s"] != [v * 1e3 for v in res.ee_speed_range], key
