"""The compiled engine on spatial robots (docs/theory.md §10.12): the Lie-group plant step, the 3-D RNS
planner, and the closed loop, against direct NumPy evaluations, Pinocchio, and physics.

The engine's spatial plant must be ``spacerobot.sim.rk4.lie_rk4_step`` with
``SpatialRobot.integrate`` (and, independently, Pinocchio's ``aba`` and
``integrate``); its planner ``qd_md = P xi``, ``qdd_md = Pdot xi`` with
``P = I - G_w^+ G_w`` of the MODEL (theory.md eq. (66), §1.5), evaluated here from
the SpatialRobot kernels with explicit matrices.
"""
import numpy as np
import pytest

from spatial_cases import random_state, random_urdf, rel_err
from spacerobot import Robot
from spacerobot.control.deadzone import DeadZone
from spacerobot.model.urdf import load_urdf
from spacerobot.plan.rns import RNSPlanner
from spacerobot.sim import _engine
from spacerobot.sim.engine import simulate_compiled
from spacerobot.sim.rk4 import lie_rk4_step, rk4_step


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    """Random spatial chains of 4 and 7 joints (offsets, rpy, full inertias, a fixed mid link)."""
    d = tmp_path_factory.mktemp("spatial_engine")
    paths = {n: random_urdf(d / f"r{n}.urdf", n, seed=40 + n) for n in (4, 7)}
    out = {n: Robot(load_urdf(p)) for n, p in paths.items()}
    out["urdf"] = paths
    return out


def spatial_rns(robot, xi):
    """The exact-row RNS plan on a spatial model."""
    return RNSPlanner(robot, np.asarray(xi, float))


def numpy_rns(robot, xi, q_m):
    """``qd_md = P xi``, ``qdd_md = Pdot xi`` by explicit matrices (theory.md eqs. (66), (69), (70)).

    ``G = D_b^-1 D_bm``, ``G_w = G[3:6]``, ``P = I - G_w^+ G_w`` with the
    pseudo-inverse ``G_w^+ = G_w^T (G_w G_w^T)^-1``; ``dG/dth_j = D_b^-1
    (dD_bm/dth_j - dD_b/dth_j G)``; ``Gdot_w = sum_j dG_w/dth_j qd_md,j``;
    ``Pdot = -G_w^+ Gdot_w P - (G_w^+ Gdot_w P)^T``.
    """
    q = robot.neutral()
    q[7:] = q_m
    D, dD = robot.mass_matrix(q), robot.mass_matrix_partials(q)
    Db, Dbm = D[:6, :6], D[:6, 6:]
    G = np.linalg.solve(Db, Dbm)
    Gw = G[3:]
    pinv = Gw.T @ np.linalg.inv(Gw @ Gw.T)
    P = np.eye(robot.n_joints) - pinv @ Gw
    qd = P @ xi
    dG = [np.linalg.solve(Db, dDj[:6, 6:] - dDj[:6, :6] @ G) for dDj in dD]
    Gwd = sum(dGj[3:] * qd[j] for j, dGj in enumerate(dG))
    X = pinv @ Gwd @ P
    return qd, (-X - X.T) @ xi, P, Gw


def rns_case(robot, xi, model=None):
    """The engine's case fields for an RNS plan on ``model`` (default the plant)."""
    from spacerobot.sim.engine import case_struct

    ctrl = _zero_law(robot.n_joints)
    case = case_struct(robot, _deadzone(robot.n_joints), spatial_rns(model or robot, xi), ctrl, 0.01, 1, 1e3)
    return case


class _zero_law:
    """A user controller commanding constant joint torques ``u`` (before the dead zone)."""

    def __init__(self, n, u=None):
        self.u = np.zeros(n) if u is None else np.asarray(u, float)

    def initial_state(self):
        return np.zeros(self.u.size)

    def __call__(self, t, q, qd, ref, z, h):
        return self.u.copy(), z


def _deadzone(n, d=1e-3):
    return DeadZone(k=(1.0,) * n, d_plus=(d,) * n, d_minus=(-d,) * n)


@pytest.mark.parametrize("n", [4, 7])
def test_plant_is_lie_rk4_step_and_pinocchio(robots, n):
    """200 steps under a constant tau: the C plant equals lie_rk4_step + SpatialRobot, and Pinocchio's aba + integrate."""
    pin = pytest.importorskip("pinocchio")
    from spacerobot.testing.spatial_peers import pinocchio_spatial_model

    robot = robots[n]
    rng = np.random.default_rng(n)
    q0, v0 = random_state(rng, n, speed=0.5)
    tau = rng.uniform(-5, 5, n)
    h, steps = 0.01, 200
    x = _engine.spatial_plant_run(n, robot.p, np.r_[q0, v0], tau, h, steps)
    q, v = q0, v0
    for k in range(steps):
        q, v = lie_rk4_step(lambda t, qq, vv: robot.forward_dynamics(qq, vv, tau), k * h, q, v, h, robot.integrate)
    assert rel_err(x[: robot.nq], q) < 1e-12 and rel_err(x[robot.nq:], v) < 1e-12
    assert abs(np.linalg.norm(x[3:7]) - 1.0) < 1e-15  # renormalised
    # an independent oracle: Pinocchio's ABA and exp map in the same RKMK step
    model, data = pinocchio_spatial_model(robots["urdf"][n])
    qp, vp = q0, v0
    for k in range(steps):
        qp, vp = lie_rk4_step(lambda t, qq, vv: pin.aba(model, data, qq, vv, np.r_[np.zeros(6), tau]).copy(), k * h, qp, vp, h,
                              lambda qq, dv: pin.integrate(model, qq, dv))
    assert rel_err(x[: robot.nq], qp) < 1e-9 and rel_err(x[robot.nq:], vp) < 1e-9


@pytest.mark.parametrize("n", [4, 7])
def test_rns_planner_matches_numpy_and_keeps_the_base_still(robots, n):
    """qd_md, qdd_md of the C planner = the explicit-matrix formulas; G_w qd_md = 0; Pdot xi = d/dt (P xi) along the plan."""
    robot = robots[n]
    rng = np.random.default_rng(10 + n)
    xi = rng.uniform(-0.05, 0.05, n)
    case = rns_case(robot, xi)
    for _ in range(5):
        q_m = rng.uniform(-np.pi, np.pi, n)
        qd, qdd = _engine.rns_eval(case, q_m)
        qd_np, qdd_np, P, Gw = numpy_rns(robot, xi, q_m)
        assert rel_err(qd, qd_np) < 1e-12, "qd_md"
        assert rel_err(qdd, qdd_np) < 1e-9, "qdd_md"
        # reactionless: w_b = -G_w qd_md vanishes to rounding (G_w entries ~ 1e-2..1)
        assert np.abs(Gw @ qd).max() < 1e-14 * np.abs(Gw).max() * np.abs(xi).max() * n * 10
        # analytic Pdot xi against a central difference of P(q(t)) xi along the plan
        e = 1e-5
        fd = (_engine.rns_eval(case, q_m + e * qd)[0] - _engine.rns_eval(case, q_m - e * qd)[0]) / (2 * e)
        assert rel_err(qdd, fd) < 1e-6
        assert np.abs(qdd).max() > 0


def test_rns_planner_uses_the_model_not_the_plant(robots, tmp_path):
    """theory.md §1.5: the planner's rows come from its own robot; a heavier model gives another plan."""
    robot = robots[4]
    heavy = Robot(load_urdf(random_urdf(tmp_path / "h4.urdf", 4, seed=99)))
    xi = np.array([0.03, -0.02, 0.02, 0.01])
    q_m = np.array([0.3, -0.5, 0.8, 0.1])
    qd_plant = _engine.rns_eval(rns_case(robot, xi), q_m)[0]
    qd_model = _engine.rns_eval(rns_case(robot, xi, model=heavy), q_m)[0]
    assert rel_err(qd_model, numpy_rns(heavy, xi, q_m)[0]) < 1e-12
    assert rel_err(qd_model, qd_plant) > 1e-3


def test_closed_loop_plant_momentum_and_plan_state(robots):
    """A constant-torque user law on the 7-joint chain: q, qd = lie_rk4_step's; momentum = SpatialRobot.momentum;
    energy; joint work; q_md = RK4 of z' = P(z) xi from the NumPy planner."""
    robot = robots[7]
    n, h, steps = 7, 0.01, 150
    rng = np.random.default_rng(3)
    q0, v0 = random_state(rng, n, speed=0.3)
    u = rng.uniform(-4, 4, n)
    xi = rng.uniform(-0.04, 0.04, n)
    dz = _deadzone(n)
    res = simulate_compiled(robot, dz, spatial_rns(robot, xi), _zero_law(n, u), q0, v0, h, steps)
    assert res.status == "ok" and res.q.shape == (steps + 1, 7 + n) and res.qd.shape == (steps + 1, 6 + n)
    assert res.momentum.shape == (steps + 1, 6) and res.energy.shape == (steps + 1,)
    tau = dz(u)
    np.testing.assert_array_equal(res.tau, np.tile(tau, (steps + 1, 1)))
    q, v, z = q0, v0, q0[7:].copy()
    work = 0.0
    for k in range(steps + 1):
        assert rel_err(res.q[k], q) < 1e-12 and rel_err(res.qd[k], v) < 1e-12, k
        assert rel_err(res.momentum[k], robot.momentum(q, v)) < 1e-12
        assert abs(res.energy[k] - robot.kinetic_energy(q, v)) < 1e-12 * robot.kinetic_energy(q, v)
        assert rel_err(res.q_md[k], z) < 1e-12
        assert abs(res.joint_work[k] - work) < 1e-9 * max(abs(work), 1.0)
        if k == steps:
            break
        qn, v = lie_rk4_step(lambda t, qq, vv: robot.forward_dynamics(qq, vv, tau), k * h, q, v, h, robot.integrate)
        work += tau @ (qn[7:] - q[7:])
        q = qn
        z = rk4_step(lambda t, zz: numpy_rns(robot, xi, zz)[0], k * h, z, h)
    # momentum is conserved (joint torques are internal) to the method's rounding
    p0 = np.abs(res.momentum[0]).max()
    assert np.abs(res.momentum - res.momentum[0]).max() < 1e-9 * p0


def test_spatial_refusals(robots):
    """Paper rows and capture are refused for spatial robots, with one line naming the problem."""
    from spacerobot.sim.engine import case_struct

    robot = robots[4]
    planner = spatial_rns(robot, np.zeros(4))
    planner.mode = "paper"
    with pytest.raises(ValueError, match="exact attitude rows"):
        case_struct(robot, _deadzone(4), planner, _zero_law(4), 0.01, 1, 1e3)
    with pytest.raises(ValueError, match="both be planar or both spatial"):
        case_struct(robot, _deadzone(4), RNSPlanner(Robot(), np.zeros(3), "exact"), _zero_law(4), 0.01, 1, 1e3)


@pytest.mark.parametrize("adc, phi", [(True, 0.0), (True, 0.01), (False, 0.0)])
def test_nftsm_law_on_spatial_states(robots, adc, phi):
    """The compiled NFTSM + ADC law (the planar law's code, sized by the base-kind hooks) at spatial states equals
    the Python law evaluated on the spatial reduced dynamics (theory.md §10.8: D*, h* with a 6-DoF base)."""
    from spacerobot.control.laws import NFTSMController, NFTSMGains
    from spacerobot.control.protocols import Reference
    from spacerobot.sim.engine import case_struct

    robot = robots[7]
    n = 7
    rng = np.random.default_rng(5)
    gains = NFTSMGains(alpha=tuple(rng.uniform(1, 3, n)), beta=tuple(rng.uniform(4, 6, n)), mu1=(2.0,) * n,
                       mu2=(1.5,) * n, delta_hat0=(1.0,) * n, adc=adc, boundary_layer=phi)
    k = rng.uniform(0.8, 1.5, n)
    ctrl = NFTSMController(robot, gains, k)
    case = case_struct(robot, _deadzone(n), spatial_rns(robot, np.zeros(n)), ctrl, 0.01, 1, 1e3)
    for _ in range(5):
        q, v = random_state(rng, n, speed=0.2)
        q_md, qd_md, qdd_md = q[7:] + rng.normal(0, 0.05, n), v[6:] + rng.normal(0, 0.05, n), rng.normal(0, 0.1, n)
        dhat = rng.uniform(0, 3, n)
        u_c, d_c = _engine.control_law(case, q, v, q_md, qd_md, qdd_md, dhat)
        u_p, _, _, _, sigma = ctrl.law(q, v, Reference(q_md, qd_md, qdd_md), dhat)
        assert rel_err(u_c, u_p) < 1e-12
        np.testing.assert_allclose(d_c, dhat + 0.01 * np.asarray(gains.epsilon) * np.abs(sigma) if adc else dhat, rtol=1e-12)
