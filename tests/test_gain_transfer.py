"""A new arm on the defaults: the paper's adaptation rate transferred to the robot (theory.md eq. (33a)), the
chattering measure (eq. (61b)), and the paper's acceleration requirement kept to the paper's robot (eq. (15)).

``tests/data/six_joint_arm`` is an arm written as a researcher would (skewed axes, rpy origins, full inertia
tensors, a 500 kg base, a 2 kg wrist with a tool, 0.5 rad/s joint rate limits) with its config, which sets no
law gain but ``beta`` and ``delta_hat0``.  Under the paper's epsilon = 0.5 on every joint its wrist's
dead-zone estimate grows until joint 6 leaves its rate limit."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.control.laws import PAPER_LIGHTEST_REDUCED_INERTIA, epsilon_bound, transferred_epsilon
from spacerobot.study.case import gain_warnings, run_case
from spacerobot.study.config import load, parse, reduced_inertia_at_start

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "tests" / "data" / "six_joint_arm"


@pytest.fixture(scope="module")
def paper_run():
    return run_case(next(c for c in parse({}).cases if c.name == "default"), warn=False)


def test_the_reference_inertia_is_the_paper_robot_s_lightest_joint():
    d = reduced_inertia_at_start(parse({}).cases[0])
    assert d.argmin() == 2
    # cut down in the 7th digit: never above the paper's own, so its joint keeps 0.5 exactly
    assert 0.0 <= d.min() - PAPER_LIGHTEST_REDUCED_INERTIA < 1e-6 * d.min()
    assert transferred_epsilon(d) == (0.5, 0.5, 0.5) == parse({}).cases[0].controller.epsilon


def test_the_bound_scales_with_the_square_of_the_reduced_inertia():
    d = np.array([PAPER_LIGHTEST_REDUCED_INERTIA, PAPER_LIGHTEST_REDUCED_INERTIA / 10, 10 * PAPER_LIGHTEST_REDUCED_INERTIA])
    np.testing.assert_allclose(epsilon_bound(d), [0.5, 0.005, 50.0], rtol=1e-15)
    eps = transferred_epsilon(d)
    assert eps == (0.5, 0.005, 0.5)  # never above the paper's value, never above the bound
    light = transferred_epsilon([1.2345678e-3])[0]
    assert light <= epsilon_bound([1.2345678e-3])[0] and light == 9.453e-8  # 4 digits, cut down


def test_an_unset_epsilon_is_the_robot_s_own_and_a_set_one_is_kept():
    case = load(ARM / "rns.toml").cases[0]
    d = reduced_inertia_at_start(case)
    assert case.controller.epsilon == transferred_epsilon(d)
    assert case.controller.epsilon[:3] == (0.5, 0.5, 0.5) and case.controller.epsilon[5] < 1e-5  # the wrist
    doc = {"controller": {"epsilon": 0.2}}
    assert parse(doc).cases[0].controller.epsilon == (0.2, 0.2, 0.2)
    assert parse({"controller": {"epsilon": [0.1, 0.2, 0.3]}}).cases[0].controller.epsilon == (0.1, 0.2, 0.3)
    with pytest.raises(sr.ConfigError, match=r"^controller\.epsilon\[1\]: must be > 0, got 0\.0$"):
        parse({"controller": {"epsilon": [0.1, 0.0, 0.3]}})
    with pytest.raises(sr.ConfigError, match=r"^controller\.epsilon: the robot has 3 links \(the paper robot; "
                                             r"robot\.lengths is unset\), so controller\.epsilon needs 3 values, got 2$"):
        parse({"controller": {"epsilon": [0.1, 0.2]}})


def test_epsilon_per_joint_acts_per_joint_in_both_loops():
    """Two joints, two rates: each joint's delta_hat moves by its own epsilon, the same in both engines."""
    doc = {"controller": {"epsilon": [0.5, 0.5, 0.0005]}, "sim": {"T": 3.0}}
    one = replace(parse(doc).cases[0], name="one")
    fast = run_case(one, warn=False).result
    slow = run_case(replace(one, sim=replace(one.sim, engine="python")), warn=False).result
    np.testing.assert_allclose(fast.delta_hat, slow.delta_hat, rtol=0, atol=1e-9 * np.abs(slow.delta_hat).max())
    same = run_case(replace(one, controller=replace(one.controller, epsilon=(0.5, 0.5, 0.5))), warn=False).result
    grew = np.abs(same.delta_hat[-1] - same.delta_hat[0])
    assert grew[2] > 0  # the paper's rate moves joint 3's estimate ...
    moved = np.abs(fast.delta_hat[-1] - fast.delta_hat[0])
    np.testing.assert_allclose(moved[2], grew[2] * 1e-3, rtol=0.05)  # ... and a thousandth of it moves it less
    # the other joints adapt at their own rate: their estimates move as under the common rate (the coupling
    # through joint 3's slightly different torque aside)
    np.testing.assert_allclose(moved[:2], grew[:2], rtol=1e-2)


def run_arm(tmp_path, *extra):
    work = tmp_path / "arm"
    shutil.copytree(ARM, work)
    cfg = work / "rns.toml"
    if extra:
        cfg.write_text(cfg.read_text().replace("[controller]\n", "[controller]\n" + "\n".join(extra) + "\n"))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "spacerobot", "run", str(cfg), "--out", str(out)],
                          capture_output=True, text=True)
    summary = json.loads((out / "summary.json").read_text())["cases"] if (out / "summary.json").exists() else None
    return proc, summary


def test_the_six_joint_arm_runs_on_the_defaults_and_chatters_no_more_than_the_paper_case(tmp_path, paper_run):
    proc, summary = run_arm(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr  # neither the gain check nor the paper's acceleration requirement
    s, paper = summary["adc_on"], paper_run.summary
    assert s["status"] == "ok"
    # the base held at least as well as in the paper case (2.4e-5 rad), the joints tracked as well (2.1e-5 rad)
    assert s["base_attitude_max_deviation"] <= paper["base_attitude_max_deviation"]
    assert max(s["max_abs_joint_error_after_settle"]) <= max(paper["max_abs_joint_error_after_settle"])
    # and no joint chatters more than the paper case's least chattering joint does
    assert max(s["rate_chatter_ratio"]) < min(paper["rate_chatter_ratio"])


def test_the_paper_s_rate_on_the_arm_is_warned_naming_the_joints_and_a_value_that_meets_the_bound(tmp_path):
    proc, summary = run_arm(tmp_path, "epsilon = 0.5")
    assert proc.returncode == 5 and summary["adc_on"]["status"] == "limit"  # the wrist leaves its rate limit
    warned = [ln for ln in proc.stderr.splitlines() if "times faster" in ln]
    assert len(warned) == 1  # one line, for the case with ADC on (adc_off does not adapt)
    line = warned[0]
    assert line.startswith("warning: case adc_on: controller.epsilon adapts more than 2 times faster than the paper's "
                           "law on joint 4:")
    assert "joint 5: 0.5 > 0.00187 (D*_55 = 0.173 kg m^2); joint 6: 0.5 > 1.93e-06 (D*_66 = 0.00557 kg m^2)" in line
    assert "bound 0.5 (D*_ii / 2.839258 kg m^2)^2, docs/theory.md eq. (33a)" in line
    assert line.endswith("epsilon = [0.5, 0.5, 0.5, 0.008286, 0.001866, 1.926e-06] meets it")
    case = load(ARM / "rns.toml").cases[0]
    assert gain_warnings(case) == []  # the defaults meet it
    # the paper's 0.5 on a robot a little lighter than the paper's (bound 0.498) is not worth a line; 1.1 is
    near = parse({"robot": {"masses": [1200.0, 35.0, 22.5, 21.9]}, "controller": {"epsilon": 0.5}}).cases[0]
    assert gain_warnings(near) == []
    fast = replace(near, controller=replace(near.controller, epsilon=(0.5, 0.5, 1.1)))
    assert len(gain_warnings(fast)) == 1 and "joint 3: 1.1 > 0.498" in gain_warnings(fast)[0]


def test_the_paper_s_acceleration_requirement_applies_to_the_paper_s_robot_only():
    assert parse({}).cases[0].planner.accel_limit_deg_s2 == 0.05
    other = {"robot": {"masses": [1000.0, 30.0, 22.5, 21.9]}}
    assert parse(other).cases[0].planner.accel_limit_deg_s2 == np.inf
    set_ = {**other, "planner": {"accel_limit_deg_s2": 0.01}}
    run = run_case(replace(parse({**set_, "sim": {"T": 2.0}}).cases[0]), warn=False)
    assert run.summary["plan_accel_within_limit"] is False  # a level the user sets is checked


def test_the_chattering_measure_is_eq_61b(paper_run):
    res, s = paper_run.result, paper_run.summary
    inside = res.t >= 20.0
    steps = np.diff(res.qd[inside, 3:], axis=0)
    ratio = np.sqrt((steps ** 2).mean(axis=0)) / np.abs(res.qd_md[inside]).max(axis=0)
    np.testing.assert_allclose(s["rate_chatter_ratio"], ratio, rtol=1e-12)
    np.testing.assert_allclose(s["u_step_rms_N_m"], np.sqrt((np.diff(res.u[inside], axis=0) ** 2).mean(axis=0)),
                               rtol=1e-12)
    # the paper's switching law: the rates jump by several times the plan's rate, u by tens of N m a step
    assert min(s["rate_chatter_ratio"]) > 2 and min(s["u_step_rms_N_m"]) > 10
    short = run_case(parse({"sim": {"T": 10.0}}).cases[0], warn=False).summary
    assert short["rate_chatter_ratio"] is None and "rate_chatter_ratio" in short["notes"]


def test_a_capture_task_near_singular_from_the_start_is_said_up_front_naming_the_joint(tmp_path):
    """The tool on the last roll axis: joint 6 does not move the end effector, and the first line says so."""
    from spacerobot.study.case import capture_start

    case = load(ARM / "capture.toml").cases[0]
    sigma, joint, share = capture_start(case)
    assert joint == 5 and share < 1e-2 and sigma < case.planner.damping_threshold
    work = tmp_path / "arm"
    shutil.copytree(ARM, work)
    proc = subprocess.run([sys.executable, "-m", "spacerobot", "run", str(work / "capture.toml"), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True)
    lines = proc.stderr.splitlines()
    assert lines[0].startswith("warning: case default: the capture task starts below planner.damping_threshold = "
                               "0.004 at initial.q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.2, 0.6, -0.8, 0.4, 0.5, "
                               "0.1]: sigma_min = ")
    assert "joint 6 moves the end effector" in lines[0] and "(the tool lies on or near its axis)" in lines[0]
    assert proc.returncode == 4  # and, damped from the first step, it misses


def test_a_capture_task_singular_at_the_start_is_refused(monkeypatch):
    from spacerobot.study import case as case_mod

    case = load(ARM / "capture.toml").cases[0]
    monkeypatch.setattr(case_mod, "capture_start", lambda c: (1e-9, 5, 1e-12))
    with pytest.raises(sr.ConfigError, match=r"^planner\.mode: the capture task is singular from the start at "
                                             r"initial\.q = \[.*\]: sigma_min = 1e-09 .* joint 6 moves"):
        case_mod.check_plan_limits(case)


def test_the_example_user_controller_runs_on_the_spatial_example_unchanged(tmp_path):
    """examples/pd_controller.py indexes the joints as the last n entries, so the spatial arm runs it as is."""
    work = tmp_path / "ex"
    shutil.copytree(ROOT / "examples", work)
    cfg = work / "spatial_rns.toml"
    text = cfg.read_text()
    cfg.write_text(text + '\n[cases.user_pd.controller]\ntype = "python"\nclass = "pd_controller.py:PDWithDeadZoneInverse"\n'
                   '[cases.user_pd.controller.options]\nd = [8.4, 8.4, 6.3, 6.3, 1.05, 2.1, 0.525]\n'
                   '[cases.user_pd.sim]\nT = 5.0\n')
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "spacerobot", "run", str(cfg), "--out", str(out), "--quiet"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())["cases"]["user_pd"]
    assert s["status"] == "ok" and s["controller_type"] == "python"
    assert max(s["max_abs_joint_error"]) < 5e-3 and s["base_attitude_max_deviation"] < 1e-4
