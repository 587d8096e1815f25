"""The paper case end to end, against paper.md §8.6 and the acceptance of issue #3.

Golden numbers: plan end points q_md(66 s) from paper.md §8.6 ("Plan (paper
mode) at 66 s ... exact mode ..."); thresholds from issue #3 "Acceptance".
"""
import numpy as np
import pytest

from spacerobot.config import load, parse
from spacerobot.experiment import build, run_case
from spacerobot.sim import simulate
from spacerobot.engine import simulate_compiled
from pathlib import Path

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"
PLAN_END = {"paper": [0.442, 2.407, -1.902], "exact": [0.441, 2.324, -1.876]}  # paper.md §8.6


@pytest.fixture(scope="module")
def runs():
    return {case.name: run_case(case) for case in load(PAPER).cases}


def test_paper_toml_has_the_three_cases(runs):
    assert set(runs) == {"adc_on", "adc_off", "exact_adc_on"}


def test_adc_on_tracks(runs):
    for name in ("adc_on", "exact_adc_on"):
        s = runs[name].summary
        assert s["status"] == "ok"
        assert max(s["max_abs_joint_error_after_20s"]) <= 1e-3
        assert max(s["max_abs_joint_error"]) <= 5e-3  # the initial transient only (§8.6: ~1e-3)


def test_adc_off_stalls_in_the_dead_zone(runs):
    s = runs["adc_off"].summary
    assert min(s["max_abs_joint_error"]) >= 0.1
    # stalled: the joints barely move during the first 50 s while the plan does
    res = runs["adc_off"].result
    early = res.t <= 50
    assert np.abs(res.q[early, 3:] - res.q[0, 3:]).max() < 0.01
    assert np.abs(res.q_md[early][-1] - res.q_md[0]).min() > 0.1


def test_base_attitude_reactionless(runs):
    assert runs["adc_on"].summary["base_attitude_max_deviation"] <= 1e-4
    assert runs["exact_adc_on"].summary["base_attitude_max_deviation"] <= 1e-5


def test_momentum_conserved_and_energy_balanced(runs):
    for run in runs.values():
        s = run.summary
        assert max(s["momentum_max_drift"]) <= 1e-6
        assert s["energy_balance_max_residual_J"] <= 1e-6
        assert np.abs(run.result.energy).max() > 1e-4  # the robot does move


def test_plan_matches_spec(runs):
    for name, mode in (("adc_on", "paper"), ("exact_adc_on", "exact")):
        s = runs[name].summary
        np.testing.assert_allclose(s["plan_final_joints"], PLAN_END[mode], atol=0.01)
        assert max(s["plan_max_joint_accel_deg_s2"]) <= 0.05
        assert s["plan_accel_within_limit"]


def test_ee_speed_at_start(runs):
    """paper.md §5.4: 8.57 mm/s at t = 0 along the plan; 6.4-9.7 mm/s over the plotted 0-70 s."""
    res = runs["adc_on"]
    from spacerobot.metrics import planned_ee_speed

    assert planned_ee_speed(res.robot, res.result)[0] * 1e3 == pytest.approx(8.57, abs=0.01)
    lo, hi = res.summary["ee_speed_min_max_mm_s"]
    assert 6.0 <= lo <= hi <= 10.0


@pytest.mark.parametrize("adc", [True, False])
def test_compiled_engine_matches_python_reference(adc):
    """Issue #4: the two paths agree over the whole 66 s paper case to <= 1e-9 on every channel."""
    case = parse({"controller": {"adc": adc}}).cases[0]
    args = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    ref, fast = simulate(*args), simulate_compiled(*args)
    assert ref.steps == fast.steps == 6600
    for f in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "joint_work"):
        a, b = getattr(ref, f), getattr(fast, f)
        assert np.abs(a - b).max() <= 1e-9, f


def test_runs_are_deterministic():
    case = parse({"sim": {"T": 5.0}}).cases[0]
    a, b = run_case(case), run_case(case)
    for f in ("q", "u", "delta_hat"):
        assert np.array_equal(getattr(a.result, f), getattr(b.result, f))
