"""python -m spacerobot.sweep: grids, Monte Carlo, ids, resume, bad sweeps, Dask with a killed worker."""
import csv
import hashlib
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from spacerobot import sweep as sweepmod
from spacerobot.study.resolved import case_tables
from spacerobot.study.config import parse
from spacerobot.study.output import MARKER
from spacerobot.sweep.spec import load_sweep
from spacerobot.sweep.cli import main
from spacerobot.sweep.results import wilson_interval

ROOT = Path(__file__).resolve().parents[1]
GRID = """
[sim]
T = 2.0
[sweep.grid]
"deadzone.d_plus" = [[20, 45, 15], [35, 45, 15], [50.0, 45, 15]]
"controller.epsilon" = [0.5, 5]
"""
MC = """
[sim]
T = {T}
[sweep]
chunk_cases = 3
[sweep.monte_carlo]
samples = {samples}
seed = {seed}
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
[sweep.monte_carlo.vary."controller.epsilon"]
dist = "normal"
mean = 50
std = 5
"""


def write(tmp_path, text, name="sweep.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def run(tmp_path, sweep, out="out", *extra):
    code = main([str(sweep), "--out", str(tmp_path / out), "--quiet", *map(str, extra)])
    return code, tmp_path / out


def rows(out):
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def listed_files(out):
    return set(json.loads((out / MARKER).read_text())["files"])


def test_grid_table_ids_figures_and_marker(tmp_path):
    code, out = run(tmp_path, write(tmp_path, GRID))
    assert code == 0
    table = rows(out)
    assert len(table) == 6  # the product of the axes, first axis slowest
    assert [(r["deadzone.d_plus_1"], r["controller.epsilon_1"]) for r in table] == [
        (d, e) for d in ("20.0", "35.0", "50.0") for e in ("0.5", "5.0")
    ]
    assert {r["status"] for r in table} == {"ok"}
    header = list(table[0])
    for col in ("case_id", "grid_point", "max_abs_joint_error_3", "peak_abs_u_1", "base_attitude_max_deviation"):
        assert col in header
    assert "sim_wall_s" not in header
    # ids are the B5 hash of the resolved case, recomputed here from the case itself
    cfg = parse({"sim": {"T": 2.0}, "deadzone": {"d_plus": [35.0, 45.0, 15.0]}, "controller": {"epsilon": 5.0}})
    tables = {s: {k: list(v) if isinstance(v, tuple) else v for k, v in t.items()} for s, t in case_tables(cfg.cases[0]).items()}
    text = json.dumps({"case": tables}, sort_keys=True, separators=(",", ":"))
    assert table[3]["case_id"] == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert len({r["case_id"] for r in table}) == 6
    # each row's metrics are the case run on its own
    from spacerobot.study.case import run_case

    s = run_case(cfg.cases[0]).summary
    assert [float(table[3][f"peak_abs_u_{i}"]) for i in (1, 2, 3)] == s["peak_abs_u"]
    png = (out / "heatmap.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert {p.name for p in out.iterdir()} - {MARKER} <= listed_files(out)
    # the resolved sweep is a sweep file giving the same cases
    code, out2 = run(tmp_path, out / "sweep.resolved.toml", "again")
    assert code == 0 and (out2 / "results.csv").read_text() == (out / "results.csv").read_text()


def test_one_axis_figure_and_diverged_case_is_a_row(tmp_path):
    sw = write(tmp_path, '[sim]\nT = 2.0\n[sweep.grid]\n"sim.rate_limit" = [1000.0, 1e-9, 500.0]\n')
    code, out = run(tmp_path, sw)
    assert code == 3  # some cases diverged; the sweep still finished
    assert [r["status"] for r in rows(out)] == ["ok", "diverged", "ok"]
    assert rows(out)[1]["diverged_at_s"] != ""
    assert (out / "grid_sim.rate_limit.png").is_file()
    assert json.loads((out / "sweep.json").read_text())["diverged"] == 1


def test_monte_carlo_deterministic_and_within_bounds(tmp_path):
    code, out = run(tmp_path, write(tmp_path, MC.format(T=2.0, samples=12, seed=3)), "a")
    assert code == 0
    a = (out / "results.csv").read_text()
    code, out_b = run(tmp_path, tmp_path / "sweep.toml", "b")
    assert code == 0 and (out_b / "results.csv").read_text() == a  # same seed: same rows, bit for bit
    table = rows(out)
    nominal = (1430.0, 35.0, 22.5, 21.9)
    masses = np.array([[float(r[f"robot.masses_{i + 1}"]) for i in range(4)] for r in table])
    ratio = masses / nominal - 1
    assert np.all(np.abs(ratio) <= 0.1) and ratio.std() > 0.03  # U(-10 %, +10 %), really drawn
    assert len({tuple(m) for m in masses}) == 12
    assert [int(r["sample"]) for r in table] == list(range(12))
    for name in ("mc_histograms.png", "mc_ecdf.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    code, out_c = run(tmp_path, write(tmp_path, MC.format(T=2.0, samples=12, seed=4), "s4.toml"), "c")
    assert code == 0 and rows(out_c)[0]["robot.masses_1"] != table[0]["robot.masses_1"]


def test_grid_of_monte_carlo_sets_and_report(tmp_path):
    text = MC.format(T=22.0, samples=4, seed=1) + '[sweep.grid]\n"deadzone.d_plus" = [[35, 45, 15], [50, 45, 15]]\n'
    code, out = run(tmp_path, write(tmp_path, text))
    assert code == 0
    table = rows(out)
    assert len(table) == 8 and [int(r["grid_point"]) for r in table] == [0] * 4 + [1] * 4
    # sample s draws the same values at every grid point
    assert [r["robot.masses_2"] for r in table[:4]] == [r["robot.masses_2"] for r in table[4:]]
    info = json.loads((out / "sweep.json").read_text())
    rep = info["report"]
    tracking = [max(float(r[f"max_abs_joint_error_after_settle_{i}"]) for i in (1, 2, 3)) for r in table]
    attitude = [float(r["base_attitude_max_deviation"]) for r in table]
    both = sum(t <= 1e-3 and a <= 1e-3 for t, a in zip(tracking, attitude))
    assert rep["both"]["within"] == both and rep["cases"] == 8
    assert rep["both"]["ci95_wilson"] == list(wilson_interval(both, 8))
    assert [g["cases"] for g in rep["by_grid_point"]] == [4, 4]


def test_wilson_interval_known_values():
    # Wilson score interval, 95 %: k = 5 of n = 10 -> (0.2366, 0.7634); k = 0 of 10 -> (0, 0.2775)
    lo, hi = wilson_interval(5, 10)
    assert abs(lo - 0.23659) < 1e-4 and abs(hi - 0.76341) < 1e-4
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and abs(hi - 0.27753) < 1e-4
    assert wilson_interval(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize("n", [1, 7, 100, 1000, 10_000])
def test_wilson_interval_is_the_closed_form(n):
    """SciPy's interval equals docs/theory.md's closed form to rounding, at every k."""
    z = 1.959963984540054
    for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
        p = k / n
        mid = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        lo, hi = wilson_interval(k, n)
        assert abs(lo - max(0.0, mid - half)) < 1e-15 and abs(hi - min(1.0, mid + half)) < 1e-15, (k, n)
        assert 0.0 <= lo <= p <= hi <= 1.0


def test_ids_change_with_any_key_but_not_int_vs_float():
    def cid(d):
        return sweepmod.case_id(parse(d).cases[0])

    base = cid({"deadzone": {"d_plus": [35, 45, 15]}})
    assert base == cid({"deadzone": {"d_plus": [35.0, 45.0, 15.0]}}) == cid({})
    assert cid({"sim": {"rate_limit": 999.0}}) != base
    assert sweepmod.case_id(parse({}).cases[0], seed=1, sample=0) != sweepmod.case_id(parse({}).cases[0], seed=1, sample=1)


def test_keep_timeseries_for_listed_ids(tmp_path):
    ids = [sc.id for sc in load_sweep(write(tmp_path, GRID)).cases]
    text = GRID.replace("[sweep.grid]", f'[sweep]\nkeep_timeseries = ["{ids[4]}"]\n[sweep.grid]')
    code, out = run(tmp_path, write(tmp_path, text))
    assert code == 0
    assert [p.name for p in (out / "timeseries").glob("*.csv")] == [f"{ids[4]}.csv"]
    data = np.loadtxt(out / "timeseries" / f"{ids[4]}.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 201


def test_resume_runs_only_missing_ids_and_refuses_a_changed_base(tmp_path):
    sw = write(tmp_path, MC.format(T=2.0, samples=10, seed=5))
    code, full = run(tmp_path, sw, "full")
    assert code == 0
    code, part = run(tmp_path, sw, "part")
    chunks = sorted((part / "chunks").glob("*.jsonl"))
    assert len(chunks) == 4  # chunk_cases = 3
    removed = 0
    for c in chunks[1:3]:
        removed += json.loads(c.read_text().splitlines()[-1])["chunk_end"]  # its last line counts its cases
        c.unlink()  # as if the sweep had been stopped before these chunks finished
    stale = part / ".spacerobot-output.tmp-999999-0badc0de-results.csv"  # a SIGKILLed run's streamed table
    stale.write_text("case_id\n")
    assert main([str(sw), "--out", str(part), "--quiet", "--resume"]) == 0
    assert not stale.exists()
    assert json.loads((part / "sweep.json").read_text())["ran_now"] == removed >= 4
    assert (part / "results.csv").read_text() == (full / "results.csv").read_text()
    # more samples, same seed: the first 10 are kept and only 10 more run
    write(tmp_path, MC.format(T=2.0, samples=20, seed=5))
    assert main([str(sw), "--out", str(part), "--quiet", "--resume"]) == 0
    assert json.loads((part / "sweep.json").read_text())["ran_now"] == 10
    assert rows(part)[:10] == rows(full)
    # a changed base: refused, one line, nothing touched
    before = {p.name: p.stat().st_mtime_ns for p in part.rglob("*")}
    write(tmp_path, MC.format(T=3.0, samples=20, seed=5))
    proc = subprocess.run([sys.executable, "-m", "spacerobot.sweep", str(sw), "--out", str(part), "--resume"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: --resume: the base case changed")
    assert {p.name: p.stat().st_mtime_ns for p in part.rglob("*")} == before


BAD = [
    ('[sweep.grid]\n"controller.epsilonn" = [1.0]\n', 'sweep.grid."controller.epsilonn": unknown key', "did you mean 'epsilon'"),
    ('[sweep.grid]\n"controler.epsilon" = [1.0]\n', "unknown section 'controler'", "controller"),
    ('[sweep.grid]\n"controller.epsilon" = 5.0\n', 'sweep.grid."controller.epsilon": expected a non-empty list', ""),
    ('[sweep.grid]\n"controller.epsilon" = []\n', 'sweep.grid."controller.epsilon": expected a non-empty list', ""),
    ('[sweep.grid]\n"controller.epsilon" = [1.0, -2.0]\n', 'sweep.grid."controller.epsilon" = -2.0 gives an invalid case', "epsilon"),
    ('[sweep.grid]\n"controller.epsilon" = [1.0, 1]\n', "sweep.grid: cases 1 and 2 are identical", ""),
    ('[sweep.monte_carlo]\nsamples = 50\nseed = 1\n[sweep.monte_carlo.vary."robot.masses"]\n'
     'dist = "uniform"\nlow = -1.5\nhigh = 0.0\nrelative = true\n', 'sweep.monte_carlo.vary."robot.masses"', "masses"),
    ('[sweep.monte_carlo]\nsamples = 5\nseed = 1\n[sweep.monte_carlo.vary."robot.masses"]\ndist = "uniform"\nlow = 0.1\n',
     'sweep.monte_carlo.vary."robot.masses".high: missing', ""),
    ('[sweep.monte_carlo]\nsamples = 5\nseed = 1\n[sweep.monte_carlo.vary."robot.masses"]\ndist = "gauss"\n',
     'sweep.monte_carlo.vary."robot.masses".dist: must be one of uniform, normal', '"gauss"'),
    ('[sweep.monte_carlo]\nsamples = 0\nseed = 1\n', "sweep.monte_carlo.samples: expected a whole number >= 1", ""),
    ('[sweep.monte_carlo]\nsamples = 3\nseed = true\n', "sweep.monte_carlo.seed", "got true"),
    ("[sweep]\nchunk_cases = 2\n", "sweep: needs a [sweep.grid] or a [sweep.monte_carlo]", ""),
    ('[sweep]\nbase = "nope.toml"\n[sweep.grid]\n"controller.epsilon" = [1.0]\n', "sweep.base:", "no such file"),
    ('[sweep]\nkeep_timeseries = ["abc"]\n[sweep.grid]\n"controller.epsilon" = [1.0]\n', "sweep.keep_timeseries: no case has id", ""),
    ('[sweep]\nbogus = 1\n[sweep.grid]\n"controller.epsilon" = [1.0]\n', "sweep.bogus: unknown key", ""),
    ('[sweep.grid]\n"controller.eps\\nilon" = [1.0]\n', 'sweep.grid."controller.eps\\nilon"', "unknown key"),
]


@pytest.mark.parametrize("text,first,second", BAD, ids=range(len(BAD)))
def test_bad_sweeps_exit_2_one_line_nothing_written(tmp_path, text, first, second):
    sw = write(tmp_path, "[sim]\nT = 2.0\n" + text)
    proc = subprocess.run([sys.executable, "-m", "spacerobot.sweep", str(sw), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert first in proc.stderr and second in proc.stderr
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.toml"]


def test_plant_only_keeps_the_model_nominal(tmp_path):
    nominal = (1430.0, 35.0, 22.5, 21.9)
    text = MC.format(T=2.0, samples=3, seed=1)
    for sc in load_sweep(write(tmp_path, text)).cases:  # without plant_only the model follows the plant
        assert sc.case.model_matches_plant and sc.case.robot.masses != nominal
    text = text.replace("relative = true\n", "relative = true\nplant_only = true\n", 1)
    cases = load_sweep(write(tmp_path, text)).cases
    for sc in cases:
        assert sc.case.model.masses == nominal
        assert sc.case.robot.masses == tuple(sc.inputs["robot.masses"]) != nominal
        assert sc.case.model.inertias == sc.case.robot.inertias
    code, out = run(tmp_path, tmp_path / "sweep.toml")
    assert code == 0 and len(rows(out)) == 3
    # the resolved sweep keeps the model where it was (same ids)
    assert [sc.id for sc in load_sweep(out / "sweep.resolved.toml").cases] == [sc.id for sc in cases]


def test_output_dir_rules(tmp_path):
    sw = write(tmp_path, GRID)
    other = tmp_path / "thesis"
    other.mkdir()
    (other / "chapter1.tex").write_text("mine")
    assert main([str(sw), "--out", str(other), "--quiet"]) == 2
    assert [p.name for p in other.iterdir()] == ["chapter1.tex"]
    assert main([str(sw), "--out", str(tmp_path), "--quiet"]) == 2  # the sweep file's folder
    code, out = run(tmp_path, sw)
    assert code == 0 and main([str(sw), "--out", str(out), "--quiet"]) == 0  # a previous output is replaced
    (out / "chunks" / "a").write_text("x")  # ... but not once the user put a file anywhere in it
    assert main([str(sw), "--out", str(out), "--quiet"]) == 2
    assert (out / "chunks" / "a").read_text() == "x"


def _wait_for(pred, timeout, what):
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


LONG = """
[sweep]
chunk_cases = 4
[sweep.monte_carlo]
samples = 240
seed = 11
[sweep.monte_carlo.vary."robot.inertias"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
"""


@pytest.fixture(scope="module")
def long_threads_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("long")
    sw = write(tmp, LONG)
    assert main([str(sw), "--out", str(tmp / "threads"), "--quiet"]) == 0
    return sw, (tmp / "threads" / "results.csv").read_text()


def test_sigterm_keeps_finished_chunks_and_resume_completes(tmp_path, long_threads_run):
    sw, expected = long_threads_run
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "spacerobot.sweep", str(sw), "--out", str(out), "--quiet"],
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        _wait_for(lambda: len(list((out / "chunks").glob("*.jsonl"))) >= 2 if (out / "chunks").is_dir() else False,
                  60, "two chunks")
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        err = proc.communicate(timeout=60)[1]
    finally:
        proc.kill()
    assert proc.returncode == 143
    assert err.count("\n") == 1 and err.startswith("error: interrupted;") and "--resume continues" in err
    kept = len(sweepmod.read_chunks(out))
    assert 0 < kept < 240
    assert not (out / "results.csv").exists()
    assert main([str(sw), "--out", str(out), "--quiet", "--resume"]) == 0
    assert json.loads((out / "sweep.json").read_text())["ran_now"] == 240 - kept
    assert (out / "results.csv").read_text() == expected


def test_an_interrupt_while_writing_the_report_keeps_the_chunks_and_says_so(tmp_path, long_threads_run, monkeypatch,
                                                                            capsys):
    """Ctrl-C after the last case but before the report is written: the message counts the finished cases (not
    "nothing written"), every chunk stays, and --resume writes the same table without running a case again."""
    from spacerobot.sweep import cli as sweep_cli

    sw, expected = long_threads_run
    out = tmp_path / "out"
    real_finish = sweep_cli._finish

    def interrupted_finish(*args, **kwargs):
        raise KeyboardInterrupt()

    monkeypatch.setattr(sweep_cli, "_finish", interrupted_finish)
    assert main([str(sw), "--out", str(out), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert err == f"error: interrupted; 240 of 240 cases are in {out}; --resume continues\n"
    assert len(sweepmod.read_chunks(out)) == 240
    assert not (out / "results.csv").exists()
    monkeypatch.setattr(sweep_cli, "_finish", real_finish)
    assert main([str(sw), "--out", str(out), "--quiet", "--resume"]) == 0
    assert json.loads((out / "sweep.json").read_text())["ran_now"] == 0
    assert (out / "results.csv").read_text() == expected


def test_dask_local_cluster_rows_equal_threads_rows(tmp_path):
    pytest.importorskip("distributed")
    sw = write(tmp_path, MC.format(T=2.0, samples=9, seed=2))
    code, a = run(tmp_path, sw, "threads")
    code_b, b = run(tmp_path, sw, "dask", "--scheduler", "local")
    assert code == code_b == 0
    assert (a / "results.csv").read_text() == (b / "results.csv").read_text()
    assert json.loads((b / "sweep.json").read_text())["runner"] == "dask local"


def test_unreachable_scheduler_exit_2_nothing_written(tmp_path):
    pytest.importorskip("distributed")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    sw = write(tmp_path, GRID)
    proc = subprocess.run([sys.executable, "-m", "spacerobot.sweep", str(sw), "--out", str(tmp_path / "o"),
                           "--scheduler", f"tcp://127.0.0.1:{port}"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    # a refused connection is known at once, not reported as a time-out
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "connection refused" in proc.stderr, proc.stderr
    assert not (tmp_path / "o").exists()


def test_dask_scheduler_with_a_worker_killed_mid_sweep(tmp_path, long_threads_run):
    """A scheduler and two workers on 127.0.0.1; one worker is SIGKILLed while the sweep runs."""
    distributed = pytest.importorskip("distributed")
    sw, expected = long_threads_run
    sched_file = tmp_path / "scheduler.json"
    procs = []

    def start(*args):
        p = subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
        procs.append(p)
        return p

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file))
        _wait_for(lambda: sched_file.is_file() and sched_file.stat().st_size > 0, 60, "the scheduler")
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = [start("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                         "--memory-limit", "0", "--death-timeout", "60") for _ in range(2)]
        with distributed.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "dask"
        sweep_proc = subprocess.Popen(
            [sys.executable, "-m", "spacerobot.sweep", str(sw), "--out", str(out), "--quiet", "--scheduler", address],
            cwd=ROOT, stderr=subprocess.PIPE, text=True,
        )
        procs.append(sweep_proc)
        _wait_for(lambda: len(list((out / "chunks").glob("*.jsonl"))) >= 1 if (out / "chunks").is_dir() else False,
                  60, "the first chunk")
        assert sweep_proc.poll() is None and workers[0].poll() is None
        workers[0].kill()  # SIGKILL: the worker's chunks in flight are lost
        at_kill = len(list((out / "chunks").glob("*.jsonl")))
        err = sweep_proc.communicate(timeout=120)[1]
        assert sweep_proc.returncode == 0, err
        assert at_kill < 60  # it really died mid-sweep (60 chunks of 4)
        assert (out / "results.csv").read_text() == expected  # complete, and identical row for row
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


def test_sweeps_accept_every_controller_type(tmp_path):
    """A grid over laws by name, and a user class from a file next to the sweep."""
    (tmp_path / "mine.py").write_text(
        "import numpy as np\n"
        "class PD:\n"
        "    def __init__(self, kp=400.0, kd=40.0):\n"
        "        self.kp, self.kd = kp, kd\n"
        "    def initial_state(self):\n"
        "        return np.zeros(3)\n"
        "    def __call__(self, t, q, qd, ref, z, h):\n"
        "        e, ed = q[3:] - ref.q_md, qd[3:] - ref.qd_md\n"
        "        return -self.kp * e - self.kd * ed - np.array([50.0, 50.0, 20.0]) * np.sign(ed + 2 * e), z\n")
    sw = write(tmp_path, '[sim]\nT = 2.0\n[controller]\ntype = "computed_torque"\n'
               '[sweep.grid]\n"controller.kp" = [4.0, 9.0]\n"controller.dz_inverse" = ["none", "switching"]\n')
    code, out = run(tmp_path, sw)
    assert code == 0 and len(rows(out)) == 4 and {r["controller_type"] for r in rows(out)} == {"computed_torque"}
    err = {(r["controller.kp_1"], r["controller.dz_inverse"]): float(r["max_abs_joint_error_2"]) for r in rows(out)}
    assert err[("4.0", "switching")] < err[("4.0", "none")]
    sw = write(tmp_path, '[sim]\nT = 2.0\n[controller]\ntype = "python"\nclass = "mine.py:PD"\n'
               '[sweep.grid]\n"controller.options" = [{kp = 100.0}, {kp = 400.0}]\n', name="user.toml")
    code, out = run(tmp_path, sw, "out_user")
    assert code == 0, out
    table = rows(out)
    assert len(table) == 2 and {r["controller_type"] for r in table} == {"python"}
    assert table[0]["max_abs_joint_error_1"] != table[1]["max_abs_joint_error_1"]
