"""Sweep ids, seeds, resume and reports: the pieces between the cases."""
import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spacerobot import sweep as sweepmod
from spacerobot.study.config import parse
from spacerobot.study.run import main as run_main
from spacerobot.study.schema import ConfigError
from spacerobot.sweep.spec import load_sweep
from spacerobot.sweep.cli import main

ROOT = Path(__file__).resolve().parents[1]
NOMINAL_MASSES = (1430.0, 35.0, 22.5, 21.9)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def mc(seed: int, samples: int, extra: str = "") -> str:
    return (f"[sim]\nT = 2.0\n{extra}[sweep.monte_carlo]\nsamples = {samples}\nseed = {seed}\n"
            '[sweep.monte_carlo.vary."controller.epsilon"]\ndist = "uniform"\nlow = 0.0\nhigh = 1.0\n'
            '[sweep.monte_carlo.vary."controller.beta"]\ndist = "normal"\nmean = 5.0\nstd = 1.0\n')


def draws(sweep_file: Path) -> np.ndarray:
    """(samples, 2): the epsilon_1 and beta_1 drawn for each sample."""
    return np.array([[sc.inputs["controller.epsilon"][0], sc.inputs["controller.beta"][0]]
                     for sc in load_sweep(sweep_file).cases])


# ------------------------------------------------------------------ seeds and ids
def test_each_sample_has_its_own_stream(tmp_path):
    """Sample s draws from the stream (seed, s): independent of the other samples (distinct, uncorrelated,
    U(0, 1) mean and variance), of how many samples there are, and not shared with (seed + 1, s - 1)."""
    d = draws(write(tmp_path / "a.toml", mc(7, 400)))
    assert np.unique(d[:, 0]).size == 400
    eps, beta = d[:, 0], d[:, 1]
    assert abs(eps.mean() - 0.5) < 0.05 and abs(eps.var() - 1 / 12) < 0.015
    assert abs(beta.mean() - 5.0) < 0.2 and abs(beta.std() - 1.0) < 0.15
    for x in (eps, beta):  # lag-1 correlation between consecutive samples
        assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 0.15
    assert abs(np.corrcoef(eps, beta)[0, 1]) < 0.15  # the keys of one sample are not tied either
    np.testing.assert_array_equal(draws(write(tmp_path / "b.toml", mc(7, 5))), d[:5])
    shifted = draws(write(tmp_path / "c.toml", mc(8, 5)))
    assert not np.isin(shifted[:, 0], d[:, 0]).any()  # (8, s) is no (7, s') stream


def test_the_seed_is_part_of_the_case_id(tmp_path):
    """Same inputs, other seed: other id (the seed is in the id, not only in the draws)."""
    case = parse({}).cases[0]
    assert sweepmod.case_id(case, seed=1, sample=0) != sweepmod.case_id(case, seed=2, sample=0)
    assert sweepmod.case_id(case, seed=1, sample=0) == sweepmod.case_id(case, seed=1, sample=0)
    a = [sc.id for sc in load_sweep(write(tmp_path / "a.toml", mc(3, 4))).cases]
    b = [sc.id for sc in load_sweep(write(tmp_path / "b.toml", mc(3, 4))).cases]
    c = [sc.id for sc in load_sweep(write(tmp_path / "c.toml", mc(4, 4))).cases]
    assert a == b and not set(a) & set(c)


def test_resume_refuses_the_ids_of_another_sweep(tmp_path):
    """Same base, other axis values: --resume into the first sweep's directory is refused (exit 2, one
    line, nothing touched) instead of mixing its rows with these."""
    grid = "[sim]\nT = 1.0\n[sweep.grid]\n\"controller.epsilon\" = [{}]\n"
    first = write(tmp_path / "a.toml", grid.format("0.5, 1.0"))
    out = tmp_path / "out"
    assert main([str(first), "--out", str(out), "--quiet"]) == 0
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    other = write(tmp_path / "b.toml", grid.format("2.0, 3.0"))
    proc = subprocess.run([sys.executable, "-m", "spacerobot.sweep", str(other), "--out", str(out), "--resume"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "not in this sweep" in proc.stderr
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


CONTROLLER = """import numpy as np
class PD:
    def __init__(self, kp=400.0, kd=40.0):
        self.kp, self.kd = kp, kd
    def initial_state(self):
        return np.zeros(3)
    def __call__(self, t, q, qd, ref, z, h):
        e, ed = q[3:] - ref.q_md, qd[3:] - ref.qd_md
        return -self.kp * e - self.kd * ed{tail}, z
"""
USER_SWEEP = ('[sim]\nT = 1.0\n[controller]\ntype = "python"\nclass = "mine.py:PD"\n'
              '[sweep.grid]\n"controller.options" = [{kp = 100.0}, {kp = 400.0}]\n')


def test_a_python_controller_enters_the_id_by_content_and_options_not_path(tmp_path):
    """Editing the controller file changes every id (so --resume reruns instead of keeping stale rows);
    moving the folder keeps them; the options are in the id."""
    a = tmp_path / "a"
    write(a / "mine.py", CONTROLLER.format(tail=""))
    ids = [sc.id for sc in load_sweep(write(a / "sweep.toml", USER_SWEEP)).cases]
    assert len(set(ids)) == 2  # the options differ
    shutil.copytree(a, tmp_path / "elsewhere")
    assert [sc.id for sc in load_sweep(tmp_path / "elsewhere" / "sweep.toml").cases] == ids
    write(a / "mine.py", CONTROLLER.format(tail=" + 1.0"))
    edited = [sc.id for sc in load_sweep(a / "sweep.toml").cases]
    assert not set(edited) & set(ids)
    # and --resume over the old rows refuses to keep them (the base, controller included, changed)
    write(a / "mine.py", CONTROLLER.format(tail=""))
    out = tmp_path / "out"
    assert main([str(a / "sweep.toml"), "--out", str(out), "--quiet"]) == 0
    write(a / "mine.py", CONTROLLER.format(tail=" + 1.0"))
    proc = subprocess.run([sys.executable, "-m", "spacerobot.sweep", str(a / "sweep.toml"), "--out", str(out),
                           "--resume"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "--resume: the base case changed" in proc.stderr


# --------------------------------------------------------- plant_only and the base's model
def test_plant_only_keeps_the_base_model_error(tmp_path):
    """A base whose [model] deliberately differs from the plant: plant_only perturbs the plant
    and leaves the model as the base set it (not the plant's nominal values); keys the base's model
    leaves to the plant are pinned to the plant's nominal values."""
    model_masses = [1300.0, 30.0, 20.0, 20.0]
    base = (f"[sim]\nT = 2.0\n[model]\nmasses = {model_masses}\n"
            "[sweep.monte_carlo]\nsamples = 4\nseed = 2\n"
            '[sweep.monte_carlo.vary."robot.masses"]\ndist = "uniform"\nlow = -0.1\nhigh = 0.1\nrelative = true\n'
            "plant_only = true\n"
            '[sweep.monte_carlo.vary."robot.inertias"]\ndist = "uniform"\nlow = -0.1\nhigh = 0.1\nrelative = true\n'
            "plant_only = true\n")
    nominal_inertias = parse({}).cases[0].robot.inertias
    for sc in load_sweep(write(tmp_path / "s.toml", base)).cases:
        assert sc.case.robot.masses == tuple(sc.inputs["robot.masses"]) != NOMINAL_MASSES
        assert sc.case.model.masses == tuple(model_masses)
        assert sc.case.model.inertias == nominal_inertias != sc.case.robot.inertias


def test_plant_only_keeps_the_base_model_error_on_the_full_path(tmp_path):
    """The same rule for a drawn key the fast samples do not cover (robot.lengths goes through
    config.parse for every sample): the model keeps the base's deliberate lengths error, not the
    plant's nominal lengths, while the plant's lengths are drawn."""
    model_lengths = [0.5, 0.4, 0.8, 0.6]
    base = (f"[sim]\nT = 2.0\n[model]\nlengths = {model_lengths}\n"
            "[sweep.monte_carlo]\nsamples = 3\nseed = 2\n"
            '[sweep.monte_carlo.vary."robot.lengths"]\ndist = "uniform"\nlow = -0.05\nhigh = 0.05\n'
            "relative = true\nplant_only = true\n")
    nominal_lengths = parse({}).cases[0].robot.lengths
    cases = load_sweep(write(tmp_path / "s.toml", base)).cases
    assert len(cases) == 3
    for sc in cases:
        assert sc.case.robot.lengths == tuple(sc.inputs["robot.lengths"]) != nominal_lengths
        assert sc.case.model.lengths == tuple(model_lengths)


def test_a_model_urdf_is_a_sweep_key(tmp_path, monkeypatch):
    """Sweeping model.urdf: each value gives the model's chain, paths relative to the sweep file (as for
    robot.urdf); the plant keeps the base's URDF, and the resolved sweep gives the same cases."""
    text = (ROOT / "examples" / "four_link.urdf").read_text()
    sub = tmp_path / "study"
    write(sub / "a.urdf", text)
    write(sub / "b.urdf", text.replace('<mass value="30"/>', '<mass value="33"/>'))
    base = (ROOT / "examples" / "four_link.toml").read_text().replace('"four_link.urdf"', '"a.urdf"')
    write(sub / "base.toml", base.replace("T = 60.0", "T = 1.0"))
    sw = write(sub / "s.toml", '[sweep]\nbase = "base.toml"\ncase = "adc_on"\n[sweep.grid]\n'
               '"model.urdf" = ["a.urdf", "b.urdf"]\n')
    monkeypatch.chdir(tmp_path)  # not the sweep file's folder
    s = load_sweep(sw)
    a, b = (c.case for c in s.cases)
    assert a.robot.masses == b.robot.masses == a.model.masses and a.model_matches_plant
    assert b.model.masses[1] == 33.0 != b.robot.masses[1] and not b.model_matches_plant
    assert sub / "b.urdf" in s.files
    out = tmp_path / "out"
    assert main([str(sw), "--out", str(out), "--quiet"]) == 0
    with open(out / "results.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [Path(r["model.urdf"]).name for r in table] == ["a.urdf", "b.urdf"]
    assert [sc.id for sc in load_sweep(out / "sweep.resolved.toml").cases] == [sc.id for sc in s.cases]


def test_controller_model_is_not_a_sweep_key(tmp_path):
    """The model's keys are model.KEY only: controller.model.KEY is an unknown key, and so is an inline
    [controller.model] table over a base, each in one line."""
    sw = write(tmp_path / "s.toml", '[sim]\nT = 1.0\n[sweep.grid]\n'
               '"controller.model.masses" = [[1430, 35, 22.5, 20]]\n')
    with pytest.raises(ConfigError) as exc:
        load_sweep(sw)
    assert str(exc.value) == (f"{sw}: sweep.grid.\"controller.model.masses\": unknown key 'controller.model.masses'; "
                              "keys are SECTION.KEY as in docs/config.md")
    sw = write(tmp_path / "s.toml", f'[sweep]\nbase = "{ROOT / "examples" / "paper.toml"}"\ncase = "adc_on"\n'
               '[sweep.grid]\n"controller.epsilon" = [0.5]\n[controller.model]\nmasses = [1430, 35, 22.5, 20]\n')
    with pytest.raises(ConfigError) as exc:
        load_sweep(sw)
    assert str(exc.value) == f"{sw}: controller.model: unknown key"


# ------------------------------------------------------------------ settle_after
SETTLE = "[sim]\nT = 6.0\n[metrics]\nsettle_after = 3.0\n"


def test_sweep_tracking_fraction_uses_metrics_settle_after(tmp_path):
    """T = 6 s, settle_after = 3 s: the error after 3 s is ~1e-5 rad, so every case is within 1e-3 rad
    tracking (the report used the 20 s window, empty here, and said 0 of N), and the report names the
    window."""
    sw = write(tmp_path / "s.toml", SETTLE + '[sweep.grid]\n"controller.epsilon" = [0.5, 1.0]\n')
    out = tmp_path / "out"
    assert main([str(sw), "--out", str(out), "--quiet"]) == 0
    rep = json.loads((out / "sweep.json").read_text())["report"]
    assert rep["tracking"]["within"] == 2 and rep["both"]["within"] == 2
    assert rep["settle_after_s"] == 3.0
    summaries = sweepmod.read_chunks(out)
    assert len(summaries) == 2
    for s in summaries.values():
        assert s["settle_after_s"] == 3.0 and max(s["max_abs_joint_error_after_settle"]) < 1e-3


def test_sweep_tracking_threshold_is_tested_after_settle(tmp_path):
    """The same sweep with a threshold below the measured error after 3 s: 0 within (the test is real)."""
    sw = write(tmp_path / "s.toml", SETTLE + "[sweep.report]\ntracking_rad = 1e-9\n"
               '[sweep.grid]\n"controller.epsilon" = [0.5]\n')
    out = tmp_path / "out"
    assert main([str(sw), "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "sweep.json").read_text())["report"]["tracking"]["within"] == 0


def test_settle_after_reaches_every_report_of_a_run(tmp_path, capsys):
    """Two cases with different metrics.settle_after: summary.json has each case's window, and the
    comparison (comparison.csv and .md) reports each case's own t_s, not the first case's."""
    cfg = write(tmp_path / "c.toml", "[sim]\nT = 4.0\n[output]\nfigures = false\n"
                "[cases.early.metrics]\nsettle_after = 1.0\n[cases.late.metrics]\nsettle_after = 3.0\n")
    out = tmp_path / "out"
    assert run_main([str(cfg), "--out", str(out), "--quiet"]) == 0
    cases = json.loads((out / "summary.json").read_text())["cases"]
    assert cases["early"]["settle_after_s"] == 1.0 and cases["late"]["settle_after_s"] == 3.0
    e_early, e_late = (max(cases[k]["max_abs_joint_error_after_settle"]) for k in ("early", "late"))
    assert e_early > e_late  # the windows really differ
    with open(out / "comparison.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert {r["case"]: float(r["settle_after_s"]) for r in table} == {"early": 1.0, "late": 3.0}
    md = (out / "comparison.md").read_text()
    assert "t_s = each case's metrics.settle_after" in md
    assert "| early | " in md and any(line.startswith("| late |") and "| 3 |" in line for line in md.splitlines())
