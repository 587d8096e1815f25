"""URDF -> RobotParams (docs/theory.md §1.6): the loader equals the chain written out by hand; misfits are clean errors."""
from pathlib import Path

import numpy as np
import pytest

from spacerobot import Robot, RobotParams
from spacerobot.model.urdf import load_urdf

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[1]
GOOD = DATA / "three_link_lumped.urdf"

# The same chain by hand (the lumping worked out in the URDF's header comment).
BY_HAND = RobotParams(
    lengths=(0.5, 0.75, 1.0, 0.5),
    com_offsets=(0.25, 0.75, 0.375),
    masses=(64.0, 8.0, 8.0, 4.0),
    inertias=(34.25, 0.125, 0.8125, 0.15625),
    # <limit> of j1 and j3; j2 is continuous without one
    joint_lower=(-3.14, -float("inf"), -3.14), joint_upper=(3.14, float("inf"), 3.14),
    joint_velocity=(1.0, float("inf"), 1.0), joint_effort=(100.0, float("inf"), 100.0),
)


def test_loader_equals_the_chain_by_hand_bit_for_bit():
    loaded = load_urdf(GOOD)
    assert loaded == BY_HAND
    assert loaded.as_array().tobytes() == BY_HAND.as_array().tobytes()


def test_fixed_tip_lump_equals_a_tip_body():
    """The gripper lumped by the loader is the tip body of RobotParams (the same parallel-axis rule)."""
    tipped = RobotParams(
        lengths=BY_HAND.lengths,
        com_offsets=(0.25, 0.75, 0.25),
        masses=(64.0, 8.0, 8.0, 2.0),
        inertias=(34.25, 0.125, 0.8125, 0.03125),
        tip_mass=2.0,
        tip_inertia=0.0625,
    )
    np.testing.assert_array_equal(tipped.as_array(), load_urdf(GOOD).as_array())


def test_four_link_example_loads():
    params = load_urdf(ROOT / "examples" / "four_link.urdf")
    assert params.n_links == 4
    robot = Robot(params)
    q = np.zeros(7)
    assert robot.end_effector(q)[0] == pytest.approx(sum(params.lengths))


def edited(tmp_path, old, new, count=1):
    text = GOOD.read_text()
    assert old in text
    path = tmp_path / "bad.urdf"
    path.write_text(text.replace(old, new, count))
    return path


@pytest.mark.parametrize(
    "old,new,match",
    [
        ('name="j2" type="continuous"', 'name="j2" type="prismatic"', r"^joint 'j2': type 'prismatic' is not supported"),
        ('<origin xyz="0.75 0 0"/><axis xyz="0 0 1"/>', '<origin xyz="0.75 0 0"/><axis xyz="1 0 0"/>', r"^joint 'j2': axis \(1 0 0\) is not along z"),
        ('<origin xyz="0.75 0 0"/>', '<origin xyz="0.75 0.1 0"/>', r"^joint 'j2': origin xyz \(0\.75 0\.1 0\) is off"),
        ('<origin xyz="1 0 0"/><axis', '<origin xyz="1 0 0" rpy="0 0 0.3"/><axis', r"^joint 'j3': origin rpy \(0 0 0\.3\) is not zero"),
        ('<origin xyz="0.5 0 0"/><mass value="4"/>', '<origin xyz="0.5 0 0.2"/><mass value="4"/>', r"^link 'link2' <inertial>: origin xyz"),
        ('<inertial><origin xyz="0.25 0 0"/><mass value="2"/><inertia ixx="0.03125" iyy="0.03125" izz="0.03125" ixy="0" ixz="0" iyz="0"/></inertial>', "", r"^link 'link3': no <inertial>"),
        ('<inertia ixx="0.125" iyy="0.125" izz="0.125"', '<inertia ixx="0.125" iyy="0.125"', r"^link 'link1': <inertial> has no <inertia izz"),
        ('<child link="link3"/>', '<child link="link9"/>', r"^joint 'j3': child link 'link9' is not defined"),
        ('<parent link="link2"/><child link="link3"/>', '<parent link="link1"/><child link="link3"/>', r"^joint 'j3': a branch; link 'link1' already continues"),
        ('<mass value="8"/>', '<mass value="-8"/>', r"link '[a-z0-9_]+': <mass value> must be > 0, got -8.0"),
        ('<joint name="tool" type="fixed">', '<joint name="tool" type="floating">', r"^joint 'tool': type 'floating'"),
    ],
    ids=["prismatic", "axis", "y-offset", "rpy", "inertial-z", "no-inertial", "no-izz", "unknown-link", "branch", "mass", "floating"],
)
def test_bad_urdfs_name_the_element(tmp_path, old, new, match):
    with pytest.raises(ValueError, match=match):
        load_urdf(edited(tmp_path, old, new), spatial=False)  # misfits of the planar model (spatial ones: test_spatial_urdf.py)


def test_two_tips_need_tip_link(tmp_path):
    extra = '<link name="camera"/><joint name="cam" type="fixed"><parent link="link3"/><child link="camera"/><origin xyz="0.25 0 0"/></joint></robot>'
    path = edited(tmp_path, "</robot>", extra)
    with pytest.raises(ValueError, match=r"^link 'link3': the tip of the last link .* 'gripper', 'camera'|'camera', 'gripper'"):
        load_urdf(path, spatial=False)
    assert load_urdf(path, tip_link="gripper") == BY_HAND


def test_not_xml(tmp_path):
    path = tmp_path / "x.urdf"
    path.write_text("<robot><link></robot>")
    with pytest.raises(ValueError, match=r"x\.urdf: cannot read as XML"):
        load_urdf(path)
