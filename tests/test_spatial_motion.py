"""Spatial motion (docs/theory.md §10.6, §10.7, §10.10): the Lie-group step, conservation, the free-floating quintic, the planar special case."""
import numpy as np
import pytest

from spatial_cases import planar_to_spatial, random_state, random_urdf, rel_err, spatial_to_planar
from spacerobot import Robot, RobotParams
from spacerobot.sim.rk4 import integrate_fixed
from spacerobot.model import SpatialBody, SpatialLink, SpatialParams
from spacerobot.sim.rk4 import lie_rk4_step
from spacerobot.model.urdf import load_urdf

pin = pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def seven(tmp_path_factory):
    from spacerobot.testing.spatial_peers import pinocchio_spatial_model

    path = random_urdf(tmp_path_factory.mktemp("seven") / "r7.urdf", 7, seed=77)
    model, data = pinocchio_spatial_model(path)
    return Robot(load_urdf(path)), model, data


def test_integrate_difference_neutral_match_pinocchio(seven):
    robot, model, _ = seven
    np.testing.assert_array_equal(robot.neutral(), pin.neutral(model))
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, v = random_state(rng, 7, speed=2.0)
        q1 = robot.integrate(q, v, 0.7)
        np.testing.assert_allclose(q1, pin.integrate(model, q, 0.7 * v), rtol=0, atol=1e-13)
        np.testing.assert_allclose(robot.difference(q, q1), 0.7 * v, rtol=0, atol=1e-12)
        q2, _ = random_state(rng, 7)
        np.testing.assert_allclose(robot.difference(q, q2), pin.difference(model, q, q2), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match=r"q\[3:7\]: the base quaternion \(x, y, z, w\) must have unit norm"):
        robot.mass_matrix(np.r_[0, 0, 0, 0, 0, 0, 2.0, np.zeros(7)])


def test_66s_torque_run_conserves_momentum_and_energy(seven):
    """66 s of RK4 (RKMK, h = 0.01) with joint torques from rest: momentum drift <= 1e-8 of the arm's momentum, T = joint work.

    The joint work ``W = int tau . dth dt`` is a 14th velocity-like state
    stepped by the same RK4 weights, so ``T(66 s) = W(66 s)`` to the method's error.
    """
    robot, _, _ = seven
    n = 7
    amp = np.linspace(0.5, 0.125, n)  # [N m]: joint rates up to ~0.5 rad/s
    freq = 2 * np.pi / 66.0 * np.arange(1, n + 1)

    def tau(t):
        return amp * np.sin(freq * t)

    def f(t, q, va):  # va = [v, W]
        return np.r_[robot.forward_dynamics(q, va[:-1], tau(t)), tau(t) @ va[6:-1]]

    def integrate(q, dva):
        return robot.integrate(q, dva[:-1])

    q, va = robot.neutral(), np.zeros(robot.nv + 1)
    q[7:] = np.linspace(-0.5, 0.5, n)
    h, steps = 0.01, 6600
    mom0 = robot.momentum(q, va[:-1])
    drift, scale = 0.0, 0.0
    for k in range(steps):
        q, va = lie_rk4_step(f, k * h, q, va, h, integrate)
        v = va[:-1]
        arm = np.r_[np.zeros(6), v[6:]]
        scale = max(scale, np.linalg.norm(robot.mass_matrix(q)[:6] @ arm))  # the arm's share of the base-frame momentum
        drift = max(drift, np.linalg.norm(robot.momentum(q, v) - mom0))
    assert scale > 1.0  # the arm really moved
    assert drift <= 1e-8 * scale
    T = robot.kinetic_energy(q, va[:-1])
    assert T > 1e-2
    assert T == pytest.approx(va[-1], rel=1e-8)


def quintic(t, T=10.0):
    """s(t) = 10 x^3 - 15 x^4 + 6 x^5, x = t / T, and its first two derivatives."""
    x = min(max(t / T, 0.0), 1.0)
    return 10 * x**3 - 15 * x**4 + 6 * x**5, (30 * x**2 - 60 * x**3 + 30 * x**4) / T, (60 * x - 180 * x**2 + 120 * x**3) / T**2


def free_floating_run(mass_bias, integrate, q0, h, t_end=10.0):
    """Joints on the quintic (+45 deg each), the base free: D_b dv_b/dt = -D_bm ddth - h_b (momentum stays zero)."""
    n = q0.size - 7
    swing = np.full(n, np.pi / 4)

    def f(t, q, v):
        D, hb = mass_bias(q, v)
        _, _, s2 = quintic(t)
        ddth = swing * s2
        return np.r_[np.linalg.solve(D[:6, :6], -D[:6, 6:] @ ddth - hb[:6]), ddth]

    q, v = q0.copy(), np.zeros(6 + n)
    for k in range(int(round(t_end / h))):
        q, v = lie_rk4_step(f, k * h, q, v, h, integrate)
    return q, v


def test_free_floating_quintic_matches_converged_pinocchio(seven):
    """Base attitude after the 10 s quintic at h = 0.01 within 1e-6 rad of Pinocchio at h = 0.001; CoM fixed.

    Both runs use :func:`lie_rk4_step` (RKMK4); the reference takes Pinocchio's
    crba, nle and integrate, ours the generated kernels and SpatialRobot.integrate.
    """
    robot, model, data = seven
    q0 = robot.neutral()
    q0[7:] = np.linspace(-0.6, 0.6, 7)

    def pin_mass_bias(q, v):
        M = pin.crba(model, data, q)
        return np.triu(M) + np.triu(M, 1).T, pin.nonLinearEffects(model, data, q, v).copy()

    def pin_integrate(q, dv):
        return pin.integrate(model, q, dv)

    ref, _ = free_floating_run(pin_mass_bias, pin_integrate, q0, 0.001)
    ref2, _ = free_floating_run(pin_mass_bias, pin_integrate, q0, 0.002)
    converged = np.linalg.norm(pin.difference(model, ref2, ref)[3:6])
    assert converged <= 1e-9  # the reference is converged to far better than the tolerance

    ours, v = free_floating_run(lambda q, v: (robot.mass_matrix(q), robot.bias(q, v)), robot.integrate, q0, 0.01)
    attitude_error = np.linalg.norm(robot.difference(ref, ours)[3:6])
    turned = np.linalg.norm(robot.difference(q0, ours)[3:6])
    assert turned > 1e-3  # the base really turned (reaction of the arm)
    assert attitude_error <= 1e-6  # measured 7e-13 rad (order-4 RKMK; 1e-8 with the wrong-sign correction)
    np.testing.assert_allclose(ours[7:], q0[7:] + np.pi / 4, atol=1e-10)
    drift = np.linalg.norm(robot.center_of_mass(ours) - robot.center_of_mass(q0))
    moved = np.linalg.norm(robot.end_effector(ours) - robot.end_effector(q0))
    assert moved > 0.3 and drift <= 1e-10  # the CoM stays within 0.1 nm (measured 4e-13 m) while the tip moves > 0.3 m


def paper_as_spatial(params: RobotParams) -> SpatialParams:
    """The planar chain as a spatial one: z axes, offsets on x, inertias J about z (and J about x, y)."""
    l, b, m, J = params.lengths, params.com_offsets, params.masses, params.inertias
    links = []
    for i in range(1, params.n_links + 1):
        origin = l[0] if i == 1 else l[i - 1]
        links.append(SpatialLink(m[i], (b[i - 1], 0, 0), (J[i], 0, 0, J[i], 0, J[i]), origin_xyz=(origin, 0, 0), axis=(0, 0, 1)))
    return SpatialParams(SpatialBody(m[0], (0, 0, 0), (J[0], 0, 0, J[0], 0, J[0])), tuple(links), tip_xyz=(l[-1], 0, 0))


def test_planar_special_case_reproduces_the_planar_kernels():
    """The paper's 3-link robot as a spatial chain: the same ODE to rounding, so the same RK4 run to rounding."""
    planar = Robot(RobotParams())
    spatial = Robot(paper_as_spatial(RobotParams()))
    tau = np.array([0.5, -0.2, 0.1])

    def f_planar(t, x):
        return np.r_[x[6:], planar.forward_dynamics(x[:6], x[6:], tau * np.cos(0.3 * t))]

    def f_spatial(t, x):
        q, v = planar_to_spatial(x[:6], x[6:])
        a = spatial.forward_dynamics(q, v, tau * np.cos(0.3 * t))
        assert np.max(np.abs(a[[2, 3, 4]])) <= 1e-12 * np.max(np.abs(a))  # stays planar
        R = spatial.body_poses(q)[0][1]
        acc = R @ (a[:3] + np.cross(v[3:6], v[:3]))  # d/dt (R v_b)
        return np.r_[x[6:], acc[:2], a[5], a[6:]]

    x0 = np.r_[0.1, 0.2, -np.pi / 6, 0.8, 1.7, -2.65, 0.0, 0.0, 0.01, 0.2, -0.3, 0.4]
    xp = integrate_fixed(f_planar, x0, 0.01, 1000)
    xs = integrate_fixed(f_spatial, x0, 0.01, 1000)
    assert rel_err(xs, xp) <= 1e-11
    # and the spatial model's own Lie-group RK4 from the same start agrees to the integration error
    q, v = planar_to_spatial(x0[:6], x0[6:])
    for k in range(1000):
        q, v = lie_rk4_step(lambda t, qq, vv: spatial.forward_dynamics(qq, vv, tau * np.cos(0.3 * t)), k * 0.01, q, v, 0.01, spatial.integrate)
    qp, qdp = spatial_to_planar(q, v)
    np.testing.assert_allclose(np.r_[qp, qdp], xp[-1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(q[[2, 3, 4]], 0, atol=1e-13)


def test_lie_rk4_is_fourth_order(seven):
    """The RKMK step converges at order 4 on a tumbling, drifting robot: halving h divides the pose error by ~16.

    With the dexp^-1 correction of the stage increments dropped, or its 1/2
    bracket of the wrong sign (as first written), the order is 2 (ratio ~4).
    """
    robot, _, _ = seven
    q0, v0 = robot.neutral(), np.r_[0.8, -0.4, 0.3, 1.2, -0.7, 0.9, 0.1 * np.linspace(-1, 1, 7)]

    def f(t, q, v):
        return robot.forward_dynamics(q, v, np.zeros(7))

    def run(h, t_end=2.0):
        q, v = q0.copy(), v0.copy()
        for k in range(int(round(t_end / h))):
            q, v = lie_rk4_step(f, k * h, q, v, h, robot.integrate)
        return q

    ref = run(0.0025)
    errors = [np.linalg.norm(robot.difference(ref, run(h))) for h in (0.02, 0.01)]
    assert errors[0] / errors[1] > 12.0, errors
