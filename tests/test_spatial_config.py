"""Spatial robots in the config: [robot] spatial = true or a spatial URDF, [model], initial.q with the
base quaternion; every bad value is one line naming its key."""
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spacerobot.model.spatial_robot import SpatialRobot
from spacerobot.model.spatial_urdf import load_spatial_urdf
from spacerobot.model.spatial_params import rpy_matrix
from spacerobot.study.config import load, parse
from spacerobot.study.resolved import case_tables, dump_resolved
from spacerobot.study.schema import ConfigError
from spacerobot.study.spatial_chain import SPATIAL_KEYS, SpatialChain, matrix_rpy

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "examples" / "seven_dof_satellite.urdf"
Q7 = [0.1, -0.2, 0.3, 0.0, 0.0, math.sin(0.2), math.cos(0.2), 0.3, -0.5, 0.2, 1.0, -0.1, 0.4, 0.0]
REST = {  # what a 7-joint spatial case must set besides the robot (the planar paper's defaults differ per joint)
    "initial": {"q": Q7},
    "planner": {"xi": [0.02, -0.01, 0.015, 0.02, 0.01, -0.02, 0.01]},
    "deadzone": {"d_plus": 5.0},
    "controller": {"beta": 5.0, "delta_hat0": 6.0},
}


def satellite_tables():
    """The satellite's [robot] table in the TOML form (from the URDF, via SpatialChain)."""
    chain = SpatialChain.from_params(load_spatial_urdf(URDF))
    return {"spatial": True, **{k: list(getattr(chain, k)) for k in SPATIAL_KEYS}}


def spatial(robot=None, **sections):
    data = {"robot": satellite_tables() if robot is None else robot, **REST}
    for sec, table in sections.items():
        data[sec] = {**data.get(sec, {}), **table}
    return data


def error(data) -> str:
    with pytest.raises(ConfigError) as err:
        parse(data, base_dir=str(ROOT / "examples"))
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_a_spatial_urdf_gives_a_spatial_robot_equal_to_the_loader_s(tmp_path):
    case = parse({"robot": {"urdf": "seven_dof_satellite.urdf"}, **REST}, base_dir=str(ROOT / "examples")).cases[0]
    assert isinstance(case.robot, SpatialChain) and case.robot.n_links == 7
    assert case.model_matches_plant and case.planner.mode == "exact"
    assert case.initial.qd == (0.0,) * 13
    loaded = SpatialRobot(load_spatial_urdf(URDF))
    robot = SpatialRobot(case.robot.params)
    q = np.array(Q7)
    # the joint rotations went through rpy angles: equal to rounding
    np.testing.assert_allclose(robot.p, loaded.p, rtol=0, atol=1e-14)
    np.testing.assert_allclose(robot.mass_matrix(q), loaded.mass_matrix(q), rtol=1e-13, atol=1e-12)


def test_the_resolved_config_reruns_the_urdf_case_bit_for_bit(tmp_path):
    cfg_path = tmp_path / "c.toml"
    lines = [f'[robot]\nurdf = "{URDF}"', "[initial]", f"q = {Q7}", "[planner]", f"xi = {REST['planner']['xi']}",
             "[deadzone]", "d_plus = 5.0", "[controller]", "beta = 5.0", "delta_hat0 = 6.0"]
    cfg_path.write_text("\n".join(lines) + "\n")
    cfg = load(cfg_path)
    text = dump_resolved(cfg, {"version": "x"})
    again = parse(tomllib.loads(text)).cases[0]
    first = cfg.cases[0]
    assert again.robot.as_array().tobytes() == first.robot.as_array().tobytes()
    assert case_tables(replace_name(again, first.name)) == case_tables(first)
    assert "spatial = true" in text and "joint_axes = [0.0, 0.0, 1.0, 0.0, 1.0, 0.0" in text


def replace_name(case, name):
    from dataclasses import replace

    return replace(case, name=name)


def test_spatial_true_reads_a_planar_urdf_as_a_spatial_chain():
    case = parse({"robot": {"urdf": "four_link.urdf", "spatial": True}, "initial": {"q": [0, 0, 0, 0, 0, 0, 1, .1, .2, .3, .4]},
                  "planner": {"xi": [0.01, 0.02, 0.01, 0.02]}, "deadzone": {"d_plus": 5.0},
                  "controller": {"beta": 5.0, "delta_hat0": 6.0}}, base_dir=str(ROOT / "examples")).cases[0]
    assert isinstance(case.robot, SpatialChain) and case.robot.n_links == 4
    assert case.robot.joint_axes == (0.0, 0.0, 1.0) * 4


def test_spatial_false_refuses_a_spatial_urdf_naming_the_element():
    msg = error({"robot": {"urdf": "seven_dof_satellite.urdf", "spatial": False}, **REST})
    assert msg.startswith("robot.urdf: ") and "seven_dof_satellite.urdf" in msg
    assert "(robot.spatial = false reads it as a planar chain)" in msg
    assert "joint 'array_mount': origin xyz (0 2.4 0) is off the link's x axis" in msg  # the element that is not planar


def test_the_toml_form_needs_masses_inertias_joint_xyz_and_axes():
    robot = satellite_tables()
    assert error(spatial({**robot, "masses": None} if False else {k: v for k, v in robot.items() if k != "masses"})) == (
        "robot.masses: a spatial robot needs [m0 (base), m1, ..., mn], n >= 1 joints from its length; it is not set")
    for key in ("inertias", "joint_xyz", "joint_axes"):
        msg = error(spatial({k: v for k, v in robot.items() if k != key}))
        assert msg.startswith(f"robot.{key}: a spatial robot of 7 joints (from masses) needs "), msg
    # coms, joint_rpy, tip_xyz, tip_rpy default to zero
    bare = {k: v for k, v in robot.items() if k not in ("coms", "joint_rpy", "tip_xyz", "tip_rpy")}
    case = parse(spatial(bare)).cases[0]
    assert case.robot.coms == (0.0,) * 24 and case.robot.tip_rpy == (0.0,) * 3


@pytest.mark.parametrize("key, value, expected", [
    ("inertias", [1.0] * 42, r"^robot\.inertias: the robot has 7 joints \(from robot\.masses\), so robot\.inertias needs 48 values, got 42$"),
    ("joint_xyz", [0.0] * 20, r"^robot\.joint_xyz: the robot has 7 joints .* needs 21 values, got 20$"),
    ("coms", [0.0] * 3, r"^robot\.coms: .* needs 24 values, got 3$"),
    ("tip_xyz", [0.0, 0.0], r"^robot\.tip_xyz: .* needs 3 values, got 2$"),
    ("joint_axes", 1.0, r"^robot\.joint_axes: expected a list of 3n numbers, got 1\.0$"),
    ("masses", [1500.0], r"^robot\.masses: a spatial robot needs .* got 1 value\(s\)$"),
    ("masses", [1500.0] + [1.0] * 8, r"^robot\.masses: .*this build ships spatial kernels for n = 1\.\.7"),
])
def test_a_wrong_size_names_the_key(key, value, expected):
    robot = satellite_tables()
    robot[key] = value
    msg = error(spatial(robot))
    assert __import__("re").match(expected, msg), msg


def test_bad_bodies_and_axes_name_the_key_the_body_and_its_values():
    robot = satellite_tables()
    masses = list(robot["masses"])
    masses[2] = -1.0
    assert error(spatial({**robot, "masses": masses})) == "robot.masses[2]: the mass of link 2 must be > 0 kg, got -1.0"
    inertias = list(robot["inertias"])
    inertias[6:12] = [1.0, 2.0, 0.0, 1.0, 0.0, 1.0]  # ixy = 2 > sqrt(ixx iyy): not positive definite
    msg = error(spatial({**robot, "inertias": inertias}))
    assert msg.startswith("robot.inertias[6:12]: the inertia of link 1 (ixx, ixy, ixz, iyy, iyz, izz = [1.0, 2.0, 0.0, "
                          "1.0, 0.0, 1.0]) is not positive definite (eigenvalues -1"), msg
    base = list(robot["inertias"])
    base[0] = -5.0
    assert error(spatial({**robot, "inertias": base})).startswith("robot.inertias[0:6]: the inertia of the base")
    axes = list(robot["joint_axes"])
    axes[6:9] = [0.0, 0.0, 0.0]
    assert error(spatial({**robot, "joint_axes": axes})) == (
        "robot.joint_axes[6:9]: the axis of joint 3 must not be zero, got [0.0, 0.0, 0.0]")
    nan = list(robot["joint_xyz"])
    nan[4] = float("nan")
    assert error(spatial({**robot, "joint_xyz": nan})) == "robot.joint_xyz[4]: must be finite, got nan"


def test_keys_of_the_other_kind_are_refused():
    robot = satellite_tables()
    assert error(spatial({**robot, "lengths": [1.0, 2.0]})).startswith(
        "robot.lengths: a planar chain's key; a spatial robot (robot.spatial = true) is written with masses, coms")
    assert error(spatial({**robot, "tip_mass": 1.0})).startswith("robot.tip_mass: a planar chain's key; a spatial robot")
    assert error({"robot": {"coms": [0.0] * 12}}) == "robot.coms: a spatial robot's key; set robot.spatial = true (or remove it)"
    assert error(spatial(robot, model={"spatial": False})) == (
        "model.spatial: the model is the plant's robot as the onboard software knows it, so it is spatial as "
        "[robot] is; remove it")
    assert error(spatial(robot, model={"lengths": [1.0, 1.0]})).startswith("model.lengths: a planar chain's key")
    msg = error({"robot": {"urdf": "seven_dof_satellite.urdf", "inertias": [1.0] * 48}, **REST})
    assert msg == ("robot.urdf: the URDF gives the chain, so robot.inertias cannot also be set; remove them or the urdf key")


def test_initial_state_and_planner_of_a_spatial_case():
    robot = satellite_tables()
    q = list(Q7)
    q[6] = 1.0  # |quat| = 1.0198
    assert error(spatial(robot, initial={"q": q})) == (
        "initial.q[3:7]: the base quaternion (x, y, z, w) must have unit norm (within 1e-06), got "
        f"[0.0, 0.0, {math.sin(0.2)!r}, 1.0] of norm {math.hypot(math.sin(0.2), 1.0):.9g}")
    assert error(spatial(robot, initial={"q": Q7[:-1]})) == (
        "initial.q: the robot has 7 joints (from robot.masses), so initial.q needs 14 values, got 13")
    assert error(spatial(robot, initial={"qd": [0.0] * 14})) == (
        "initial.qd: the robot has 7 joints (from robot.masses), so initial.qd needs 13 values, got 14")
    case = parse(spatial(robot, initial={"qd": [0.01, 0, 0, 0, 0.002, 0] + [0.0] * 7})).cases[0]
    assert case.initial.qd[:6] == (0.01, 0, 0, 0, 0.002, 0)
    assert error(spatial(robot, planner={"mode": "paper"})).startswith(
        "planner.mode: 'paper' (row 3 of D_bm, the planar paper's row) has no spatial form")
    three = {"spatial": True, "masses": [100.0, 5.0, 5.0, 5.0], "inertias": [10, 0, 0, 10, 0, 10] + [1, 0, 0, 1, 0, 1] * 3,
             "joint_xyz": [0.5, 0, 0, 0, 0, 0.5, 0, 0, 0.5], "joint_axes": [0, 0, 1, 0, 1, 0, 1, 0, 0]}
    msg = error({"robot": three, "initial": {"q": [0, 0, 0, 0, 0, 0, 1, 0.1, 0.2, 0.3]}, "planner": {"xi": [0.01] * 3},
                 "deadzone": {"d_plus": 5.0}, "controller": {"beta": 5.0, "delta_hat0": 6.0}})
    assert msg == ("robot.masses: the RNS planner of this spatial robot needs more joints than its 3 attitude rows "
                   "(G_w), got 3: there is no null space")
    # a spatial chain that stays planar has one attitude row (w_z), so 2 joints have a null space
    flat = {"spatial": True, "masses": [100.0, 5.0, 5.0], "inertias": [10, 0, 0, 10, 0, 10] + [1, 0, 0, 1, 0, 1] * 2,
            "joint_xyz": [0.5, 0, 0, 1.0, 0, 0], "joint_axes": [0, 0, 1, 0, 0, 1]}
    rest = {"initial": {"q": [0, 0, 0, 0, 0, 0, 1, 0.1, 0.2]}, "planner": {"xi": [0.01] * 2}, "deadzone": {"d_plus": 5.0},
            "controller": {"beta": 5.0, "delta_hat0": 6.0}}
    assert parse({"robot": flat, **rest}).cases[0].robot.n_links == 2
    one = {**flat, "masses": [100.0, 5.0], "inertias": flat["inertias"][:12], "joint_xyz": [0.5, 0, 0], "joint_axes": [0, 0, 1]}
    assert error({"robot": one, **{**rest, "initial": {"q": [0, 0, 0, 0, 0, 0, 1, 0.1]}, "planner": {"xi": [0.01]}}}) == (
        "robot.masses: the RNS planner of this spatial robot needs more joints than its 1 attitude row (G_w), got 1: "
        "there is no null space")


def test_a_case_override_is_named_and_the_model_follows_the_plant():
    data = spatial()
    data["cases"] = {"heavy": {"model": {"masses": [1600.0] + data["robot"]["masses"][1:]}},
                     "bad": {"robot": {"masses": [0.0] + data["robot"]["masses"][1:]}}}
    msg = error(data)
    assert msg == "cases.bad.robot.masses[0]: the mass of the base must be > 0 kg, got 0.0"
    del data["cases"]["bad"]
    case = parse(data).cases[0]
    assert not case.model_matches_plant
    assert case.model.masses[0] == 1600.0 and case.model.inertias == case.robot.inertias
    from spacerobot.study.spatial_chain import relative_difference

    diff = relative_difference(case.model, case.robot)
    assert diff["masses[0]"] == pytest.approx(1600.0 / case.robot.masses[0] - 1.0, rel=1e-15)
    assert all(v == 0.0 for k, v in diff.items() if k != "masses[0]")


def test_matrix_rpy_inverts_rpy_matrix():
    rng = np.random.default_rng(3)
    for rpy in [*rng.uniform(-3, 3, (50, 3)), (0.3, math.pi / 2, -0.4), (0.0, -math.pi / 2, 1.0)]:
        R = rpy_matrix(rpy)
        np.testing.assert_allclose(rpy_matrix(matrix_rpy(R)), R, atol=1e-14)


def test_the_cli_refuses_a_bad_spatial_config_with_one_line_and_writes_nothing(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(f'[robot]\nurdf = "{URDF}"\n[initial]\nq = [0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0]\n')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out)], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "robot.masses: a spatial robot of 7 joints" in lines[0] and "deadzone.d_plus (7 values)" in lines[0]
    assert not out.exists()


def test_a_urdf_read_as_spatial_beside_planar_keys_says_why_it_is_spatial():
    msg = error({"robot": {"urdf": "seven_dof_satellite.urdf", "tip_mass": 2.0}, **REST})
    assert msg.startswith("robot.urdf: ") and (
        "seven_dof_satellite.urdf: joint 'array_mount': origin xyz (0 2.4 0) is off the link's x axis (y and z must be "
        "0), so the chain is read as a spatial robot, which has no robot.tip_mass (planar keys); set robot.spatial = "
        "false to read it as a planar chain, or remove them") in msg, msg


def test_the_guide_s_spatial_toml_block_is_a_valid_robot():
    text = (ROOT / "docs" / "guide" / "spatial.md").read_text()
    block = text.split("```toml")[1].split("```")[0]
    robot = tomllib.loads(block)["robot"]
    case = parse({"robot": robot, "initial": {"q": [0, 0, 0, 0, 0, 0, 1, 0.1, 0.2, 0.3, 0.4]},
                  "planner": {"xi": [0.01] * 4}, "deadzone": {"d_plus": 2.0},
                  "controller": {"beta": 5.0, "delta_hat0": 2.1}}).cases[0]
    assert isinstance(case.robot, SpatialChain) and case.robot.n_links == 4
    assert SpatialRobot(case.robot.params).mass_matrix(np.array(case.initial.q)).shape == (10, 10)


def test_a_monte_carlo_draw_can_sample_one_link_s_inertia_tensor_alone(tmp_path):
    from spacerobot.sweep.spec import parse_sweep

    spread = [0.0] * 48
    spread[6:12] = [0.1] * 6  # link 1's ixx..izz only
    data = {**spatial(), "sim": {"T": 1.0},
            "sweep": {"monte_carlo": {"samples": 4, "seed": 5, "vary": {"robot.inertias": {
                "dist": "uniform", "low": [-x for x in spread], "high": spread, "relative": True, "plant_only": True}}}}}
    sw = parse_sweep(data, tmp_path / "s.toml")
    nominal = np.array(parse(spatial()).cases[0].robot.inertias)
    for sc in sw.cases:
        plant = np.array(sc.case.robot.inertias)
        changed = np.flatnonzero(plant != nominal)
        assert set(changed) <= set(range(6, 12)) and len(changed) >= 2  # link 1's non-zero elements (ixx, iyy, izz)
        assert np.all(np.abs(plant[6:12] / np.where(nominal[6:12] == 0, 1, nominal[6:12]) - 1)[nominal[6:12] != 0] <= 0.1)
        assert np.array(sc.case.model.inertias).tolist() == nominal.tolist()
