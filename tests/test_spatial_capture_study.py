"""A spatial capture case from the config through the CLI: [target] in 3-D, the summary's capture
metrics, the grasp columns, the figures and the GIF; every bad value one line naming its key."""
import csv
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spacerobot.study.config import load, parse
from spacerobot.study.schema import ConfigError
from spacerobot.study.case import build

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def example_tables():
    text = (EXAMPLES / "spatial_capture.toml").read_text()
    data = tomllib.loads(text)
    data["robot"]["urdf"] = str(EXAMPLES / data["robot"]["urdf"])
    data.pop("cases", None)
    return data


def error(data) -> str:
    with pytest.raises(ConfigError) as err:
        parse(data)
    assert "\n" not in str(err.value)
    return str(err.value)


def test_the_example_builds_a_spatial_capture_planner_on_a_reachable_target():
    from spacerobot.plan.capture import SpatialCapturePlanner, SpatialTarget

    cfg = load(EXAMPLES / "spatial_capture.toml")
    robot, _, planner, _ = build(cfg.cases[0])
    assert isinstance(planner, SpatialCapturePlanner) and isinstance(planner.target, SpatialTarget)
    t = cfg.cases[0].target
    assert planner.target.center == t.center and planner.target.spin_rate == t.spin
    np.testing.assert_allclose(np.linalg.norm(planner.target.spin_axis), 1.0)


def test_spatial_capture_errors_name_their_key():
    data = example_tables()
    assert error({**data, "target": {**data["target"], "center": [1.0, 2.0]}}).startswith(
        "target.center: the robot has 7 joints (from robot.masses), so target.center needs 3 values, got 2")
    t = {k: v for k, v in data["target"].items() if k != "grasp_offset"}
    assert error({**data, "target": t}) == (
        "target.grasp_offset: a spatial robot's target needs 3 values (x, y, z), got [-0.15, 0.0]; set it")
    assert error({**data, "planner": {**data["planner"], "attitude_row": "paper"}}).startswith(
        "planner.attitude_row: a spatial robot's capture planner holds the exact attitude rows G_w")
    far = {**data["target"], "center": [30.0, 0.0, 0.0]}
    assert error({**data, "target": far}).startswith("target: the grasp path leaves the arm's reach at t = ")
    assert error({**data, "target": {**data["target"], "spin_axis": [0.0, 0.0, 0.0]}}).startswith("target.spin_axis")
    assert error({**data, "initial": {**data["initial"], "qd": [0.01] + [0.0] * 12}}).startswith(
        "initial.qd: the capture planner assumes zero momentum")
    # a planar target keeps its z spin axis
    assert error({"planner": {"mode": "capture"}, "target": {"spin_axis": [1.0, 0.0, 0.0]}}).startswith(
        "target.spin_axis: a planar robot's target moves in the plane")


@pytest.fixture(scope="module")
def capture_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spatial_capture")
    text = (EXAMPLES / "spatial_capture.toml").read_text().replace(
        'urdf = "seven_dof_satellite.urdf"', f'urdf = "{EXAMPLES / "seven_dof_satellite.urdf"}"')
    data = tomllib.loads(text)
    Tc = data["target"]["capture_time"]
    cfg = tmp / "capture.toml"
    cfg.write_text(text + "\n[cases.adc_on.output]\nanimation = true\n")
    out = tmp / "out"
    r = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    return cfg, out, r, Tc


def test_spatial_capture_through_the_cli_meets_the_tolerances(capture_run):
    cfg, out, r, Tc = capture_run
    # the ADC-off case beside it stalls in the dead zone and misses (exit 4, its results written)
    assert r.returncode == 4, r.stderr
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: case adc_off missed the capture at t = 10 s")
    cases = json.loads((out / "summary.json").read_text())["cases"]
    s, off = cases["adc_on"], cases["adc_off"]
    assert off["status"] == "missed" and off["capture_position_error_m"] > 10 * off["capture_position_tolerance_m"]
    assert off["base_attitude_max_deviation"] > 10 * s["base_attitude_max_deviation"]
    assert (out / "timeseries_adc_off.csv").stat().st_size > 0
    assert s["status"] == "ok" and s["engine"] == "compiled"
    assert s["capture_within_tolerance"] is True
    assert s["capture_position_error_m"] <= 1e-3 and s["capture_relative_speed_m_s"] <= 0.02
    assert s["base_attitude_max_deviation"] <= 1e-4
    for f in ("capture_workspace_adc_on.png", "capture_distance_adc_on.png", "capture_adc_on.gif", "arm3d_adc_on.png"):
        assert (out / f).stat().st_size > 5_000, f
    # the grasp columns are the target's grasp point, and at T_c the end effector is on it
    with open(out / "timeseries_adc_on.csv") as fh:
        rows = list(csv.reader(fh))
    cols, data = rows[0], np.array(rows[1:], float)
    c = {name: data[:, i] for i, name in enumerate(cols)}
    case = load(cfg).cases[0]
    tgt = case.target.spatial_target()
    np.testing.assert_allclose(np.c_[c["grasp_x"], c["grasp_y"], c["grasp_z"]], tgt.grasp(c["t"])[0], rtol=0, atol=1e-15)
    k = int(np.argmin(np.abs(c["t"] - Tc)))
    ee = np.array([c["ee_x"][k], c["ee_y"][k], c["ee_z"][k]])
    gp = np.array([c["grasp_x"][k], c["grasp_y"][k], c["grasp_z"][k]])
    assert np.linalg.norm(ee - gp) == pytest.approx(s["capture_position_error_m"], rel=1e-9)
    assert np.abs(np.c_[c["px"], c["py"], c["pz"], c["Lx"], c["Ly"], c["Lz"]]).max() < 1e-9  # zero momentum kept
