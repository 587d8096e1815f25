"""User code never decides how a run ends (no silent success, and exit 1 for user-code errors).

A user controller that raises, calls ``sys.exit``, returns the wrong shape, a
string or ``None``, or whose ``initial_state()`` raises stops its run with
``status = "controller_error"`` (exit 6) and one line naming the class, the
method and the time -- in the compiled loop, the reference loop, the run CLI
and sweeps.  Before the fix these were exit 1 ("internal error"), or, for
``sys.exit(0)``, exit 0 with nothing written.
"""
import csv
import json
import sys

import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.control.deadzone import DeadZone
from spacerobot.sim.engine import simulate_compiled
from spacerobot.plan.rns import RNSPlanner
from spacerobot.sim.reference import simulate

Q0 = np.array([0.0, 0.0, -0.5, 0.8, 1.7, -2.65])
FAIL_AFTER = 0.05  # s: the faulty controllers work for t <= 0.05, i.e. steps 0..5 at h = 0.01


class PD:
    """A working joint PD law; its state counts the calls."""

    def initial_state(self):
        return np.zeros(3)

    def __call__(self, t, q, qd, ref, z, h):
        return -400.0 * (q[3:] - ref.q_md) - 40.0 * (qd[3:] - ref.qd_md), z + 1.0


def faulty(kind):
    """A PD that goes wrong in the way ``kind`` names once t > FAIL_AFTER."""

    class Faulty(PD):
        def __call__(self, t, q, qd, ref, z, h):
            u, z = super().__call__(t, q, qd, ref, z, h)
            if t <= FAIL_AFTER:
                return u, z
            if kind == "raises":
                raise RuntimeError("the gain table ran out")
            if kind == "exit0":
                sys.exit(0)
            if kind == "shape":
                return u[:2], z
            if kind == "string":
                return "full speed"
            if kind == "none":
                return None
            if kind == "u_string":
                return "abc", z
            if kind == "z_string":
                return u, "state"
            raise AssertionError(kind)

    return Faulty()


WHAT = {
    "raises": "raised RuntimeError: the gain table ran out",
    "exit0": "raised SystemExit: 0",
    "shape": "returned u of shape (2,); expected (3,)",
    "string": 'returned str "full speed"; expected a tuple (u, z_next)',
    "none": "returned None; expected a tuple (u, z_next)",
    "u_string": 'returned u = "abc", which is not numbers',
    "z_string": 'returned z_next = "state", which is not numbers',
}


def loops():
    robot = Robot()
    planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]), "paper")
    return {
        "compiled": lambda c, n=100: simulate_compiled(robot, DeadZone(), planner, c, Q0, np.zeros(6), 0.01, n),
        "python": lambda c, n=100: simulate(robot, DeadZone(), planner, c, Q0, np.zeros(6), 0.01, n),
    }


@pytest.mark.parametrize("kind", list(WHAT))
def test_a_failing_controller_stops_both_loops_at_the_same_step_with_one_line(kind):
    runs = {name: run(faulty(kind)) for name, run in loops().items()}
    good = loops()["python"](PD(), 5)
    for name, res in runs.items():
        assert res.status == "controller_error", name
        assert res.t.size == 6, name  # rows 0..5 (t <= 0.05 s) are kept; the call at t = 0.06 s failed
        assert res.message.startswith(f"controller error: Faulty.__call__ at t = 0.06 s {WHAT[kind]}"), (
            name, res.message)
        assert "\n" not in res.message
        np.testing.assert_allclose(res.q, good.q, rtol=0, atol=1e-12, err_msg=name)  # the rows before it are real
    np.testing.assert_allclose(runs["compiled"].u, runs["python"].u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", ["raises", "exit0", "string"])
def test_a_failing_initial_state_is_a_controller_error_in_both_loops(kind):
    class BadStart(PD):
        def initial_state(self):
            if kind == "raises":
                raise ValueError("no calibration file")
            if kind == "exit0":
                sys.exit(0)
            return "zeros"

    for name, run in loops().items():
        res = run(BadStart())
        assert res.status == "controller_error" and res.t.size == 0, name
        assert res.message.startswith("controller error: BadStart.initial_state at t = 0 s "), (name, res.message)


def test_an_interrupt_inside_a_controller_is_still_an_interrupt():
    class CtrlC(PD):
        def __call__(self, t, q, qd, ref, z, h):
            raise KeyboardInterrupt

    for run in loops().values():
        with pytest.raises(KeyboardInterrupt):
            run(CtrlC())


CONTROLLER = '''
import sys
import numpy as np

class PD:
    def __init__(self, fail_at=1e9, how="raise"):
        self.fail_at, self.how = fail_at, how
    def initial_state(self):
        return np.zeros(3)
    def __call__(self, t, q, qd, ref, z, h):
        if t >= self.fail_at:
            if self.how == "exit":
                sys.exit(0)
            raise RuntimeError("boom")
        return -400.0 * (q[3:] - ref.q_md) - 40.0 * (qd[3:] - ref.qd_md), z
'''


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_run_cli_controller_error_exit_6_results_written(tmp_path, capsys, engine):
    from spacerobot.study.run import main

    (tmp_path / "mine.py").write_text(CONTROLLER)
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[sim]\nT = 0.5\nengine = "{engine}"\n[output]\nfigures = false\n[controller]\ntype = "python"\n'
                   'class = "mine.py:PD"\n[controller.options]\nfail_at = 0.2\nhow = "exit"\n'
                   '[cases.bad]\n[cases.good]\ncontroller.options = {fail_at = 100.0}\n')
    code = main([str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 6, err
    assert err.count("\n") == 1 and err.startswith("error: case bad stopped on a controller error: PD.__call__ at "
                                                   "t = 0.2 s raised SystemExit: 0"), err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["cases"]["bad"]["status"] == "controller_error"
    assert summary["cases"]["bad"]["steps"] == 19  # rows at t = 0 .. 0.19 s
    assert summary["cases"]["bad"]["status_message"].startswith("stopped on a controller error: PD.__call__ at t = 0.2 s")
    assert summary["cases"]["good"]["status"] == "ok"


def test_run_cli_sys_exit_while_importing_or_constructing_is_exit_2(tmp_path, capsys):
    from spacerobot.study.run import main

    (tmp_path / "quits.py").write_text("import sys\nsys.exit(0)\n")
    (tmp_path / "ctor.py").write_text("import sys\nclass C:\n    def __init__(self):\n        sys.exit(3)\n")
    for spec in ("quits.py:C", "ctor.py:C"):
        cfg = tmp_path / "c.toml"
        cfg.write_text(f'[controller]\ntype = "python"\nclass = "{spec}"\n')
        code = main([str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "SystemExit" in err, err
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_sweep_controller_error_is_a_row_and_exit_6(tmp_path, capsys, engine):
    from spacerobot.sweep.cli import main

    (tmp_path / "mine.py").write_text(CONTROLLER)
    sw = tmp_path / "s.toml"
    sw.write_text(f'[sim]\nT = 0.5\nengine = "{engine}"\n[controller]\ntype = "python"\nclass = "mine.py:PD"\n'
                  '[sweep.grid]\n"controller.options" = [{fail_at = 0.3}, {fail_at = 100.0}]\n')
    code = main([str(sw), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 6, err
    with open(tmp_path / "out" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["controller_error", "ok"]
    assert rows[0]["status_message"].startswith(
        "stopped on a controller error: PD.__call__ at t = 0.3 s raised RuntimeError: boom")
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["statuses"] == {"controller_error": 1, "ok": 1}


def test_garbage_last_parts_is_a_controller_error_in_both_loops():
    class Parts(PD):
        def __call__(self, t, q, qd, ref, z, h):
            self.last_parts = "junk" if t > FAIL_AFTER else np.zeros((4, 3))
            return super().__call__(t, q, qd, ref, z, h)

    for name, run in loops().items():
        res = run(Parts())
        assert res.status == "controller_error" and res.t.size == 6, name
        assert res.message.startswith('controller error: Parts.last_parts at t = 0.06 s is "junk", not numbers'), (
            name, res.message)


def test_a_set_stop_flag_abandons_a_run_with_a_python_controller_in_both_loops():
    """What an interrupted sweep relies on (tests/test_sweep_safety.py): the loops poll the flag."""
    import threading

    from spacerobot.sim.reference import Stopped

    stop = threading.Event()
    robot = Robot()
    planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]), "paper")
    calls = []

    class Counting(PD):
        def __call__(self, t, q, qd, ref, z, h):
            calls.append(t)
            if len(calls) == 3:
                stop.set()
            return super().__call__(t, q, qd, ref, z, h)

    for loop in (simulate_compiled, simulate):
        stop.clear()
        calls.clear()
        with pytest.raises(Stopped):
            loop(robot, DeadZone(), planner, Counting(), Q0, np.zeros(6), 0.01, 100, stop=stop)
        assert len(calls) == 3, loop.__name__
