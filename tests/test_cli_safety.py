"""The run command never loses a user's file and never calls a broken run a success.

Each test states the fault a user hit before the fix; the assertion is what
now happens instead.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from spacerobot.study import case as experiment
from spacerobot.study.config import parse
from spacerobot.sim.engine import simulate_compiled
from spacerobot.study.case import build
from spacerobot.study.output import MARKER
from spacerobot.study.run import main
from spacerobot.sim.reference import simulate

ROOT = Path(__file__).resolve().parents[1]
SHORT = "[sim]\nT = 0.5\n[output]\nfigures = false\n"


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


def tree(path: Path) -> dict:
    """Every file below ``path`` with its bytes (what 'nothing touched' compares)."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.fixture
def project(tmp_path):
    """A user's folder: a config beside a thesis, and a nested results folder."""
    proj = tmp_path / "thesis"
    proj.mkdir()
    (proj / "thesis.tex").write_text("\\chapter{Years of work}\n")
    cfg = proj / "cfg.toml"
    cfg.write_text(SHORT)
    return proj, cfg


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a case is simulated: refusals must come before any run."""
    def boom(*a, **k):
        raise AssertionError("simulated before checking the output directory")

    monkeypatch.setattr(experiment, "run_case", boom)


@pytest.mark.parametrize("where", ["config folder", "parent of config folder", "foreign folder"])
def test_refuses_a_directory_it_did_not_write(tmp_path, capsys, project, no_simulation, where):
    proj, cfg = project
    out = {"config folder": proj, "parent of config folder": tmp_path, "foreign folder": proj}[where]
    if where == "foreign folder":
        cfg = tmp_path / "elsewhere.toml"
        cfg.write_text(SHORT)
    before = tree(tmp_path)
    code, err = run_cli(capsys, cfg, "--out", out)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"error: output directory {out} ")
    assert ("holds the input file" in err) if where != "foreign folder" else ("not written by spacerobot" in err)
    assert tree(tmp_path) == before
    assert [p.name for p in tmp_path.rglob(".*")] == []  # no temporary sibling either


@pytest.mark.parametrize("which", [".", "~", "/"])
def test_refuses_cwd_home_and_root(tmp_path, capsys, monkeypatch, no_simulation, which):
    cfg = tmp_path / "cfg" / "c.toml"
    cfg.parent.mkdir()
    cfg.write_text(SHORT)
    work = tmp_path / "work"
    work.mkdir()
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(home))
    out = {".": Path("."), "~": Path.home(), "/": Path("/")}[which]
    code, err = run_cli(capsys, cfg, "--out", out)
    assert code == 2
    why = {".": "the working directory", "~": "your home directory", "/": "the root directory"}[which]
    assert err.strip() == f"error: output directory {out} is {why} or a parent of it; name a new directory for the results"
    assert list(work.iterdir()) == [] and list(home.iterdir()) == []


def test_a_previous_output_with_a_user_file_added_is_refused(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT)
    out = tmp_path / "out"
    assert run_cli(capsys, cfg, "--out", out, "--quiet")[0] == 0
    (out / "my_notes.md").write_text("do not lose me")
    before = tree(out)
    code, err = run_cli(capsys, cfg, "--out", out, "--quiet")
    assert code == 2 and "holds 'my_notes.md', which spacerobot did not write" in err
    assert tree(out) == before


def test_a_forged_or_broken_marker_is_not_trusted(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT)
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("not json")
    (out / "data.csv").write_text("1,2,3\n")
    code, err = run_cli(capsys, cfg, "--out", out)
    assert code == 2 and "not written by spacerobot" in err
    assert (out / "data.csv").read_text() == "1,2,3\n"


def test_an_empty_directory_is_used(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT)
    out = tmp_path / "empty"
    out.mkdir()
    assert run_cli(capsys, cfg, "--out", out, "--quiet")[0] == 0
    assert (out / "summary.json").exists() and (out / MARKER).exists()


def test_stale_partial_siblings_of_killed_runs_are_removed(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT)
    out = tmp_path / "out"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".out.spacerobot-partial-{dead.pid}-x1"
    stale.mkdir()
    (stale / "summary.json").write_text("{")
    live = tmp_path / f".out.spacerobot-partial-{os.getppid()}-x2"  # another run still going: keep it
    live.mkdir()
    unrelated = tmp_path / ".out.mine"
    unrelated.mkdir()
    assert run_cli(capsys, cfg, "--out", out, "--quiet")[0] == 0
    assert not stale.exists() and live.exists() and unrelated.exists()


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_interruption_leaves_nothing_behind(tmp_path, sig, code):
    """A long Python-engine run, interrupted once its temporary directory exists."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sim]\nT = 600.0\nengine = 'python'\n[output]\nfigures = false\n")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out), "--quiet"],
        stderr=subprocess.PIPE, text=True, cwd=ROOT,
        # as from a terminal: a background launcher (`cmd &` in a script) starts us with SIGINT ignored,
        # which the child would inherit and then never see the interrupt (Python installs no handler then)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".out.spacerobot-partial-*")):
        assert proc.poll() is None and time.monotonic() < deadline, "the run never started"
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code
    assert err.strip() == "error: interrupted; nothing written"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


# ------------------------------------------------------------ non-finite runs
NAN_GAINS = "[controller]\nalpha = [1e-300, 1e-300, 1e-300]\n"
"""alpha^-1 sig(e)^g1 overflows once e != 0 (step 1): u becomes non-finite."""


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_non_finite_command_is_a_divergence_not_a_success(engine):
    case = parse({"sim": {"T": 1.0, "engine": engine}, "controller": {"alpha": [1e-300] * 3}}).cases[0]
    run = experiment.run_case(case)
    s = run.summary
    assert s["status"] == "diverged"
    dv = s["diverged_values"]
    assert dv["channel"] == "u" and dv["reason"] == "non-finite" and dv["value"] in ("nan", "inf", "-inf")
    assert s["diverged_at_s"] == dv["t_s"] == pytest.approx(0.01)
    assert run.result.t.size == 1  # only the good row is kept
    json.dumps(s, allow_nan=False)


def test_engines_agree_on_where_and_why_a_run_breaks():
    case = parse({"sim": {"T": 1.0}, "controller": {"alpha": [1e-300] * 3}}).cases[0]
    args = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    a, b = simulate_compiled(*args), simulate(*args)
    assert a.diverged_values["channel"] == b.diverged_values["channel"] == "u"
    assert a.diverged_values["index"] == b.diverged_values["index"]
    assert a.diverged_at == b.diverged_at and a.t.size == b.t.size


def test_a_nan_from_a_user_controller_is_caught():
    """Before: NaN u passed the dead zone as zero torque and the run said 'ok'."""
    case = parse({"sim": {"T": 0.2}}).cases[0]
    robot, dz, planner, ctrl = build(case)

    class Broken:
        def initial_state(self):
            return ctrl.initial_state()

        def __call__(self, t, q, qd, ref, z, h):
            u, z_next = ctrl(t, q, qd, ref, z, h)
            return (u * np.nan if t >= 0.05 - 1e-12 else u), z_next

    res = simulate(robot, dz, planner, Broken(), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    assert res.status == "diverged" and res.diverged_values["channel"] == "u"
    assert res.diverged_at == pytest.approx(0.05) and np.all(np.isfinite(res.tau))


def _strict(text):
    def bad(name):
        raise ValueError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=bad)


def test_summary_is_strict_json_and_says_why_a_metric_is_missing(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sim]\nT = 10.0\n[output]\nfigures = false\n[cases.short]\n[cases.broken.controller]\n"
                   "alpha = [1e-300, 1e-300, 1e-300]\n")
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "o", "--quiet")
    assert code == 3 and "case broken diverged at t = 0.01 s" in err
    cases = _strict((tmp_path / "o" / "summary.json").read_text())["cases"]
    short = cases["short"]
    assert short["status"] == "ok" and short["max_abs_joint_error_after_settle"] is None
    assert short["notes"]["max_abs_joint_error_after_settle"] == ("the run ends at 10 s, not after "
                                                                "metrics.settle_after = 20 s")
    assert cases["broken"]["status"] == "diverged"


def test_divergence_at_the_initial_state_writes_a_clean_record(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sim]\nT = 1.0\nrate_limit = 0.1\n[initial]\nqd = [0, 0, 0, 0.5, 0, 0]\n")
    code, err = run_cli(capsys, cfg, "--out", tmp_path / "o", "--quiet")
    assert code == 3
    s = _strict((tmp_path / "o" / "summary.json").read_text())["cases"]["default"]
    assert s["steps"] == 0 and s["diverged_at_s"] == 0.0 and s["diverged_values"]["channel"] == "qd"
    assert s["max_abs_joint_error"] is None and "no step was recorded" in s["notes"]["max_abs_joint_error"]


@pytest.mark.parametrize("module,args", [("spacerobot.run", []), ("spacerobot.run", ["c.toml", "--bogus"]),
                                         ("spacerobot.sweep", ["--out"])])
def test_usage_errors_are_one_line_exit_2(tmp_path, module, args):
    proc = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2 and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and lines[0].endswith(f"(see python -m {module} --help)")
    assert list(tmp_path.iterdir()) == []
