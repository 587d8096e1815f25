"""Tests for the connecting pieces: everything at n != 3 outside the law, the actuator
chain's order, tip bodies with mass only or inertia only, the reach annulus and URDF sub-links.

Each test computes what it expects independently (formulas written out here, Pinocchio for the
dynamics) and holds both loops to it where a loop is involved.
"""
import math

import numpy as np
import pytest

from spacerobot import Robot, RobotParams
from spacerobot.control.actuation import ActuatorConfig, DisturbanceConfig
from spacerobot.plan.capture import Target, check_reachable, reach_annulus
from spacerobot.study.schema import ConfigError
from spacerobot.study.config import parse
from spacerobot.control.laws import NFTSMController, NFTSMGains
from spacerobot.control.deadzone import DeadZone
from spacerobot.sim.engine import simulate_compiled
from spacerobot.study.case import run_case
from spacerobot.plan.rns import RNSPlanner
from spacerobot.testing.peers import pinocchio_model
from spacerobot.sim.reference import simulate
from spacerobot.model.urdf import load_urdf

LOOPS = {"python": simulate, "compiled": simulate_compiled}


def chain(n, tip_mass=0.0, tip_inertia=0.0, seed=0):
    """An n-link arm with uneven CoM offsets on a 1430 kg base."""
    rng = np.random.default_rng(seed)
    lengths = np.r_[0.5, rng.uniform(0.3, 0.9, n)]
    return RobotParams(lengths=tuple(lengths), com_offsets=tuple(lengths[1:] * rng.uniform(0.2, 0.8, n)),
                       masses=(1430.0, *rng.uniform(10, 35, n)), inertias=(7090.0, *rng.uniform(0.2, 1.0, n)),
                       tip_mass=tip_mass, tip_inertia=tip_inertia)


def start(n):
    return np.r_[0.0, 0.0, -0.3, np.linspace(0.9, -0.7, n)]


class Seen:
    """Joint PD that records the (q, qd) it is called with."""

    def __init__(self, robot):
        self.robot, self.seen = robot, []

    def initial_state(self):
        return np.zeros(self.robot.n_joints)

    def __call__(self, t, q, qd, ref, z, h):
        self.seen.append((q, qd))
        D_star, h_star = self.robot.reduced_dynamics(q, qd)
        e, ed = ref.q_md - q[3:], ref.qd_md - qd[3:]
        return D_star @ (ref.qdd_md + 8.0 * ed + 16.0 * e) + h_star, z


# ----------------------------------------------------------- n != 3: noise tables
@pytest.mark.parametrize("n", [2, 4, 5])
def test_noise_rows_reach_the_controller_at_every_chain_length(n):
    """Row k of the noise tables (n columns) is what the controller sees at step k, in both loops: the
    compiled loop indexes its tables with the row stride n, not 3."""
    robot = Robot(chain(n))
    rng = np.random.default_rng(n)
    steps = 40
    noise = (rng.normal(0, 1e-3, (steps + 1, n)), rng.normal(0, 1e-2, (steps + 1, n)))
    planner = RNSPlanner(robot, np.full(n, 0.02), "exact")
    dz = DeadZone(k=(1.0,) * n, d_plus=(1e-9,) * n, d_minus=(-1e-9,) * n)
    for loop, run in LOOPS.items():
        ctrl = Seen(robot)
        res = run(robot, dz, planner, ctrl, start(n), np.zeros(n + 3), 0.01, steps, noise=noise)
        assert res.status == "ok" and len(ctrl.seen) == steps + 1, loop
        for k, (q, qd) in enumerate(ctrl.seen):
            np.testing.assert_array_equal(q[3:], res.q[k, 3:] + noise[0][k], err_msg=f"{loop} q, step {k}")
            np.testing.assert_array_equal(qd[3:], res.qd[k, 3:] + noise[1][k], err_msg=f"{loop} qd, step {k}")


@pytest.mark.parametrize("n", [2, 4])
def test_noisy_compiled_law_agrees_with_the_reference_loop_at_n(n):
    """The built-in law in C with joint noise at n != 3 against the Python loop (30 steps)."""
    robot = Robot(chain(n))
    rng = np.random.default_rng(10 + n)
    noise = (rng.normal(0, 1e-4, (31, n)), rng.normal(0, 1e-3, (31, n)))
    gains = NFTSMGains(alpha=(2.0,) * n, beta=(5.0,) * n, mu1=(2.0,) * n, mu2=(2.0,) * n, delta_hat0=(5.0,) * n)
    dz = DeadZone(k=(1.0,) * n, d_plus=(2.0,) * n, d_minus=(-2.0,) * n)
    args = (robot, dz, RNSPlanner(robot, np.full(n, 0.02), "exact"), NFTSMController(robot, gains, np.ones(n)),
            start(n), np.zeros(n + 3), 0.01, 30)
    a, b = simulate(*args, noise=noise), simulate_compiled(*args, noise=noise)
    for name in ("q", "qd", "u", "tau", "delta_hat"):
        x, y = getattr(b, name), getattr(a, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * max(1.0, np.abs(y).max()), err_msg=name)


# ------------------------------------------ actuator chain: saturation, dead zone, disturbance
class OpenLoop:
    """u_i(t) = A sin(2 pi f t + i): sweeps |u| through the dead band and past the saturation."""

    def __init__(self, n, amp):
        self.n, self.amp = n, amp

    def initial_state(self):
        return np.zeros(self.n)

    def __call__(self, t, q, qd, ref, z, h):
        return self.amp * np.sin(2 * math.pi * 0.8 * t + np.arange(self.n)), z


@pytest.mark.parametrize("loop", list(LOOPS))
def test_saturation_then_dead_zone_then_disturbance(loop):
    """tau = DZ(sat(u)) + d(t) (written out here), with |u| crossing the asymmetric dead band and the
    saturation: recorded u is the saturated command, tau the dead zone of it plus the disturbance
    added after the band (inside the band tau is the disturbance alone)."""
    n, steps, h = 3, 300, 0.01
    robot = Robot()
    k, dp, dm, u_max = np.array([0.8, 1.0, 1.2]), np.array([2.0, 1.5, 1.0]), np.array([-1.0, -2.5, -0.5]), 3.0
    dist = DisturbanceConfig(amplitude=(0.3, 0.2, 0.1), frequency=(0.5, 0.9, 1.3), phase=(0.0, 1.0, 2.0))
    res = LOOPS[loop](robot, DeadZone(k=tuple(k), d_plus=tuple(dp), d_minus=tuple(dm)),
                      RNSPlanner(robot, np.zeros(n), "paper"), OpenLoop(n, 4.0), start(n), np.zeros(6), h, steps,
                      actuator=ActuatorConfig(u_max=(u_max,) * n), disturbance=dist)
    assert res.status == "ok"
    t = np.arange(steps + 1) * h
    cmd = 4.0 * np.sin(2 * math.pi * 0.8 * t[:, None] + np.arange(n))
    sat = np.clip(cmd, -u_max, u_max)
    dz = np.where(sat > dp, k * (sat - dp), np.where(sat < dm, k * (sat - dm), 0.0))
    d = np.array(dist.amplitude) * np.sin(2 * math.pi * np.array(dist.frequency) * t[:, None] + np.array(dist.phase))
    np.testing.assert_allclose(res.u, sat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.tau, dz + d, rtol=0, atol=1e-12)
    inside = (sat <= dp) & (sat >= dm)
    assert inside.any() and (~inside).any() and (np.abs(cmd) > u_max).any()  # every regime is visited


# ----------------------------------------------------- tip body: mass only, inertia only
@pytest.mark.parametrize("n", [2, 4])
@pytest.mark.parametrize("tip", [(4.0, 0.0), (0.0, 0.3)], ids=["mass_only", "inertia_only"])
def test_tip_body_with_mass_or_inertia_only_matches_pinocchio(n, tip):
    """D(q) and the tip position of a chain with a tip body of mass only or inertia only against
    Pinocchio (where the tip body is a separate rigid body), and against the tip-free chain (it matters)."""
    pin = pytest.importorskip("pinocchio")
    params = chain(n, *tip, seed=3)
    robot, bare = Robot(params), Robot(chain(n, seed=3))
    model = pinocchio_model(params)
    data = model.createData()
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, n + 1)]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(robot.mass_matrix(q), M, rtol=1e-10, atol=1e-10)
        assert np.abs(bare.mass_matrix(q) - M).max() > 1e-3
    assert robot.params.total_mass == pytest.approx(sum(params.masses) + tip[0])


# ---------------------------------------------------------------- reach annulus at any n
def _com_fixed(robot, q, r_cm):
    """q with the base moved so that the system CoM is at r_cm (zero momentum keeps it there)."""
    q = q.copy()
    q[:2] = 0.0
    n = robot.n_joints
    m = robot.p[2 * n + 1: 3 * n + 2]
    pts = robot.points(q)
    q[:2] = r_cm - sum(m[i] * pts[f"C{i}"] for i in range(n + 1)) / m.sum()
    return q


def _virtual_links(params):
    """W_i = (l_i sum_{j<=i} m_j - m_i b_i) / M, i = 0..n (b_0 = 0), from the lumped parameters."""
    com, m, _ = params.lumped()
    l, b, m = np.array(params.lengths), np.r_[0.0, com], np.array(m)
    return (l * np.cumsum(m) - m * b) / m.sum()


@pytest.mark.parametrize("n,tip", [(2, 0.0), (4, 2.0), (5, 0.0)])
def test_reach_annulus_at_any_chain_length(n, tip):
    """Centre = r_cm + W_0 e_0 and radii from W_1..W_n (Vafa & Dubowsky), at n != 3 with uneven CoM
    offsets and a tip mass: every zero-momentum pose with th0 held lies in the annulus, the stretched
    arm is on the outer rim, and the folded pose (the longest virtual link out, the rest back) on the
    inner rim."""
    params = RobotParams(lengths=(0.5, 1.6, *(0.25,) * (n - 1)),
                         com_offsets=(1.2, *(0.05 + 0.04 * i for i in range(n - 1))),
                         masses=(1430.0, 30.0, *(8.0,) * (n - 1)), inertias=(7090.0, 2.0, *(0.1,) * (n - 1)),
                         tip_mass=tip)
    robot = Robot(params)
    q0 = start(n)
    centre, r_in, r_out = reach_annulus(robot, q0)
    W = _virtual_links(params)
    m = robot.p[2 * n + 1: 3 * n + 2]
    pts = robot.points(q0)
    r_cm = sum(m[i] * pts[f"C{i}"] for i in range(n + 1)) / m.sum()
    th0 = q0[2]
    np.testing.assert_allclose(centre, r_cm + W[0] * np.array([math.cos(th0), math.sin(th0)]), atol=1e-12)
    assert r_out == pytest.approx(W[1:].sum(), rel=1e-12)
    assert r_in == pytest.approx(2 * W[1:].max() - W[1:].sum(), rel=1e-12) and r_in > 0.1
    rng = np.random.default_rng(n)
    for _ in range(40):
        q = _com_fixed(robot, np.r_[0.0, 0.0, th0, rng.uniform(-np.pi, np.pi, n)], r_cm)
        assert r_in - 1e-12 <= np.linalg.norm(robot.end_effector(q) - centre) <= r_out + 1e-12
    stretched = _com_fixed(robot, np.r_[0.0, 0.0, th0, 0.4, np.zeros(n - 1)], r_cm)
    assert np.linalg.norm(robot.end_effector(stretched) - centre) == pytest.approx(r_out, abs=1e-12)
    folded = _com_fixed(robot, np.r_[0.0, 0.0, th0, 0.4, math.pi, np.zeros(n - 2)], r_cm)
    assert np.linalg.norm(robot.end_effector(folded) - centre) == pytest.approx(r_in, abs=1e-12)


def test_reach_check_covers_the_inner_radius_and_the_whole_run():
    """A path that dips inside the inner radius is refused as such; one that is inside the annulus up to
    the capture time but leaves it before T is refused too (the check runs over [0, T])."""
    params = RobotParams(lengths=(0.5, 1.6, 0.25, 0.25), com_offsets=(1.2, 0.05, 0.09),
                         masses=(1430.0, 30.0, 8.0, 8.0), inertias=(7090.0, 2.0, 0.1, 0.1))
    robot = Robot(params)
    q0 = start(3)
    centre, r_in, r_out = reach_annulus(robot, q0)
    p0 = robot.end_effector(q0)
    mid = 0.5 * (r_in + r_out)
    # grasp point at the centre's side of the annulus: the closing path crosses the hole
    inner = Target(tuple(centre + 0.2 * r_in * (p0 - centre) / np.linalg.norm(p0 - centre)), capture_time=10.0)
    why = check_reachable(robot, inner, q0, 20.0, 0.01)
    assert why is not None and "inside the inner radius" in why
    # a grasp point on the mid circle, drifting outwards after the capture: out of reach only after T_c
    u = (p0 - centre) / np.linalg.norm(p0 - centre)
    g0 = centre + mid * u
    drift = Target(tuple(g0), velocity=tuple((r_out - mid) / 8.0 * u), capture_time=5.0)  # r_out at t = 8 s
    reach_tc = np.linalg.norm(drift.grasp(5.0)[0] - centre)
    assert r_in < reach_tc < r_out < np.linalg.norm(drift.grasp(20.0)[0] - centre)
    why = check_reachable(robot, drift, q0, 20.0, 0.01)
    assert why is not None and "beyond the outer radius" in why
    assert check_reachable(robot, drift, q0, 5.0, 0.01) is None


# -------------------------------------------------------------- capture configs at n != 3
FOUR = {"robot": {"lengths": [0.5, 0.5, 0.4, 0.6, 0.5], "masses": [1430.0, 30.0, 25.0, 20.0, 15.0],
                  "inertias": [7090.0, 0.5, 0.8, 0.5, 0.3]},
        "initial": {"q": [0.0, 0.0, -0.5, 0.8, 1.2, -1.5, -0.8]},
        "planner": {"mode": "capture", "null_gain": 0.2},  # xi is not needed (the capture planner has none)
        "deadzone": {"d_plus": [1.0, 1.0, 1.0, 1.0]},
        "controller": {"delta_hat0": [2.0, 2.0, 2.0, 2.0], "alpha": 2.0, "beta": 5.0, "mu1": 2.0, "mu2": 2.0},
        "sim": {"T": 12.0}}


def _four_link_capture(**target):
    robot = Robot(RobotParams(lengths=tuple(FOUR["robot"]["lengths"]), masses=tuple(FOUR["robot"]["masses"]),
                              inertias=tuple(FOUR["robot"]["inertias"])))
    q0 = np.array(FOUR["initial"]["q"])
    p0 = robot.end_effector(q0)
    doc = {k: dict(v) for k, v in FOUR.items()}
    doc["target"] = {"center": list(p0 + [0.15, 0.1]), "velocity": [0.005, -0.004], "spin": 0.02,
                     "grasp_offset": [-0.05, 0.0], "capture_time": 10.0, **target}
    return robot, q0, doc


def test_a_four_link_capture_config_runs_the_same_in_both_engines():
    """A capture config at n = 4 (null-space objective on): accepted, captures, and the compiled and the
    Python engines agree on the run."""
    _, _, doc = _four_link_capture()
    runs = {}
    for engine in ("compiled", "python"):
        doc["sim"] = {**doc["sim"], "engine": engine}
        runs[engine] = run_case(parse(doc).cases[0], warn=False)
    a, b = runs["python"], runs["compiled"]
    assert a.summary["status"] == b.summary["status"] == "ok"
    assert b.summary["capture_position_error_m"] < 1e-3
    for name in ("q", "qd", "q_md", "qd_md", "u"):
        np.testing.assert_allclose(getattr(b.result, name), getattr(a.result, name), rtol=0,
                                   atol=1e-7 * max(1.0, np.abs(getattr(a.result, name)).max()), err_msg=name)


def test_a_four_link_capture_config_is_refused_exactly_out_of_its_own_reach():
    """The config's reach check uses the 4-link robot of the case: a grasp point just beyond the outer
    radius of its annulus is refused, one just inside is accepted."""
    robot, q0, _ = _four_link_capture()
    centre, _, r_out = reach_annulus(robot, q0)
    u = np.array([math.cos(0.3), math.sin(0.3)])
    for radius, refused in ((1.02 * r_out, True), (0.98 * r_out, False)):
        _, _, doc = _four_link_capture(center=list(centre + radius * u), velocity=[0.0, 0.0], spin=0.0,
                                       grasp_offset=[0.0, 0.0])
        if refused:
            with pytest.raises(ConfigError, match=r"^target: the grasp path leaves the arm's reach"):
                parse(doc)
        else:
            assert parse(doc).cases[0].robot.n_links == 4


# ---------------------------------------------------- URDF: nested fixed joints, sub-link joints
URDF = """<robot name="nested">
  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="1200"/><inertia ixx="6000" iyy="6000" izz="6000" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="plate"><inertial><origin xyz="0.05 0 0"/><mass value="40"/><inertia ixx="2.0" iyy="2.0" izz="2.0" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="mount"><inertial><origin xyz="0.02 0 0"/><mass value="15"/><inertia ixx="0.5" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.35 0 0"/><mass value="25"/><inertia ixx="1.1" iyy="1.1" izz="1.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.25 0 0"/><mass value="12"/><inertia ixx="0.4" iyy="0.4" izz="0.4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="bracket"><inertial><origin xyz="0.03 0 0"/><mass value="3"/><inertia ixx="0.02" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wrist"><inertial><origin xyz="0.01 0 0"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.2 0 0"/><mass value="6"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"><inertial><origin xyz="0.04 0 0"/><mass value="1.5"/><inertia ixx="0.005" iyy="0.005" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="f_plate" type="fixed"><parent link="base"/><child link="plate"/><origin xyz="0.3 0 0"/></joint>
  <joint name="f_mount" type="fixed"><parent link="plate"/><child link="mount"/><origin xyz="0.2 0 0"/></joint>
  <joint name="j1" type="revolute"><parent link="mount"/><child link="l1"/><origin xyz="0.1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-100" upper="100" effort="100" velocity="100"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.7 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-100" upper="100" effort="100" velocity="100"/></joint>
  <joint name="f_bracket" type="fixed"><parent link="l2"/><child link="bracket"/><origin xyz="0.4 0 0"/></joint>
  <joint name="f_wrist" type="fixed"><parent link="bracket"/><child link="wrist"/><origin xyz="0.1 0 0"/></joint>
  <joint name="j3" type="continuous"><parent link="wrist"/><child link="l3"/><origin xyz="0.05 0 0"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="f_tool" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0.3 0 0"/></joint>
  <joint name="f_tip" type="fixed"><parent link="tool"/><child link="tip"/><origin xyz="0.12 0 0"/></joint>
</robot>
"""
PLANAR_ROOT = """<robot name="nested">
  <link name="world"/><link name="sx"/><link name="sy"/>
  <joint name="px" type="prismatic"><parent link="world"/><child link="sx"/><axis xyz="1 0 0"/>
    <limit lower="-100" upper="100" effort="1" velocity="1"/></joint>
  <joint name="py" type="prismatic"><parent link="sx"/><child link="sy"/><axis xyz="0 1 0"/>
    <limit lower="-100" upper="100" effort="1" velocity="1"/></joint>
  <joint name="rz" type="continuous"><parent link="sy"/><child link="base"/><axis xyz="0 0 1"/></joint>
"""


def _pin_configuration(model, coords):
    """Pinocchio's q for joint coordinates in tree order (a continuous joint is a (cos, sin) pair)."""
    q = np.zeros(model.nq)
    for value, joint in zip(coords, list(model.joints)[1:]):
        if joint.nq == 1:
            q[joint.idx_q] = value
        else:
            q[joint.idx_q: joint.idx_q + 2] = math.cos(value), math.sin(value)
    assert model.njoints - 1 == len(coords)
    return q


def test_urdf_with_nested_fixed_joints_and_joints_on_fixed_sub_links_matches_pinocchio(tmp_path):
    """A URDF whose base carries two nested fixed sub-links with joint 1 hanging from the inner one, and
    whose link 2 carries two nested fixed sub-links with joint 3 hanging from the outer one: the chain
    read by spacerobot has Pinocchio's kinetic energy (the same URDF, on a planar root) at random
    states, and its tip E is Pinocchio's 'tip' frame.  spacerobot's base pose is the lumped base CoM
    (x_c along the base axis from the base link origin), Pinocchio's the base link origin."""
    pin = pytest.importorskip("pinocchio")
    path = tmp_path / "nested.urdf"
    path.write_text(URDF)
    params = load_urdf(path)
    robot = Robot(params)
    # lumped base: base (0), plate at 0.35, mount at 0.52; joint 1 at 0.6 from the base link origin
    x_c = (40 * 0.35 + 15 * 0.52) / 1255
    assert params.n_links == 3 and params.lengths[0] == pytest.approx(0.6 - x_c)
    assert params.lengths[1] == pytest.approx(0.7) and params.lengths[2] == pytest.approx(0.55)
    assert params.lengths[3] == pytest.approx(0.42)
    model = pin.buildModelFromXML(PLANAR_ROOT + URDF.split(">", 1)[1])
    data = model.createData()
    tip = model.getFrameId("tip")
    rng = np.random.default_rng(9)
    for _ in range(8):
        th = rng.uniform(-np.pi, np.pi, 4)
        xo, vo = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        thd = rng.uniform(-1, 1, 4)
        e0, de0 = np.array([math.cos(th[0]), math.sin(th[0])]), np.array([-math.sin(th[0]), math.cos(th[0])])
        q = np.r_[xo + x_c * e0, th]  # base CoM = origin + x_c e0
        qd = np.r_[vo + x_c * thd[0] * de0, thd]
        qp = _pin_configuration(model, np.r_[xo, th])
        T = pin.computeKineticEnergy(model, data, qp, np.r_[vo, thd])
        assert robot.kinetic_energy(q, qd) == pytest.approx(T, rel=1e-10)
        pin.framesForwardKinematics(model, data, qp)
        np.testing.assert_allclose(robot.end_effector(q), data.oMf[tip].translation[:2], rtol=0, atol=1e-12)
