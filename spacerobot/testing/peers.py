"""The same robot in independent libraries (Pinocchio, MuJoCo), for tests and benchmarks.

Neither library is a runtime dependency: each builder imports its library on
call and raises ``ImportError`` if it is absent.  Both model the base as a
PX-PY-RZ chain (two prismatic joints then a revolute joint about z, through
the base CoM), followed by the n revolute joints of the arm (theory.md §1,
theory.md §1).  A tip body is a separate rigid body fixed to link n at its
tip, so these models check the lumping of :meth:`~spacerobot.model.params.RobotParams.as_array`
rather than repeat it.
"""
from __future__ import annotations

import numpy as np

from ..model.params import RobotParams


def pinocchio_model(params: RobotParams):
    """A ``pinocchio.Model`` of the robot, gravity off; ``q`` order equals spacerobot's."""
    import pinocchio as pin

    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    l, b, m, J = params.lengths, params.com_offsets, params.masses, params.inertias

    def planar_inertia(mass, cx, Jz):
        return pin.Inertia(mass, np.array([cx, 0.0, 0.0]), np.diag([Jz, Jz, Jz]))

    parent = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x0")
    parent = model.addJoint(parent, pin.JointModelPY(), pin.SE3.Identity(), "y0")
    parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3.Identity(), "th0")
    model.appendBodyToJoint(parent, planar_inertia(m[0], 0.0, J[0]), pin.SE3.Identity())
    offset = l[0]
    for i in range(1, params.n_links + 1):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"th{i}")
        model.appendBodyToJoint(parent, planar_inertia(m[i], b[i - 1], J[i]), pin.SE3.Identity())
        offset = l[i]
    if params.tip_mass or params.tip_inertia:
        model.appendBodyToJoint(parent, planar_inertia(params.tip_mass, offset, params.tip_inertia), pin.SE3.Identity())
    return model


def mujoco_xml(params: RobotParams, h: float = 0.01) -> str:
    """MJCF of the robot with MuJoCo's RK4 integrator at step ``h``, gravity off."""
    l, b, m, J = params.lengths, params.com_offsets, params.masses, params.inertias

    def inertial(mass, cx, Jz):
        return f'<inertial pos="{cx!r} 0 0" mass="{mass!r}" diaginertia="{Jz!r} {Jz!r} {Jz!r}"/>'

    body = ""
    if params.tip_mass or params.tip_inertia:
        body = f'<body name="tip" pos="{l[-1]!r} 0 0">{inertial(params.tip_mass, 0.0, params.tip_inertia)}</body>'
    for i in range(params.n_links, 0, -1):
        body = (
            f'<body name="link{i}" pos="{l[i - 1]!r} 0 0"><joint name="th{i}" type="hinge" axis="0 0 1"/>'
            f"{inertial(m[i], b[i - 1], J[i])}{body}</body>"
        )
    motors = "".join(f'<motor joint="th{i}" gear="1"/>' for i in range(1, params.n_links + 1))
    return (
        '<mujoco model="spacerobot">'
        f'<option timestep="{h!r}" integrator="RK4" gravity="0 0 0"><flag contact="disable"/></option>'
        '<worldbody><body name="base">'
        '<joint name="x0" type="slide" axis="1 0 0"/><joint name="y0" type="slide" axis="0 1 0"/>'
        '<joint name="th0" type="hinge" axis="0 0 1"/>'
        f"{inertial(m[0], 0.0, J[0])}{body}</body></worldbody>"
        f"<actuator>{motors}</actuator>"
        "</mujoco>"
    )


def mujoco_model(params: RobotParams, h: float = 0.01):
    """``(mujoco.MjModel, mujoco.MjData)``; ``data.ctrl`` are the joint torques."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mujoco_xml(params, h))
    return model, mujoco.MjData(model)
