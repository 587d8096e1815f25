"""Sweeps keep the promises of the run command.

Each test names what a hostile user hit before the fix; the assertions are
what happens now.  Sweeps here are a few cases of T = 0.3 s.
"""
import csv
import errno
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from spacerobot import sweep as sweepmod
from spacerobot.sweep.cli import main
from spacerobot.sweep.chunks import scan_chunks
from spacerobot.sweep.runners import ThreadRunner

ROOT = Path(__file__).resolve().parents[1]
SMALL = """
[sim]
T = 0.3
[sweep]
chunk_cases = 2
[sweep.grid]
"controller.epsilon" = [0.5, 5, 50]
"deadzone.d_plus" = [[20, 45, 15], [35, 45, 15]]
"""


def write(tmp_path, text, name="sweep.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def sweep(tmp_path, sw, out="out", *extra):
    return main([str(sw), "--out", str(tmp_path / out), "--quiet", *map(str, extra)])


def tree(path: Path) -> dict:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def cli(*args, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", *map(str, args)], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout, **kw)


# ------------------------------------------------------------ data loss
@pytest.mark.parametrize("where", ["chunks", "timeseries"])
def test_a_user_file_anywhere_in_a_sweep_output_is_never_deleted(tmp_path, capsys, where):
    """A re-run into its own --out deleted a file the user put under chunks/ (the rule checked the top level)."""
    sw = write(tmp_path, SMALL.replace("chunk_cases = 2", "chunk_cases = 2\nkeep_timeseries = true"))
    assert sweep(tmp_path, sw) == 0
    out = tmp_path / "out"
    (out / where / "notes.txt").write_text("my notes")
    before = tree(out)
    for extra in ((), ("--resume",)):
        assert sweep(tmp_path, sw, "out", *extra) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"holds '{where}/notes.txt', which spacerobot did not write" in err, err
        assert tree(out) == before
    # a sub-folder the user made inside chunks/ is theirs too
    (out / where / "notes.txt").unlink()
    (out / "chunks" / "mine").mkdir()
    (out / "chunks" / "mine" / "a.jsonl").write_text("x")
    assert sweep(tmp_path, sw) == 2 and (out / "chunks" / "mine" / "a.jsonl").read_text() == "x"


def test_the_run_command_uses_the_same_whole_tree_rule(tmp_path, capsys):
    """A folder the user made under a name the marker lists was deleted with its contents."""
    from spacerobot.study.run import main as run_main

    cfg = write(tmp_path, "[sim]\nT = 0.3\n[output]\nfigures = false\n", "c.toml")
    out = tmp_path / "out"
    assert run_main([str(cfg), "--out", str(out), "--quiet"]) == 0
    (out / "timeseries_default.csv").unlink()
    (out / "timeseries_default.csv").mkdir()
    (out / "timeseries_default.csv" / "draft.tex").write_text("mine")
    assert run_main([str(cfg), "--out", str(out), "--quiet"]) == 2
    assert "holds 'timeseries_default.csv/draft.tex'" in capsys.readouterr().err
    assert (out / "timeseries_default.csv" / "draft.tex").read_text() == "mine"
    (out / "timeseries_default.csv" / "draft.tex").unlink()
    (out / "timeseries_default.csv").rmdir()
    os.symlink(tmp_path / "c.toml", out / "timeseries_default.csv")  # nor a link under a listed name
    assert run_main([str(cfg), "--out", str(out), "--quiet"]) == 2
    assert "symbolic link 'timeseries_default.csv'" in capsys.readouterr().err


HOLD = """
import sys, time
from pathlib import Path
from spacerobot.study.output import OutputLock
lock = OutputLock(Path(sys.argv[1]))
print("held", flush=True)
time.sleep(600)
"""


@pytest.mark.parametrize("tool", ["run", "sweep"])
def test_an_output_directory_in_use_is_refused_naming_the_pid_and_a_dead_owner_is_taken_over(tmp_path, tool):
    """Two jobs into one --out both exited 0, one's results replaced and the chunks mixed."""
    sw = write(tmp_path, SMALL)
    cfg = write(tmp_path, "[sim]\nT = 0.3\n[output]\nfigures = false\n", "c.toml")
    args = (f"spacerobot.{tool}", sw if tool == "sweep" else cfg, "--out", tmp_path / "out", "--quiet")
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "out")], cwd=ROOT,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        proc = cli(*args)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and f"in use by another spacerobot run (pid {holder.pid}" in proc.stderr
        assert not (tmp_path / "out").exists()
    finally:
        holder.kill()  # SIGKILL: its lock file stays behind, naming a dead pid
        holder.wait()
    lock_file = tmp_path / ".out.spacerobot-lock"
    assert lock_file.read_text().strip() == str(holder.pid)
    proc = cli(*args)
    assert proc.returncode == 0, proc.stderr
    assert not lock_file.exists()  # released at the end


SLOW = """
import time
import numpy as np
from pathlib import Path

class Slow:
    def __init__(self, delay=0.02, flag=""):
        self.delay, self.flag = delay, flag
    def initial_state(self):
        return np.zeros(3)
    def __call__(self, t, q, qd, ref, z, h):
        if self.flag and Path(self.flag).exists():
            time.sleep(self.delay)
        return -400.0 * (q[3:] - ref.q_md) - 40.0 * (qd[3:] - ref.qd_md), z
"""


def slow_sweep(tmp_path, delay, samples=6):
    (tmp_path / "slow.py").write_text(SLOW)
    flag = tmp_path / "slow.flag"
    flag.write_text("")
    sw = write(tmp_path, f"""
[sim]
T = 2.0
[controller]
type = "python"
class = "slow.py:Slow"
options = {{delay = {delay}, flag = "{flag}"}}
[sweep]
chunk_cases = 1
[sweep.monte_carlo]
samples = {samples}
seed = 3
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
""")
    return sw, flag


def test_a_second_sweep_into_a_running_sweeps_directory_is_refused(tmp_path):
    sw, flag = slow_sweep(tmp_path, 0.01)
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "spacerobot.sweep", sw, "--out", out, "--quiet"], cwd=ROOT,
                             stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not (out / "chunks").is_dir():
            assert time.monotonic() - t0 < 60 and first.poll() is None
            time.sleep(0.02)
        second = cli("spacerobot.sweep", sw, "--out", out, "--quiet")
        assert second.returncode == 2 and f"(pid {first.pid}" in second.stderr, second.stderr
        flag.unlink()  # let the first one finish quickly
        assert first.wait(120) == 0, first.stderr.read()
    finally:
        first.kill()
        first.wait()


def test_a_refused_sweep_writes_nothing(tmp_path, capsys):
    """A missing user controller class was refused only after DIR and its chunks were made."""
    (tmp_path / "mine.py").write_text("class Other:\n    pass\n")
    for spec in ("mine.py:PD", "missing.py:PD"):
        sw = write(tmp_path, f'[sim]\nT = 0.3\n[controller]\ntype = "python"\nclass = "{spec}"\n'
                   '[sweep.grid]\n"controller.options" = [{}]\n')
        assert sweep(tmp_path, sw) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "controller.class" in err, err
        assert not (tmp_path / "out").exists()
        assert not list(tmp_path.glob(".out*"))  # no lock file, no partial sibling


# ------------------------------------------------------------ resume over damage
def test_resume_reports_damaged_chunks_and_runs_their_cases_again(tmp_path, capsys):
    sw = write(tmp_path, SMALL)
    assert sweep(tmp_path, sw, "clean") == 0
    expected = (tmp_path / "clean" / "results.csv").read_text()
    assert sweep(tmp_path, sw, "out") == 0
    chunks = sorted((tmp_path / "out" / "chunks").glob("*.jsonl"))
    assert len(chunks) == 3
    a, b, c = (p.read_text() for p in chunks)
    chunks[0].write_text(a[: a.index("\n") + 1])               # truncated (at a line boundary, even)
    chunks[1].write_text(c)                                   # another chunk's cases under its name
    chunks[2].write_text('{"id": 5}\n')                       # JSON of the wrong shape
    capsys.readouterr()
    assert sweep(tmp_path, sw, "out", "--resume") == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("warning: --resume: ") for line in err), err
    for path, why in zip(chunks, ("it is truncated", "is not its name", "line 1 is not a case record")):
        assert any(str(path) in line and why in line and "its cases are run again" in line for line in err), (why, err)
    info = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert info["ran_now"] == 6 and (tmp_path / "out" / "results.csv").read_text() == expected
    # not JSON at all, and an id repeated in two chunks
    chunks = sorted((tmp_path / "out" / "chunks").glob("*.jsonl"))
    chunks[0].write_text("\x00\x01 not json\n")
    recs = chunks[1].read_text().splitlines()[:-1]
    chunks[1].write_text("\n".join(recs + recs[:1] + ['{"chunk_end": 3}']) + "\n")
    assert sweep(tmp_path, sw, "out", "--resume") == 0
    err = capsys.readouterr().err
    assert "line 1 is not JSON" in err and "appears twice" in err
    assert (tmp_path / "out" / "results.csv").read_text() == expected
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["ran_now"] == 4
    assert not scan_chunks(tmp_path / "out")[1]


@pytest.mark.parametrize("counted, kept", [(".jsonl", 4), ("results.csv", 2)])
def test_a_full_disk_is_a_clean_error_with_nothing_half_written(tmp_path, capsys, monkeypatch, counted, kept):
    """ENOSPC was exit 1 and left a .tmp chunk behind.  The disk fills after two writes of the chunks, or of
    the results table streamed beside them (its header and first row: the first chunk is kept).  One thread,
    so the chunks finish in sweep order: with two, which chunks are on disk when the table's third write
    fails depends on which thread finished first (CI saw all three, 6 cases, at stop 24)."""
    sw = write(tmp_path, SMALL)
    assert sweep(tmp_path, sw, "clean") == 0
    import spacerobot.sweep.cli as sweep_cli

    monkeypatch.setattr(sweep_cli, "ThreadRunner", lambda threads=None: ThreadRunner(1))
    real_open, writes = open, []

    class Full:
        def __init__(self, f, chunk):
            self.f, self.chunk = f, chunk

        def write(self, data):
            if self.chunk:  # the counted writer's writes (results.csv is streamed beside the chunks, row by row)
                writes.append(1)
            if len(writes) > 2:  # two chunks fit, then the disk is full
                self.f.write(data[: len(data) // 2])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self.f.write(data)

        def __getattr__(self, name):
            return getattr(self.f, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.f.__exit__(*exc)

    def full_open(path, mode="r", *a, **k):
        f = real_open(path, mode, *a, **k)
        return Full(f, str(path).endswith(counted)) if "w" in mode and ".tmp-" in str(path) else f

    import builtins
    import io

    monkeypatch.setattr(builtins, "open", full_open)  # every writer of the sweep goes through these
    monkeypatch.setattr(io, "open", full_open)
    capsys.readouterr()
    assert sweep(tmp_path, sw, "out") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "--resume" in err, err
    out = tmp_path / "out"
    assert not [p for p in out.rglob("*") if ".tmp" in p.name], list(out.rglob("*"))
    done, damaged = scan_chunks(out)
    assert len(done) == kept and not damaged  # the chunks written are whole
    assert not (out / "results.csv").exists()
    monkeypatch.undo()
    assert sweep(tmp_path, sw, "out", "--resume") == 0
    assert (out / "results.csv").read_text() == (tmp_path / "clean" / "results.csv").read_text()


# ------------------------------------------------------------ hangs and memory
def _limited():
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # a regression fails here, not the machine


@pytest.mark.parametrize("grid", [
    '[sweep.grid]\n' + "\n".join(f'"controller.{k}" = [{", ".join(str(1.0 + i) for i in range(25))}]'
                                 for k in ("epsilon", "r1", "gamma1", "gamma2", "r2")),
    '[sweep.monte_carlo]\nsamples = 1000000000\nseed = 1\n[sweep.monte_carlo.vary."controller.epsilon"]\n'
    'dist = "uniform"\nlow = 1\nhigh = 2\n',
])
def test_a_huge_sweep_is_counted_and_refused_before_any_case_is_built(tmp_path, grid):
    """A 10^7-case grid or 10^9 Monte Carlo samples were built in memory up front (2 GB in 40 s, then more)."""
    sw = write(tmp_path, "[sim]\nT = 0.3\n" + grid)
    proc = cli("spacerobot.sweep", sw, "--out", tmp_path / "out", timeout=60, preexec_fn=_limited)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "exceed sweep.max_cases = 100000" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()


def test_max_cases_raises_the_limit_and_is_kept_in_the_resolved_sweep(tmp_path, capsys):
    text = SMALL.replace("chunk_cases = 2", "chunk_cases = 2\nmax_cases = 5")
    assert sweep(tmp_path, write(tmp_path, text)) == 2
    assert "sweep: 6 cases (3 x 2) exceed sweep.max_cases = 5" in capsys.readouterr().err
    text = text.replace("max_cases = 5", "max_cases = 6")
    assert sweep(tmp_path, write(tmp_path, text)) == 0
    resolved = tmp_path / "out" / "sweep.resolved.toml"
    assert "max_cases = 6" in resolved.read_text()
    assert len(sweepmod.load_sweep(resolved).cases) == 6


@pytest.mark.parametrize("tool", ["run", "sweep"])
def test_an_endless_input_file_is_refused_unread(tmp_path, tool):
    """A config or sweep base naming /dev/zero was read until memory ran out."""
    if tool == "run":
        args = ("spacerobot.run", "/dev/zero", "--out", tmp_path / "out")
    else:
        args = ("spacerobot.sweep", write(tmp_path, 'sweep.base = "/dev/zero"\n[sweep.grid]\n"sim.T" = [1.0]\n'),
                "--out", tmp_path / "out")
    proc = cli(*args, timeout=60, preexec_fn=_limited)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "/dev/zero: larger than 16 MiB" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()


def _interrupt(tmp_path, signum, delay):
    sw, flag = slow_sweep(tmp_path, delay)
    out = tmp_path / "out"
    # as from a terminal: a background launcher (`cmd &` in a script, CI) starts us with SIGINT ignored,
    # which the child would inherit
    proc = subprocess.Popen([sys.executable, "-m", "spacerobot.sweep", sw, "--out", out, "--quiet"], cwd=ROOT,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        t0 = time.monotonic()
        while not (out / "chunks").is_dir():
            assert time.monotonic() - t0 < 60 and proc.poll() is None
            time.sleep(0.02)
        time.sleep(0.5)  # the workers are inside the slow controller now
        assert proc.poll() is None
        sent = time.monotonic()
        proc.send_signal(signum)
        err = proc.communicate(timeout=60)[1]
        latency = time.monotonic() - sent
    finally:
        proc.kill()
        proc.wait()
    return sw, flag, proc.returncode, err, latency


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_sweep_stops_within_about_a_second_even_with_a_slow_controller(tmp_path, signum, code):
    """It printed "interrupted" and kept running until its threads finished their cases (30 s and more).

    Each case here calls a controller that sleeps 50 ms per step: 200 steps,
    10 s per case.  The bound is loose (3 s) for a loaded machine; before the fix
    the sweep ran its busy cases to their end.
    """
    sw, flag, rc, err, latency = _interrupt(tmp_path, signum, 0.05)
    print(f"latency {latency:.2f} s")
    assert rc == code, err
    assert err.count("\n") == 1 and err.startswith("error: interrupted;"), err
    assert latency < 3.0, latency
    out = tmp_path / "out"
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    flag.unlink()  # fast from now on; the abandoned cases are run by --resume
    assert main([str(sw), "--out", str(out), "--quiet", "--resume"]) == 0
    with open(out / "results.csv", newline="") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["ok"] * 6


def test_an_interrupt_does_not_wait_for_one_long_controller_call(tmp_path):
    """A single call that takes 60 s cannot be interrupted (threads cannot be killed): the exit does not wait."""
    sw, flag, rc, err, latency = _interrupt(tmp_path, signal.SIGTERM, 60.0)
    assert rc == 143 and latency < 3.0, (err, latency)
    print(f"latency {latency:.2f} s")
