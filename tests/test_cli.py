"""python -m spacerobot.run: outputs, bad input and faults."""
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spacerobot.study.case import timeseries_columns
from spacerobot.study.run import main

ROOT = Path(__file__).resolve().parents[1]
SHORT = """
[sim]
T = 2.0
[output]
figures = false
"""


def write(tmp_path, text, name="cfg.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    return code, err


def test_paper_case_outputs(tmp_path):
    """The README's first command, as a subprocess: files, columns, figures, summary keys."""
    out = tmp_path / "paper"
    proc = subprocess.run(
        [sys.executable, "-m", "spacerobot.run", str(ROOT / "examples" / "paper.toml"), "--out", str(out), "--quiet"],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["cases"]) == {"adc_on", "adc_off", "exact_adc_on"}
    required = {
        "max_abs_joint_error", "max_abs_joint_error_after_settle", "base_attitude_max_deviation", "momentum_max_drift",
        "plan_final_joints", "plan_max_joint_accel_deg_s2", "ee_speed_min_max_mm_s", "peak_abs_u",
        "final_delta_hat", "steps", "sim_wall_s", "status",
    }
    for case, s in summary["cases"].items():
        assert required <= set(s), case
        assert s["status"] == "ok" and s["steps"] == 6600
        header = (out / f"timeseries_{case}.csv").read_text().splitlines()[0]
        assert header.split(",") == timeseries_columns(3, parts=True)
        data = np.loadtxt(out / f"timeseries_{case}.csv", delimiter=",", skiprows=1)
        assert data.shape == (6601, len(timeseries_columns(3, parts=True)))
        for fig in ("joints", "base_attitude", "tracking_error", "control", "ee_path"):
            png = out / f"{fig}_{case}.png"
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    resolved = tomllib.loads((out / "config.resolved.toml").read_text())
    assert resolved["provenance"]["kernels_sha256"]
    assert resolved["cases"]["adc_off"]["controller"]["adc"] is False
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp dirs left behind


def test_resolved_config_reproduces_the_run(tmp_path, capsys):
    cfg = write(tmp_path, SHORT + "\n[cases.a]\n[cases.b.controller]\nadc = false\n")
    assert run_cli(capsys, cfg, "--out", tmp_path / "r1", "--quiet")[0] == 0
    assert run_cli(capsys, tmp_path / "r1" / "config.resolved.toml", "--out", tmp_path / "r2", "--quiet")[0] == 0
    s1 = json.loads((tmp_path / "r1" / "summary.json").read_text())["cases"]
    s2 = json.loads((tmp_path / "r2" / "summary.json").read_text())["cases"]
    for case in s1:
        for key in ("max_abs_joint_error", "final_delta_hat", "peak_abs_u", "momentum_max_drift"):
            assert s1[case][key] == s2[case][key]
    assert (tmp_path / "r1" / "timeseries_a.csv").read_bytes() == (tmp_path / "r2" / "timeseries_a.csv").read_bytes()


def test_rerun_replaces_a_previous_output_atomically(tmp_path, capsys):
    cfg = write(tmp_path, SHORT + "\n[cases.a]\n[cases.b]\n")
    out = tmp_path / "out"
    assert run_cli(capsys, cfg, "--out", out, "--quiet")[0] == 0
    assert (out / "timeseries_b.csv").exists() and (out / ".spacerobot-output").exists()
    cfg.write_text(SHORT + "\n[cases.a]\n")
    assert run_cli(capsys, cfg, "--out", out, "--quiet")[0] == 0
    assert not (out / "timeseries_b.csv").exists() and (out / "timeseries_a.csv").exists()
    marker = json.loads((out / ".spacerobot-output").read_text())
    assert marker["tool"] == "spacerobot" and "summary.json" in marker["files"]
    assert marker["provenance"]["config_sha256"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.toml", "out"]


BAD = [
    ("[robot]\nmases = [1, 2, 3, 4]\n", r"^robot\.mases: unknown key \(did you mean 'masses'\?\)$"),
    ("[planer]\nmode = 'exact'\n", r"^planer: unknown section \(did you mean 'planner'\?\)$"),
    ("[sim]\nh = '0.01'\n", r'^sim\.h: expected a number, got "0\.01"$'),
    ("[controller]\nadc = 1\n", r"^controller\.adc: expected true or false, got 1$"),
    ("[initial]\nq = [0, 0, 0]\n", r"^initial\.q: the robot has 3 links \(the paper robot; robot\.lengths is unset\), so initial\.q needs 6 values, got 3$"),
    ("[robot]\nmasses = [1430, -35, 22.5, 21.9]\n", r"^robot\.masses\[1\]: must be > 0, got -35\.0$"),
    ("[robot]\ninertias = [7090, 0.42, 0, 0.63]\n", r"^robot\.inertias\[2\]: must be > 0, got 0\.0$"),
    ("[robot]\nlengths = [0.5, 0.0, 0.86, 0.64]\n", r"^robot\.lengths\[1\]: must be > 0"),
    ("[robot]\ncom_offsets = [0.1, 0.9, 0.3]\n", r"^robot\.com_offsets: b2 = 0\.9 lies outside the link"),
    ("[sim]\nh = 0.0\n", r"^sim\.h: must satisfy 0\.0 < h, got 0\.0$"),
    ("[sim]\nh = 0.03\nT = 1.0\n", r"^sim\.T: T/h = 1\.0/0\.03 = 33\.3333 is not a whole number of steps$"),
    ("[sim]\nT = 1e9\n", r"^sim\.T: 1000000000\.0 s at h = 0\.01 s is 100000000000 steps, about [0-9.]+ TiB .*"
     r"above sim\.max_memory_gib = 2\.0; shorten T, raise h, or raise sim\.max_memory_gib$"),
    ("[sim]\nT = 1e300\nh = 1e-300\n", r"^sim\.T: T/h = 1e\+300/1e-300 = inf is not a whole number of steps$"),
    ("[deadzone]\nd_plus = [35, 0, 15]\n", r"^deadzone\.d_plus\[1\]: must be > 0, got 0\.0$"),
    ("[deadzone]\nk = [1, -1, 1]\n", r"^deadzone\.k\[1\]: must be > 0"),
    ("[planner]\nmode = 'exakt'\n", r"^planner\.mode: must be one of paper, exact, capture, got \"exakt\" \(did you mean 'exact'\?\)$"),
    ("[controller]\ngamma2 = 2.5\n", r"^controller\.gamma2: must satisfy 1\.0 < gamma2 < 2\.0, got 2\.5$"),
    ("[controller]\nedot_floor = 1e-9\n", r"^controller\.edot_floor: unknown key"),
    ("[cases.x.controller]\nalpah = [1, 1, 1]\n", r"^cases\.x\.controller\.alpah: unknown key \(did you mean 'alpha'\?\)$"),
    # a top-level value is not blamed on a case; a case's own override is
    ("[controller]\nr2 = 3.0\n[cases.x]\n[cases.y]\n", r"^controller\.r2: must satisfy 0\.0 < r2 < 1\.0, got 3\.0$"),
    ("[cases.x]\n[cases.y.controller]\nr2 = 3.0\n", r"^cases\.y\.controller\.r2: must satisfy"),
    ("[cases.y.output]\nfigures = true\n[cases.y.sim]\nT = 0.5\nh = 0.3\n", r"^cases\.y\.sim\.T: T/h"),
    ("[sim]\nh = 0.01\nT = [66]\n", r"^sim\.T: expected a number, got \[66\]$"),
    ("[output]\nfigures = 'yes'\n", r'^output\.figures: expected true or false, got "yes"$'),
    ("[sim]\nh = 0.01\nT = 66\n[robot\nmasses = 1\n", r"invalid TOML: .*line 4"),
    # case names: length and characters, all checked before any case runs
    ("[cases.%s]\n" % ("a" * 65), r"^cases\.\"a{65}\": case names have at most 64 characters, got 65$"),
    ('[cases."bad\\nname"]\n', r'^cases\."bad\\nname": case names may hold only ASCII letters'),
    ('[cases.ok]\n[cases."x\\u001b[31m"]\n', r'^cases\."x\\x1b\[31m": case names may hold only'),
    # echoed keys and values never break the line
    ('[robot]\n"ma\\nsses" = 1\n', r"^robot\.ma\\nsses: unknown key"),
    ('[sim]\nengine = "fast\\nslow"\n', r'^sim\.engine: must be one of python, compiled, got "fast\\nslow"$'),
]


@pytest.mark.parametrize("text,match", BAD, ids=[b[1][:30] for b in BAD])
def test_bad_config_is_one_line_error_and_writes_nothing(tmp_path, capsys, text, match):
    cfg = write(tmp_path, text)
    out = tmp_path / "out"
    code, err = run_cli(capsys, cfg, "--out", out)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {cfg}: "), err
    import re

    assert re.search(match, lines[0][len(f"error: {cfg}: "):]), lines[0]
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.toml"]


def test_missing_file(tmp_path, capsys):
    code, err = run_cli(capsys, tmp_path / "nope.toml", "--out", tmp_path / "o")
    assert code == 2 and err.strip() == f"error: {tmp_path / 'nope.toml'}: no such file"
    assert not (tmp_path / "o").exists()


def test_unwritable_output_directory(tmp_path, capsys):
    cfg = write(tmp_path, SHORT)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, err = run_cli(capsys, cfg, "--out", blocker / "out")
    assert code == 2 and err.startswith("error: cannot write output directory") and len(err.strip().splitlines()) == 1
    code, err = run_cli(capsys, cfg, "--out", blocker)
    assert code == 2 and "exists and is not a directory" in err


def test_divergence_keeps_results_and_exits_nonzero(tmp_path, capsys):
    # the plan alone moves the joints at ~0.03 rad/s: a 0.02 rad/s limit trips at once
    cfg = write(tmp_path, "[sim]\nT = 2.0\nrate_limit = 0.02\n[output]\nfigures = false\n")
    out = tmp_path / "out"
    code, err = run_cli(capsys, cfg, "--out", out, "--quiet")
    assert code == 3
    assert err.startswith("error: case default diverged at t = ") and '"channel": "qd"' in err
    s = json.loads((out / "summary.json").read_text())["cases"]["default"]
    assert s["status"] == "diverged" and s["diverged_at_s"] > 0 and s["steps"] < 200
    dv = s["diverged_values"]
    assert dv["channel"] == "qd" and dv["index"] >= 3 and abs(dv["value"]) > 0.02
    assert dv["t_s"] == s["diverged_at_s"]


def test_no_traceback_from_subprocess_on_bad_input(tmp_path):
    cfg = write(tmp_path, "[sim]\nh = -1\n")
    proc = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"error: {cfg}: sim.h: must satisfy 0.0 < h, got -1.0"


def test_config_reference_is_current():
    from spacerobot.study.config_docs import reference_markdown

    assert (ROOT / "docs" / "config.md").read_text() == reference_markdown(), "run: python -m spacerobot.study.config_docs > docs/config.md"


def test_plan_over_the_accel_limit_warns_but_runs(tmp_path, capsys):
    """Vector-norm check, eq. (15): exceeding (qdd_m)_in is a warning, not an error."""
    cfg = write(tmp_path, SHORT + "[planner]\naccel_limit_deg_s2 = 1e-4\n")
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "out", "--quiet")
    assert code == 0
    assert err.startswith("warning: case default: RNS plan exceeds (qdd_m)_in = 0.0001 deg/s^2")
    s = json.loads((tmp_path / "out" / "summary.json").read_text())["cases"]["default"]
    assert s["plan_accel_within_limit"] is False
