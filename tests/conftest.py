"""Shared fixtures: parameter sets, random states, and the Pinocchio reference model."""
import numpy as np
import pytest

from spacerobot import Robot, RobotParams

# Table 1 (paper.md §8.5) and a deliberately different, lighter, asymmetric set.
PARAM_SETS = {
    "table1": RobotParams(),
    "light": RobotParams(
        lengths=(0.3, 0.7, 0.5, 0.9),
        com_offsets=(0.2, 0.1, 0.6),
        masses=(80.0, 9.0, 4.0, 6.5),
        inertias=(15.0, 0.3, 0.2, 0.5),
    ),
}


@pytest.fixture(params=sorted(PARAM_SETS))
def params(request):
    return PARAM_SETS[request.param]


@pytest.fixture
def robot(params):
    return Robot(params)


def random_states(n, seed=0):
    """``n`` random (q, qd) pairs with angles over the full circle."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi, 4)])
        qd = rng.uniform(-1, 1, 6)
        yield q, qd


def pinocchio_model(params):
    """The robot as a Pinocchio chain PX-PY-RZ (base) then three RZ joints."""
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    parent = 0
    for joint in (pin.JointModelPX(), pin.JointModelPY()):
        parent = model.addJoint(parent, joint, pin.SE3.Identity(), f"base_{len(model.names)}")
    l, b, m, J = params.lengths, params.com_offsets, params.masses, params.inertias

    def planar_inertia(mass, cx, Jz):
        return pin.Inertia(mass, np.array([cx, 0.0, 0.0]), np.diag([Jz, Jz, Jz]))

    parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3.Identity(), "base_rz")
    model.appendBodyToJoint(parent, planar_inertia(m[0], 0.0, J[0]), pin.SE3.Identity())
    offset = l[0]
    for i in range(1, params.n_links + 1):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i}")
        model.appendBodyToJoint(parent, planar_inertia(m[i], b[i - 1], J[i]), pin.SE3.Identity())
        offset = l[i]
    return model
