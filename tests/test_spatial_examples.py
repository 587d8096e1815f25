"""The spatial examples end to end through the CLI, shortened; numbers checked against physics."""
import csv
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spacerobot.model.spatial_robot import SpatialRobot
from spacerobot.study.config import load
from spacerobot.study.case import robot_of
from spacerobot.study.spatial_output import attitude_angle

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def shortened(tmp_path, name: str, T: float, **sections) -> Path:
    """A copy of examples/NAME.toml with sim.T = T (and other top-level keys replaced), the URDF path absolute."""
    text = (EXAMPLES / name).read_text().replace('urdf = "seven_dof_satellite.urdf"',
                                                  f'urdf = "{EXAMPLES / "seven_dof_satellite.urdf"}"')
    data = tomllib.loads(text)
    assert "sim" in data
    out = tmp_path / name
    extra = "".join(f"\n[{sec}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in table.items())
                    for sec, table in sections.items())
    out.write_text(text.replace("T = 66.0", f"T = {T}") + extra)
    return out


def run(cfg: Path, out: Path):
    return subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, cwd=ROOT)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.reader(f))
    data = np.array(rows[1:], float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


@pytest.fixture(scope="module")
def rns(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spatial_rns")
    cfg = shortened(tmp, "spatial_rns.toml", 4.0)
    out = tmp / "out"
    r = run(cfg, out)
    return cfg, out, r


def test_spatial_rns_runs_and_writes_everything(rns):
    cfg, out, r = rns
    assert r.returncode == 0, r.stderr
    names = {p.name for p in out.iterdir()}
    for case in ("adc_on", "adc_off"):
        for f in (f"timeseries_{case}.csv", f"arm3d_{case}.png", f"base_attitude_{case}.png", f"joints_{case}.png",
                  f"tracking_error_{case}.png", f"control_{case}.png"):
            assert f in names, f
    assert {"summary.json", "comparison.md", "comparison.csv", "config.resolved.toml"} <= names


def test_spatial_rns_numbers_against_physics(rns):
    cfg, out, r = rns
    summary = json.loads((out / "summary.json").read_text())["cases"]
    case = load(cfg).cases[0]
    robot = robot_of(case.robot)
    assert isinstance(robot, SpatialRobot) and robot.n_joints == 7
    ts = read_csv(out / "timeseries_adc_on.csv")
    n = 7
    q = np.column_stack([ts[k] for k in ("x0", "y0", "z0", "qx", "qy", "qz", "qw")] + [ts[f"th{i}"] for i in range(1, n + 1)])
    v = np.column_stack([ts[k] for k in ("vb_x", "vb_y", "vb_z", "wb_x", "wb_y", "wb_z")] + [ts[f"dth{i}"] for i in range(1, n + 1)])
    M = np.column_stack([ts[k] for k in ("px", "py", "pz", "Lx", "Ly", "Lz")])
    for k in (0, 150, len(ts["t"]) - 1):  # the momentum columns are SpatialRobot.momentum of the recorded state
        np.testing.assert_allclose(M[k], robot.momentum(q[k], v[k]), rtol=0, atol=1e-13)
    # started on the plan (initial.on_plan): zero momentum, the joints at the plan's rates, zero error
    assert np.abs(M[0]).max() < 1e-12
    # (the compiled planner's qd_md(0) equals the Python planner's, which on_plan uses, to rounding)
    np.testing.assert_allclose(v[0, 6:], [ts[f"dth{i}_d"][0] for i in range(1, n + 1)], rtol=1e-12, atol=1e-18)
    s = summary["adc_on"]
    assert s["status"] == "ok" and s["steps"] == 400
    # the base attitude: the summary's maximum is the att_angle column's, and the planner holds it (to <= 1e-5 rad)
    assert s["base_attitude_max_deviation"] == pytest.approx(ts["att_angle"].max(), rel=1e-12)
    np.testing.assert_allclose(ts["att_angle"], attitude_angle(q[:, 3:7]), rtol=1e-12, atol=1e-18)
    assert s["base_attitude_max_deviation"] <= 1e-5
    # momentum conserved by the plant (to <= 1e-7 relative to the arm's momentum)
    assert all(x is not None and x <= 1e-7 for x in s["momentum_max_drift_relative"]), s["momentum_max_drift_relative"]
    # the work of the held torques is the kinetic energy gained
    assert s["energy_balance_max_residual_J"] <= 1e-6 * max(ts["T"].max(), 1e-9) + 1e-12
    # ADC off: the dead zone is left uncompensated, so tracking is far worse than with ADC on
    off = summary["adc_off"]
    assert max(off["max_abs_joint_error"]) > 10 * max(s["max_abs_joint_error"])


def test_the_resolved_spatial_config_reruns_bit_for_bit(rns, tmp_path):
    cfg, out, r = rns
    resolved = out / "config.resolved.toml"
    again = tmp_path / "again"
    r2 = run(resolved, again)
    assert r2.returncode == 0, r2.stderr
    assert (again / "timeseries_adc_on.csv").read_bytes() == (out / "timeseries_adc_on.csv").read_bytes()


def test_spatial_monte_carlo_shortened_through_the_sweep_cli(tmp_path):
    base = shortened(tmp_path, "spatial_rns.toml", 1.0)
    text = (EXAMPLES / "spatial_monte_carlo.toml").read_text()
    assert 'base = "spatial_rns.toml"' in text and "samples = 500" in text
    sweep = tmp_path / "mc.toml"
    sweep.write_text(text.replace("samples = 500", "samples = 3").replace('base = "spatial_rns.toml"', f'base = "{base}"'))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "spacerobot.sweep", str(sweep), "--out", str(out)], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    import re

    comments = "\n".join(line for line in text.splitlines() if line.startswith("#"))
    promised = set(re.findall(r"(?<![\w/.])\w+\.(?:md|json|csv|png)\b", comments))  # not docs/... pages
    assert promised and promised <= {p.name for p in out.iterdir()}, "the example's comments promise a file not written"
    report = json.loads((out / "sweep.json").read_text())
    found = []

    def walk(node):  # the report's fractions with their Wilson intervals, wherever sweep.json nests them
        if isinstance(node, dict):
            if "ci95_wilson" in node:
                found.append(node)
            for v in node.values():
                walk(v)
    walk(report)
    assert found, report
    for w in found:  # 3 cases: each fraction k/3 inside its own interval
        lo, hi = w["ci95_wilson"]
        assert w["fraction"] in (0.0, 1 / 3, 2 / 3, 1.0) and lo <= w["fraction"] <= hi
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 and all(row["status"] == "ok" for row in rows)
    # each case's plant differs from the nominal model (plant_only), element by element
    from spacerobot.sweep.spec import load_sweep

    cases = load_sweep(sweep).cases
    nominal = load(base).cases[0].robot
    for sc in cases:
        assert sc.case.model.as_array().tobytes() == nominal.as_array().tobytes()
        plant, nom = np.array(sc.case.robot.inertias), np.array(nominal.inertias)
        rel = plant[nom != 0] / nom[nom != 0] - 1
        assert np.all(np.abs(rel) <= 0.1 + 1e-12) and len(set(np.round(rel, 12))) == rel.size  # each its own draw
        assert np.all(plant[nom == 0] == 0)
        # the slender upper arm (link 3) and forearm (link 5) within +-1 %: their tensors stay rigid bodies'
        for link in (3, 5):
            part, ref = plant[6 * link:6 * link + 6], nom[6 * link:6 * link + 6]
            assert np.all(np.abs(part[ref != 0] / ref[ref != 0] - 1) <= 0.01 + 1e-12)


def test_every_figure_the_readme_and_the_docs_show_exists():
    import re

    pages = [ROOT / "README.md", *(ROOT / "docs").rglob("*.md")]
    images = [(page, p) for page in pages if "_build" not in page.parts and "_generated" not in page.parts
              for p in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text())]
    assert any("spatial" in p for _, p in images)
    missing = [f"{page.relative_to(ROOT)}: {p}" for page, p in images if not (page.parent / p).is_file()]
    assert not missing, f"figures shown that are not in the repository: {missing}"
