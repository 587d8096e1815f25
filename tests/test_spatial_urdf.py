"""Spatial URDF -> SpatialParams (docs/theory.md §10.5): lumping, dispatch, parameters from Python, misfits."""
from pathlib import Path

import numpy as np
import pytest

from spatial_cases import planar_to_spatial, random_state, random_urdf, rel_err
from spacerobot import Robot, RobotParams
from spacerobot.model import SpatialBody, SpatialLink, SpatialParams
from spacerobot.model.urdf import load_urdf

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[1]

INERTIA = 'ixx="0.5" ixy="0.01" ixz="0" iyy="0.4" iyz="0.02" izz="0.3"'


def chain(tip_mass: float | None = 30.0, extra: str = "") -> str:
    """A 2-joint spatial chain; ``tip_mass`` on a fixed joint at the tip (None: no tip link)."""
    tip = ""
    if tip_mass is not None:
        tip = (
            f'<link name="tool"><inertial><origin xyz="0 0 0.05" rpy="0.3 0 0"/><mass value="{tip_mass}"/><inertia {INERTIA}/></inertial></link>'
            '<joint name="tool_fix" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.4 0 0.1" rpy="0 0.5 0"/></joint>'
        )
    return (
        '<robot name="two">'
        f'<link name="base"><inertial><origin xyz="0.1 0 0"/><mass value="800"/><inertia ixx="300" ixy="0" ixz="0" iyy="250" iyz="0" izz="200"/></inertial></link>'
        f'<link name="l1"><inertial><origin xyz="0.2 0 0" rpy="0 0 0.2"/><mass value="10"/><inertia {INERTIA}/></inertial></link>'
        f'<link name="l2"><inertial><origin xyz="0.3 0.05 0"/><mass value="6"/><inertia {INERTIA}/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0.5 0 0.2" rpy="0.1 0 0"/><axis xyz="0 1 0"/>'
        '<limit lower="-2" upper="2" effort="50" velocity="1"/></joint>'
        '<joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0.6 0 0"/><axis xyz="1 0 1"/></joint>'
        f"{tip}{extra}</robot>"
    )


def write(tmp_path, text, name="r.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_massive_fixed_tip_link_keeps_its_mass(tmp_path):
    """A 30 kg link on a fixed joint at the tip is lumped into link 2, its mass kept (total mass 846 kg)."""
    with_tip = load_urdf(write(tmp_path, chain(30.0)))
    without = load_urdf(write(tmp_path, chain(None), "b.urdf"))
    assert isinstance(with_tip, SpatialParams)
    assert with_tip.links[-1].mass == pytest.approx(36.0) and with_tip.total_mass == pytest.approx(846.0)
    assert without.links[-1].mass == pytest.approx(6.0)
    # the lumped CoM is the mass-weighted mean of the two CoMs (3-D, in link 2's frame)
    from spacerobot.model.spatial_params import rpy_matrix

    tool_com = np.array([0.4, 0, 0.1]) + rpy_matrix((0, 0.5, 0)) @ np.array([0, 0, 0.05])
    np.testing.assert_allclose(with_tip.links[-1].com, (6 * np.array([0.3, 0.05, 0]) + 30 * tool_com) / 36, atol=1e-15)
    # and the end effector is the tool frame
    assert with_tip.tip_xyz == (0.4, 0.0, 0.1)


def test_fixed_tip_link_equals_tip_body(tmp_path):
    """The loader's lumping of a fixed tip link equals SpatialParams' tip_body lumping, and both equal Pinocchio."""
    pin = pytest.importorskip("pinocchio")
    from spacerobot.testing.spatial_peers import pinocchio_spatial_model

    path = write(tmp_path, chain(30.0))
    loaded = load_urdf(path)
    bare = load_urdf(write(tmp_path, chain(None), "b.urdf"))
    from spacerobot.model.spatial_params import inertia_matrix, inertia_six, rpy_matrix

    R = rpy_matrix((0.3, 0, 0))
    I = R @ inertia_matrix([0.5, 0.01, 0, 0.4, 0.02, 0.3]) @ R.T
    tool = SpatialBody(30.0, (0.0, 0.0, 0.05), inertia_six(I))
    by_hand = SpatialParams(bare.base, bare.links, tip_xyz=(0.4, 0, 0.1), tip_rpy=(0, 0.5, 0), tip_body=tool)
    np.testing.assert_allclose(by_hand.as_array(), loaded.as_array(), rtol=1e-14, atol=1e-14)
    model, data = pinocchio_spatial_model(path)
    q, v = random_state(np.random.default_rng(0), 2)
    M = pin.crba(model, data, q)
    assert rel_err(Robot(by_hand).mass_matrix(q), np.triu(M) + np.triu(M, 1).T) <= 1e-12


def test_params_built_in_python_equal_the_urdf(tmp_path):
    loaded = load_urdf(write(tmp_path, chain(None)))
    base = SpatialBody(800.0, (0.1, 0, 0), (300, 0, 0, 250, 0, 200))
    from spacerobot.model.spatial_params import inertia_matrix, inertia_six, rpy_matrix

    R = rpy_matrix((0, 0, 0.2))
    I1 = inertia_six(R @ inertia_matrix([0.5, 0.01, 0, 0.4, 0.02, 0.3]) @ R.T)
    links = (
        SpatialLink(10.0, (0.2, 0, 0), I1, origin_xyz=(0.5, 0, 0.2), origin_rpy=(0.1, 0, 0), axis=(0, 1, 0)),
        SpatialLink(6.0, (0.3, 0.05, 0), (0.5, 0.01, 0, 0.4, 0.02, 0.3), origin_xyz=(0.6, 0, 0), axis=(1, 0, 1)),
    )
    np.testing.assert_allclose(SpatialParams(base, links).as_array(), loaded.as_array(), rtol=1e-15, atol=1e-15)


def test_dispatch_planar_and_spatial():
    """A planar chain loads as RobotParams, spatial=True forces the spatial model; both give the same T and momentum."""
    path = ROOT / "examples" / "four_link.urdf"
    planar = load_urdf(path)
    spatial = load_urdf(path, spatial=True)
    assert isinstance(planar, RobotParams) and isinstance(spatial, SpatialParams)
    assert load_urdf(path, spatial=False) == planar
    rp, rs = Robot(planar), Robot(spatial)
    assert (rs.nq, rs.nv) == (7 + 4, 6 + 4)
    rng = np.random.default_rng(4)
    for _ in range(3):
        qp, qdp = rng.uniform(-2, 2, 7), rng.uniform(-1, 1, 7)
        q, v = planar_to_spatial(qp, qdp, spatial.base.com)
        assert rs.kinetic_energy(q, v) == pytest.approx(rp.kinetic_energy(qp, qdp), rel=1e-13)
        mp, ms = rp.momentum(qp, qdp), rs.momentum(q, v)
        np.testing.assert_allclose(ms[[0, 1, 5]], mp, rtol=1e-12, atol=1e-12 * np.abs(mp).max())
        np.testing.assert_allclose(ms[[2, 3, 4]], 0, atol=1e-12 * np.abs(mp).max())
        np.testing.assert_allclose(rs.end_effector(q)[:2], rp.end_effector(qp), rtol=0, atol=1e-14)


def test_random_urdf_is_spatial(tmp_path):
    assert isinstance(load_urdf(random_urdf(tmp_path / "r.urdf", 3, seed=0)), SpatialParams)


@pytest.mark.parametrize(
    "old,new,match",
    [
        ('name="j2" type="continuous"', 'name="j2" type="prismatic"', r"^joint 'j2': type 'prismatic' is not supported"),
        ('name="j2" type="continuous"', 'name="j2" type="floating"', r"^joint 'j2': type 'floating' is not supported"),
        ('name="j2" type="continuous"', 'name="j2" type="planar"', r"^joint 'j2': type 'planar' is not supported"),
        ('<parent link="l1"/><child link="l2"/>', '<parent link="base"/><child link="l2"/>', r"^joint 'j\d': a branch; link 'base' already continues the chain through joint 'j\d'"),
        ("</robot>", '<joint name="back" type="fixed"><parent link="l2"/><child link="l1"/></joint></robot>', r"^joint 'back': link 'l1' already has parent joint 'j1' \(a closed loop\)"),
        ("</robot>", '<link name="a"/><link name="b"/><joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
         '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>', r": links 'a', 'b' are not reachable from the base 'base': the joints of 'a', 'b' form a closed loop "
         r"\('a' -> 'b' -> 'a'\)$"),
        ('<link name="l2"><inertial><origin xyz="0.3 0.05 0"/><mass value="6"/><inertia ' + INERTIA + '/></inertial></link>', '<link name="l2"/>', r"^link 'l2': no <inertial>"),
        ('<link name="base"><inertial>', '<link name="base"><visual/><inertial>', None),
        ('ixx="300" ixy="0" ixz="0" iyy="250"', 'ixx="300" ixy="400" ixz="0" iyy="250"', r"^link 'base': <inertia> is not positive definite \(eigenvalues -"),
        ('<mass value="6"/>', '<mass value="0"/>', r"^link 'l2': <mass value> must be > 0"),
        ('<axis xyz="1 0 1"/>', '<axis xyz="0 0 0"/>', r"^joint 'j2': axis \(0 0 0\) is not a direction"),
        ('<child link="l2"/>', '<child link="l9"/>', r"^joint 'j2': child link 'l9' is not defined"),
    ],
    ids=["prismatic", "floating", "planar", "branch", "loop", "cycle", "no-inertial", "control", "not-pd", "mass", "zero-axis", "unknown-link"],
)
def test_bad_urdfs_name_the_element(tmp_path, old, new, match):
    text = chain(30.0)
    assert old in text
    path = write(tmp_path, text.replace(old, new, 1))
    if match is None:  # the unedited-in-substance control loads
        assert isinstance(load_urdf(path), SpatialParams)
        return
    for spatial in (None, True):
        with pytest.raises(ValueError, match=match):
            load_urdf(path, spatial=spatial)


def test_bad_parameters_in_python_name_the_field():
    with pytest.raises(ValueError, match=r"not positive definite"):
        SpatialBody(1.0, (0, 0, 0), (1, 2, 0, 1, 0, 1))
    with pytest.raises(ValueError, match=r"mass must be a finite number > 0"):
        SpatialLink(-1.0)
    with pytest.raises(ValueError, match=r"axis must not be zero"):
        SpatialLink(1.0, axis=(0, 0, 0))
    with pytest.raises(ValueError, match=r"links must be a non-empty sequence of SpatialLink"):
        SpatialParams(SpatialBody(1.0), ())
    with pytest.raises(ValueError, match=r"spatial kernels for n = 1..7 only"):
        Robot(SpatialParams(SpatialBody(1.0), tuple(SpatialLink(1.0) for _ in range(8))))


def test_cli_bad_spatial_urdf_is_exit_2(tmp_path):
    """The run CLI's [robot].urdf that fits neither model names the element, exit 2, nothing written.

    The chain is not planar (axis (0 1 0)), so the config reads it as spatial (theory.md §1.6), and the spatial
    loader names what it cannot hold (the prismatic joint); ``spatial = false`` gives the planar loader's message.
    """
    import subprocess
    import sys

    path = write(tmp_path, chain(30.0).replace('type="continuous"', 'type="prismatic"'))
    config = tmp_path / "c.toml"
    config.write_text(f'[robot]\nurdf = "{path.name}"\n')
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "spacerobot.run", str(config), "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.rstrip().endswith("r.urdf: joint 'j2': type 'prismatic' is not supported (only revolute, continuous and fixed)")
    assert not out.exists()
    config.write_text(f'[robot]\nurdf = "{path.name}"\nspatial = false\n')
    proc = subprocess.run([sys.executable, "-m", "spacerobot.run", str(config), "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.rstrip().endswith(
        "r.urdf: joint 'j1': axis (0 1 0) is not along z (robot.spatial = false reads it as a planar chain)")
    assert not out.exists()


def test_seven_dof_example_loads_and_matches_pinocchio():
    """examples/seven_dof_satellite.urdf: 7 joints, 1633 kg with the gripper, solar array and tracker kept; equals Pinocchio."""
    pin = pytest.importorskip("pinocchio")
    from spacerobot.testing.spatial_peers import pinocchio_spatial_model

    path = ROOT / "examples" / "seven_dof_satellite.urdf"
    params = load_urdf(path)
    assert isinstance(params, SpatialParams) and params.n_links == 7
    assert params.total_mass == pytest.approx(1633.0) and params.links[-1].mass == pytest.approx(12.0)
    robot = Robot(params)
    np.testing.assert_allclose(robot.end_effector(robot.neutral()), [0.9, 0.0, 4.35], atol=1e-14)  # 3.45 m of arm above the mount
    model, data = pinocchio_spatial_model(path)
    q, v = random_state(np.random.default_rng(7), 7)
    M = pin.crba(model, data, q)
    assert rel_err(robot.mass_matrix(q), np.triu(M) + np.triu(M, 1).T) <= 1e-12
    assert rel_err(robot.bias(q, v), pin.nonLinearEffects(model, data, q, v)) <= 1e-12


def test_readme_spatial_block_runs(monkeypatch):
    """The user guide's "Spatial chains" example runs as written."""
    text = (ROOT / "docs" / "guide" / "robots.md").read_text()
    start = text.index("## Spatial chains")
    code = text[text.index("```python", start) + len("```python") : text.index("```\n", text.index("```python", start) + 9)]
    monkeypatch.chdir(ROOT)
    exec(compile(code, "README.md", "exec"), {})
