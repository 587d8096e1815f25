"""Joint limits of a spatial robot (docs/theory.md eqs. (56)-(57)), end to end as for planar robots.

The URDF's ``<limit lower upper velocity effort>`` (a continuous joint has no angle limit) and the
``[robot] joint_lower / joint_upper / joint_velocity / joint_effort`` keys give a SpatialParams its
limits; bad values are one line naming the key (exit 2); the plan and the initial state are checked up
front (exit 2); a run that leaves them ends with status ``limit`` (exit 5) at the same sample in the
compiled and the reference loop, its results still written.

The limits are placed as in tests/test_limits.py: the free run's plant leads or lags its plan by a few
1e-6 rad (and its joint rates jump in the first step of a start from rest), so a bound half-way across
that gap lets the plan through and stops the run.
"""
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from spacerobot.model.robot import Robot
from spacerobot.model.spatial_urdf import load_spatial_urdf
from spacerobot.plan.rns import RNSPlanner
from spacerobot.sim.engine import simulate_compiled
from spacerobot.sim.reference import simulate
from spacerobot.study.config import parse
from spacerobot.study.run import main
from spacerobot.study.schema import ConfigError
from test_spatial_engine_agreement import CHANNELS, XI7, deadzone, nftsm, state

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "examples" / "seven_dof_satellite.urdf"
N = 7
STEPS = 150


def test_urdf_limits_are_read_and_the_continuous_joint_has_no_angle_limit():
    p = load_spatial_urdf(URDF)
    assert p.joint_lower == (-3.05, -2.1, -3.05, -2.6, -3.05, -2.5, -math.inf)
    assert p.joint_upper == (3.05, 2.1, 3.05, 2.6, 3.05, 2.5, math.inf)
    assert p.joint_velocity == (0.2, 0.2, 0.3, 0.3, 0.4, 0.4, 0.5)
    assert p.joint_effort == (60.0, 60.0, 40.0, 40.0, 20.0, 20.0, 10.0)
    assert p.has_motion_limits
    free = replace(p, joint_lower=None, joint_upper=None, joint_velocity=None)
    assert not free.has_motion_limits and free.joint_effort == p.joint_effort


@pytest.mark.parametrize("limit, match", [
    ('<limit lower="1" upper="-1"/>', "joint 'j1': <limit lower=1 upper=-1> needs lower < upper"),
    ('<limit velocity="0"/>', "joint 'j1': <limit velocity='0'> must be > 0"),
    ('<limit lower="abc"/>', "joint 'j1': <limit lower='abc'> is not a number"),
])
def test_bad_urdf_limits_name_the_joint(tmp_path, limit, match):
    text = URDF.read_text()
    start = text.index("<limit", text.index('<joint name="j1"'))
    end = text.index("/>", start) + 2
    path = tmp_path / "bad.urdf"
    path.write_text(text[:start] + limit + text[end:])
    with pytest.raises(ValueError, match=match):
        load_spatial_urdf(path)


# ---------------------------------------------------------------- config
REST = {
    "initial": {"q": [0, 0, 0, 0, 0, 0, 1, 0.3, -0.5, 0.2, 1.0, -0.1, 0.4, 0.0]},
    "planner": {"xi": list(XI7)},
    "deadzone": {"d_plus": 5.0},
    "controller": {"beta": 5.0, "delta_hat0": 6.0},
    "sim": {"T": 1.0},
}


def case_of(**robot):
    return parse({"robot": {"urdf": "seven_dof_satellite.urdf", **robot}, **REST},
                 base_dir=str(ROOT / "examples")).cases[0]


def error(**robot) -> str:
    with pytest.raises(ConfigError) as err:
        case_of(**robot)
    assert "\n" not in str(err.value)
    return str(err.value)


def test_config_takes_the_urdf_limits_and_the_keys_replace_them():
    case = case_of()
    assert case.robot.joint_upper[:2] == (3.05, 2.1) and case.robot.params.joint_velocity[0] == 0.2
    assert case.actuator.u_max == (60.0, 60.0, 40.0, 40.0, 20.0, 20.0, 10.0)  # effort is u_max, eq. (55)
    case = case_of(joint_upper=1.5, joint_velocity=[0.1] * 7)
    assert case.robot.joint_upper == (1.5,) * 7 and case.robot.params.joint_upper == (1.5,) * 7
    assert case.robot.joint_velocity == (0.1,) * 7
    assert case.robot.joint_lower[0] == -3.05  # the URDF's, not set by the config


def test_bad_limit_keys_are_one_line_naming_the_key():
    assert error(joint_upper=[1.0, 2.0]) == (
        "robot.joint_upper: the robot has 7 joints (from robot.masses), so robot.joint_upper needs 7 values, got 2")
    assert error(joint_velocity=[0.1, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1]) == (
        "robot.joint_velocity[1]: must be > 0 (inf: no limit), got 0.0")
    assert error(joint_lower=0.5, joint_upper=0.4) == (
        "robot.joint_lower: joint 1 needs joint_lower < joint_upper, got 0.5 and 0.4")
    assert error(joint_effort=-1.0).startswith("robot.joint_effort[0]: must be > 0")
    assert error(joint_upper=[3.0, 3.0, 0.1, 3.0, 3.0, 3.0, 3.0]).startswith(
        "initial.q: joint 3 (th3) reaches 0.2 rad at t = 0 s, above its upper limit 0.1 rad (robot.joint_upper)")


def test_toml_spatial_robot_takes_the_keys_and_resolved_toml_keeps_them(tmp_path):
    from spacerobot.study.resolved import case_tables

    case = case_of(joint_upper=2.0)
    tables = case_tables(case)
    tables["robot"] = {k: list(v) if isinstance(v, tuple) else v for k, v in tables["robot"].items()}
    assert tables["robot"]["joint_upper"] == [2.0] * 7 and tables["robot"]["joint_velocity"][0] == 0.2
    again = parse({"robot": tables["robot"], **REST}).cases[0]
    assert again.robot.params == case.robot.params
    free = parse({"robot": {k: v for k, v in tables["robot"].items() if not k.startswith("joint_") or
                            k in ("joint_xyz", "joint_rpy", "joint_axes")}, **REST}).cases[0]
    assert not free.robot.has_motion_limits
    assert not any(k in case_tables(free)["robot"] for k in ("joint_lower", "joint_upper", "joint_velocity",
                                                             "joint_effort"))  # unlimited: ids as before


def test_a_plan_that_leaves_the_limits_is_refused_with_exit_2(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[robot]\nurdf = "{URDF}"\njoint_upper = [3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.005]\n'
                   '[initial]\nq = [0, 0, 0, 0, 0, 0, 1, 0.3, -0.5, 0.2, 1.0, -0.1, 0.4, 0.0]\n'
                   f"[planner]\nxi = {XI7.tolist()}\n[deadzone]\nd_plus = 5.0\n[controller]\nbeta = 5.0\n"
                   'delta_hat0 = 6.0\n[sim]\nT = 1.0\n')
    assert main([str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "robot.joint_upper: the plan: joint 7 (th7) reaches" in err, err
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- both loops
@pytest.fixture(scope="module")
def sat_free():
    p = load_spatial_urdf(URDF)
    return replace(p, joint_lower=None, joint_upper=None, joint_velocity=None, joint_effort=None)


def run_both(params, on_plan=True):
    robot = Robot(params)
    q0, qd0 = state(robot)
    if not on_plan:
        qd0 = np.zeros_like(qd0)
    args = (robot, deadzone(), RNSPlanner(robot, XI7), nftsm(robot), q0, qd0, 0.01, STEPS)
    return simulate(*args), simulate_compiled(*args)


@pytest.fixture(scope="module")
def free_runs(sat_free):
    ref, fast = run_both(sat_free)
    assert ref.status == fast.status == "ok"
    return ref, fast


def limited(sat_free, free):
    """Limits the plan keeps and the plant leaves: (params, joint, kind, first row outside) per kind."""
    e = free.q[:, 7:] - free.q_md
    j = int(np.argmax(np.abs(e[20:]).max(axis=0)))  # the joint that strays furthest from its plan
    up = e[20:, j].max() > -e[20:, j].min()
    if up:
        cap = 0.5 * (free.q_md[:, j].max() + free.q[:, 7 + j].max())
        assert free.q_md[:, j].max() < cap < free.q[:, 7 + j].max()
        upper = [3.0] * N
        upper[j] = cap
        pos = (replace(sat_free, joint_upper=tuple(upper)), j + 1, "upper", int(np.flatnonzero(free.q[:, 7 + j] > cap)[0]))
    else:
        floor = 0.5 * (free.q_md[:, j].min() + free.q[:, 7 + j].min())
        lower = [-3.0] * N
        lower[j] = floor
        pos = (replace(sat_free, joint_lower=tuple(lower)), j + 1, "lower", int(np.flatnonzero(free.q[:, 7 + j] < floor)[0]))
    # the rates: above the plan's largest |qd_md| of a joint, below the plant's largest |qd|
    k = int(np.argmax((np.abs(free.qd[:, 6:]).max(axis=0) - np.abs(free.qd_md).max(axis=0))))
    vmax = 0.5 * (np.abs(free.qd_md[:, k]).max() + np.abs(free.qd[:, 6 + k]).max())
    assert np.abs(free.qd_md[:, k]).max() < vmax < np.abs(free.qd[:, 6 + k]).max()
    vel = [1.0] * N
    vel[k] = vmax
    rate = (replace(sat_free, joint_velocity=tuple(vel)), k + 1, "velocity",
            int(np.flatnonzero(np.abs(free.qd[:, 6 + k]) > vmax)[0]))
    return {"position": pos, "velocity": rate}


@pytest.mark.parametrize("kind", ["position", "velocity"])
def test_both_loops_end_a_spatial_run_at_the_same_limit_sample(sat_free, free_runs, kind):
    free = free_runs[0]
    params, joint, side, row = limited(sat_free, free)[kind]
    ref, fast = run_both(params)
    for res in (ref, fast):
        assert res.status == "limit", (res.status, res.message)
        assert (res.limit_values["joint"], res.limit_values["kind"]) == (joint, side)
        assert res.t.size == row + 1 and res.limit_at == pytest.approx(row * 0.01)
        assert res.limit_message.startswith(f"joint {joint} (") and f"t = {row * 0.01:.6g} s" in res.limit_message
    assert ref.limit_message == fast.limit_message and ref.limit_at == fast.limit_at
    for f in CHANNELS:
        a, b = getattr(ref, f), getattr(fast, f)
        assert a.shape == b.shape
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(a).max()), f
    # up to the limit, the rows are those of the unlimited run
    assert np.array_equal(fast.q, free_runs[1].q[:row + 1])


def test_within_the_limits_a_spatial_run_is_untouched(sat_free, free_runs):
    loose = replace(sat_free, joint_lower=-3.0, joint_upper=3.0, joint_velocity=1.0)
    ref, fast = run_both(loose)
    assert ref.status == fast.status == "ok"
    assert fast.q.tobytes() == free_runs[1].q.tobytes() and ref.q.tobytes() == free_runs[0].q.tobytes()


def test_cli_spatial_limit_status_exit_5_with_results(tmp_path, capsys):
    """A case whose joint 1 rate limit the start-up transient exceeds: status limit, exit 5, results written."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[robot]\nurdf = "{URDF}"\n'
                   '[initial]\nq = [0, 0, 0, 0, 0, 0, 1, 0.3, -0.5, 0.2, 1.0, -0.1, 0.4, 0.0]\n'
                   '[planner]\nxi = [0.015, -0.015, 0.02, 0.015, -0.02, 0.02, 0.02]\n'
                   '[deadzone]\nd_plus = [8.0, 8.0, 6.0, 6.0, 1.0, 2.0, 0.5]\n'
                   '[controller]\nbeta = 5.0\ndelta_hat0 = [8.4, 8.4, 6.3, 6.3, 1.05, 2.1, 0.525]\n'
                   '[sim]\nT = 1.0\n[cases.free]\n[cases.limited.robot]\n'
                   'joint_velocity = [0.2, 0.2, 0.3, 0.3, 0.4, 0.4, 0.0205]\n')
    code = main([str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 5, err
    assert "case limited left a joint limit: joint 7 (dth7) moves at" in err and "velocity limit 0.0205 rad/s" in err
    s = json.loads((tmp_path / "out" / "summary.json").read_text())["cases"]
    assert s["free"]["status"] == "ok" and s["limited"]["status"] == "limit"
    lv = s["limited"]["limit_values"]
    assert (lv["joint"], lv["kind"], lv["bound"]) == (7, "velocity", 0.0205) and lv["t_s"] < 1.0
    rows = (tmp_path / "out" / "timeseries_limited.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + round(lv["t_s"] / 0.01) + 1


def test_the_plan_check_is_the_same_from_the_compiled_and_the_python_planner(sat_free):
    """plan_violation on a spatial plan: the compiled loop's planner and the Python RK4 of it name the same sample."""
    from spacerobot.sim.limits import plan_rows, plan_violation

    robot = Robot(sat_free)
    q0, _ = state(robot)
    planner = RNSPlanner(robot, XI7)
    angles, rates = plan_rows(planner, q0, sat_free, 0.01, STEPS, compiled=True)
    slow = plan_rows(planner, q0, sat_free, 0.01, STEPS, compiled=False)
    assert np.abs(angles - slow[0]).max() < 1e-12 and np.abs(rates - slow[1]).max() < 1e-12
    assert np.abs(angles[0] - q0[7:]).max() == 0.0  # the plan starts at the joints
    j = int(np.argmax(angles[-1] - angles[0]))  # the joint the plan turns furthest up
    assert angles[-1, j] - angles[0, j] > 1e-3
    upper = [3.0] * N
    upper[j] = 0.5 * (angles[0, j] + angles[:, j].max())
    params = replace(sat_free, joint_upper=tuple(upper))
    msgs = [plan_violation(planner, q0, params, 0.01, STEPS, compiled=c) for c in (True, False)]
    assert msgs[0] == msgs[1] and msgs[0].startswith(f"the plan: joint {j + 1} (th{j + 1}) reaches"), msgs
