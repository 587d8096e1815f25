"""Spatial kernels (docs/theory.md §10.1-§10.3) against Pinocchio and MuJoCo, n = 1..7, random robots and states, <= 1e-9 relative.

Each robot is a URDF with random axes, joint origins (xyz, rpy), inertial
origins (xyz, rpy) and full inertia tensors, a 12 kg box on a fixed joint on
link 1 and a 25 kg body on a fixed joint at the tip (tests/spatial_cases.py).
Pinocchio reads the URDF itself; MuJoCo gets an MJCF of the same URDF with the
fixed links as welded bodies, so neither oracle shares our lumping.
"""
import numpy as np
import pytest

from spatial_cases import random_state, random_urdf, rel_err
from spacerobot import Robot
from spacerobot.model.urdf import load_urdf

pin = pytest.importorskip("pinocchio")

RTOL = 1e-9
SIZES = range(1, 8)
ROBOTS = (0, 1)
STATES = 4


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    from spacerobot.testing.spatial_peers import MujocoSpatial, pinocchio_spatial_model

    out = {}
    folder = tmp_path_factory.mktemp("spatial")
    for n in SIZES:
        for k in ROBOTS:
            path = random_urdf(folder / f"r{n}_{k}.urdf", n, seed=100 * n + k)
            model, data = pinocchio_spatial_model(path)
            out[n, k] = (path, Robot(load_urdf(path)), model, data, MujocoSpatial(path))
    return out


def states(n, k):
    rng = np.random.default_rng(1000 * n + k)
    for _ in range(STATES):
        q, v = random_state(rng, n)
        yield q, v, rng.normal(scale=5.0, size=n)


@pytest.mark.parametrize("k", ROBOTS)
@pytest.mark.parametrize("n", SIZES)
def test_dynamics_match_pinocchio(cases, n, k):
    _, robot, model, data, _ = cases[n, k]
    assert (robot.nq, robot.nv) == (model.nq, model.nv) == (7 + n, 6 + n)
    for q, v, tau in states(n, k):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert rel_err(robot.mass_matrix(q), M) <= RTOL
        assert rel_err(robot.bias(q, v), pin.nonLinearEffects(model, data, q, v)) <= RTOL
        acc = pin.aba(model, data, q, v, np.r_[np.zeros(6), tau])
        assert rel_err(robot.forward_dynamics(q, v, tau), acc) <= RTOL
        assert robot.kinetic_energy(q, v) == pytest.approx(pin.computeKineticEnergy(model, data, q, v), rel=RTOL)


@pytest.mark.parametrize("k", ROBOTS)
@pytest.mark.parametrize("n", SIZES)
def test_kinematics_and_momentum_match_pinocchio(cases, n, k):
    from spacerobot.testing.spatial_peers import pinocchio_momentum

    _, robot, model, data, _ = cases[n, k]
    tip = model.getFrameId("tip")
    links = [model.getFrameId(name) for name in ["base"] + [f"link{i}" for i in range(1, n + 1)]]
    for q, v, _ in states(n, k):
        pin.framesForwardKinematics(model, data, q)
        p, R = robot.end_effector_pose(q)
        assert rel_err(p, data.oMf[tip].translation) <= RTOL and rel_err(robot.end_effector(q), p) == 0
        assert np.max(np.abs(R - data.oMf[tip].rotation)) <= RTOL
        J = pin.computeFrameJacobian(model, data, q, tip, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        assert rel_err(robot.end_effector_jacobian(q), J) <= RTOL
        for (o, Rb), fid in zip(robot.body_poses(q), links):
            assert rel_err(o, data.oMf[fid].translation) <= RTOL
            assert np.max(np.abs(Rb - data.oMf[fid].rotation)) <= RTOL
        assert rel_err(robot.momentum(q, v), pinocchio_momentum(model, data, q, v)) <= RTOL
        assert rel_err(robot.center_of_mass(q), pin.centerOfMass(model, data, q)) <= RTOL


@pytest.mark.parametrize("n", SIZES)
def test_mass_matrix_partials_match_pinocchio_differences(cases, n):
    """dD/dth_k against central differences of pinocchio.crba (step 1e-5: truncation ~1e-10 relative)."""
    _, robot, model, data, _ = cases[n, 0]

    def crba(q):
        M = pin.crba(model, data, q).copy()
        return np.triu(M) + np.triu(M, 1).T

    for q, _, _ in states(n, 0):
        dD = robot.mass_matrix_partials(q)
        for j in range(n):
            e = np.zeros(7 + n)
            e[7 + j] = 1e-5
            fd = (crba(q + e) - crba(q - e)) / 2e-5
            assert rel_err(dD[j], fd) <= 1e-7


@pytest.mark.parametrize("k", ROBOTS)
@pytest.mark.parametrize("n", SIZES)
def test_dynamics_match_mujoco(cases, n, k):
    pytest.importorskip("mujoco")
    _, robot, _, _, mj = cases[n, k]
    for q, v, tau in states(n, k):
        D, h, acc = mj.dynamics(q, v, tau)
        assert rel_err(robot.mass_matrix(q), D) <= RTOL
        assert rel_err(robot.bias(q, v), h) <= RTOL
        assert rel_err(robot.forward_dynamics(q, v, tau), acc) <= RTOL
        assert rel_err(robot.momentum(q, v), mj.momentum(q, v)) <= RTOL


def test_mujoco_free_joint_convention_is_what_the_adapter_assumes(tmp_path):
    """qvel[0:3] of a free joint is the world-frame velocity of the body origin, qvel[3:6] the body-frame angular velocity."""
    mujoco = pytest.importorskip("mujoco")
    from spacerobot.testing.spatial_peers import MujocoSpatial

    mj = MujocoSpatial(random_urdf(tmp_path / "r.urdf", 1, seed=3))
    rng = np.random.default_rng(0)
    q, _ = random_state(rng, 1)
    mj.set_state(q, np.zeros(7))
    mj.data.qvel[:] = np.r_[1.0, -2.0, 0.5, 0.3, 0.2, -0.7, 0.0]
    mujoco.mj_forward(mj.model, mj.data)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(mj.model, mj.data, mujoco.mjtObj.mjOBJ_XBODY, 1, vel, 0)  # [ang; lin] in world, at the body origin
    R = mj.data.xmat[1].reshape(3, 3)
    np.testing.assert_allclose(vel[3:], [1.0, -2.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(R.T @ vel[:3], [0.3, 0.2, -0.7], atol=1e-12)
