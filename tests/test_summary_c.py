"""The summary's reductions in C (spacerobot/study/_summary.pyx) against its NumPy expressions.

``summarize`` takes its maxima, trapezoid integrals, held-sample sums and
sign-change counts in one C pass when the run is planar and finite, and
falls back to the NumPy expressions otherwise.  The two give the same
numbers bit for bit: sums down the rows are sequential for n >= 2 and
pairwise (NumPy's own pairwise summation) for n = 1.  The whole suite also
cross-checks every summary it takes (``SPACEROBOT_CHECK_SUMMARY``, set in
conftest.py).
"""
import json
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from spacerobot.study import metrics
from spacerobot.study.case import run_case
from spacerobot.study.config import parse

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def example(stem, case, **sections):
    data = tomllib.loads((EXAMPLES / f"{stem}.toml").read_text())
    for sec, values in sections.items():
        data.setdefault(sec, {}).update(values)
    return next(c for c in parse(data, stem, str(EXAMPLES)).cases if c.name == case)


ONE_LINK = {"robot": {"lengths": [0.5, 0.8], "masses": [100.0, 10.0], "inertias": [50.0, 1.0]},
            "deadzone": {"d_plus": [5.0]}, "planner": {"xi": [0.02]},
            "controller": {"delta_hat0": [6.0], "beta": 5.0}, "initial": {"q": [0.0, 0.0, 0.0, 0.3]}}

CASES = {
    "paper adc on": lambda: parse({"sim": {"T": 24.0}}).cases[0],
    "paper adc off": lambda: example("paper", "adc_off", sim={"T": 24.0}),
    "paper exact": lambda: example("paper", "exact_adc_on", sim={"T": 24.0}),
    "saturated": lambda: parse({"sim": {"T": 22.0}, "actuator": {"u_max": [40.0, 40.0, 14.0]}}).cases[0],
    "window empty (T < settle_after)": lambda: parse({"sim": {"T": 5.0}}).cases[0],
    "settle_after 0": lambda: parse({"sim": {"T": 3.0}, "metrics": {"settle_after": 0.0}}).cases[0],
    "n = 1 (pairwise sums)": lambda: parse({**ONE_LINK, "sim": {"T": 25.0}}).cases[0],
    "n = 2": lambda: example("two_link", "adc_on", sim={"T": 22.0}),
    "n = 4": lambda: example("four_link", "exact_adc_on", sim={"T": 21.0}),
    "n = 5": lambda: example("five_link", "adc_off", sim={"T": 21.0}),
    "capture": lambda: example("capture", "adc_on", sim={"T": 31.0}),
    "reference loop": lambda: parse({"sim": {"T": 0.6, "engine": "python"}, "metrics": {"settle_after": 0.25}}).cases[0],
}


def both(run, case):
    fast = metrics.summarize(run.robot, run.result, case.metrics.settle_after, u_max=case.actuator.u_max, compiled=True)
    ref = metrics.summarize(run.robot, run.result, case.metrics.settle_after, u_max=case.actuator.u_max, compiled=False)
    return fast, ref


@pytest.mark.parametrize("name", sorted(CASES))
def test_compiled_summary_is_numpys_bit_for_bit(name):
    case = CASES[name]()
    run = run_case(case, warn=False)
    fast, ref = both(run, case)
    assert json.dumps(fast) == json.dumps(ref)  # every key, every float repr
    assert fast["status"] == "ok"


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_compiled_summary_on_chattering_commands(n):
    """Random commands (sign changes, variation, energy on every step) on rows of an n-link run; m not a multiple of 8."""
    six = {"robot": {"lengths": [0.5] + [0.4] * n, "masses": [200.0] + [5.0] * n, "inertias": [90.0] + [0.2] * n},
           "deadzone": {"d_plus": [3.0] * n}, "planner": {"mode": "paper", "xi": [0.01] * n},
           "controller": {"delta_hat0": [3.5] * n, "beta": 5.0}, "initial": {"q": [0.0, 0.0, 0.1] + [0.3] * n},
           "sim": {"T": 2.37}, "metrics": {"settle_after": 0.41}}
    case = parse(six).cases[0]
    run = run_case(case, warn=False)
    rng = np.random.default_rng(n)
    m = run.result.t.size
    res = replace(run.result, u=rng.normal(size=(m, n)), tau=rng.normal(size=(m, n)) * 3,
                  q_md=run.result.q_md + rng.normal(scale=1e-3, size=(m, n)))
    fast = metrics.summarize(run.robot, res, 0.41, u_max=[1.5] * n, compiled=True)
    ref = metrics.summarize(run.robot, res, 0.41, u_max=[1.5] * n, compiled=False)
    assert json.dumps(fast) == json.dumps(ref)
    assert all(v > 10 for v in fast["u_sign_changes_per_s"])  # the counts are exercised
    assert 0 < fast["saturation_fraction"][0] < 1


def test_the_tracking_error_window_is_metrics_settle_after_only():
    """No fixed 20 s window: the error after settling is taken from metrics.settle_after (here 21.505 s,
    between samples), by both paths and for a spatial robot, and a run ending before it notes only the
    window keys."""
    case = parse({"sim": {"T": 24.0}, "metrics": {"settle_after": 21.505}}).cases[0]
    run = run_case(case, warn=False)
    res = run.result
    after = np.abs(res.q[:, 3:] - res.q_md)[res.t >= 21.505].max(axis=0).tolist()
    for s in both(run, case):
        assert "max_abs_joint_error_after_20s" not in s and "notes" not in s
        assert s["max_abs_joint_error_after_settle"] == after
    short = parse({"sim": {"T": 5.0}}).cases[0]
    for s in both(run_case(short, warn=False), short):
        assert "max_abs_joint_error_after_20s" not in s and set(s["notes"]) == {*metrics.WINDOW_KEYS, *metrics.CHATTER_KEYS}
    spatial = run_case(example("spatial_rns", "adc_on", sim={"T": 21.0}), warn=False).summary
    assert spatial["status"] == "ok" and spatial["settle_after_s"] == 20.0
    assert "max_abs_joint_error_after_20s" not in {*spatial, *spatial.get("notes", {})}
    assert len(spatial["max_abs_joint_error_after_settle"]) == 7


def test_nonfinite_rows_go_the_numpy_way():
    """A NaN in the rows: the C pass declines (None), the default path gives NumPy's record, compiled=True refuses."""
    case = parse({"sim": {"T": 1.0}, "metrics": {"settle_after": 0.5}}).cases[0]
    run = run_case(case, warn=False)
    u = run.result.u.copy()
    u[40, 1] = np.nan
    res = replace(run.result, u=u)
    assert metrics._compiled_reductions(run.robot, res, 0.5, None) is None
    auto = metrics.summarize(run.robot, res, 0.5)
    ref = metrics.summarize(run.robot, res, 0.5, compiled=False)
    auto.pop("sim_wall_s"), ref.pop("sim_wall_s")
    assert auto == ref and auto["peak_abs_u"][1] is None  # NumPy's max is NaN, reported as missing
    with pytest.raises(ValueError, match="compiled reductions do not cover"):
        metrics.summarize(run.robot, res, 0.5, compiled=True)


def test_cross_check_names_the_key():
    """The suite's cross-check fails on a difference above 1e-12 and names the key."""
    a = {"status": "ok", "iae_rad_s": [1.0, 2.0], "sim_wall_s": 1.0}
    metrics._check_agree(a, {**a, "iae_rad_s": [1.0, 2.0 * (1 + 1e-13)], "sim_wall_s": 9.0})
    with pytest.raises(AssertionError, match="iae_rad_s"):
        metrics._check_agree(a, {**a, "iae_rad_s": [1.0, 2.0 * (1 + 1e-10)]})


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_planned_ee_speed_range_is_the_arrays_min_and_max_bit_for_bit(n):
    """The summary's end-effector speed range in one C pass equals min and max of the speed array.

    The rows are random (base pose, planned joints and rates), so the extremes fall anywhere; the speed
    itself is checked against an independent NumPy evaluation of |J (Xd_b, qd_md)| at zero momentum.
    """
    from spacerobot.model.params import RobotParams
    from spacerobot.model.robot import Robot
    from spacerobot.sim import _engine

    robot = Robot(RobotParams(lengths=[0.5] + [0.4] * n, masses=[200.0] + [5.0 + j for j in range(n)],
                              inertias=[90.0] + [0.2] * n))
    rng = np.random.default_rng(10 + n)
    m = 1001
    q = rng.normal(size=(m, 3 + n))
    q_md, qd_md = rng.normal(size=(m, n)), rng.normal(scale=0.05, size=(m, n))
    speed = _engine.planned_ee_speed(n, robot.p, q, q_md, qd_md)
    lo, hi = _engine.planned_ee_speed_range(n, robot.p, q, q_md, qd_md)
    assert (lo, hi) == (float(speed.min()), float(speed.max()))
    assert (lo * 1e3, hi * 1e3) == (float((speed * 1e3).min()), float((speed * 1e3).max()))
    rows = {int(speed.argmin()), int(speed.argmax()), *range(0, m, 97)}  # the extremes and rows between
    for k in sorted(rows):  # the physical speed, from D and J at the row's own base pose (th0 anywhere)
        qk = np.r_[q[k, :3], q_md[k]]
        D = robot.mass_matrix(qk)
        vb = -np.linalg.solve(D[:3, :3], D[:3, 3:] @ qd_md[k])
        r, J = np.empty(2), np.empty(2 * (3 + n))
        robot.kernels.end_effector(qk, robot.p, r, J)
        assert np.linalg.norm(J.reshape(2, -1) @ np.r_[vb, qd_md[k]]) == pytest.approx(speed[k], rel=1e-12)
    bad = qd_md.copy()
    bad[m // 2, 0] = np.nan
    assert all(np.isnan(v) for v in _engine.planned_ee_speed_range(n, robot.p, q, q_md, bad))
    for value in (np.nan, np.inf):  # a bad base angle makes its row NaN too, though |v| does not depend on th0
        bad_q = q.copy()
        bad_q[m // 3, 2] = value
        assert all(np.isnan(v) for v in _engine.planned_ee_speed_range(n, robot.p, bad_q, q_md, qd_md))
        assert np.isnan(_engine.planned_ee_speed(n, robot.p, bad_q, q_md, qd_md)[m // 3])
    assert all(np.isnan(v) for v in _engine.planned_ee_speed_range(n, robot.p, q[:0], q_md[:0], qd_md[:0]))


def _chain(n):
    from spacerobot.model.params import RobotParams
    from spacerobot.model.robot import Robot

    return Robot(RobotParams(lengths=[0.5] + [0.3 + 0.05 * j for j in range(n)], masses=[200.0] + [5.0 + j for j in range(n)],
                             inertias=[90.0] + [0.2 + 0.1 * j for j in range(n)]))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_planned_ee_speed_structure_the_c_solve_relies_on(n):
    """engine_chain.h ee_speed2 leaves out the products by D_b's and J_b's structural zeros and ones.

    At th0 = 0 (base_rows, end_effector as the hook calls them, any joint angles): D_b = [[m, 0, a], [0, m, b],
    [a, b, I]] with m the total mass, and J_b = [[1, 0, *], [0, 1, *]]; exactly, not to a tolerance.
    """
    robot = _chain(n)
    rng = np.random.default_rng(40 + n)
    for _ in range(20):
        q = np.r_[0.0, 0.0, 0.0, rng.uniform(-12.0, 12.0, size=n)]
        Dr, r, J = np.empty(3 * (3 + n)), np.empty(2), np.empty(2 * (3 + n))
        robot.kernels.base_rows_hoisted(q, robot.p, Dr)
        robot.kernels.end_effector_hoisted(q, robot.p, r, J)
        Db, Jb = Dr.reshape(3, -1)[:, :3], J.reshape(2, -1)[:, :3]
        assert Db[0, 0] == Db[1, 1] == sum(robot.params.masses) and Db[0, 1] == Db[1, 0] == 0.0
        assert Db[2, 0] == Db[0, 2] and Db[2, 1] == Db[1, 2]
        assert (Jb[:, :2] == np.eye(2)).all()


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_ee_speed_rows_kernel_is_base_rows_and_end_effector_bit_for_bit(n):
    """The kernel ee_speed2 calls (derive: one body, each output CSE'd on its own) gives base_rows' [D_b D_bm] and
    end_effector's J at th0 = 0 exactly, libm (_sc) and hoisted (_k) variants alike, at any joint angles."""
    robot = _chain(n)
    rng = np.random.default_rng(80 + n)
    nq = 3 + n
    for _ in range(50):
        q = np.r_[rng.normal(size=2), 0.0, rng.uniform(-40.0, 40.0, size=n)]
        for suffix in ("", "_hoisted"):
            Dr, J, ref_Dr, r, ref_J = np.empty(3 * nq), np.empty(2 * nq), np.empty(3 * nq), np.empty(2), np.empty(2 * nq)
            getattr(robot.kernels, "ee_speed_rows" + suffix)(q, robot.p, Dr, J)
            getattr(robot.kernels, "base_rows" + suffix)(q, robot.p, ref_Dr)
            getattr(robot.kernels, "end_effector" + suffix)(q, robot.p, r, ref_J)
            assert Dr.tolist() == ref_Dr.tolist() and J.tolist() == ref_J.tolist()


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_planned_ee_speed_at_large_angles_and_rates_is_numpys(n):
    """The C row speed (the loop's hook and the post pass share it) against NumPy's |J (Xd_b, qd_md)| to 1e-12.

    Joint angles over several turns, base poses anywhere, rates from 1e-6 to 1e3 rad/s; D_b is solved by
    np.linalg.solve from the full mass matrix at the row's own base pose (th0 included), J from end_effector.
    """
    from spacerobot.sim import _engine

    robot = _chain(n)
    rng = np.random.default_rng(60 + n)
    m = 400
    q = np.c_[rng.normal(scale=5.0, size=(m, 2)), rng.uniform(-30.0, 30.0, size=(m, 1 + n))]
    q_md = rng.uniform(-30.0, 30.0, size=(m, n))
    qd_md = rng.normal(size=(m, n)) * 10.0 ** rng.uniform(-6.0, 3.0, size=(m, 1))
    speed = _engine.planned_ee_speed(n, robot.p, q, q_md, qd_md)
    for k in range(m):
        qk = np.r_[q[k, :3], q_md[k]]
        D = robot.mass_matrix(qk)
        vb = -np.linalg.solve(D[:3, :3], D[:3, 3:] @ qd_md[k])
        r, J = np.empty(2), np.empty(2 * (3 + n))
        robot.kernels.end_effector(qk, robot.p, r, J)
        assert np.linalg.norm(J.reshape(2, -1) @ np.r_[vb, qd_md[k]]) == pytest.approx(speed[k], rel=1e-12, abs=0.0)


# Finite planned rates near the overflow limit whose row overflows in the base solve (x0 or x1 infinite): the
# generic 3 x 3 Cholesky's products by D_b's zeros (0 * x1, 0 * x0) made such a row NaN, and it stays NaN (not inf).
OVERFLOWING_ROWS = [(2, [-3.3840730046863294, 0.7897475581442777], [-9.181319975388448e+307, -1.2685713845494772e+308]),
                    (2, [-2.8507285349430322, -0.6625713160396174], [4.523790894714833e+307, 6.128725536626468e+307])]


@pytest.mark.parametrize("n, q_md, qd_md", OVERFLOWING_ROWS)
def test_planned_ee_speed_of_an_overflowing_row_is_nan(n, q_md, qd_md):
    from spacerobot.model.params import RobotParams
    from spacerobot.model.robot import Robot
    from spacerobot.sim import _engine

    robot = Robot(RobotParams(lengths=[0.5] + [0.4] * n, masses=[200.0] + [5.0 + j for j in range(n)],
                              inertias=[90.0] + [0.2] * n))
    fine = np.array([qd_md]) * 1e-300  # the same row at ordinary rates: a finite speed
    q, q_md = np.zeros((1, 3 + n)), np.array([q_md])
    assert np.isfinite(_engine.planned_ee_speed(n, robot.p, q, q_md, fine)[0])
    assert np.isnan(_engine.planned_ee_speed(n, robot.p, q, q_md, np.array([qd_md]))[0])
    assert all(np.isnan(v) for v in _engine.planned_ee_speed_range(n, robot.p, q, q_md, np.array([qd_md])))
