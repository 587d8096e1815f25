"""Bad arguments raise ValueError naming the argument.

The Python API and the config share one set of messages: the config's is the
API's behind a ``section.`` prefix (tests/test_cli.py checks that side).
"""
import numpy as np
import pytest

from spacerobot import Robot, RobotParams
from spacerobot.model import _kernels
from spacerobot.study.batch import run_batch
from spacerobot.study.schema import ConfigError
from spacerobot.study.config import parse
from spacerobot.control.laws import NFTSMGains
from spacerobot.control.deadzone import DeadZone

Q = np.array([0, 0, -np.pi / 6, 0.8, 1.7, -2.65])


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda r: r.mass_matrix(np.zeros(5)), r"^q: must have shape \(6,\), got shape \(5,\)$"),
        (lambda r: r.mass_matrix(np.zeros((6, 1))), r"^q: must have shape"),
        (lambda r: r.mass_matrix(np.r_[Q[:5], np.nan]), r"^q\[5\]: must be finite, got nan$"),
        (lambda r: r.bias(Q, np.zeros(7)), r"^qd: must have shape"),
        (lambda r: r.bias(Q, [0, 0, np.inf, 0, 0, 0]), r"^qd\[2\]: must be finite, got inf$"),
        (lambda r: r.forward_dynamics(Q, np.zeros(6), np.zeros(6)), r"^tau: must have shape \(3,\)"),
        (lambda r: r.momentum(Q, "abc"), r'^qd: must be a real number or numeric vector, got "abc"$'),
        (lambda r: r.end_effector(None), r"^q: must be a real number or numeric vector, got None$"),
        (lambda r: r.mass_matrix(Q + 1j), r"^q: must be real \(not complex\)"),
        (lambda r: r.mass_matrix([1j, 0, 0, 0, 0, 0]), r"^q: must be real \(not complex\)"),
        (lambda r: r.kinetic_energy(Q, [True] * 6), r"^qd: must be numeric, got \[true, true"),
        (lambda r: r.mass_matrix([0, 0, None, 0, 0, 0]), r"^q: must be numeric"),
    ],
)
def test_bad_state_arguments(call, match):
    with pytest.raises(ValueError, match=match):
        call(Robot())


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(masses=(1430, 0.0, 22.5, 21.9)), r"^masses\[1\]: must be > 0, got 0.0$"),
        (dict(inertias=(7090, 0.42, -0.94, 0.63)), r"^inertias\[2\]: must be > 0"),
        (dict(lengths=(0.5, 0.36, 0.0, 0.64)), r"^lengths\[2\]: must be > 0"),
        (dict(com_offsets=(0.1, 0.9, 0.3)), r"^com_offsets: b2 = 0.9 lies outside the link"),
        (dict(com_offsets=(-0.1, 0.4, 0.3)), r"^com_offsets: b1 = -0.1"),
        (dict(masses=(1430, 35, 22.5)), r"^masses: the robot has 3 links \(from lengths\), so masses needs 4 values, got 3"),
        (dict(lengths=(0.5, 0.4, 0.3)), r"^masses: the robot has 2 links \(from lengths\), so masses needs 3 values, got 4"),
        (dict(tip_mass=-1.0), r"^tip_mass: must satisfy 0.0 <= tip_mass, got -1.0$"),
        (dict(tip_inertia="x"), r'^tip_inertia: must be a real number or numeric vector, got "x"$'),
        (dict(lengths=(0.5, 0.36, float("nan"), 0.64)), r"^lengths\[2\]: must be finite"),
        (dict(masses="heavy"), r"^masses: must be a real number or numeric vector"),
    ],
)
def test_bad_params(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RobotParams(**kwargs)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (dict(alpha=(2.0, -1.0, 2.0)), "alpha[1]: must be > 0, got -1.0"),
        (dict(gamma2=2.5), "gamma2: must satisfy 1.0 < gamma2 < 2.0, got 2.5"),
        (dict(gamma1=1.1), "gamma1: must satisfy 1.2222222222222223 < gamma1, got 1.1"),
        (dict(r1=0.5), "r1: must satisfy 1.0 < r1, got 0.5"),
        (dict(r2=1.5), "r2: must satisfy 0.0 < r2 < 1.0, got 1.5"),
        (dict(epsilon=0.0), "epsilon: must satisfy 0.0 < epsilon, got 0.0"),
        (dict(boundary_layer=-1e-4), "boundary_layer: must satisfy 0.0 <= boundary_layer, got -0.0001"),
        (dict(delta_hat0=(50.0, -1.0, 20.0)), "delta_hat0[1]: must be >= 0, got -1.0"),
        (dict(mu1=(2.0, 2.0)), "mu1: must have 3 values like alpha, got 2"),
        (dict(adc="yes"), "adc: must be true or false, got 'yes'"),
    ],
)
def test_gains_validate_at_construction_with_the_config_message(kwargs, message):
    with pytest.raises(ValueError) as api:
        NFTSMGains(**kwargs)
    assert str(api.value) == message
    # the config reports the very same text behind its section prefix
    key, value = next(iter(kwargs.items()))
    toml_value = list(value) if isinstance(value, tuple) else value
    if key == "adc":
        return  # the config rejects a non-boolean before NFTSMGains sees it
    if key in ("mu1", "epsilon"):
        return  # per-joint keys: the config sizes them and names the element (test_gain_transfer.py)
    with pytest.raises(ConfigError) as cfg:
        parse({"controller": {key: toml_value}})
    assert str(cfg.value) == f"controller.{message}"


def test_deadzone_validates_like_the_config():
    with pytest.raises(ValueError) as api:
        DeadZone(d_minus=(-35.0, 5.0, -15.0))
    assert str(api.value) == "d_minus[1]: must be < 0, got 5.0"
    with pytest.raises(ConfigError) as cfg:
        parse({"deadzone": {"d_minus": [-35, 5, -15]}})
    assert str(cfg.value) == "deadzone.d_minus[1]: must be < 0, got 5.0"


def test_run_batch_rejects_bad_threads_and_items_by_name():
    case = parse({"sim": {"T": 0.1}}).cases[0]
    with pytest.raises(TypeError, match=r"^threads: must be an integer, got float 2.0"):
        run_batch([case], threads=2.0)
    with pytest.raises(TypeError, match=r"^threads: must be an integer, got str"):
        run_batch([case], threads="2")
    with pytest.raises(TypeError, match=r"^cases\[1\]: must be a CaseConfig, got dict"):
        run_batch([case, {"sim": {}}], threads=1)
    with pytest.raises(TypeError, match=r"^cases: must be a sequence of CaseConfig"):
        run_batch(case, threads=1)
    with pytest.raises(ValueError, match=r"^threads: must be >= 1, got 0"):
        run_batch([case], threads=0)
    assert run_batch([case], threads=np.int64(1))[0].summary["status"] == "ok"


def test_defaults_are_table1_with_half_length_offsets():
    p = RobotParams()
    assert p.com_offsets == (0.18, 0.43, 0.32)
    assert p.masses == (1430.0, 35.0, 22.5, 21.9)  # m3 read as 21.9 kg, theory.md §9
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
