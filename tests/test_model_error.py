"""[model]: the robot as the onboard software knows it (docs/theory.md §1.5).

The plant keeps [robot]; the law computes D*, h* from the model at the
measured state (and the planner plans on it: tests/test_model_truth.py).  A wrong model must degrade tracking, and both loops must
agree on the mismatched case.
"""
import numpy as np
import pytest

from spacerobot.study.config import parse
from spacerobot.study.schema import ConfigError
from spacerobot.sim.engine import simulate_compiled
from spacerobot.study.case import build, run_case
from spacerobot.sim.reference import simulate

OFF = {"masses": [1430 * 0.9, 35 * 1.3, 22.5 * 0.7, 21.9 * 1.3], "inertias": [7090 * 1.1, 0.42 * 0.7, 0.94 * 1.3, 0.63 * 0.7]}


def test_model_defaults_to_the_plant_and_overrides_only_what_it_names():
    case = parse({"robot": {"masses": [1500, 30, 20, 20]}, "model": {"inertias": [7000, 0.4, 0.9, 0.6]}}).cases[0]
    assert case.model.masses == case.robot.masses == (1500.0, 30.0, 20.0, 20.0)
    assert case.model.inertias == (7000.0, 0.4, 0.9, 0.6) != case.robot.inertias
    assert not case.model_matches_plant
    assert parse({}).cases[0].model_matches_plant


def test_model_errors_name_the_key():
    with pytest.raises(ConfigError, match=r"^model\.masses\[2\]: must be > 0, got -1\.0$"):
        parse({"model": {"masses": [1430, 35, -1, 21.9]}})
    with pytest.raises(ConfigError, match=r"^cases\.a\.model\.mases: unknown key \(did you mean 'masses'\?\)$"):
        parse({"cases": {"a": {"model": {"mases": [1, 2, 3, 4]}}}})
    with pytest.raises(ConfigError, match=r"^model: expected a table, got 3$"):
        parse({"model": 3})


def test_controller_model_is_refused_as_an_unknown_key():
    """The model is [model] only: [controller.model], whatever it holds, is one unknown-key line naming it."""
    for table in ({"masses": [1430, 35, -1, 21.9]}, {"mases": [1, 2, 3, 4]}, 3, {}):
        with pytest.raises(ConfigError, match=r"^controller\.model: unknown key$"):
            parse({"controller": {"model": table}})
        with pytest.raises(ConfigError, match=r"^cases\.a\.controller\.model: unknown key$"):
            parse({"cases": {"a": {"controller": {"model": table}}}})


HALF = {"masses": [1430, 35 * 0.5, 22.5 * 0.5, 21.9 * 0.5], "inertias": [7090, 0.42 * 0.5, 0.94 * 0.5, 0.63 * 0.5]}
SMALL_DZ = {"deadzone": {"d_plus": [0.5] * 3, "d_minus": [-0.5] * 3}, "controller": {"delta_hat0": [1.0] * 3}}


def _run(model=None, base=None):
    doc = {"sim": {"T": 30.0}, **(base or {})}
    if model:
        doc["model"] = model
    return run_case(parse(doc).cases[0]).summary


def test_a_wrong_model_degrades_tracking():
    """Measured: with a 0.5 N m dead zone and delta_hat0 = 1 N m, max |e| after 20 s is 1.6e-8 rad with the
    exact model and 1.8e-6 rad with the arm's masses and inertias halved in the model."""
    exact, wrong = _run(base=SMALL_DZ), _run(HALF, base=SMALL_DZ)
    assert exact["model_matches_plant"] and not wrong["model_matches_plant"]
    assert wrong["status"] == "ok"
    e_exact, e_wrong = max(exact["max_abs_joint_error_after_settle"]), max(wrong["max_abs_joint_error_after_settle"])
    assert e_wrong > 10 * e_exact, (e_exact, e_wrong)
    # the plant is the same: momentum is still conserved (joint torques are internal)
    assert max(wrong["momentum_max_drift"]) <= 2e-8


def test_in_the_paper_case_the_switching_hides_model_error_after_the_transient():
    """With delta_hat0 above the dead zone (docs/theory.md §9) the +-delta_hat switching dominates: the error
    after 20 s stays ~1e-5 rad, but the initial transient grows (measured 1.0e-3 -> 1.9e-3 rad)."""
    exact, wrong = _run(), _run(HALF)
    assert max(wrong["max_abs_joint_error"]) > 1.5 * max(exact["max_abs_joint_error"])
    assert max(wrong["max_abs_joint_error_after_settle"]) < 4e-5


def test_engines_agree_with_a_mismatched_model():
    case = parse({"sim": {"T": 3.0}, "model": OFF}).cases[0]
    args = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    a, b = simulate_compiled(*args), simulate(*args)
    assert a.status == b.status == "ok"
    for name in ("q", "qd", "u", "tau", "delta_hat"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * max(1.0, np.abs(y).max()), err_msg=name)
    # and the model really entered: u differs from the matched-model run
    matched = parse({"sim": {"T": 3.0}}).cases[0]
    c = simulate_compiled(*build(matched), matched.initial.q, matched.initial.qd, 0.01, matched.sim.n_steps)
    assert np.abs(c.u - a.u).max() > 1e-3
