"""Joint limits (docs/theory.md §7): URDF <limit> and axis convention, [robot] joint_* keys, the plan
refused up front (exit 2), a run that leaves them ends with status "limit" (exit 5) in both loops.

Numbers measured on the paper case shortened to T = 10 s (docs/theory.md eqs. (56)-(57)):
with xi = (0.03, 0.02, 0.02) the plant's th2 ends 8.2e-6 rad above the plan's largest th2
(it leads the plan after the start-up transient); with xi negated its th3 ends 6.6e-6 rad
below the plan's smallest th3; the plan's joint rates stay below 0.016 rad/s while the
plant's reach 0.053 rad/s in the first step.  A limit half-way across such a gap lets the
plan through and stops the run.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from spacerobot import RobotParams
from spacerobot.study.schema import ConfigError
from spacerobot.study.config import parse
from spacerobot.study.case import check_plan_limits, run_case
from spacerobot.sim.limits import first_violation
from spacerobot.study.run import main
from spacerobot.model.urdf import load_urdf

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
XI_UP, XI_DOWN = [0.03, 0.02, 0.02], [-0.03, -0.02, -0.02]


def case_of(engine="compiled", xi=XI_UP, **robot):
    return parse({"sim": {"T": 10.0, "engine": engine}, "planner": {"xi": xi}, "robot": robot}).cases[0]


@pytest.fixture(scope="module")
def free_runs():
    """The unlimited runs the limits are placed against, per xi."""
    return {tuple(xi): run_case(case_of(xi=xi)).result for xi in (XI_UP, XI_DOWN)}


# ---------------------------------------------------------------- URDF
def test_negative_z_axis_is_refused_naming_the_joint(tmp_path):
    text = (DATA / "three_link_lumped.urdf").read_text()
    bad = tmp_path / "flip.urdf"
    bad.write_text(text.replace('<origin xyz="0.75 0 0"/><axis xyz="0 0 1"/>', '<origin xyz="0.75 0 0"/><axis xyz="0 0 -1"/>'))
    with pytest.raises(ValueError, match=r"^joint 'j2': axis \(0 0 -1\) is refused"):
        load_urdf(bad, spatial=False)  # the planar model (and so [robot] urdf) refuses it
    from spacerobot.model import SpatialParams

    assert isinstance(load_urdf(bad), SpatialParams)  # by default the chain is read as the spatial one it is


def test_urdf_limits_are_read_and_continuous_joints_have_no_angle_limit():
    p = load_urdf(DATA / "three_link_lumped.urdf")  # j1, j3 revolute with <limit>, j2 continuous without
    assert p.joint_lower == (-3.14, -math.inf, -3.14)
    assert p.joint_upper == (3.14, math.inf, 3.14)
    assert p.joint_velocity == (1.0, math.inf, 1.0)
    assert p.joint_effort == (100.0, math.inf, 100.0)
    four = load_urdf(ROOT / "examples" / "four_link.urdf")
    assert four.joint_effort == (200.0, 150.0, 100.0, 50.0) and four.joint_velocity == (0.5,) * 4


@pytest.mark.parametrize("limit, match", [
    ('<limit lower="1" upper="-1" effort="5" velocity="1"/>', r"<limit lower=1 upper=-1> needs lower < upper"),
    ('<limit lower="-1" upper="1" effort="0" velocity="1"/>', r"<limit effort='0'> must be > 0"),
    ('<limit lower="-1" upper="1" effort="5" velocity="fast"/>', r"<limit velocity='fast'> is not a number"),
])
def test_bad_urdf_limits_name_the_joint(tmp_path, limit, match):
    text = (DATA / "three_link_lumped.urdf").read_text()
    bad = tmp_path / "bad.urdf"
    old = '<limit lower="-3.14" upper="3.14" effort="100" velocity="1"/>'
    bad.write_text(text.replace(old, limit, 1))
    with pytest.raises(ValueError, match=r"^joint 'j1': " + match):
        load_urdf(bad)


def test_effort_is_the_actuator_bound_unless_u_max_is_set(tmp_path):
    (tmp_path / "arm.urdf").write_text((ROOT / "examples" / "four_link.urdf").read_text())
    base = {"robot": {"urdf": "arm.urdf"}, "deadzone": {"d_plus": 10.0}, "planner": {"xi": 0.01},
            "controller": {"beta": 5.0, "delta_hat0": 11.0}, "initial": {"q": [0, 0, 0, 0.4, 0.6, 0.5, 0.4]}}
    case = parse(base, base_dir=str(tmp_path)).cases[0]
    assert case.actuator.u_max == (200.0, 150.0, 100.0, 50.0)
    case = parse({**base, "actuator": {"u_max": 500.0}}, base_dir=str(tmp_path)).cases[0]
    assert case.actuator.u_max == (500.0,) * 4
    # a TOML chain: the same through [robot] joint_effort
    assert parse({"robot": {"joint_effort": [60.0, 70.0, 80.0]}}).cases[0].actuator.u_max == (60.0, 70.0, 80.0)
    assert parse({}).cases[0].actuator.u_max == (math.inf,) * 3


def test_config_keys_beside_a_urdf_replace_its_limits(tmp_path):
    (tmp_path / "arm.urdf").write_text((DATA / "three_link_lumped.urdf").read_text())
    case = parse({"robot": {"urdf": "arm.urdf", "joint_upper": 3.0}, "initial": {"q": [0, 0, 0, 0.1, 0.1, 0.1]}},
                 base_dir=str(tmp_path)).cases[0]
    assert case.robot.joint_upper == (3.0, 3.0, 3.0)
    assert case.robot.joint_lower == (-3.14, -math.inf, -3.14)


@pytest.mark.parametrize("robot, initial, match", [
    ({"joint_lower": [0.0, 2.0, -3.0], "joint_upper": [1.0, 1.0, 0.0]}, {}, r"^robot\.joint_lower: joint 2 needs joint_lower < joint_upper"),
    ({"joint_velocity": [1.0, 0.0, 1.0]}, {}, r"^robot\.joint_velocity\[1\]: must be > 0"),
    ({"joint_upper": [0.5, 3.0, 3.0]}, {}, r"^initial\.q: joint 1 \(th1\) reaches 0\.8 rad at t = 0 s, above its upper limit 0\.5 rad"),
    ({"joint_velocity": 0.1}, {"qd": [0, 0, 0, 0, 0.2, 0]}, r"^initial\.qd: joint 2 \(dth2\) moves at 0\.2 rad/s"),
])
def test_bad_limit_keys_name_the_key(robot, initial, match):
    with pytest.raises(ConfigError, match=match):
        parse({"robot": robot, "initial": initial})


# ---------------------------------------------------------------- the plan, up front
def test_a_plan_that_leaves_the_limits_is_refused_naming_joint_and_time(free_runs):
    plan = free_runs[tuple(XI_UP)]
    cap = 0.5 * (plan.q_md[0, 1] + plan.q_md[-1, 1])  # th2 rises monotonically through it
    k = int(np.flatnonzero(plan.q_md[:, 1] > cap)[0])
    with pytest.raises(ConfigError, match=rf"^robot\.joint_upper: the plan: joint 2 \(th2\) reaches [0-9.]+ rad at t = {k * 0.01:.6g} s, above its upper limit"):
        check_plan_limits(case_of(joint_upper=[3.0, cap, 3.0]))
    with pytest.raises(ConfigError, match=r"^robot\.joint_velocity: the plan: joint 3 \(dth3\) moves at"):
        check_plan_limits(case_of(joint_velocity=[1.0, 1.0, 0.01]))
    check_plan_limits(case_of(joint_upper=[3.0, plan.q_md[:, 1].max() + 1e-9, 3.0]))  # on the plan's edge: accepted


def test_cli_refuses_the_plan_with_exit_2_and_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sim]\nT = 10.0\n[robot]\njoint_upper = [3.0, 1.75, 3.0]\n")
    code = main([str(cfg), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "robot.joint_upper: the plan: joint 2 (th2) reaches" in err and "t = " in err
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- the run, both loops
def limited_cases(free_runs):
    """(engine-independent) limit sets that the plan respects and the plant leaves, with the expected violation."""
    up, down = free_runs[tuple(XI_UP)], free_runs[tuple(XI_DOWN)]
    cap = 0.5 * (up.q_md[:, 1].max() + up.q[:, 4].max())
    floor = 0.5 * (down.q_md[:, 2].min() + down.q[:, 5].min())
    return {
        "upper": (XI_UP, {"joint_upper": [3.0, cap, 3.0]}, (2, "upper", int(np.flatnonzero(up.q[:, 4] > cap)[0]))),
        "lower": (XI_DOWN, {"joint_lower": [-3.0, -3.0, floor]}, (3, "lower", int(np.flatnonzero(down.q[:, 5] < floor)[0]))),
        "velocity": (XI_UP, {"joint_velocity": [1.0, 0.02, 1.0]},
                     (2, "velocity", int(np.flatnonzero(np.abs(up.qd[:, 4]) > 0.02)[0]))),
    }


@pytest.mark.parametrize("kind", ["upper", "lower", "velocity"])
def test_both_loops_end_a_run_at_the_same_limit_sample(free_runs, kind):
    xi, robot, (joint, side, row) = limited_cases(free_runs)[kind]
    ends = {}
    for engine in ("compiled", "python"):
        case = case_of(engine, xi, **robot)
        check_plan_limits(case)  # the plan stays inside
        run = run_case(case)
        res, s = run.result, run.summary
        assert res.status == "limit" and s["status"] == "limit"
        assert (s["limit_values"]["joint"], s["limit_values"]["kind"]) == (joint, side)
        assert res.t.size == row + 1 and s["limit_at_s"] == pytest.approx(row * 0.01)
        assert f"joint {joint} " in s["status_message"] and f"t = {row * 0.01:.6g} s" in s["status_message"]
        ends[engine] = res
    a, b = ends["compiled"], ends["python"]
    assert a.limit_values["joint"] == b.limit_values["joint"] and a.limit_values["kind"] == b.limit_values["kind"]
    assert a.limit_at == b.limit_at
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)


def test_within_limits_the_run_is_untouched(free_runs):
    """Loose limits change nothing: same rows, bit for bit, status ok."""
    free = free_runs[tuple(XI_UP)]
    res = run_case(case_of(joint_lower=-3.0, joint_upper=3.0, joint_velocity=1.0)).result
    assert res.status == "ok"
    assert res.q.tobytes() == free.q.tobytes()


def test_first_violation_against_brute_force():
    rng = np.random.default_rng(3)
    p = RobotParams(joint_lower=(-1.0, -0.5, -2.0), joint_upper=(1.0, 0.5, 2.0), joint_velocity=(0.3, 0.2, 0.1))
    for _ in range(200):
        q = rng.uniform(-1.1, 1.1, (20, 3)) * np.array([1.0, 0.5, 2.0])
        qd = rng.uniform(-0.105, 0.105, (20, 3)) * np.array([3.0, 2.0, 1.0])
        v = first_violation(q, qd, p)
        want = None
        for k in range(20):
            for j in range(3):
                if q[k, j] < p.joint_lower[j]:
                    want = (k, j + 1, "lower")
                elif q[k, j] > p.joint_upper[j]:
                    want = (k, j + 1, "upper")
                elif abs(qd[k, j]) > p.joint_velocity[j]:
                    want = (k, j + 1, "velocity")
                if want:
                    break
            if want:
                break
        assert (None if v is None else (v.row, v.joint, v.kind)) == want


def test_cli_limit_status_exit_5_with_results(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sim]\nT = 2.0\n[robot]\njoint_velocity = [1.0, 0.02, 1.0]\n"
                   "[cases.free]\n[cases.limited.robot]\njoint_velocity = [1.0, 0.02, 1.0]\n"
                   "[cases.free.robot]\njoint_velocity = 1.0\n")
    code = main([str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 5, err
    assert "case limited left a joint limit: joint 2 (dth2) moves at" in err and "t = 0.01 s" in err
    s = json.loads((tmp_path / "out" / "summary.json").read_text())["cases"]
    assert s["free"]["status"] == "ok" and s["limited"]["status"] == "limit"
    assert s["limited"]["limit_values"]["t_s"] == 0.01
    rows = (tmp_path / "out" / "timeseries_limited.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 2  # header, t = 0 and the sample outside the limit


def test_sweep_counts_limit_cases_and_exits_5(tmp_path, capsys):
    """A sweep whose cases leave a joint limit: rows with status limit, counted in sweep.json, exit 5."""
    from spacerobot.sweep.cli import main as sweep_main

    sw = tmp_path / "s.toml"
    sw.write_text("[sim]\nT = 1.0\n[sweep.grid]\n\"robot.joint_velocity\" = [[1.0, 1.0, 1.0], [1.0, 0.02, 1.0]]\n")
    assert sweep_main([str(sw), "--out", str(tmp_path / "out"), "--quiet"]) == 5
    info = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert info["statuses"] == {"limit": 1, "ok": 1}
    rows = (tmp_path / "out" / "results.csv").read_text()
    assert ",limit," in rows and ",ok," in rows


def test_sweep_refuses_a_case_whose_plan_leaves_the_limits(tmp_path, capsys):
    from spacerobot.sweep.cli import main as sweep_main

    sw = tmp_path / "s.toml"
    sw.write_text("[sim]\nT = 10.0\n[sweep.grid]\n\"robot.joint_upper\" = [[3.0, 3.0, 3.0], [3.0, 1.75, 3.0]]\n")
    assert sweep_main([str(sw), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "case 2 (id " in err and "robot.joint_upper: the plan: joint 2 (th2) reaches" in err
    assert not (tmp_path / "out").exists()


def test_plan_checks_are_remembered_per_distinct_plan():
    from spacerobot.study import case as experiment

    experiment._PLAN_CHECKS.clear()
    lim = {"joint_upper": [3.0, 1.75, 3.0]}
    slow = {"sim": {"T": 10.0}, "planner": {"xi": [0.003, 0.002, 0.002]}, "robot": lim}  # th2 stays below 1.75
    check_plan_limits(parse(slow).cases[0])
    check_plan_limits(parse({**slow, "controller": {"epsilon": 5.0}}).cases[0])  # another law, the same plan
    assert len(experiment._PLAN_CHECKS) == 1
    with pytest.raises(ConfigError, match=r"^robot\.joint_upper: the plan: joint 2"):  # a faster plan crosses 1.75
        check_plan_limits(parse({**slow, "planner": {"xi": [0.03, 0.02, 0.02]}}).cases[0])
    assert len(experiment._PLAN_CHECKS) == 2
    with pytest.raises(ConfigError):  # remembered, still refused
        check_plan_limits(parse({**slow, "planner": {"xi": [0.03, 0.02, 0.02]}}).cases[0])


@pytest.mark.parametrize("planner, model", [({"mode": "paper"}, None), ({"mode": "exact"}, None),
                                            ({"mode": "capture"}, None),
                                            ({"mode": "exact"}, {"masses": [1300.0, 38.0, 25.0, 24.0]})])
def test_the_plan_checked_up_front_is_the_plan_the_run_follows(planner, model):
    """plan_rows: the compiled plan-only pass equals the run's recorded plan bit for bit, and the Python
    planner's integration to rounding (measured 9e-16 rad, 2e-15 rad/s), on every planner branch."""
    from spacerobot.study.case import build
    from spacerobot.sim.limits import plan_rows

    tables = {"planner": planner, "sim": {"T": 31.0 if planner["mode"] == "capture" else 10.0}}
    if model is not None:  # the planner plans on the model (theory.md §1), not on the plant
        tables["model"] = model
    case = parse(tables).cases[0]
    assert case.model_matches_plant == (model is None)
    _, _, plan, _ = build(case)
    q_md, qd_md = plan_rows(plan, case.initial.q, case.robot, case.sim.h, case.sim.n_steps, compiled=True)
    res = run_case(case).result
    assert res.status == "ok"
    assert q_md.tobytes() == res.q_md.tobytes() and qd_md.tobytes() == res.qd_md.tobytes()
    short = case.sim.n_steps // 10 if planner["mode"] == "capture" else case.sim.n_steps  # the Python capture plan is slow
    p_md, pd_md = plan_rows(plan, case.initial.q, case.robot, case.sim.h, short, compiled=False)
    np.testing.assert_allclose(p_md, q_md[:short + 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pd_md, qd_md[:short + 1], rtol=0, atol=1e-12)
