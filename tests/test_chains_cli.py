"""The chain examples and the [robot] urdf key through python -m spacerobot.run."""
import json
import re
import shutil
import tomllib
from pathlib import Path

import pytest

from spacerobot.study.case import timeseries_columns
from spacerobot.study.run import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
DATA = Path(__file__).resolve().parent / "data"
PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("joints", "base_attitude", "tracking_error", "control", "ee_path")


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


def short_copy(tmp_path, stem: str, T: float = 25.0) -> Path:
    """``examples/<stem>.toml`` (and its URDF) copied into tmp_path with ``sim.T`` shortened."""
    text = (EXAMPLES / f"{stem}.toml").read_text()
    text, n = re.subn(r"(?m)^T = 60\.0$", f"T = {T}", text)
    assert n == 1
    for urdf in tomllib.loads(text).get("robot", {}).get("urdf", "").split() or ():
        shutil.copy(EXAMPLES / urdf, tmp_path / urdf)
    path = tmp_path / f"{stem}.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("stem, n, cases", [
    ("two_link", 2, {"adc_on", "adc_off"}),
    ("four_link", 4, {"adc_on", "exact_adc_on"}),
    ("five_link", 5, {"adc_on", "adc_off", "exact_adc_on"}),
])
def test_chain_examples_run_end_to_end(tmp_path, capsys, stem, n, cases):
    """Every case ok, the ADC cases track, momentum audited and conserved, figures and n-column CSVs written.

    Measured over the first 25 s (the 60 s runs give the same numbers: the
    error decays after the start-up transient): max |e| after 20 s is
    2.5e-6 (two_link), 1.2e-5 (four_link), 2.1e-5 (five_link) rad; ADC off
    stalls in the dead zone at 0.4-1.7 rad.  Bounds: 1e-4 rad tracking (the
    paper's acceptance is 1e-3), ADC off at least 100x worse.  Momentum drift
    (RK4 truncation) measured <= 1.3e-7 with the ADC; without it the 5-link arm
    sticks and slips (|u| up to 290 N m breaks the 10-40 N m bands) and drifts
    3.2e-5, so the bound there is 1e-4.
    """
    code, err = run_cli(capsys, short_copy(tmp_path, stem), "--out", tmp_path / "out", "--quiet")
    assert code == 0, err
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["cases"]) == cases
    for name, s in summary["cases"].items():
        assert s["status"] == "ok", name
        assert s["steps"] == 2500
        assert len(s["max_abs_joint_error"]) == len(s["momentum_max_drift"]) + n - 3 == n
        # zero initial momentum, internal torques: what drifts is RK4 truncation
        assert max(s["momentum_max_drift"]) <= (1e-6 if s["max_abs_joint_error"][0] < 0.1 else 1e-4), name
        if name.endswith("adc_on"):
            assert max(s["max_abs_joint_error_after_settle"]) <= 1e-4, name
            assert s["plan_accel_within_limit"], name
        header = (out / f"timeseries_{name}.csv").read_text().split("\n", 1)[0]
        assert header.split(",") == timeseries_columns(n, parts=True)  # the built-in law records its parts
        for fig in FIGURES:
            assert (out / f"{fig}_{name}.png").read_bytes()[:8] == PNG, (fig, name)
    if "adc_off" in cases:
        on, off = (summary["cases"][c]["max_abs_joint_error_after_settle"] for c in ("adc_on", "adc_off"))
        assert min(off) >= 100 * max(on)
    if "exact_adc_on" in cases:  # the exact row keeps the base attitude stiller
        dev = {c: summary["cases"][c]["base_attitude_max_deviation"] for c in ("adc_on", "exact_adc_on")}
        assert dev["exact_adc_on"] * 4 <= dev["adc_on"]  # measured over 25 s: 8x (five_link), 290x (four_link)


CHAIN_TOML = """
[robot]
{robot}
tip_mass = 1.5
tip_inertia = 0.01

[sim]
T = 5.0

[output]
figures = false
"""
# tests/data/three_link_lumped.urdf written out by hand (its header comment; test_urdf.py BY_HAND)
BY_HAND = """lengths = [0.5, 0.75, 1.0, 0.5]
com_offsets = [0.25, 0.75, 0.375]
masses = [64.0, 8.0, 8.0, 4.0]
inertias = [34.25, 0.125, 0.8125, 0.15625]"""


def test_urdf_config_equals_the_same_chain_as_toml_bit_for_bit(tmp_path, capsys):
    """robot.urdf and the hand-written TOML chain give equal summaries and byte-equal CSVs; the resolved URDF run re-runs."""
    shutil.copy(DATA / "three_link_lumped.urdf", tmp_path / "arm.urdf")
    (tmp_path / "a").mkdir()
    urdf_cfg = tmp_path / "a" / "urdf.toml"
    urdf_cfg.write_text(CHAIN_TOML.format(robot='urdf = "../arm.urdf"'))  # relative to the config, not the cwd
    toml_cfg = tmp_path / "toml.toml"
    toml_cfg.write_text(CHAIN_TOML.format(robot=BY_HAND))
    outs = {}
    for name, cfg in (("urdf", urdf_cfg), ("toml", toml_cfg)):
        code, err = run_cli(capsys, cfg, "--out", tmp_path / name, "--quiet")
        assert code == 0, err
        outs[name] = tmp_path / name
    code, err = run_cli(capsys, outs["urdf"] / "config.resolved.toml", "--out", tmp_path / "again", "--quiet")
    assert code == 0, err
    outs["resolved"] = tmp_path / "again"

    def cases(out):
        data = json.loads((out / "summary.json").read_text())["cases"]
        for s in data.values():
            s.pop("sim_wall_s")  # a wall time, not a result
        return data

    assert cases(outs["urdf"])["default"]["status"] == "ok"
    csv = (outs["toml"] / "timeseries_default.csv").read_bytes()
    for name in ("urdf", "resolved"):
        assert cases(outs[name]) == cases(outs["toml"]), name
        assert (outs[name] / "timeseries_default.csv").read_bytes() == csv, name
    resolved = (outs["urdf"] / "config.resolved.toml").read_text()
    assert "urdf =" not in resolved and "inertias = [34.25, 0.125, 0.8125, 0.15625]" in resolved
    prov = json.loads((outs["urdf"] / "summary.json").read_text())["provenance"]
    assert prov["input_files"] == [str(urdf_cfg.parent / "../arm.urdf")] and len(prov["input_sha256"][0]) == 64


@pytest.mark.parametrize("edit, match", [
    (('<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>'), r"robot\.urdf: .*arm\.urdf: joint '\w+': axis \(1 0 0\) is not along z"),
    (('type="revolute"', 'type="prismatic"'), r"robot\.urdf: .*joint '\w+': type 'prismatic' is not supported"),
    (("</robot>", "<bad"), r"robot\.urdf: .*arm\.urdf: cannot read as XML"),
])
def test_bad_urdf_in_config_is_exit_2_naming_the_element(tmp_path, capsys, edit, match):
    text = (DATA / "three_link_lumped.urdf").read_text()
    assert edit[0] in text
    (tmp_path / "arm.urdf").write_text(text.replace(edit[0], edit[1], 1))
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(CHAIN_TOML.format(robot='urdf = "arm.urdf"'))
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "out")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith(f"error: {cfg}: ")
    assert re.search(match, err), err
    assert not (tmp_path / "out").exists()


def test_urdf_with_chain_keys_or_missing_file_is_exit_2(tmp_path, capsys):
    shutil.copy(DATA / "three_link_lumped.urdf", tmp_path / "arm.urdf")
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(CHAIN_TOML.format(robot='urdf = "arm.urdf"') + "\n[cases.heavy.robot]\nmasses = [64.0, 9.0, 8.0, 4.0]\n")
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "out")
    assert code == 2
    assert err == (f"error: {cfg}: cases.heavy.robot.urdf: the URDF gives the chain, so robot.masses cannot also be "
                   "set; remove them or the urdf key\n")
    cfg.write_text(CHAIN_TOML.format(robot='urdf = "nowhere.urdf"'))
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "out")
    assert code == 2 and "robot.urdf: " in err and "nowhere.urdf" in err and err.rstrip().endswith("nowhere.urdf: no such file")
    assert not (tmp_path / "out").exists()


def test_output_dir_may_not_hold_the_urdf(tmp_path, capsys):
    """The URDF is an input like the config: its folder (or a parent) is refused as the output directory."""
    (tmp_path / "robots").mkdir()
    shutil.copy(DATA / "three_link_lumped.urdf", tmp_path / "robots" / "arm.urdf")
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(CHAIN_TOML.format(robot='urdf = "robots/arm.urdf"'))
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "robots")
    assert code == 2 and "holds the input file" in err and "arm.urdf" in err
    assert sorted(p.name for p in (tmp_path / "robots").iterdir()) == ["arm.urdf"]
