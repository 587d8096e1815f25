"""Every shipped chain size against Pinocchio and MuJoCo, with random parameters and a tip body.

The reference models carry the tip body as a separate rigid body fixed at the
tip of link n, so they check the lumping of docs/theory.md eq. (42) as well.
"""
import numpy as np
import pytest

from spacerobot import Robot, RobotParams
from spacerobot.model import _kernels
from spacerobot.testing.peers import mujoco_model, pinocchio_model

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

RTOL = 1e-9
SIZES = _kernels.SHIPPED_N_LINKS


def rel_err(a, b):
    return np.max(np.abs(np.asarray(a) - b)) / max(np.max(np.abs(b)), 1e-300)


def random_params(n, rng):
    lengths = rng.uniform(0.2, 1.2, n + 1)
    return RobotParams(
        lengths=tuple(lengths),
        com_offsets=tuple(lengths[1:] * rng.uniform(0.1, 0.9, n)),
        masses=tuple(np.r_[rng.uniform(50, 500), rng.uniform(1, 30, n)]),
        inertias=tuple(np.r_[rng.uniform(10, 200), rng.uniform(0.05, 3, n)]),
        tip_mass=rng.uniform(0.5, 10),
        tip_inertia=rng.uniform(0.01, 0.5),
    )


def cases(n, count=6):
    rng = np.random.default_rng(100 + n)
    for _ in range(count):
        params = random_params(n, rng)
        q = np.r_[rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi, n + 1)]
        qd = rng.uniform(-1, 1, n + 3)
        tau = rng.uniform(-5, 5, n)
        yield params, q, qd, tau


@pytest.mark.parametrize("n", SIZES)
def test_dynamics_match_pinocchio(n):
    for params, q, qd, tau in cases(n):
        robot = Robot(params)
        model = pinocchio_model(params)
        data = model.createData()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert rel_err(robot.mass_matrix(q), M) <= RTOL
        assert rel_err(robot.bias(q, qd), pin.nonLinearEffects(model, data, q, qd)) <= RTOL
        assert rel_err(robot.forward_dynamics(q, qd, tau), pin.aba(model, data, q, qd, np.r_[np.zeros(3), tau])) <= RTOL
        assert robot.kinetic_energy(q, qd) == pytest.approx(pin.computeKineticEnergy(model, data, q, qd), rel=RTOL)
        hg = pin.computeCentroidalMomentum(model, data, q, qd)
        c, lin = data.com[0], hg.linear
        expected = np.array([lin[0], lin[1], hg.angular[2] + c[0] * lin[1] - c[1] * lin[0]])  # L about the origin
        assert rel_err(robot.momentum(q, qd), expected) <= RTOL


@pytest.mark.parametrize("n", SIZES)
def test_tip_matches_pinocchio_frame(n):
    for params, q, _qd, _ in cases(n, 3):
        robot = Robot(params)
        model = pinocchio_model(params)
        fid = model.addFrame(
            pin.Frame("tip", model.njoints - 1, pin.SE3(np.eye(3), np.array([params.lengths[-1], 0, 0])), pin.FrameType.OP_FRAME)
        )
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        assert rel_err(robot.end_effector(q), data.oMf[fid].translation[:2]) <= RTOL
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        assert rel_err(robot.end_effector_jacobian(q), J[:2]) <= RTOL
        assert rel_err(robot.points(q)["E"], data.oMf[fid].translation[:2]) <= RTOL


@pytest.mark.parametrize("n", SIZES)
def test_dynamics_match_mujoco(n):
    for params, q, qd, tau in cases(n):
        robot = Robot(params)
        model, data = mujoco_model(params)
        model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, tau
        mujoco.mj_forward(model, data)
        M = np.zeros((n + 3, n + 3))
        mujoco.mj_fullM(model, data, M)  # MuJoCo >= 3.3 signature
        assert rel_err(robot.mass_matrix(q), M) <= RTOL
        assert rel_err(robot.bias(q, qd), data.qfrc_bias) <= RTOL
        assert rel_err(robot.forward_dynamics(q, qd, tau), data.qacc) <= RTOL
        assert robot.kinetic_energy(q, qd) == pytest.approx(data.energy[1], rel=RTOL)
        mujoco.mj_subtreeVel(model, data)
        lin = params.total_mass * data.subtree_linvel[0]
        c = data.subtree_com[0]
        expected = np.array([lin[0], lin[1], data.subtree_angmom[0][2] + c[0] * lin[1] - c[1] * lin[0]])
        assert rel_err(robot.momentum(q, qd), expected) <= RTOL
        assert rel_err(robot.end_effector(q), data.xpos[model.body("tip").id][:2]) <= RTOL


def test_tip_body_is_lumped_into_link_n():
    """A tip body changes only link n's b, m, J in the kernel parameters; the given fields stay visible."""
    base = RobotParams(lengths=(0.4, 0.6, 0.8), masses=(100.0, 5.0, 4.0), inertias=(20.0, 0.2, 0.3))
    tipped = RobotParams(lengths=base.lengths, masses=base.masses, inertias=base.inertias, tip_mass=4.0, tip_inertia=0.1)
    assert tipped.masses == base.masses and tipped.com_offsets == base.com_offsets
    assert tipped.total_mass == pytest.approx(base.total_mass + 4.0)
    p0, p1 = base.as_array(), tipped.as_array()
    names = RobotParams.names(2)
    changed = {names[i] for i in np.flatnonzero(p0 != p1)}
    assert changed == {"b2", "m2", "J2"}
    # m' = 8, b' = (4 * 0.4 + 4 * 0.8) / 8 = 0.6, J' = 0.3 + 4 * 0.2^2 + 0.1 + 4 * 0.2^2 (theory.md eq. (42))
    assert p1[names.index("m2")] == 8.0 and p1[names.index("b2")] == pytest.approx(0.6)
    assert p1[names.index("J2")] == pytest.approx(0.72)
