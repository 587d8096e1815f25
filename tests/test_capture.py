"""Reactionless capture (docs/theory.md §5): the resolved-rate law, its compiled copy, the target and the example.

The constraint checks recompute G = D_b^-1 D_bm, g and J* = J_m - J_b G here
from ``Robot.mass_matrix`` and ``Robot.end_effector_jacobian`` (an independent
NumPy transcription of theory.md eqs. (43), (50), (53)), and the target from its formula.
"""
import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from spacerobot import Robot, RobotParams
from spacerobot.sim import _engine
from spacerobot.plan.capture import CapturePlanner, Target, quintic_blend, reach_annulus
from spacerobot.study.schema import ConfigError
from spacerobot.study.config import load, parse
from spacerobot.control.laws import NFTSMController, NFTSMGains
from spacerobot.control.deadzone import DeadZone
from spacerobot.sim.engine import case_struct, simulate_compiled
from spacerobot.study.case import run_case
from spacerobot.sim.reference import simulate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "capture.toml"
Q0_3 = np.array([0.0, 0.0, -math.pi / 6, 0.8, 1.7, -2.65])
P4 = RobotParams(lengths=(0.5, 0.4, 0.6, 0.5, 0.4), masses=(1430, 30, 25, 20, 15), inertias=(7090, 0.5, 0.8, 0.5, 0.3))
Q0_4 = np.array([0.0, 0.0, -0.5, 0.8, 1.2, -1.5, -0.8])


def _robot(n):
    return (Robot(), Q0_3) if n == 3 else (Robot(P4), Q0_4)


def _target(robot, q0):
    p0 = robot.end_effector(q0)
    return Target(tuple(p0 + [0.3, 0.2]), (0.02, -0.01), 0.05, (-0.1, 0.05), 20.0)


def _grasp(t, c0, v, w, rg):
    """p_g = c0 + v t + R(w t) r_g and its velocity, written out (theory.md eq. (51))."""
    c, s = math.cos(w * t), math.sin(w * t)
    R, dR = np.array([[c, -s], [s, c]]), w * np.array([[-s, -c], [c, -s]])
    return np.asarray(c0) + np.asarray(v) * t + R @ rg, np.asarray(v) + dR @ rg


def _independent(robot, q, row):
    """G, the unit attitude row and J* at q from the public Robot API."""
    D = robot.mass_matrix(q)
    G = np.linalg.solve(D[:3, :3], D[:3, 3:])
    g = G[2] if row == "exact" else D[2, 3:]
    J = robot.end_effector_jacobian(q)
    return G, g / np.linalg.norm(g), J[:, 3:] - J[:, :3] @ G


BRANCHES = [(n, row, thr) for n in (3, 4) for row in ("exact", "paper") for thr in (0.0, 2.0)]
"""Every branch: chain length, attitude row, damping off (threshold 0) / on (threshold 2 > any sigma)."""


def _planner(n, row, thr, null_gain=0.3):
    robot, q0 = _robot(n)
    return CapturePlanner(robot, _target(robot, q0), q0, gain=0.5, attitude_row=row, damping_threshold=thr,
                          damping_max=0.3, null_gain=null_gain)


def _states(q0, k=5, seed=0):
    rng = np.random.default_rng(seed)
    return [q0 + rng.uniform(-0.3, 0.3, q0.size) * np.r_[0.1, 0.1, 0.01, np.ones(q0.size - 3)] for _ in range(k)]


@pytest.mark.parametrize("n,row", [(3, "exact"), (3, "paper"), (4, "exact"), (4, "paper")])
def test_undamped_rates_satisfy_attitude_row_and_task(n, row):
    """g qd_m = 0 and J* qd_m = pd_d + K (p_d - p), to 1e-10, at random states and times."""
    P = _planner(n, row, 0.0)
    tg = P.target
    for i, z in enumerate(_states(P.q0, seed=n)):
        t = 1.7 * i
        ref = P.reference(t, z)
        G, gh, Js = _independent(P.robot, z, row)
        s, sd, _ = quintic_blend(t, tg.capture_time)
        pg, vg = _grasp(t, tg.center, tg.velocity, tg.spin, np.array(tg.grasp_offset))
        d0 = P.robot.end_effector(P.q0) - _grasp(0.0, tg.center, tg.velocity, tg.spin, np.array(tg.grasp_offset))[0]
        v = vg - sd * d0 + P.gain * (pg + (1 - s) * d0 - P.robot.end_effector(z))
        assert abs(gh @ ref.qd_md) < 1e-10
        np.testing.assert_allclose(Js @ ref.qd_md, v, rtol=0, atol=1e-10)
        zdot = P.derivative(t, z)
        np.testing.assert_allclose(zdot[:3], -G @ ref.qd_md, rtol=0, atol=1e-12)  # zero momentum
        assert ref.damping == 0.0


@pytest.mark.parametrize("n,row", [(3, "exact"), (4, "paper")])
def test_damped_rates_keep_the_attitude_row_exact(n, row):
    """With damping only the task rows give: g qd_m = 0 still holds to 1e-10, J* qd_m falls short of v."""
    P = _planner(n, row, 2.0)
    for z in _states(P.q0, seed=7):
        ref = P.reference(3.0, z)
        _, gh, Js = _independent(P.robot, z, row)
        assert ref.damping > 0
        assert abs(gh @ ref.qd_md) < 1e-10
        v = P.commanded_velocity(3.0, z)
        assert np.linalg.norm(Js @ ref.qd_md) < np.linalg.norm(v)


def test_secondary_objective_lives_in_the_null_space():
    """n = 4: qd_m = A^+ b + (I - A^+ A) w with w = -k_null (q_m - q_m(0)) (numpy pinv)."""
    P = _planner(4, "exact", 0.0, null_gain=0.7)
    for z in _states(P.q0, seed=3):
        ref = P.reference(2.0, z)
        _, gh, Js = _independent(P.robot, z, "exact")
        A = np.vstack([gh, Js])
        b = np.r_[0.0, P.commanded_velocity(2.0, z)]
        Ap = np.linalg.pinv(A)
        w = -0.7 * (z[3:] - P.q0[3:])
        np.testing.assert_allclose(ref.qd_md, Ap @ b + (np.eye(4) - Ap @ A) @ w, rtol=0, atol=1e-12)
        assert np.linalg.norm((np.eye(4) - Ap @ A) @ w) > 1e-3  # the objective does act


@pytest.mark.parametrize("n,row,thr", BRANCHES)
def test_qdd_md_is_the_time_derivative_of_qd_md(n, row, thr):
    """qdd_md (analytic) equals the central difference of qd_md along the plan, on every branch."""
    P = _planner(n, row, thr)
    for z in _states(P.q0, k=3, seed=11):
        t, eps = 4.0, 1e-5
        zd = P.derivative(t, z)
        fd = (P.derivative(t + eps, z + eps * zd) - P.derivative(t - eps, z - eps * zd)) / (2 * eps)
        np.testing.assert_allclose(P.reference(t, z).qdd_md, fd[3:], rtol=1e-6, atol=1e-9)


def _case(P, n):
    k = np.ones(n)
    gains = NFTSMGains(alpha=(2.0,) * n, beta=(5.0,) * n, mu1=(2.0,) * n, mu2=(2.0,) * n, delta_hat0=(50.0,) * n)
    dz = DeadZone(k=(1.0,) * n, d_plus=(10.0,) * n, d_minus=(-10.0,) * n)
    return dz, NFTSMController(P.robot, gains, k)


@pytest.mark.parametrize("n,row,thr", BRANCHES)
def test_compiled_planner_matches_python(n, row, thr):
    """The C capture planner (engine_chain.h) equals spacerobot/plan/capture.py on every branch."""
    P = _planner(n, row, thr)
    dz, ctrl = _case(P, n)
    case = case_struct(P.robot, dz, P, ctrl, 0.01, 10, 1e3)
    for z in _states(P.q0, k=4, seed=5):
        ref = P.reference(2.5, z)
        zdot, qdd, info = _engine.capture_eval(case, P.q0, 2.5, z)
        np.testing.assert_allclose(zdot, P.derivative(2.5, z), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(qdd, ref.qdd_md, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(info, [ref.sigma_min, ref.damping], rtol=1e-12, atol=1e-14)
        assert (info[1] > 0) == (thr > 0)


@pytest.mark.parametrize("thr", [0.0, 0.2])
def test_compiled_closed_loop_matches_python_loop(thr):
    """The whole capture loop, C against the Python reference, over 2 s (damping never / always on)."""
    robot, q0 = Robot(), Q0_3
    P = CapturePlanner(robot, _target(robot, q0), q0, gain=1.0, damping_threshold=thr, damping_max=0.05)
    ctrl = NFTSMController(robot, NFTSMGains(), np.ones(3))
    args = (robot, DeadZone(), P, ctrl, q0, np.zeros(6), 0.01, 200)
    a, b = simulate(*args), simulate_compiled(*args)
    for name in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "sigma_min", "damping"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9, err_msg=name)
    assert (a.damping > 0).all() == (thr > 0)


def test_closing_path_meets_the_grasp_point():
    """p_d(0) = p(0); p_d, pd_d, pdd_d equal p_g, pd_g, pdd_g at and after T_c (theory.md eq. (52))."""
    tg = Target((1.0, 0.5), (-0.02, 0.01), 0.07, (0.1, -0.05), 12.0)
    d0 = np.array([0.2, -0.3])
    pd, _, _ = tg.desired(0.0, d0)
    np.testing.assert_allclose(pd, tg.grasp(0.0)[0] + d0, atol=1e-15)
    for t in (12.0, 15.0):
        for a, b in zip(tg.desired(t, d0), tg.grasp(t)):
            np.testing.assert_allclose(a, b, atol=1e-15)
    s, sd, sdd = quintic_blend(np.array([6.0 - 1e-6, 6.0 + 1e-6]), 12.0)
    assert abs((s[1] - s[0]) / 2e-6 - quintic_blend(6.0, 12.0)[1]) < 1e-6
    assert abs((sd[1] - sd[0]) / 2e-6 - quintic_blend(6.0, 12.0)[2]) < 1e-6


def test_reach_annulus_contains_every_configuration():
    """Every tip position with zero momentum and th0 = th0(0) lies in the virtual-manipulator annulus,
    and stretched-out arms reach its rim."""
    robot = Robot()
    centre, r_in, r_out = reach_annulus(robot, Q0_3)
    D = robot.mass_matrix(Q0_3)
    m = robot.p[7:11]
    pts0 = robot.points(Q0_3)
    r_cm = sum(m[i] * pts0[f"C{i}"] for i in range(4)) / m.sum()
    rng = np.random.default_rng(2)
    for _ in range(50):
        qm = rng.uniform(-np.pi, np.pi, 3)
        q = np.r_[0.0, 0.0, Q0_3[2], qm]
        pts = robot.points(q)
        q[:2] = r_cm - sum(m[i] * pts[f"C{i}"] for i in range(4)) / m.sum()  # CoM held fixed
        d = np.linalg.norm(robot.end_effector(q) - centre)
        assert r_in - 1e-12 <= d <= r_out + 1e-12
    q = np.r_[0.0, 0.0, Q0_3[2], 0.3, 0.0, 0.0]
    pts = robot.points(q)
    q[:2] = r_cm - sum(m[i] * pts[f"C{i}"] for i in range(4)) / m.sum()
    assert np.linalg.norm(robot.end_effector(q) - centre) == pytest.approx(r_out, abs=1e-12)
    assert D.shape == (6, 6)


# ------------------------------------------------------------ config and CLI
def _capture_doc(**target):
    doc = {"planner": {"mode": "capture"}, "target": {"center": [1.34, 0.49], "velocity": [-0.02, 0.01],
                                                      "spin": 0.0524, "grasp_offset": [-0.15, 0.0],
                                                      "capture_time": 30.0}, "sim": {"T": 40.0}}
    doc["target"].update(target)
    return doc


@pytest.mark.parametrize("target", [
    {"velocity": [0.1, 0.05]},                    # drifts out of reach before T
    {"grasp_offset": [-1.2, 0.0], "spin": 0.2},   # spins the grasp point out of reach
    {"center": [2.5, 0.5], "velocity": [0.0, 0.0]},
])
def test_unreachable_target_is_refused_naming_target(target):
    with pytest.raises(ConfigError, match=r"^target: the grasp path leaves the arm's reach"):
        parse(_capture_doc(**target))


def test_capture_config_checks():
    with pytest.raises(ConfigError, match=r"^target.capture_time: must be within \(0, sim.T = 40.0\]"):
        parse(_capture_doc(capture_time=41.0))
    doc = _capture_doc()
    doc["initial"] = {"qd": [0.0, 0.0, 0.0, 0.01, 0.0, 0.0]}
    with pytest.raises(ConfigError, match=r"^initial.qd: the capture planner assumes zero momentum"):
        parse(doc)
    doc = _capture_doc()
    doc["planner"]["attitude_row"] = "row3"
    with pytest.raises(ConfigError, match=r"^planner.attitude_row: must be one of exact, paper"):
        parse(doc)
    doc = _capture_doc(center=[1.0])
    with pytest.raises(ConfigError, match=r"^target.center: "):
        parse(doc)


def test_cli_refuses_unreachable_target(tmp_path):
    cfg = tmp_path / "far.toml"
    cfg.write_text(EXAMPLE.read_text().replace("velocity = [-0.02, 0.01]", "velocity = [0.1, 0.05]"))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "target: the grasp path leaves the arm's reach" in lines[0]
    assert not out.exists()


def test_singular_path_engages_damping_and_warns():
    """A grasp path that crosses a dynamic singularity: undamped, the plan's joint rates blow up; with
    damping the planner stays bounded, says so in the summary and warns."""
    doc = _capture_doc(center=[1.19, 0.64], grasp_offset=[0.0, -0.15])
    case = parse(doc).cases[0]
    with pytest.warns(UserWarning, match="damped least squares"):
        damped = run_case(case)
    s = damped.summary
    assert s["plan_damped_steps"] > 0 and s["plan_sigma_min"] < case.planner.damping_threshold
    assert s["plan_max_damping_m"] > 0 and s["status"] == "ok"
    undamped = run_case(replace(case, planner=replace(case.planner, damping_threshold=0.0)))
    assert undamped.summary["plan_damped_steps"] == 0
    peak = lambda r: max(r.summary["peak_abs_plan_joint_rate"] or [np.inf])  # noqa: E731
    assert undamped.result.status == "diverged" or peak(undamped) > 10 * peak(damped)


# ------------------------------------------------------------------ example
@pytest.fixture(scope="module")
def example_runs():
    cfg = load(EXAMPLE)
    return {case.name: run_case(case) for case in cfg.cases}


def test_capture_metrics_recomputed_from_recorded_q(example_runs):
    """capture_* metrics from the recorded q, qd through Robot.end_effector(_jacobian) and the target formula."""
    run = example_runs["adc_on"]
    robot, res, tg = run.robot, run.result, run.case.target
    k = int(round(tg.capture_time / run.case.sim.h))
    dist, speed = [], []
    for j in range(k, res.t.size):
        pg, vg = _grasp(res.t[j], tg.center, tg.velocity, tg.spin, np.array(tg.grasp_offset))
        dist.append(np.linalg.norm(robot.end_effector(res.q[j]) - pg))
        speed.append(np.linalg.norm(robot.end_effector_jacobian(res.q[j]) @ res.qd[j] - vg))
    s = run.summary
    assert s["capture_position_error_m"] == pytest.approx(dist[0], rel=1e-9, abs=1e-15)
    assert s["capture_relative_speed_m_s"] == pytest.approx(speed[0], rel=1e-9, abs=1e-15)
    assert s["post_capture_max_position_error_m"] == pytest.approx(max(dist), rel=1e-9)
    assert s["post_capture_max_relative_speed_m_s"] == pytest.approx(max(speed), rel=1e-9)
    assert s["base_attitude_max_deviation"] == pytest.approx(np.abs(res.q[:, 2] - res.q[0, 2]).max(), rel=1e-12)
    assert s["peak_abs_joint_rate"] == pytest.approx(np.abs(res.qd[:, 3:]).max(axis=0).tolist(), rel=1e-12)


def test_example_acceptance(example_runs):
    """examples/capture.toml in the compiled engine: <= 1 mm and <= 0.02 m/s at capture, base attitude
    within 1e-4 rad over the run; ADC off misses; the paper's row costs attitude."""
    on, off, paper = (example_runs[k].summary for k in ("adc_on", "adc_off", "paper_row_adc_on"))
    for s in (on, paper):
        assert s["status"] == "ok" and s["plan_damped_steps"] == 0
        assert s["capture_position_error_m"] <= 1e-3
        assert s["capture_relative_speed_m_s"] <= 0.02
        assert s["post_capture_max_position_error_m"] <= 1e-3
        assert s["base_attitude_max_deviation"] <= 1e-4
        assert s["plan_sigma_min"] > 0.1
    assert off["capture_position_error_m"] > 0.05  # the dead zone stalls the joints
    assert paper["base_attitude_max_deviation"] > 2 * on["base_attitude_max_deviation"]


def test_cli_writes_capture_outputs(tmp_path):
    """The example through the CLI: capture columns, figures and the GIF (several frames)."""
    from PIL import Image

    cfg = tmp_path / "c.toml"
    text = EXAMPLE.read_text().split("[cases.adc_on.controller]")[0]
    cfg.write_text(text)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    header = (out / "timeseries_default.csv").read_text().splitlines()[0].split(",")
    for col in ("ee_x", "ee_y", "ee_vx", "ee_vy", "grasp_x", "grasp_y", "pd_x", "pd_y", "sigma_min"):
        assert col in header
    for f in ("capture_workspace_default.png", "capture_distance_default.png", "base_attitude_default.png"):
        assert (out / f).stat().st_size > 1000
    with Image.open(out / "capture_default.gif") as im:
        assert im.n_frames >= 10
    summary = json.loads((out / "summary.json").read_text())["cases"]["default"]
    assert summary["capture_position_error_m"] <= 1e-3


# ------------------------------------------------- damped branch as lambda -> 0 (theory.md eq. (54))
def _chain(n):
    """An n-link arm on the paper's base, its start pose and a nearby drifting target."""
    robot = Robot(RobotParams(lengths=(0.5,) + (1.08 / n,) * n, masses=(1430.0,) + tuple(30.0 - 3 * i for i in range(n)),
                              inertias=(7090.0,) + tuple(0.5 + 0.1 * i for i in range(n))))
    q0 = np.r_[0.0, 0.0, -0.5, np.linspace(0.8, -0.8, n)]
    p0 = robot.end_effector(q0)
    return robot, q0, Target(tuple(p0 + [0.1, 0.05]), (0.01, -0.01), 0.03, (-0.05, 0.02), 20.0)


def _planner_at_lambda(robot, q0, tg, sigma, lam, lam_max=0.3):
    """A planner whose threshold puts lambda at exactly ``lam`` where sigma_min = ``sigma``:
    lambda = lambda_max (1 - sigma / s0)  =>  s0 = sigma / (1 - lam / lambda_max)."""
    thr = 0.0 if lam == 0.0 else sigma / (1.0 - lam / lam_max)
    return CapturePlanner(robot, tg, q0, gain=0.5, damping_threshold=thr, damping_max=lam_max, null_gain=0.3)


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_damped_branch_tends_to_the_undamped_solution(n):
    """lambda -> 0+: qd_md converges like lambda^2 and qdd_md like lambda to the undamped (KKT) solution,
    and the compiled planner stays with the Python one.  The joint-space normal equations
    J*^T J* + lambda^2 I lose conditioning like 1/lambda^2 for n > 3 (|qdd_md| 46 rad/s^2
    instead of 0.034 on a 4-link arm at lambda = 3e-7 m)."""
    robot, q0, tg = _chain(n)
    dz, ctrl = _case(CapturePlanner(robot, tg, q0), n)
    for z in [q0, *_states(q0, k=2, seed=n)]:
        P0 = _planner_at_lambda(robot, q0, tg, 0.0, 0.0)
        ref0 = P0.reference(3.0, z)
        assert ref0.damping == 0.0
        scale = max(1.0, np.abs(ref0.qdd_md).max())
        for lam in (1e-5, 3e-7, 1e-9):
            P = _planner_at_lambda(robot, q0, tg, ref0.sigma_min, lam)
            ref = P.reference(3.0, z)
            assert ref.damping == pytest.approx(lam, rel=1e-6)
            assert np.abs(ref.qd_md - ref0.qd_md).max() <= 1e4 * lam**2 + 1e-12
            assert np.abs(ref.qdd_md - ref0.qdd_md).max() <= 1e3 * lam * scale + 1e-9
            zdot, qdd, info = _engine.capture_eval(case_struct(robot, dz, P, ctrl, 0.01, 10, 1e3), q0, 3.0, z)
            assert info[1] > 0
            np.testing.assert_allclose(zdot, P.derivative(3.0, z), rtol=1e-10, atol=1e-13)
            np.testing.assert_allclose(qdd, ref.qdd_md, rtol=1e-9, atol=1e-12 * scale)


@pytest.mark.parametrize("n", [4, 6])
def test_loops_agree_where_damping_starts(n):
    """The closed loop with the threshold just above the start's sigma_min: damping switches on at
    lambda ~ 1e-7 m and grows; the compiled loop follows the Python reference loop."""
    robot, q0, tg = _chain(n)
    sigma = CapturePlanner(robot, tg, q0, damping_threshold=0.0).reference(0.0, q0).sigma_min
    P = CapturePlanner(robot, tg, q0, gain=0.5, damping_threshold=sigma * (1 + 1e-6), damping_max=0.3,
                       null_gain=0.3)
    dz, ctrl = _case(P, n)
    args = (robot, dz, P, ctrl, q0, np.zeros(q0.size), 0.01, 100)
    a, b = simulate(*args), simulate_compiled(*args)
    assert 0 < a.damping[0] < 1e-6 and (a.damping > 0).any()
    for name in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "sigma_min", "damping"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9, err_msg=name)


# ------------------------------------------------------------ capture needs n >= 3
def test_capture_with_two_links_is_refused(tmp_path):
    """n = 2: [g; J*] (3 x 2) has sigma_min = 0 everywhere, so no joint rate holds the attitude and tracks
    the path.  The CLI refuses it with one line naming planner.mode (exit 2, nothing written); the API too."""
    doc = (ROOT / "examples" / "two_link.toml").read_text().split("[cases.adc_on]")[0]
    doc = doc.replace('mode = "paper"', 'mode = "capture"')
    doc += "\n[target]\ncenter = [1.2, 0.6]\ncapture_time = 20.0\n"
    cfg = tmp_path / "two.toml"
    cfg.write_text(doc)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "planner.mode: 'capture' needs an arm of at least 3 links" in lines[0]
    assert "got 2" in lines[0]
    assert not out.exists()
    robot = Robot(RobotParams(lengths=(0.5, 0.8, 0.6), masses=(1200.0, 25.0, 15.0), inertias=(6000.0, 1.3, 0.45)))
    with pytest.raises(ValueError, match="at least 3 links"):
        CapturePlanner(robot, Target(), np.array([0.0, 0.0, 0.0, 0.6, 1.2]))
