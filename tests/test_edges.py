"""Edge cases of input and output: each test names the behaviour it pins down."""
from pathlib import Path


import numpy as np
import pytest

from spacerobot._validate import toml_value
from spacerobot.model.spatial_params import SpatialBody
from spacerobot.model.spatial_urdf import load_spatial_urdf
from spacerobot.study.run import main as run_main
from spacerobot.study.spatial_chain import SPATIAL_KEYS, SpatialChain

ROOT = Path(__file__).resolve().parents[1]


def run_cli(capsys, *args):
    code = run_main([str(a) for a in args])
    return code, capsys.readouterr().err


def write(folder: Path, text: str, name: str = "cfg.toml") -> Path:
    p = folder / name
    p.write_text(text)
    return p


def md_rows(path: Path) -> dict:
    """``{case: what}`` of the comparison table of ``path`` (comparison.md)."""
    rows = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("| ") and cells[0] not in ("case", "---"):
            rows[cells[0]] = cells[1]
    return rows


def test_title_says_saturated_only_when_a_sample_reached_u_max(tmp_path, capsys):
    cfg = write(tmp_path, "[sim]\nT = 0.5\n[output]\nfigures = false\n"
                          "[cases.wide.actuator]\nu_max = [1e6, 1e6, 1e6]\n"
                          "[cases.tight.actuator]\nu_max = [1.0, 1.0, 1.0]\n")
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "out", "--quiet")
    assert code == 0, err
    assert md_rows(tmp_path / "out" / "comparison.md") == {
        "wide": "NFTSM + ADC (ε = 0.5), paper RNS planner",
        "tight": "NFTSM + ADC (ε = 0.5), paper RNS planner, saturated",
    }


SPATIAL = """
[robot]
urdf = "{urdf}"
[initial]
q = {q}
[planner]
mode = "exact"
xi = [0.015, -0.015, 0.02, 0.015, -0.02, 0.02, 0.02]
[deadzone]
d_plus = 1.0
[controller]
beta = 5.0
delta_hat0 = 1.1
[sim]
h = 0.01
T = 0.1
[output]
figures = false
"""
URDF = ROOT / "examples" / "seven_dof_satellite.urdf"
ARM = [0.3, -0.5, 0.2, 1.0, -0.1, 0.4, 0.0]


def spatial_config(folder: Path, quat, extra: str = "") -> Path:
    return write(folder, SPATIAL.format(urdf=URDF, q=[0.0, 0.0, 0.0, *quat, *ARM]) + extra)


def one_error(capsys, cfg: Path, out: Path) -> str:
    """The single stderr line of a refused run (exit 2, nothing written), without ``error: CFG: ``."""
    code, err = run_cli(capsys, cfg, "--out", out)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"error: {cfg}: "), err
    assert not out.exists()
    return lines[0][len(f"error: {cfg}: "):]


def test_messages_index_toml_arrays_from_0(tmp_path, capsys):
    """``key[i]`` is 0-based (``key[a:b]`` Python's half-open slice); a joint is named by its number, 1-based."""
    assert one_error(capsys, spatial_config(tmp_path, [0.0, 0.0, 0.0, 2.0]), tmp_path / "out") == (
        "initial.q[3:7]: the base quaternion (x, y, z, w) must have unit norm (within 1e-06), "
        "got [0.0, 0.0, 0.0, 2.0] of norm 2")
    cfg = write(tmp_path, "[robot]\nmasses = [100.0, 0.0, 5.0, 5.0]\n", "m.toml")
    assert one_error(capsys, cfg, tmp_path / "out") == "robot.masses[1]: must be > 0, got 0.0"
    cfg = write(tmp_path, "[robot]\njoint_lower = [-1.0, 2.0, -1.0]\njoint_upper = [1.0, 1.0, 1.0]\n", "j.toml")
    assert one_error(capsys, cfg, tmp_path / "out") == (
        "robot.joint_lower: joint 2 needs joint_lower < joint_upper, got 2.0 and 1.0")


def test_identity_quaternion_written_w_first_is_refused(tmp_path, capsys):
    assert one_error(capsys, spatial_config(tmp_path, [1.0, 0.0, 0.0, 0.0]), tmp_path / "out") == (
        "initial.q[3:7]: the base quaternion is (x, y, z, w), scalar last; [1.0, 0.0, 0.0, 0.0] looks like the "
        "identity written w first: write [0.0, 0.0, 0.0, 1.0] (or [-1.0, 0.0, 0.0, 0.0] for a half turn about x)")
    # the same half turn written as -q, and attitudes near the pattern, are real attitudes and run
    for quat in ([-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.6, 0.0, 0.0, 0.8]):
        out = tmp_path / f"out{quat[0]}{quat[3]}"
        code, err = run_cli(capsys, spatial_config(tmp_path, quat), "--out", out, "--quiet")
        assert code == 0 and err == "", (quat, err)


def robot_table(**changes) -> str:
    """The satellite's ``[robot]`` table written out key by key (``spatial = true``), with ``changes``."""
    chain = SpatialChain.from_params(load_spatial_urdf(URDF))
    values = {k: list(getattr(chain, k)) for k in SPATIAL_KEYS} | changes
    return "[robot]\nspatial = true\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in values.items())


def test_inertia_breaking_the_triangle_inequality_is_refused(tmp_path, capsys):
    chain = SpatialChain.from_params(load_spatial_urdf(URDF))
    six = list(chain.inertias)
    six[12:18] = [0.0723333, 0.0, 0.0, 0.0723333, 0.0, 0.2]  # link 2: 0.0723333 + 0.0723333 < 0.2
    text = SPATIAL.format(urdf=URDF, q=[0.0] * 6 + [1.0] + ARM).split("[initial]", 1)[1]
    cfg = write(tmp_path, robot_table(inertias=six) + "[initial]" + text)
    assert one_error(capsys, cfg, tmp_path / "out") == (
        "robot.inertias[12:18]: the inertia of link 2: principal moments 0.0723333, 0.0723333, 0.2 break the "
        "triangle inequality 0.0723333 + 0.0723333 >= 0.2 (no rigid body has them)")
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(URDF.read_text().replace('iyy="0.0723333" iyz="0" izz="0.0405"', 'iyy="0.0723333" iyz="0" izz="0.2"'))
    cfg = write(tmp_path, SPATIAL.format(urdf=urdf, q=[0.0] * 6 + [1.0] + ARM), "u.toml")
    assert one_error(capsys, cfg, tmp_path / "out") == (
        f"robot.urdf: {urdf}: link 'shoulder_pitch': <inertia> principal moments 0.0723333, 0.0723333, 0.2 break "
        "the triangle inequality 0.0723333 + 0.0723333 >= 0.2 (no rigid body has them)")
    with pytest.raises(ValueError) as err:
        SpatialBody(1.0, inertia=(1.0, 0.0, 0.0, 1.0, 0.0, 3.0))
    assert str(err.value) == ("inertia (1.0, 0.0, 0.0, 1.0, 0.0, 3.0): principal moments 1, 1, 3 break the "
                              "triangle inequality 1 + 1 >= 3 (no rigid body has them)")
    # a flat lamina (equality, up to the rounding of the moments) is a body
    SpatialBody(1.0, inertia=(0.1, 0.0, 0.0, 0.2, 0.0, 0.1 + 0.2))


def test_messages_print_numbers_not_numpy_reprs(tmp_path, capsys):
    text = (ROOT / "examples" / "spatial_capture.toml").read_text()
    text = text.replace('"seven_dof_satellite.urdf"', f'"{URDF}"').replace(
        "spin_axis = [0.3, -0.2, 1.0]", "spin_axis = [0.0, 0.0, 0.0]")
    assert one_error(capsys, write(tmp_path, text), tmp_path / "out") == (
        "target.spin_axis: must not be zero when spin_rate = 0.05, got [0.0, 0.0, 0.0]")
    from spacerobot.model.spatial_params import SpatialLink

    with pytest.raises(ValueError) as err:
        SpatialLink(1.0, axis=np.zeros(3))
    assert str(err.value) == "axis must not be zero, got [0.0, 0.0, 0.0]"
    with pytest.raises(ValueError) as err:
        SpatialBody(np.float64(-1.0))
    assert str(err.value) == "mass must be a finite number > 0, got -1.0"


@pytest.mark.parametrize("old,new,attr", [
    ('<mass value="8"/><inertia ixx="0.05"', '<mass value="8"/><inertia ixx="nan"', 'inertia ixx="nan"'),
    ('<mass value="8"/><inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="0"',
     '<mass value="8"/><inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="inf"', 'inertia ixy="inf"'),
    ('<mass value="8"/>', '<mass value="-inf"/>', 'mass value="-inf"'),
])
def test_a_planar_urdf_refuses_non_finite_inertial_numbers_it_does_not_read(tmp_path, capsys, old, new, attr):
    text = (ROOT / "examples" / "four_link.urdf").read_text()
    assert text.count(old) == 1
    (tmp_path / "arm.urdf").write_text(text.replace(old, new))
    cfg = write(tmp_path, '[robot]\nurdf = "arm.urdf"\n[sim]\nT = 0.1\n[output]\nfigures = false\n')
    assert one_error(capsys, cfg, tmp_path / "out") == (
        f"robot.urdf: {tmp_path / 'arm.urdf'}: link 'star_tracker': <{attr}> must be a finite number")


def test_a_urdf_with_links_unreachable_from_the_base_is_refused(tmp_path, capsys):
    """A loop of joints off to the side (and a link hanging from it) is named, in the planar and spatial loader."""
    side = ('<link name="a"/><link name="b"/><link name="c"/><link name="d"/>'
            '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="bc" type="fixed"><parent link="b"/><child link="c"/></joint>'
            '<joint name="ca" type="fixed"><parent link="c"/><child link="a"/></joint>'
            '<joint name="cd" type="fixed"><parent link="c"/><child link="d"/></joint></robot>')
    for source in (ROOT / "examples" / "four_link.urdf", URDF):
        urdf = tmp_path / f"loop_{source.name}"
        urdf.write_text(source.read_text().replace("</robot>", side))
        cfg = write(tmp_path, f'[robot]\nurdf = "{urdf}"\n[sim]\nT = 0.1\n[output]\nfigures = false\n')
        assert one_error(capsys, cfg, tmp_path / "out") == (
            f"robot.urdf: {urdf}: links 'a', 'b', 'c', 'd' are not reachable from the base 'bus': the joints of "
            "'a', 'b', 'c' form a closed loop ('a' -> 'b' -> 'c' -> 'a')")


def sweep_cli(capsys, *args):
    from spacerobot.sweep.cli import main as sweep_main

    code = sweep_main([str(a) for a in args])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("text,tail", [
    ("[sim]\nT = 0.1\n[sweep.grid]\n",
     "without an axis or a [sweep.monte_carlo] table the sweep has nothing to vary"),
    ('[sim]\nT = 0.1\n[sweep.grid]\n[sweep.monte_carlo]\nsamples = 2\nseed = 1\n'
     '[sweep.monte_carlo.vary."controller.epsilon"]\ndist = "uniform"\nlow = 0.4\nhigh = 0.6\n',
     "add one or remove the empty table"),
])
def test_an_empty_sweep_grid_is_refused(tmp_path, capsys, text, tail):
    sweep = write(tmp_path, text, "sweep.toml")
    code, err = sweep_cli(capsys, sweep, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and err.splitlines() == [
        f'error: {sweep}: sweep.grid: names no axis ("SECTION.KEY" = [value, ...]); {tail}']
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("key", ["robot.urdf", "model.urdf"])
def test_a_sweep_over_a_missing_urdf_names_the_axis_and_the_path(tmp_path, capsys, key):
    for name in ("four_link.toml", "four_link.urdf"):
        (tmp_path / name).write_bytes((ROOT / "examples" / name).read_bytes())
    sweep = write(tmp_path, f'[sweep]\nbase = "four_link.toml"\ncase = "adc_on"\n[sim]\nT = 0.1\n'
                            f'[sweep.grid]\n"{key}" = ["four_link.urdf", "parts/missing.urdf"]\n', "sweep.toml")
    code, err = sweep_cli(capsys, sweep, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and err.splitlines() == [
        f'error: {sweep}: sweep.grid."{key}" = "parts/missing.urdf": {tmp_path / "parts" / "missing.urdf"}: no such '
        "file (URDF paths are relative to the sweep file)"]
    assert not (tmp_path / "out").exists()


def test_resume_reruns_a_chunk_whose_record_lacks_metrics(tmp_path, capsys):
    import json

    sweep = write(tmp_path, '[sim]\nT = 0.3\n[sweep]\nchunk_cases = 2\n[sweep.grid]\n'
                            '"controller.epsilon" = [0.3, 0.4, 0.5, 0.6]\n', "sweep.toml")
    assert sweep_cli(capsys, sweep, "--out", tmp_path / "whole", "--quiet") == (0, "")
    assert sweep_cli(capsys, sweep, "--out", tmp_path / "cut", "--quiet") == (0, "")
    chunk = sorted((tmp_path / "cut" / "chunks").glob("*.jsonl"))[1]
    lines = chunk.read_text().splitlines()
    rec = json.loads(lines[1])
    for key in ("rms_error_rad", "iae_rad_s", "peak_abs_u"):
        del rec["summary"][key]
    lines[1] = json.dumps(rec)
    assert json.loads(lines[-1]) == {"chunk_end": 2}
    chunk.write_text("\n".join(lines) + "\n")
    code, err = sweep_cli(capsys, sweep, "--out", tmp_path / "cut", "--resume", "--quiet")
    assert code == 0 and err.splitlines() == [
        f"warning: --resume: {chunk} is damaged (the summary of case {rec['id']} lacks iae_rad_s, peak_abs_u, "
        "rms_error_rad); its cases are run again"]
    assert (tmp_path / "cut" / "results.csv").read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()


def test_ctrl_c_on_a_local_dask_sweep_leaves_only_spacerobot_s_line(tmp_path):
    """Ctrl-C reaches the terminal's whole process group: the LocalCluster's workers print nothing of it."""
    import os
    import re
    import signal
    import subprocess
    import sys
    import time

    pytest.importorskip("distributed")
    values = ", ".join(f"{0.1 * k:.1f}" for k in range(1, 31))
    sweep = write(tmp_path, f'[sim]\nT = 2.0\n[sweep]\nchunk_cases = 1\n[sweep.grid]\n"controller.epsilon" = [{values}]\n',
                  "sweep.toml")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "spacerobot", "sweep", str(sweep), "--out", str(out), "--scheduler",
                          "local", "--quiet"], stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 25
        while not (out.joinpath("chunks").is_dir() and any(out.joinpath("chunks").glob("*.jsonl"))):
            assert time.monotonic() < deadline and p.poll() is None, "no chunk was written"
            time.sleep(0.05)
        os.killpg(p.pid, signal.SIGINT)  # as the terminal's Ctrl-C: the sweep and its worker processes
        err = p.communicate(timeout=25)[1]
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130
    lines = err.splitlines()
    assert len(lines) == 1 and re.fullmatch(
        rf"error: interrupted; \d+ of 30 cases are in {re.escape(str(out))}; --resume continues", lines[0]), err


def test_a_config_name_that_is_not_utf8_runs_or_fails_in_one_line(tmp_path):
    """``caf\\xe9.toml`` (Latin-1 bytes on Linux): run and sweep work, messages write the byte as ``\\xe9``."""
    import os
    import subprocess
    import sys

    folder = os.fsencode(tmp_path)
    good, bad, sweep = (os.path.join(folder, name) for name in (b"caf\xe9.toml", b"bad\xe9.toml", b"sw\xe9.toml"))
    with open(good, "wb") as f:
        f.write(b"[sim]\nT = 0.2\n[output]\nfigures = false\n")
    with open(bad, "wb") as f:
        f.write(b"[sim]\nT = -1.0\n")
    with open(sweep, "wb") as f:
        f.write(b'[sim]\nT = 0.2\n[output]\nfigures = false\n[sweep.grid]\n"controller.epsilon" = [0.4, 0.5]\n')
    env = {**os.environ, "PYTHONPATH": str(ROOT)}

    def cli(*args):
        r = subprocess.run([sys.executable, "-m", "spacerobot", *args], capture_output=True, cwd=folder, env=env)
        return r.returncode, r.stderr.decode("utf-8")

    assert cli(b"run", b"caf\xe9.toml", b"--out", b"o\xe9", b"--quiet") == (0, "")
    resolved = (tmp_path / os.fsdecode(b"o\xe9") / "config.resolved.toml").read_text(encoding="utf-8")
    assert 'config_file = "caf\\\\xe9.toml"' in resolved
    assert cli(b"run", b"bad\xe9.toml", b"--out", b"o2") == (2, "error: bad\\xe9.toml: sim.T: must satisfy 0.0 < T, "
                                                                 "got -1.0\n")
    assert cli(b"run", b"nope\xe9.toml", b"--out", b"o2") == (2, "error: nope\\xe9.toml: no such file\n")
    assert cli(b"sweep", b"sw\xe9.toml", b"--out", b"s\xe9", b"--quiet") == (0, "")
    assert (tmp_path / os.fsdecode(b"s\xe9") / "results.csv").is_file()
    assert not (tmp_path / "o2").exists()


def test_a_grasp_point_inside_the_base_is_refused(tmp_path, capsys):
    """The base body is the sphere about its CoM out to joint 1 (l0 = 0.5 m here); the grasp path enters it."""
    text = (ROOT / "examples" / "capture.toml").read_text()
    assert text.count("center = [1.34, 0.49]") == 1 and text.count("velocity = [-0.02, 0.01]") == 1
    text = text.replace("center = [1.34, 0.49]", "center = [0.55, 0.2]").replace(
        "velocity = [-0.02, 0.01]", "velocity = [-0.02, -0.01]").replace("animation = true", "animation = false")
    cfg = write(tmp_path, text.replace("[output]", "[output]\nfigures = false", 1))
    assert one_error(capsys, cfg, tmp_path / "out") == (
        "target: the grasp point passes inside the base at t = 0 s, 0.4472 m from the base CoM, within the base's "
        "radius 0.5 m (the distance from its CoM to joint 1; theory.md §5)")
