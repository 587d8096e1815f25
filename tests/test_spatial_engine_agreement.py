"""Compiled engine vs the Python reference loop on spatial robots, every branch (docs/theory.md §10.12).

The planar suites (test_engine_agreement.py, test_baseline_laws.py, test_input_limits.py,
test_user_controller_parity.py, test_model_error.py) hold the two loops together for planar
chains; this file does the same for a SpatialRobot plant (q = [r0, quat (x, y, z, w), th],
qd = [v_b, w_b, dth]): the NFTSM law with ADC on (sgn and boundary layer) and off,
computed torque and SMC with each dead-zone inverse (fixed and adapted), saturation,
sensor noise, a joint disturbance, a user controller (and one that fails:
controller_error), divergence, a model that differs from the plant (planner and law), and a
spatial chain that stays planar (one attitude row).  Every recorded channel is compared, and
each case asserts that its branch is taken.  The satellite here has its URDF's joint limits removed
(the divergence case would end at a rate limit first); the ``limit`` branch is held together in
tests/test_spatial_limits.py.
"""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from spatial_cases import planar_params_as_spatial, random_urdf
from spacerobot.control.actuation import ActuatorConfig, DisturbanceConfig
from spacerobot.control.deadzone import DeadZone
from spacerobot.control.laws import BaselineController, ComputedTorqueGains, NFTSMController, NFTSMGains, SMCGains
from spacerobot.model.robot import Robot
from spacerobot.model.urdf import load_urdf
from spacerobot.plan.rns import PLANAR_SPATIAL_ROWS, SPATIAL_ROWS, RNSPlanner
from spacerobot.sim.engine import simulate_compiled
from spacerobot.sim.reference import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
N = 7
Q7 = np.array([0.3, 0.6, -0.2, 1.2, 0.4, 0.8, -0.3])
XI7 = np.array([0.02, -0.015, 0.02, 0.01, -0.02, 0.015, 0.01])
DZ7 = np.array([20.0, 20.0, 10.0, 10.0, 2.0, 2.0, 0.5])  # [N m], in proportion to the reduced inertias at Q7
K7 = np.array([0.9, 1.1, 1.0, 1.2, 0.8, 1.0, 1.3])
CHANNELS = ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "joint_work", "parts")
STEPS = 200


@pytest.fixture(scope="module")
def sat():
    p = load_urdf(EXAMPLES / "seven_dof_satellite.urdf", spatial=True)
    return Robot(replace(p, joint_lower=None, joint_upper=None, joint_velocity=None))  # limits: test_spatial_limits.py


def deadzone(scale=1.0, k=K7):
    return DeadZone(k=tuple(k), d_plus=tuple(scale * DZ7), d_minus=tuple(-0.8 * scale * DZ7))


def state(robot, spin=True):
    """q0 (base turned, joints at Q7) and a non-zero initial velocity (so the momentum is not zero)."""
    q0 = robot.neutral()
    q0[:3] = (0.4, -0.2, 0.1)
    q0[3:7] = np.array([0.1, -0.2, 0.15, 0.96]) / np.linalg.norm([0.1, -0.2, 0.15, 0.96])
    q0[7:] = Q7
    qd0 = np.r_[0.002, -0.001, 0.003, (0.001, -0.002, 0.0015) if spin else (0, 0, 0), 0.3 * XI7]
    return q0, qd0


def nftsm(robot, adc=True, phi=0.0, dh0=1.2 * DZ7):
    g = NFTSMGains(alpha=(2.0, 2.5, 1.5, 2.0, 3.0, 2.0, 2.0), beta=(5.0, 4.5, 5.5, 5.0, 4.0, 5.0, 6.0),
                   mu1=(2.0,) * N, mu2=(2.0,) * N, delta_hat0=tuple(dh0), adc=adc, boundary_layer=phi, epsilon=0.8)
    return NFTSMController(robot, g, k=K7)


def assert_agree(ref, fast, steps=STEPS, status="ok"):
    assert ref.status == fast.status == status, (ref.status, fast.status, fast.message, ref.message)
    assert ref.steps == fast.steps
    if status == "ok":
        assert ref.steps == steps
    assert ref.q.shape[1] == 7 + N and ref.qd.shape[1] == 6 + N and ref.momentum.shape[1] == 6
    for f in CHANNELS:
        a, b = getattr(ref, f), getattr(fast, f)
        assert a.shape == b.shape, f
        pairs = zip(np.moveaxis(a, 1, 0), np.moveaxis(b, 1, 0)) if f == "parts" else [(a, b)]
        for j, (aj, bj) in enumerate(pairs):
            if f == "parts" and np.isnan(aj).all():
                assert np.isnan(bj).all()
                continue
            assert np.isfinite(aj).all(), (f, j)
            assert np.abs(aj - bj).max() <= 1e-9 * max(1.0, np.abs(aj).max()), (f, j, np.abs(aj - bj).max())


def both(*args, **kw):
    return simulate(*args, **kw), simulate_compiled(*args, **kw)


@pytest.mark.parametrize("adc, phi", [(True, 0.0), (True, 0.05), (False, 0.0)], ids=["adc-sgn", "adc-layer", "adc-off"])
def test_nftsm_agrees(sat, adc, phi):
    planner = RNSPlanner(sat, XI7)
    ctrl = nftsm(sat, adc, phi, dh0=0.3 * DZ7 if phi else 1.2 * DZ7)
    dz = deadzone()
    ref, fast = both(sat, dz, planner, ctrl, *state(sat), 0.01, STEPS)
    assert_agree(ref, fast)
    assert planner.rows == SPATIAL_ROWS
    tau = ref.tau  # all three regions of eq. (2)
    assert (tau > 0).any() and (tau < 0).any() and (tau == 0).any()
    if adc:
        assert np.all(ref.delta_hat[-1] > ref.delta_hat[0])
    else:
        assert np.all(ref.delta_hat == ref.delta_hat[0])
    if phi:
        sigma = ref.parts[:, 3]
        assert (np.abs(sigma) < phi).any() and (np.abs(sigma) > phi).any()  # sat(sigma / phi) on both pieces


BASELINES = {
    "ct-none": (ComputedTorqueGains, "none", False),
    "ct-switching": (ComputedTorqueGains, "switching", False),
    "ct-smooth-adapt": (ComputedTorqueGains, "smooth", True),
    "smc-switching-adapt": (SMCGains, "switching", True),
    "smc-smooth": (SMCGains, "smooth", False),
    "smc-none": (SMCGains, "none", False),
}


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_baseline_laws_agree(sat, name):
    cls, inverse, adapt = BASELINES[name]
    common = dict(lam=(2.0,) * N, dz_inverse=inverse, width=0.05, delta_hat0=tuple(DZ7), adapt=adapt, epsilon=0.5)
    gains = cls(kp=(4.0,) * N, kd=(4.0,) * N, **common) if cls is ComputedTorqueGains else cls(
        reach_gain=(0.05,) * N, phi=0.02, **common)
    ctrl = BaselineController(sat, gains, k=K7)
    ref, fast = both(sat, deadzone(), RNSPlanner(sat, XI7), ctrl, *state(sat), 0.01, STEPS)
    assert_agree(ref, fast)
    if inverse != "none":
        assert np.abs(ref.parts[:, 1]).max() > 0  # u_sw carries the dead-zone inverse
    if adapt:
        assert np.all(ref.delta_hat[-1] > ref.delta_hat[0])


def test_saturation_noise_disturbance_agree(sat):
    rng = np.random.default_rng(19)
    noise = (rng.normal(0, 1e-4, (STEPS + 1, N)), rng.normal(0, 1e-4, (STEPS + 1, N)))
    act = ActuatorConfig(u_max=tuple(1.1 * DZ7))
    dist = DisturbanceConfig(amplitude=tuple(0.2 * DZ7), frequency=(0.5,) * N, phase=tuple(np.linspace(0, 1, N)))
    ref, fast = both(sat, deadzone(), RNSPlanner(sat, XI7), nftsm(sat), *state(sat), 0.01, STEPS,
                     actuator=act, disturbance=dist, noise=noise)
    assert_agree(ref, fast)
    assert (np.abs(ref.u) == 1.1 * DZ7).any()  # saturated samples
    np.testing.assert_allclose(fast.q_meas, ref.q_meas, rtol=0, atol=1e-9)
    assert np.abs(ref.q_meas - ref.q[:, 7:]).max() > 0
    # the disturbance reaches tau where the dead zone outputs 0
    assert (ref.tau[ref.u == np.clip(ref.u, -0.8 * DZ7, DZ7)] != 0).any()


class SpatialPD:
    """A NumPy user controller on the joints q[7:], qd[6:] of a spatial state; fails at ``fail_at`` if given."""

    def __init__(self, fail_at=None):
        self.fail_at = fail_at

    def initial_state(self):
        return np.full(N, 0.5)

    def __call__(self, t, q, qd, ref, z, h):
        if self.fail_at is not None and t >= self.fail_at:
            raise RuntimeError("boom")
        e, ed = q[7:] - ref.q_md, qd[6:] - ref.qd_md
        assert q.shape == (7 + N,) and qd.shape == (6 + N,)
        return -4.0 * e - 2.0 * ed - 1.1 * DZ7 * np.sign(ed + 2 * e), z + h * np.abs(e)


def test_user_controller_and_controller_error_agree(sat):
    ref, fast = both(sat, deadzone(), RNSPlanner(sat, XI7), SpatialPD(), *state(sat), 0.01, STEPS)
    assert_agree(ref, fast)
    assert np.all(ref.delta_hat[-1] > ref.delta_hat[0])  # the user state is recorded
    ref, fast = both(sat, deadzone(), RNSPlanner(sat, XI7), SpatialPD(fail_at=0.5), *state(sat), 0.01, STEPS)
    assert_agree(ref, fast, status="controller_error")
    assert ref.steps == fast.steps == 49 and ref.message == fast.message and "SpatialPD" in fast.message


def test_divergence_agrees(sat):
    """A law with far too much gain on the light wrist joints diverges; both loops stop at the same row and value."""
    ctrl = BaselineController(sat, ComputedTorqueGains(kp=(4e4,) * N, kd=(3e3,) * N, lam=(2.0,) * N,
                                                       dz_inverse="none", delta_hat0=(0.0,) * N), k=(1.0,) * N)
    ref, fast = both(sat, deadzone(0.01, k=(1.0,) * N), RNSPlanner(sat, XI7), ctrl, *state(sat), 0.01, STEPS,
                     rate_limit=50.0)
    assert_agree(ref, fast, status="diverged")
    assert ref.diverged_at == fast.diverged_at
    rv, fv = ref.diverged_values, fast.diverged_values
    assert (rv["channel"], rv["index"], rv["reason"]) == (fv["channel"], fv["index"], fv["reason"])
    assert abs(rv["value"] - fv["value"]) <= 1e-9 * abs(rv["value"])
    assert ref.steps < STEPS


def test_model_differs_from_plant(sat, tmp_path):
    """theory.md §1.5: planner and law on a model ~10 % off the plant, in both loops alike."""
    from dataclasses import replace

    p = sat.params
    model = Robot(replace(p, base=replace(p.base, mass=1.1 * p.base.mass),
                          links=tuple(replace(l, mass=0.9 * l.mass) for l in p.links)))
    ref, fast = both(sat, deadzone(), RNSPlanner(model, XI7), nftsm(model), *state(sat), 0.01, STEPS)
    assert_agree(ref, fast)
    ref0 = simulate(sat, deadzone(), RNSPlanner(sat, XI7), nftsm(sat), *state(sat), 0.01, STEPS)
    assert np.abs(ref.qd_md - ref0.qd_md).max() > 1e-6  # the model's plan, not the plant's


def test_planar_spatial_chain_one_attitude_row(tmp_path):
    """A spatial chain that stays planar plans on the single w_z row (RNSPlanner.rows); both loops alike."""
    robot = Robot(planar_params_as_spatial(load_urdf(EXAMPLES / "four_link.urdf")))
    planner = RNSPlanner(robot, np.array([0.03, -0.02, 0.02, 0.01]))
    assert planner.rows == PLANAR_SPATIAL_ROWS
    n = robot.n_joints
    # the boundary layer: with sgn(sigma) this light, weakly coupled chain amplifies rounding (5e-8 in u by 2 s)
    g = NFTSMGains(alpha=(2.0,) * n, beta=(5.0,) * n, mu1=(2.0,) * n, mu2=(2.0,) * n, delta_hat0=(1.0,) * n,
                   boundary_layer=0.05)
    dz = DeadZone(k=(1.0,) * n, d_plus=(2.0,) * n, d_minus=(-2.0,) * n)
    q0 = robot.neutral()
    q0[7:] = np.linspace(0.5, -0.4, n)
    qd0 = np.r_[np.zeros(5), 0.002, np.linspace(0.01, -0.01, n)]
    ref = simulate(robot, dz, planner, NFTSMController(robot, g, k=(1.0,) * n), q0, qd0, 0.01, STEPS)
    fast = simulate_compiled(robot, dz, planner, NFTSMController(robot, g, k=(1.0,) * n), q0, qd0, 0.01, STEPS)
    assert ref.status == fast.status == "ok"
    for f in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "momentum", "energy"):
        a, b = getattr(ref, f), getattr(fast, f)
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(a).max()), f


def test_random_chain_agrees(tmp_path):
    """A random 5-joint chain (rpy offsets, full inertias, a fixed mid link): NFTSM + ADC, both loops alike."""
    robot = Robot(load_urdf(random_urdf(tmp_path / "r5.urdf", 5, seed=5)))
    n = robot.n_joints
    g = NFTSMGains(alpha=(2.0,) * n, beta=(5.0,) * n, mu1=(2.0,) * n, mu2=(2.0,) * n, delta_hat0=(0.5,) * n,
                   boundary_layer=0.05)
    dz = DeadZone(k=(1.0,) * n, d_plus=(0.4,) * n, d_minus=(-0.3,) * n)
    q0 = robot.neutral()
    q0[7:] = np.linspace(0.6, -0.5, n)
    qd0 = np.r_[0.01, 0.0, -0.01, 0.002, 0.001, -0.002, np.linspace(0.01, -0.02, n)]
    args = (robot, dz, RNSPlanner(robot, np.linspace(0.02, -0.02, n)), NFTSMController(robot, g, k=(1.0,) * n),
            q0, qd0, 0.01, 150)
    ref, fast = simulate(*args), simulate_compiled(*args)
    assert ref.status == fast.status == "ok"
    for f in CHANNELS[:-1]:
        a, b = getattr(ref, f), getattr(fast, f)
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(a).max()), f


# ------------------------------------------------------------------ the 3-D capture planner (theory.md (71)-(78))
QC = np.array([0.659, -1.746, 1.884, 1.834, 1.524, 1.736, -1.383])
OFFSET = np.array([0.0628, -0.0929, -0.0997])


def capture_planner(robot, model=None, thr=0.0, lam_max=0.0, null_gain=0.0, T_c=4.0):
    from spacerobot.plan.capture import SpatialCapturePlanner, SpatialTarget

    model = model or robot
    q0 = robot.neutral()
    q0[7:] = QC
    tgt = SpatialTarget(center=tuple(model.end_effector(q0) + OFFSET), velocity=(0.005, 0.005, -0.003),
                        spin_axis=(0.3, -0.2, 1.0), spin_rate=0.05, grasp_offset=(0.1, 0.0, 0.0), capture_time=T_c)
    return SpatialCapturePlanner(model, tgt, q0, gain=1.0, damping_threshold=thr, damping_max=lam_max,
                                 null_gain=null_gain), q0


@pytest.mark.parametrize("thr, lam_max, null_gain", [(0.0, 0.0, 0.0), (0.5, 0.05, 0.3)], ids=["exact", "damped-null"])
def test_capture_planner_matches_python(sat, thr, lam_max, null_gain):
    """qd_md, qdd_md and [sigma_min, lambda] of the C planner = SpatialCapturePlanner's at plan states along the plan."""
    from spacerobot.sim import _engine
    from spacerobot.sim.engine import case_struct
    from spacerobot.sim.rk4 import rk4_step

    planner, q0 = capture_planner(sat, thr=thr, lam_max=lam_max, null_gain=null_gain)
    case = case_struct(sat, deadzone(), planner, nftsm(sat), 0.01, 1, 1e3)
    z = planner.initial_state(QC)
    for k in range(120):
        if k % 30 == 0:
            qd, qdd, (sigma, lam) = planner._evaluate(k * 0.01, z, True)
            zd_c, qdd_c, info = _engine.capture_eval(case, q0, k * 0.01, z)
            assert np.abs(zd_c - qd).max() <= 1e-10 * np.abs(qd).max()
            assert np.abs(qdd_c - qdd).max() <= 1e-8 * np.abs(qdd).max()
            assert abs(info[0] - sigma) <= 1e-10 and abs(info[1] - lam) <= 1e-12
            assert (lam > 0) == (thr > 0)
        z = rk4_step(planner.derivative, k * 0.01, z, 0.01)


@pytest.mark.parametrize("thr, lam_max", [(0.0, 0.0), (0.5, 0.05)], ids=["exact", "damped"])
def test_capture_closed_loop_agrees(sat, thr, lam_max):
    """The 7-DoF satellite catches the drifting, spinning target: both loops alike on every channel, sigma and lambda."""
    planner, q0 = capture_planner(sat, thr=thr, lam_max=lam_max)
    dz = DeadZone(k=(1.0,) * N, d_plus=tuple(DZ7), d_minus=tuple(-DZ7))
    g = NFTSMGains(alpha=(2.0,) * N, beta=(5.0,) * N, mu1=(2.0,) * N, mu2=(2.0,) * N, delta_hat0=tuple(1.2 * DZ7))
    args = (sat, dz, planner, NFTSMController(sat, g, k=(1.0,) * N), q0, np.zeros(sat.nv), 0.01, 150)
    ref, fast = simulate(*args), simulate_compiled(*args)
    assert_agree(ref, fast, steps=150)
    for f in ("sigma_min", "damping"):
        a, b = getattr(ref, f), getattr(fast, f)
        assert a is not None and np.abs(a - b).max() <= 1e-9 * max(np.abs(a).max(), 1e-3), f
    assert (ref.damping > 0).any() == (thr > 0)


def test_capture_model_differs(sat):
    """theory.md §1.5: the capture plan on a model ~10 % off the plant, in both loops alike."""
    from dataclasses import replace

    p = sat.params
    model = Robot(replace(p, links=tuple(replace(l, mass=0.9 * l.mass) for l in p.links)))
    planner, q0 = capture_planner(sat, model=model)
    g = NFTSMGains(alpha=(2.0,) * N, beta=(5.0,) * N, mu1=(2.0,) * N, mu2=(2.0,) * N, delta_hat0=tuple(1.2 * DZ7))
    dz = DeadZone(k=(1.0,) * N, d_plus=tuple(DZ7), d_minus=tuple(-DZ7))
    args = (sat, dz, planner, NFTSMController(model, g, k=(1.0,) * N), q0, np.zeros(sat.nv), 0.01, 100)
    assert_agree(simulate(*args), simulate_compiled(*args), steps=100)
