"""A spatial URDF in independent libraries (Pinocchio, MuJoCo): the oracle adapters of the tests and benchmarks,
and random spatial robots written as URDF (:func:`random_spatial_urdf`).

Neither library is a runtime dependency; each builder imports its library on
call.  Pinocchio reads the URDF itself (``buildModelFromUrdf`` with a
``JointModelFreeFlyer`` root) and uses spacerobot's conventions already
(docs/theory.md §10.1).  MuJoCo gets an MJCF written here from the same URDF, the
fixed-joint links kept as jointless child bodies (MuJoCo welds them; nothing
is lumped here), and MuJoCo's own conventions are converted at this boundary
only (:class:`MujocoSpatial`):

- ``qpos[3:7]`` is the quaternion (w, x, y, z), ours (x, y, z, w);
- a free joint's ``qvel[0:3]`` is the world-frame velocity of the body frame
  origin, ``qvel[3:6]`` the body-frame angular velocity; ours is
  ``[v_b, w_b]`` both in the base frame, so ``qvel = T v`` with
  ``T = diag(R, 1, 1)``.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


def pinocchio_spatial_model(urdf):
    """``(model, data)``: the URDF with a free-flyer root, gravity off.

    Pinocchio models a ``continuous`` joint by (cos, sin) (two ``q`` entries);
    the adapter reads it as ``revolute`` so ``q`` is spacerobot's.
    """
    import pinocchio as pin

    root = ET.parse(urdf).getroot()
    for joint in root.findall("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            for old in joint.findall("limit"):
                joint.remove(old)
            ET.SubElement(joint, "limit", lower="-1e6", upper="1e6", effort="1e6", velocity="1e6")
    model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"), pin.JointModelFreeFlyer())
    model.gravity = pin.Motion.Zero()
    return model, model.createData()


def pinocchio_momentum(model, data, q, v) -> np.ndarray:
    """Pinocchio's linear and angular momentum about the inertial origin, inertial frame, shape (6,)."""
    import pinocchio as pin

    hg = pin.computeCentroidalMomentum(model, data, q, v)  # about the CoM, world-aligned
    pin.centerOfMass(model, data, q, v)
    c = data.com[0]
    return np.r_[hg.linear, hg.angular + np.cross(c, hg.linear)]


def _urdf_to_mjcf(urdf: Path, h: float) -> tuple[str, list[str]]:
    from scipy.spatial.transform import Rotation

    root = ET.parse(urdf).getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    joints = root.findall("joint")
    child_of = {j.find("child").get("link") for j in joints}
    base = next(name for name in links if name not in child_of)
    below = {}
    for j in joints:
        below.setdefault(j.find("parent").get("link"), []).append(j)

    def frame(elem) -> str:
        o = elem.find("origin")
        xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
        rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
        x, y, z, w = (float(c) for c in Rotation.from_euler("xyz", rpy).as_quat())  # scipy lowercase = extrinsic = URDF rpy
        return f'pos="{xyz[0]!r} {xyz[1]!r} {xyz[2]!r}" quat="{w!r} {x!r} {y!r} {z!r}"'

    def inertial(link) -> str:
        i = link.find("inertial")
        if i is None:
            return ""
        t = i.find("inertia")
        o = i.find("origin")
        xyz = (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()
        rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
        xx, xy, xz, yy, yz, zz = (float(t.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        R = Rotation.from_euler("xyz", rpy).as_matrix()  # MJCF takes fullinertia in the body frame only
        I = R @ np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) @ R.T
        full = " ".join(repr(float(v)) for v in (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))
        return f'<inertial pos="{" ".join(xyz)}" mass="{float(i.find("mass").get("value"))!r}" fullinertia="{full}"/>'

    hinges = []

    def body(name, joint=None) -> str:
        head = f'<body name="{name}"' + (f" {frame(joint)}>" if joint is not None else ">")
        inner = ""
        if joint is None:
            inner += "<freejoint/>"
        elif joint.get("type") in ("revolute", "continuous"):
            axis = joint.find("axis").get("xyz") if joint.find("axis") is not None else "1 0 0"
            inner += f'<joint name="{joint.get("name")}" type="hinge" axis="{axis}"/>'
            hinges.append(joint.get("name"))
        inner += inertial(links[name])
        for j in below.get(name, []):
            inner += body(j.find("child").get("link"), j)
        return head + inner + "</body>"

    tree = body(base)
    motors = "".join(f'<motor joint="{j}" gear="1"/>' for j in hinges)
    return (
        '<mujoco model="spatial">'
        f'<option timestep="{h!r}" integrator="RK4" gravity="0 0 0"><flag contact="disable"/></option>'
        f"<worldbody>{tree}</worldbody><actuator>{motors}</actuator></mujoco>"
    ), hinges


class MujocoSpatial:
    """A spatial URDF in MuJoCo, read and written in spacerobot's q and v (module docstring).

    Parameters
    ----------
    urdf : str or Path
    h : float
        MuJoCo's time step [s] (RK4).
    """

    def __init__(self, urdf, h: float = 0.01):
        import mujoco

        self.mujoco = mujoco
        xml, self.hinges = _urdf_to_mjcf(Path(urdf), h)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.nv = self.model.nv

    def set_state(self, q, v, tau=None) -> np.ndarray:
        """Write ``q = [r0, quat (x, y, z, w), th]`` and ``v = [v_b, w_b (base frame), dth]``; returns ``T``."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        d = self.data
        d.qpos[:3], d.qpos[3:7], d.qpos[7:] = q[:3], np.r_[q[6], q[3:6]], q[7:]
        x, y, z, w = q[3:7]
        R = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        T = np.eye(self.nv)
        T[:3, :3] = R
        d.qvel[:] = T @ v
        d.ctrl[:] = 0.0 if tau is None else tau
        self.mujoco.mj_forward(self.model, d)
        self._R = R
        return T

    def dynamics(self, q, v, tau=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(D, h, dv/dt)`` in spacerobot's convention.

        With ``qvel = T v``: ``D = T^T M T``, ``h = T^T (M dT/dt v + c)`` where
        ``dT/dt v = [R (w_b x v_b); 0]``, and ``dv/dt = T^-1 (qacc - dT/dt v)``.
        """
        T = self.set_state(q, v, tau)
        M = np.zeros((self.nv, self.nv))
        self.mujoco.mj_fullM(self.model, self.data, M)
        v = np.asarray(v, float)
        Tdv = np.zeros(self.nv)
        Tdv[:3] = self._R @ np.cross(v[3:6], v[:3])
        D = T.T @ M @ T
        h = T.T @ (M @ Tdv + self.data.qfrc_bias)
        acc = np.linalg.solve(T, self.data.qacc - Tdv)
        return D, h, acc

    def momentum(self, q, v) -> np.ndarray:
        """MuJoCo's linear and angular momentum about the inertial origin, inertial frame, shape (6,)."""
        self.set_state(q, v)
        self.mujoco.mj_subtreeVel(self.model, self.data)
        d, root = self.data, 1  # body 1: the base, root of the whole tree
        P = self.model.body_subtreemass[root] * d.subtree_linvel[root]
        return np.r_[P, d.subtree_angmom[root] + np.cross(d.subtree_com[root], P)]  # subtree_angmom: about the subtree CoM


# ------------------------------------------------------------ random robots (tests, benchmarks)
def _f(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def random_inertia(rng, mass, size=0.3) -> np.ndarray:
    """A physical inertia about the CoM (a box of random sides, turned by a random rotation), shape (6,)."""
    a, b, c = rng.uniform(0.3, 1.0, 3) * size
    principal = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ np.diag(principal) @ Q.T
    return np.array([I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]])


def _inertial(rng, mass, size, rpy=True) -> str:
    I = random_inertia(rng, mass, size)
    origin = f'<origin xyz="{_f(rng.uniform(-0.2, 0.2, 3) * size / 0.3)}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3) if rpy else (0, 0, 0))}"/>'
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    attrs = " ".join(f'{k}="{float(v)!r}"' for k, v in zip(keys, I))
    return f'<inertial>{origin}<mass value="{float(mass)!r}"/><inertia {attrs}/></inertial>'


def random_spatial_urdf(path: Path, n: int, seed: int, fixed_mid: bool = True, tip_mass: float = 25.0) -> Path:
    """An n-joint chain with random axes, origins (xyz, rpy), full inertias; fixed-joint bodies.

    Link 1 (for n >= 2) carries a massive body on a fixed joint (an instrument
    box, lumped into link 1), and the last link carries a ``tip_mass`` kg body on
    a fixed joint: the end effector and a massive link on a fixed joint at the
    tip.  Every joint has a ``<limit>`` too wide to bind (100 rad, 100 rad/s): the
    random states and torques of the tests that use these chains stay far inside it.
    """
    rng = np.random.default_rng(seed)
    parts = ['<?xml version="1.0"?>', f'<robot name="random{n}_{seed}">']
    parts.append(f'<link name="base">{_inertial(rng, rng.uniform(300, 1500), 1.5)}</link>')
    parent = "base"
    for i in range(1, n + 1):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        parts.append(f'<link name="link{i}">{_inertial(rng, rng.uniform(2, 30), 0.6)}</link>')
        parts.append(
            f'<joint name="j{i}" type="{"revolute" if i % 2 else "continuous"}"><parent link="{parent}"/><child link="link{i}"/>'
            f'<origin xyz="{_f(rng.uniform(-0.6, 0.6, 3))}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3))}"/>'
            f'<axis xyz="{_f(axis)}"/><limit lower="-100" upper="100" effort="100" velocity="100"/></joint>'
        )
        if fixed_mid and i == 1 and n >= 2:
            parts.append(f'<link name="box1">{_inertial(rng, 12.0, 0.4)}</link>')
            parts.append(
                f'<joint name="box1_fix" type="fixed"><parent link="link1"/><child link="box1"/>'
                f'<origin xyz="{_f(rng.uniform(-0.3, 0.3, 3))}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3))}"/></joint>'
            )
        parent = f"link{i}"
    parts.append(f'<link name="tip">{_inertial(rng, tip_mass, 0.3)}</link>')
    parts.append(
        f'<joint name="tip_fix" type="fixed"><parent link="{parent}"/><child link="tip"/>'
        f'<origin xyz="{_f(rng.uniform(-0.5, 0.5, 3))}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3))}"/></joint>'
    )
    parts.append("</robot>")
    path = Path(path)
    path.write_text("\n".join(parts) + "\n")
    return path
