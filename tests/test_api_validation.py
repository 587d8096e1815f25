"""Bad arguments raise ValueError naming the argument (issue #2, item 4)."""
import numpy as np
import pytest

from spacerobot import Robot, RobotParams, _kernels

Q = np.array([0, 0, -np.pi / 6, 0.8, 1.7, -2.65])


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda r: r.mass_matrix(np.zeros(5)), r"^q must have shape \(6,\)"),
        (lambda r: r.mass_matrix(np.zeros((6, 1))), r"^q must have shape"),
        (lambda r: r.mass_matrix(np.r_[Q[:5], np.nan]), r"^q must be finite"),
        (lambda r: r.bias(Q, np.zeros(7)), r"^qd must have shape"),
        (lambda r: r.bias(Q, [0, 0, np.inf, 0, 0, 0]), r"^qd must be finite"),
        (lambda r: r.forward_dynamics(Q, np.zeros(6), np.zeros(6)), r"^tau must have shape \(3,\)"),
        (lambda r: r.momentum(Q, "abc"), r"^qd must be a numeric vector"),
        (lambda r: r.end_effector(None), r"^q must"),
    ],
)
def test_bad_state_arguments(call, match):
    with pytest.raises(ValueError, match=match):
        call(Robot())


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(masses=(1430, 0.0, 22.5, 21.9)), r"^masses must be > 0, got masses\[1\] = 0.0"),
        (dict(inertias=(7090, 0.42, -0.94, 0.63)), r"^inertias must be > 0"),
        (dict(lengths=(0.5, 0.36, 0.0, 0.64)), r"^lengths must be > 0"),
        (dict(com_offsets=(0.1, 0.9, 0.3)), r"^com_offsets: b2 = 0.9 lies outside the link"),
        (dict(com_offsets=(-0.1, 0.4, 0.3)), r"^com_offsets: b1 = -0.1"),
        (dict(masses=(1430, 35, 22.5)), r"^masses: the robot has 3 links \(from lengths\), so masses needs 4 values, got 3"),
        (dict(lengths=(0.5, 0.4, 0.3)), r"^masses: the robot has 2 links \(from lengths\), so masses needs 3 values, got 4"),
        (dict(tip_mass=-1.0), r"^tip_mass must be finite and >= 0"),
        (dict(lengths=(0.5, 0.36, float("nan"), 0.64)), r"^lengths must be finite"),
    ],
)
def test_bad_params(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RobotParams(**kwargs)


def test_defaults_are_table1_with_half_length_offsets():
    p = RobotParams()
    assert p.com_offsets == (0.18, 0.43, 0.32)
    assert p.masses == (1430.0, 35.0, 22.5, 21.9)  # m3 read as 21.9 kg, paper.md §6 item 12
    assert p.total_mass == pytest.approx(1509.4)


def test_outputs_are_fresh_arrays():
    r = Robot()
    a, b = r.mass_matrix(Q), r.mass_matrix(Q)
    a[0, 0] = -1
    assert b[0, 0] > 0


def test_too_long_chain_says_how_to_derive():
    n = _kernels.MAX_LINKS + 1
    params = RobotParams(lengths=(0.5,) * (n + 1), masses=(10.0,) * (n + 1), inertias=(1.0,) * (n + 1))
    with pytest.raises(ValueError, match=rf"ships kernels for n = 1\.\.{n - 1} only; run `make derive N_MAX={n}` and rebuild"):
        Robot(params)
