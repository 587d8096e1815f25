"""Config for any chain length: n from robot.lengths, per-joint scalars, defaults only where they apply."""
import pytest

from spacerobot.study.schema import ConfigError
from spacerobot.study.config import parse

TWO = {"lengths": [0.5, 0.8, 0.6], "masses": [1000, 20, 15], "inertias": [5000, 0.5, 0.3]}


def test_n_is_inferred_and_per_joint_scalars_broadcast():
    case = parse({
        "robot": TWO,
        "deadzone": {"d_plus": 10.0},
        "controller": {"beta": 5, "delta_hat0": [12, 12]},
        "planner": {"xi": [0.02, -0.01]},
        "initial": {"q": [0, 0, 0.1, 0.5, 1.0]},
    }).cases[0]
    assert case.robot.n_links == 2
    assert case.deadzone.d_plus == (10.0, 10.0) and case.deadzone.d_minus == (-10.0, -10.0)  # -d_plus
    assert case.deadzone.k == (1.0, 1.0)  # a paper default that is the same for every joint
    assert case.controller.beta == (5.0, 5.0) and case.controller.alpha == (2.0, 2.0)
    assert case.initial.qd == (0.0,) * 5


def test_paper_defaults_that_differ_per_joint_must_be_set_and_are_listed():
    with pytest.raises(ConfigError) as err:
        parse({"robot": TWO})
    assert str(err.value) == (
        "robot.lengths: the robot has 2 links, and the paper's 3-link defaults do not apply to: "
        "deadzone.d_plus (2 values), planner.xi (2 values), controller.beta (2 values), "
        "controller.delta_hat0 (2 values), initial.q (5 values); set them"
    )


def test_a_wrong_size_names_the_key_and_the_link_count():
    with pytest.raises(ConfigError, match=r"^robot\.masses: the robot has 2 links \(from robot\.lengths\), so robot\.masses needs 3 values, got 4$"):
        parse({"robot": {**TWO, "masses": [1, 2, 3, 4]}})
    with pytest.raises(ConfigError, match=r"^cases\.a\.deadzone\.k: the robot has 3 links .* needs 3 values, got 2$"):
        parse({"cases": {"a": {"deadzone": {"k": [1, 1]}}}})
    with pytest.raises(ConfigError, match=r"^robot\.lengths: expected l0 and at least one link length, got 1 value"):
        parse({"robot": {"lengths": [0.5]}})
    with pytest.raises(ConfigError, match=r"^robot\.lengths: expected a list of n\+1 numbers, got 0\.5$"):
        parse({"robot": {"lengths": 0.5}})


def test_the_paper_case_is_unchanged_by_the_generalisation():
    case = parse({}).cases[0]
    assert case.robot.n_links == 3 and case.deadzone.d_minus == (-35.0, -45.0, -15.0)
    assert case.controller.beta == (5.0, 4.5, 5.0) and case.planner.xi == (0.03, 0.02, 0.02)
