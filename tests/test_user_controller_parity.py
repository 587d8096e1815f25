"""The user-controller path is the same in both loops (spacerobot.control.protocols).

Each test runs one controller through the reference loop (:func:`spacerobot.sim.reference.simulate`) and the
compiled loop (:func:`spacerobot.sim.engine.simulate_compiled`) and checks what the controller was given
(time, measured state, reference type and values, its own state) and what was recorded (its state
before the call, its law parts), against the loop's own recorded channels and against each other.
"""
import math

import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.plan.capture import CapturePlanner, CaptureReference, Target
from spacerobot.control.laws import NFTSMController, NFTSMGains
from spacerobot.control.deadzone import DeadZone
from spacerobot.sim.engine import simulate_compiled
from spacerobot.plan.rns import RNSPlanner
from spacerobot.control.protocols import Reference
from spacerobot.sim.reference import simulate

Q0 = np.array([0.0, 0.0, -math.pi / 6, 0.8, 1.7, -2.65])
TINY = DeadZone(d_plus=(1e-9,) * 3, d_minus=(-1e-9,) * 3)
LOOPS = {"python": simulate, "compiled": simulate_compiled}


class PD:
    """u = D* (qdd_md + 8 ed + 16 e) + h*; state: the integral of |e| (updated as a new array)."""

    def __init__(self, robot):
        self.robot = robot
        self.init_calls = 0

    def initial_state(self):
        self.init_calls += 1
        return np.array([0.1, 0.2, 0.3])

    def __call__(self, t, q, qd, ref, z, h):
        D_star, h_star = self.robot.reduced_dynamics(q, qd)
        e, ed = ref.q_md - q[3:], ref.qd_md - qd[3:]
        return D_star @ (ref.qdd_md + 8.0 * ed + 16.0 * e) + h_star, z + h * np.abs(e)


class Recorder(PD):
    """PD that keeps what it was given: t, q, qd, the reference and the state (the objects themselves)."""

    def __init__(self, robot):
        super().__init__(robot)
        self.seen = []

    def __call__(self, t, q, qd, ref, z, h):
        self.seen.append((t, q, qd, ref, None if z is None else np.array(z, float)))
        return super().__call__(t, q, qd, ref, z, h)


class Vandal(PD):
    """PD that, after computing u, overwrites everything it was handed, and updates its state in place."""

    def __call__(self, t, q, qd, ref, z, h):
        u, z_next = super().__call__(t, q, qd, ref, z, h)
        q[:] = 7.0
        qd[:] = -3.0
        ref.q_md[:] = 0.0
        ref.qd_md[:] = 0.0
        ref.qdd_md[:] = 0.0
        z += z_next - z  # z += ...; return u, z: the common in-place update
        return u, z


def _rns(robot):
    return RNSPlanner(robot, np.array([0.03, 0.02, 0.02]), "paper")


def _agree(a, b, names=("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum")):
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-10 * max(1.0, np.abs(y).max()), err_msg=name)


@pytest.mark.parametrize("loop", list(LOOPS))
def test_edits_to_the_arrays_given_change_nothing(loop):
    """A controller that overwrites q, qd and the reference arrays after use runs exactly as one that
    does not (the plant, the plan and the records are untouched; momentum stays 0 to 1e-9)."""
    robot = Robot()
    run = LOOPS[loop]
    clean = run(robot, TINY, _rns(robot), PD(robot), Q0, np.zeros(6), 0.01, 200)
    vandal = run(robot, TINY, _rns(robot), Vandal(robot), Q0, np.zeros(6), 0.01, 200)
    assert clean.status == vandal.status == "ok"
    for name in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum"):
        np.testing.assert_array_equal(getattr(vandal, name), getattr(clean, name), err_msg=name)
    np.testing.assert_allclose(vandal.momentum, 0.0, atol=1e-9)


def test_an_in_place_state_update_records_the_state_before_the_call():
    """z += ...; return u, z: both loops record at row k the state the call at t_k was given,
    z_0 = initial_state() at row 0, and agree."""
    robot = Robot()
    a = simulate(robot, TINY, _rns(robot), Vandal(robot), Q0, np.zeros(6), 0.01, 100)
    b = simulate_compiled(robot, TINY, _rns(robot), Vandal(robot), Q0, np.zeros(6), 0.01, 100)
    _agree(a, b)
    for res in (a, b):
        np.testing.assert_array_equal(res.delta_hat[0], [0.1, 0.2, 0.3])
        e = np.abs(res.q[:, 3:] - res.q_md)
        expected = np.array([0.1, 0.2, 0.3]) + np.vstack([np.zeros(3), np.cumsum(0.01 * e[:-1], axis=0)])
        np.testing.assert_allclose(res.delta_hat, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("loop", list(LOOPS))
def test_what_the_controller_sees(loop):
    """Called at t = k h, with the measured (noisy) state, never the true one; a kept array is not
    overwritten by later steps; initial_state() is called once and its value recorded at row 0."""
    robot = Robot()
    rng = np.random.default_rng(4)
    n_steps = 60
    noise = (rng.normal(0, 1e-3, (n_steps + 1, 3)), rng.normal(0, 1e-2, (n_steps + 1, 3)))
    ctrl = Recorder(robot)
    res = LOOPS[loop](robot, TINY, _rns(robot), ctrl, Q0, np.zeros(6), 0.01, n_steps, noise=noise)
    assert res.status == "ok" and len(ctrl.seen) == n_steps + 1
    assert ctrl.init_calls == 1
    np.testing.assert_array_equal(res.delta_hat[0], [0.1, 0.2, 0.3])
    for k, (t, q, qd, ref, z) in enumerate(ctrl.seen):
        assert t == k * 0.01
        np.testing.assert_array_equal(q[:3], res.q[k, :3])  # base exact
        np.testing.assert_array_equal(q[3:], res.q[k, 3:] + noise[0][k])  # joints measured
        np.testing.assert_array_equal(qd[3:], res.qd[k, 3:] + noise[1][k])
        assert type(ref) is Reference
        np.testing.assert_array_equal(ref.q_md, res.q_md[k])
        np.testing.assert_array_equal(ref.qdd_md, res.qdd_md[k])
        np.testing.assert_array_equal(z, res.delta_hat[k])


def test_noisy_runs_agree_between_loops():
    robot = Robot()
    rng = np.random.default_rng(5)
    noise = (rng.normal(0, 1e-3, (101, 3)), rng.normal(0, 1e-2, (101, 3)))
    a = simulate(robot, TINY, _rns(robot), PD(robot), Q0, np.zeros(6), 0.01, 100, noise=noise)
    b = simulate_compiled(robot, TINY, _rns(robot), PD(robot), Q0, np.zeros(6), 0.01, 100, noise=noise)
    _agree(a, b)


def test_capture_planner_gives_its_own_reference_type_in_both_loops():
    """Under the capture planner the controller gets a CaptureReference whose sigma_min and damping
    are the recorded ones, in both loops (the compiled loop used to pass a plain Reference)."""
    robot = Robot()
    p0 = robot.end_effector(Q0)
    tg = Target(tuple(p0 + [0.3, 0.2]), (0.02, -0.01), 0.05, (-0.1, 0.05), 20.0)
    seen = {}
    for loop, run in LOOPS.items():
        P = CapturePlanner(robot, tg, Q0, gain=0.5, damping_threshold=2.0, damping_max=0.05)
        ctrl = Recorder(robot)
        res = run(robot, TINY, P, ctrl, Q0, np.zeros(6), 0.01, 50)
        assert res.status == "ok"
        for k, (_, _, _, ref, _) in enumerate(ctrl.seen):
            assert type(ref) is CaptureReference
            assert ref.sigma_min == res.sigma_min[k] and ref.damping == res.damping[k] > 0
        seen[loop] = res
    _agree(seen["python"], seen["compiled"], ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "sigma_min", "damping"))


class Shadow(NFTSMController):
    """A subclass of the built-in law (it runs as Python code in both loops)."""

    def __call__(self, t, q, qd, ref, z, h):
        return super().__call__(t, q, qd, ref, z, h)


def test_a_subclass_of_a_built_in_law_records_its_law_parts_in_both_loops():
    """u_eq, u_sw, s, sigma of the subclass are recorded in both loops (the compiled loop used to
    record NaN), equal to each other and to the built-in law's compiled run."""
    robot = Robot()
    gains = NFTSMGains()
    args = (robot, DeadZone(), _rns(robot))
    a = simulate(*args, Shadow(robot, gains, np.ones(3)), Q0, np.zeros(6), 0.01, 200)
    b = simulate_compiled(*args, Shadow(robot, gains, np.ones(3)), Q0, np.zeros(6), 0.01, 200)
    c = simulate_compiled(*args, NFTSMController(robot, gains, np.ones(3)), Q0, np.zeros(6), 0.01, 200)
    assert np.isfinite(a.parts).all() and np.isfinite(b.parts).all()
    for x, y in ((b, a), (b, c)):
        _agree(x, y, ("q", "qd", "u", "delta_hat"))
        np.testing.assert_allclose(x.parts, y.parts, rtol=0, atol=1e-8 * np.abs(y.parts).max())


class Short(PD):
    def initial_state(self):
        return np.array([0.5])

    def __call__(self, t, q, qd, ref, z, h):
        return super().__call__(t, q, qd, ref, 0.0, h)[0], z + h


class Stateless(PD):
    def initial_state(self):
        return None

    def __call__(self, t, q, qd, ref, z, h):
        assert z is None
        return super().__call__(t, q, qd, ref, 0.0, h)[0], None


@pytest.mark.parametrize("cls, first, last", [(Short, [0.5, 0.0, 0.0], [1.5, 0.0, 0.0]),
                                              (Stateless, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])])
def test_a_short_or_absent_state_is_recorded_with_zeros_in_both_loops(cls, first, last):
    """A state shorter than n is recorded with 0 for the missing entries, None (a stateless
    controller) as zeros; both runs complete ok and agree (C padded with 0 and Python with NaN, and
    None was 'diverged' in C and a TypeError in Python)."""
    robot = Robot()
    a = simulate(robot, TINY, _rns(robot), cls(robot), Q0, np.zeros(6), 0.01, 100)
    b = simulate_compiled(robot, TINY, _rns(robot), cls(robot), Q0, np.zeros(6), 0.01, 100)
    assert a.status == b.status == "ok"
    _agree(a, b)
    for res in (a, b):
        np.testing.assert_allclose(res.delta_hat[0], first)
        np.testing.assert_allclose(res.delta_hat[-1], last, atol=1e-12)
