"""The base attitude deviation as the engine's base-kind hook (theory.md §8; §10.1 for the spatial base).

Both loops record the deviation per row (``SimResult.attitude``): planar ``|th0(t) - th0(0)|``, spatial the
angle of ``R0(0)^T R0(t)`` in [0, pi] (engine_chain.h ``attitude_deviation``: 2 atan2(|v|, |w|) of the
relative quaternion; the reference loop :func:`spacerobot.model.family.attitude_deviation`).  Here the
compiled hook is held against the NumPy metric of the recorded quaternions on the spatial runs of the
agreement tests, a base that tumbles through pi, and a run cut short at a joint limit; the planar hook
equals the summary's NumPy and C numbers bit for bit; the spatial summary reads the hook.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from spacerobot.control.deadzone import DeadZone
from spacerobot.control.laws import BaselineController, ComputedTorqueGains
from spacerobot.model.family import attitude_angle, attitude_deviation
from spacerobot.model.robot import Robot
from spacerobot.plan.rns import RNSPlanner
from spacerobot.sim.engine import simulate_compiled
from spacerobot.sim.reference import simulate
from spacerobot.study.spatial_output import summarize as spatial_summarize
from test_spatial_engine_agreement import XI7, capture_planner, deadzone, nftsm, state


@pytest.fixture(scope="module")
def sat():
    from spacerobot.model.urdf import load_urdf
    from test_spatial_engine_agreement import EXAMPLES

    p = load_urdf(EXAMPLES / "seven_dof_satellite.urdf", spatial=True)
    return Robot(replace(p, joint_lower=None, joint_upper=None, joint_velocity=None))


def check_hook(res, tol=1e-12):
    """The recorded deviation equals the NumPy metric of the recorded quaternions, within [0, pi]."""
    ref = attitude_angle(res.q[:, 3:7])
    assert res.attitude is not None and res.attitude.shape == (res.t.size,)
    assert np.abs(res.attitude - ref).max() <= tol, np.abs(res.attitude - ref).max()
    assert (res.attitude >= 0).all() and (res.attitude <= math.pi).all()
    assert res.attitude[0] == 0.0


def test_spatial_hook_equals_the_numpy_metric_rns_and_capture(sat):
    runs = []
    cap, qc = capture_planner(sat, thr=0.05, lam_max=0.02)
    for planner, q0, qd0 in ((RNSPlanner(sat, XI7), *state(sat)), (cap, qc, np.zeros(sat.nv))):
        args = (sat, deadzone(), planner, nftsm(sat), q0, qd0, 0.01, 200)
        runs += [simulate(*args), simulate_compiled(*args)]
    for res in runs:
        assert res.status == "ok"
        check_hook(res)
        assert res.attitude.max() > 1e-6  # the initial base spin turns it: the metric is not trivially zero
    for ref, fast in (runs[:2], runs[2:]):
        assert np.abs(ref.attitude - fast.attitude).max() <= 1e-9 * max(1.0, ref.attitude.max())


def test_spatial_hook_through_pi_when_the_base_tumbles(sat):
    """A base spun at 1.2 rad/s turns through pi within 4 s: the angle rises to pi and falls, as 2 atan2(|v|, |w|)
    of the relative quaternion (w changes sign there)."""
    q0, qd0 = state(sat)
    qd0[3:6] = (0.7, -0.5, 0.8)  # |w_b| = 1.17 rad/s
    n = sat.n_joints
    law = BaselineController(sat, ComputedTorqueGains(kp=(1.0,) * n, kd=(1.0,) * n, lam=(1.0,) * n,
                                                     dz_inverse="none", delta_hat0=(0.0,) * n), k=(1.0,) * n)
    wall = DeadZone(k=(1.0,) * n, d_plus=(1e300,) * n, d_minus=(-1e300,) * n)  # no torque: a free tumble
    args = (sat, wall, RNSPlanner(sat, XI7), law, q0, qd0, 0.01, 400)
    fast, ref = simulate_compiled(*args), simulate(*args)
    for res in (fast, ref):
        check_hook(res)
        top = int(np.argmax(res.attitude))
        assert res.attitude[top] > math.pi - 0.02 and res.attitude[-1] < res.attitude[top] - 0.5  # through pi
    assert np.abs(fast.attitude - ref.attitude).max() <= 1e-9


def test_spatial_hook_ends_with_the_run_at_a_joint_limit(sat):
    p = sat.params
    q0, qd0 = state(sat)
    tight = Robot(replace(p, joint_velocity=(1.0,) * 6 + (0.9 * abs(qd0[-1]),)))  # joint 7 starts too fast
    res = simulate_compiled(tight, deadzone(), RNSPlanner(tight, XI7), nftsm(tight), q0, qd0, 0.01, 50)
    assert res.status == "limit" and res.attitude.shape == (res.t.size,) == (1,)


def test_spatial_summary_reads_the_hook(sat):
    res = simulate_compiled(sat, deadzone(), RNSPlanner(sat, XI7), nftsm(sat), *state(sat), 0.01, 200)
    s = spatial_summarize(sat, res)
    assert s["base_attitude_max_deviation"] == float(res.attitude.max())
    assert abs(s["base_attitude_max_deviation"] - attitude_angle(res.q[:, 3:7]).max()) <= 1e-12
    assert abs(np.linalg.norm(s["base_attitude_final_rotvec"]) - res.attitude[-1]) <= 1e-12
    # without the hook's rows the summary computes the same number from q
    s2 = spatial_summarize(sat, replace(res, attitude=None))
    assert abs(s2["base_attitude_max_deviation"] - s["base_attitude_max_deviation"]) <= 1e-12


def test_planar_hook_is_the_summary_s_number_bit_for_bit():
    from spacerobot.study.config import parse
    from spacerobot.study.case import run_case
    from spacerobot.study.metrics import summarize

    for engine in ("compiled", "python"):
        run = run_case(parse({"sim": {"T": 3.0, "engine": engine}}).cases[0])
        res = run.result
        assert res.attitude.tobytes() == np.abs(res.q[:, 2] - res.q[0, 2]).tobytes()
        assert res.attitude.tobytes() == attitude_deviation(run.robot, res.q).tobytes()
        assert res.q[0, 2] != 0.0 and res.attitude.max() > 0  # th0(0) = -pi/6: the offset matters
        for compiled in (True, False):
            s = summarize(run.robot, res, compiled=compiled)
            assert s["base_attitude_max_deviation"] == float(res.attitude.max())
