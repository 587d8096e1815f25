"""No small input hangs the tool or exhausts memory; a chain beyond the kernels is bad input.

Before the fix: a 5 MB URDF took 20 s and a 50 MB one about 25 minutes (the
parent -> children map cost links x joints), and a 7-link URDF was exit 1.
"""
import json

import pytest

from spacerobot.model import urdf
from spacerobot.study.run import main

LINK = '<link name="{n}"><inertial><origin xyz="0.5 0 0"/><mass value="5"/><inertia izz="0.4"/></inertial></link>'


def chain_urdf(n_moving: int, n_fixed: int = 0) -> str:
    """A planar chain of ``n_moving`` revolute links; ``n_fixed`` massless fixed links hang off the base."""
    parts = ['<?xml version="1.0"?>', '<robot name="arm">', LINK.format(n="base").replace('0.5 0 0', '0 0 0')]
    for i in range(n_fixed):
        parts.append(f'<link name="f{i}"/>')
        parts.append(f'<joint name="jf{i}" type="fixed"><parent link="base"/><child link="f{i}"/></joint>')
    prev = "base"
    for i in range(1, n_moving + 1):
        parts.append(LINK.format(n=f"l{i}"))
        parts.append(f'<joint name="j{i}" type="revolute"><parent link="{prev}"/><child link="l{i}"/>'
                     f'<origin xyz="{0.5 if i == 1 else 1.0} 0 0"/><axis xyz="0 0 1"/></joint>')
        prev = f"l{i}"
    parts.append('<link name="tip"/>')
    parts.append(f'<joint name="tool" type="fixed"><parent link="{prev}"/><child link="tip"/><origin xyz="1 0 0"/></joint>')
    return "\n".join(parts + ["</robot>"]) + "\n"


def test_the_parent_children_map_is_built_in_linear_time(tmp_path, monkeypatch):
    """Count the reads of a joint's parent: about one per joint, not links x joints."""
    reads = []

    class Counted(urdf._Joint):
        def __getattribute__(self, name):
            if name == "parent":
                reads.append(1)
            return object.__getattribute__(self, name)

    monkeypatch.setattr(urdf, "_Joint", Counted)
    for n_fixed in (200, 2000):
        reads.clear()
        path = tmp_path / f"wide{n_fixed}.urdf"
        path.write_text(chain_urdf(3, n_fixed))
        params = urdf.load_urdf(path)
        assert params.n_links == 3 and params.masses[0] == 5.0
        joints = n_fixed + 4
        assert len(reads) <= 2 * joints, (n_fixed, len(reads))  # links x joints would be ~ joints^2


def test_a_urdf_over_the_size_or_link_limit_is_refused_before_it_is_parsed(tmp_path, capsys):
    big = tmp_path / "big.urdf"
    with open(big, "w") as f:  # valid XML, just large: a comment of 17 MiB
        f.write('<?xml version="1.0"?>\n<robot name="a"><!-- ')
        f.write("x" * (urdf.MAX_URDF_BYTES + 1024))
        f.write(" --></robot>\n")
    many = tmp_path / "many.urdf"
    many.write_text(chain_urdf(3, urdf.MAX_URDF_LINKS))
    cfg = tmp_path / "c.toml"
    for path, what in ((big, "larger than 16 MiB, the limit of a URDF file"),
                       (many, f"{urdf.MAX_URDF_LINKS + 5} links, over the limit of 10000 links")):
        cfg.write_text(f'[robot]\nurdf = "{path.name}"\n')
        assert main([str(cfg), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "robot.urdf: " in err and what in err, err
        assert not (tmp_path / "out").exists()


SEVEN = {
    "deadzone": {"d_plus": [20.0] * 7, "d_minus": [-20.0] * 7, "k": [1.0] * 7},
    "planner": {"xi": [0.01] * 7},
    "controller": {"beta": [5.0] * 7, "delta_hat0": [0.0] * 7},
    "initial": {"q": [0.0, 0.0, 0.0] + [0.1] * 7},
}


def _toml(tables: dict) -> str:
    return "".join(f"[{sec}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in t.items()) for sec, t in tables.items())


@pytest.mark.parametrize("source", ["urdf", "lengths"])
def test_a_chain_beyond_the_shipped_kernels_is_exit_2_with_the_robot_message(tmp_path, capsys, source):
    from spacerobot.model import _kernels

    n = _kernels.MAX_LINKS + 1
    if n != 7:
        pytest.skip("this build ships other kernels")
    (tmp_path / "arm7.urdf").write_text(chain_urdf(7))
    robot = ({"urdf": "arm7.urdf"} if source == "urdf" else
             {"lengths": [0.5] + [1.0] * 7, "masses": [100.0] + [5.0] * 7, "inertias": [50.0] + [0.4] * 7})
    cfg = tmp_path / "c.toml"
    cfg.write_text(_toml({"robot": robot, **SEVEN}))
    assert main([str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    key = "robot.urdf" if source == "urdf" else "robot.lengths"
    assert err.count("\n") == 1 and f"{key}: " in err, err
    assert "the robot has 7 links, but this build ships kernels for n = 1..6 only" in err
    assert not (tmp_path / "out").exists()
