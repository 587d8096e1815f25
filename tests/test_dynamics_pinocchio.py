"""The generated kernels against Pinocchio, an independent rigid-body library.

Base modelled as a PX-PY-RZ chain; 24 random states x 2 parameter sets.
"""
import numpy as np
import pytest

from conftest import pinocchio_model, random_states

pin = pytest.importorskip("pinocchio")

RTOL = 1e-9


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.parametrize("state", list(random_states(24, seed=1)), ids=lambda s: f"q0={s[0][2]:+.2f}")
def test_mass_bias_and_forward_dynamics_match_pinocchio(robot, params, state):
    q, qd = state
    model = pinocchio_model(params)
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, q, qd)
    tau = np.array([3.0, -1.5, 0.7])
    qdd_pin = pin.aba(model, data, q, qd, np.concatenate([np.zeros(3), tau]))

    assert rel_err(robot.mass_matrix(q), M) <= RTOL
    assert rel_err(robot.bias(q, qd), nle) <= RTOL
    assert rel_err(robot.forward_dynamics(q, qd, tau), qdd_pin) <= RTOL


def test_end_effector_matches_pinocchio_frame(robot, params):
    model = pinocchio_model(params)
    tip = pin.Frame("tip", model.njoints - 1, pin.SE3(np.eye(3), np.array([params.lengths[-1], 0, 0])), pin.FrameType.OP_FRAME)
    fid = model.addFrame(tip)
    data = model.createData()
    for q, _ in random_states(5, seed=2):
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(robot.end_effector(q), data.oMf[fid].translation[:2], rtol=0, atol=1e-12)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(robot.end_effector_jacobian(q), J[:2], rtol=0, atol=1e-12)
