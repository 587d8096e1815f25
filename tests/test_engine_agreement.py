"""Compiled engine (engine.c, engine_chain.h) vs the Python reference loop (sim.py) over every branch.

Branches: planner mode ``paper`` / ``exact`` (docs/theory.md §3); dead zone eq. (2)
with asymmetric breakpoints, slopes k != 1 and all three regions (u > d+,
u < d-, band); controller k != 1 (``u = k^-1 (u1 + u2)``, eq. (45)); ADC on / off;
``sgn(sigma)`` and the boundary layer ``sat(sigma / phi)`` with samples inside
and outside the layer; a non-zero initial velocity (so the momentum is not zero).
Every recorded channel is compared, including the law's (u1, u2, s, sigma) per step.
Each case is short (3 s) but the assertions below show its branches are taken.
"""
import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.control.laws import NFTSMController, NFTSMGains
from spacerobot.control.deadzone import DeadZone
from spacerobot.sim.engine import simulate_compiled
from spacerobot.plan.rns import RNSPlanner
from spacerobot.sim.reference import simulate

Q0 = np.array([0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65])
QD0 = np.array([0.002, -0.001, 0.003, 0.4, -0.5, 0.6])
K = (0.8, 1.25, 2.0)
DZ = DeadZone(k=K, d_plus=(20.0, 30.0, 8.0), d_minus=(-35.0, -15.0, -12.0))
GAINS = dict(alpha=(1.5, 2.5, 3.0), beta=(4.0, 6.0, 5.5), mu1=(1.0, 3.0, 2.0), mu2=(2.5, 1.0, 1.5), epsilon=0.8)
CHANNELS = ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "joint_work", "parts")
# (mode, adc, boundary layer phi, delta_hat0).  With phi > 0 the layer is a linear
# gain delta_hat / phi on sigma; a small delta_hat keeps that loop well conditioned
# (a stiff in-layer loop amplifies rounding, and the two loops would part by
# chaos, not by a difference in the law).
CASES = {
    "paper-adc-sgn": ("paper", True, 0.0, (40.0, 35.0, 25.0)),
    "exact-adc-sgn": ("exact", True, 0.0, (40.0, 35.0, 25.0)),
    "paper-adc-layer": ("paper", True, 0.005, (3.0, 2.0, 1.0)),
    "exact-adc-layer": ("exact", True, 0.005, (3.0, 2.0, 1.0)),
    "paper-off": ("paper", False, 0.0, (40.0, 35.0, 25.0)),
    "exact-off": ("exact", False, 0.005, (40.0, 35.0, 25.0)),
}


def run_both(mode, adc, phi, delta_hat0, n_steps=300):
    robot = Robot()
    planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]), mode)
    ctrl = NFTSMController(robot, NFTSMGains(adc=adc, boundary_layer=phi, delta_hat0=delta_hat0, **GAINS), k=K)
    args = (robot, DZ, planner, ctrl, Q0, QD0, 0.01, n_steps)
    return simulate(*args), simulate_compiled(*args), planner, ctrl


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    return request.param, CASES[request.param], run_both(*CASES[request.param])


def test_every_channel_agrees(case):
    _, _, (ref, fast, _, _) = case
    assert ref.status == fast.status == "ok" and ref.steps == fast.steps == 300
    for f in CHANNELS:
        a, b = getattr(ref, f), getattr(fast, f)
        # parts = the law's (u1, u2, s, sigma) per step: each on its own scale
        for j, (aj, bj) in enumerate(zip(np.moveaxis(a, 1, 0), np.moveaxis(b, 1, 0))) if f == "parts" else [(0, (a, b))]:
            assert np.isfinite(aj).all()
            assert np.abs(aj - bj).max() <= 1e-9 * max(1.0, np.abs(aj).max()), (f, j)


def test_branches_are_exercised(case):
    _, (mode, adc, phi, _), (ref, _, planner, ctrl) = case
    tau = ref.tau
    # all three regions of eq. (2) occur (over the joints) ...
    assert (tau > 0).any() and (tau < 0).any() and (tau == 0).any()
    if adc and phi == 0:
        # ... and with the switching ADC on every joint
        assert (tau > 0).any(axis=0).all() and (tau < 0).any(axis=0).all() and (tau == 0).any(axis=0).all()
    assert np.abs(ref.qd[0]).min() > 0 and np.abs(ref.momentum[0]).max() > 1e-3  # non-zero initial velocity
    assert planner.mode == mode
    if adc:
        assert np.all(ref.delta_hat[-1] > ref.delta_hat[0])  # the estimate adapts
    else:
        assert np.all(ref.delta_hat == ref.delta_hat[0])
    if phi > 0 and adc:
        sigma = np.array([ctrl.law(ref.q[k], ref.qd[k], planner.reference(0.0, ref.q_md[k]), ref.delta_hat[k])[4]
                          for k in range(ref.t.size)])
        inside = np.abs(sigma) < phi
        assert inside.any(axis=0).all() and (~inside).any(axis=0).all()  # sat(sigma/phi) on both of its pieces
