"""The paper case end to end, against docs/theory.md §9.

Golden numbers are those of theory.md §9 ("What the paper case shows"); each
closed-loop threshold is within a factor 2 of its value there:
``[0.5 x, 2 x]`` where §9 gives an approximate value, ``<= 2 x`` where it gives
a bound-like figure (max |e| after 20 s, momentum drift).
"""
import numpy as np
import pytest

from spacerobot.study.config import load, parse
from spacerobot.study.case import build, run_case
from spacerobot.sim.reference import simulate
from spacerobot.sim.engine import simulate_compiled
from pathlib import Path

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"
PLAN_END = {"paper": [0.442, 2.407, -1.902], "exact": [0.441, 2.324, -1.876]}  # theory.md §9
# theory.md §9, ADC on: max |e| after 20 s ~ 2e-5 rad on every joint; whole run ~ (1.0, 1.2, 0.6)e-3 rad;
# peak |u| ~ (53, 50, 21) N m.  ADC off: errors reach 0.31, 0.55, 0.62 rad.
E_AFTER_20S = 2e-5
E_WHOLE_RUN = np.array([1.0e-3, 1.2e-3, 0.6e-3])
PEAK_U = np.array([53.0, 50.0, 21.0])
E_ADC_OFF = np.array([0.31, 0.55, 0.62])
# theory.md §9: base attitude deviation ~ 2.4e-5 rad (paper mode), ~ 1.7e-6 rad (exact); momentum drift ~ 1e-8.
BASE_ATTITUDE = {"adc_on": 2.4e-5, "exact_adc_on": 1.7e-6}
MOMENTUM_DRIFT = 1e-8


def within_factor_2(value, spec):
    """``spec / 2 <= value <= 2 spec`` elementwise."""
    value, spec = np.asarray(value, float), np.asarray(spec, float)
    return bool(np.all((value >= 0.5 * spec) & (value <= 2.0 * spec)))


@pytest.fixture(scope="module")
def runs():
    return {case.name: run_case(case) for case in load(PAPER).cases}


def test_paper_toml_has_the_three_cases(runs):
    assert set(runs) == {"adc_on", "adc_off", "exact_adc_on"}


def test_adc_on_tracks(runs):
    for name in ("adc_on", "exact_adc_on"):
        s = runs[name].summary
        assert s["status"] == "ok"
        assert max(s["max_abs_joint_error_after_settle"]) <= 2 * E_AFTER_20S, name
        assert within_factor_2(s["max_abs_joint_error"], E_WHOLE_RUN), (name, s["max_abs_joint_error"])
        assert within_factor_2(s["peak_abs_u"], PEAK_U), (name, s["peak_abs_u"])


def test_adc_off_stalls_in_the_dead_zone(runs):
    s = runs["adc_off"].summary
    assert within_factor_2(s["max_abs_joint_error"], E_ADC_OFF), s["max_abs_joint_error"]
    # stalled: the joints barely move during the first 50 s while the plan does
    res = runs["adc_off"].result
    early = res.t <= 50
    assert np.abs(res.q[early, 3:] - res.q[0, 3:]).max() < 0.01
    assert np.abs(res.q_md[early][-1] - res.q_md[0]).min() > 0.1


def test_base_attitude_reactionless(runs):
    for name, spec in BASE_ATTITUDE.items():
        dev = runs[name].summary["base_attitude_max_deviation"]
        assert within_factor_2(dev, spec), (name, dev)


def test_momentum_conserved_and_energy_balanced(runs):
    for run in runs.values():
        s = run.summary
        assert max(s["momentum_max_drift"]) <= 2 * MOMENTUM_DRIFT  # theory.md §9
        assert s["energy_balance_max_residual_J"] <= 1e-7  # dT/dt = tau . qd_m, eq. (41)
        assert np.abs(run.result.energy).max() > 1e-4  # the robot does move


def test_plan_matches_spec(runs):
    for name, mode in (("adc_on", "paper"), ("exact_adc_on", "exact")):
        s = runs[name].summary
        np.testing.assert_allclose(s["plan_final_joints"], PLAN_END[mode], atol=1e-3)  # §9 gives 3 decimals
        assert max(s["plan_max_joint_accel_deg_s2"]) <= 0.05
        assert s["plan_accel_within_limit"]


def test_ee_speed_at_start(runs):
    """theory.md §9: 8.57 mm/s at t = 0 along the plan; 6.4-8.9 mm/s over the 66 s."""
    res = runs["adc_on"]
    from spacerobot.study.metrics import planned_ee_speed

    assert planned_ee_speed(res.robot, res.result)[0] * 1e3 == pytest.approx(8.57, abs=0.01)
    lo, hi = res.summary["ee_speed_min_max_mm_s"]
    assert 6.0 <= lo <= hi <= 10.0


@pytest.mark.parametrize("adc", [True, False])
def test_compiled_engine_matches_python_reference(adc):
    """The two paths agree over the whole 66 s paper case to <= 1e-9 on every channel."""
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
