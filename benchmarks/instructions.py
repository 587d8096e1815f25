"""Instructions per step under callgrind: the paper case's closed loop against MuJoCo's rollout.

Wall-clock ratios on a shared or virtual machine swing by 2x from run to run
(README, "Runs on this session's machine"); instruction counts do not depend
on load, so this is the figure engineering decisions are made on.

- Closed loop: ``valgrind --tool=callgrind --toggle-collect=sr_run_n3`` of one
  ``_engine.run`` of ``examples/paper.toml`` case ``adc_on`` (the struct built
  as ``bench_engine`` builds it), divided by the run's rows (``n_steps + 1``).
- MuJoCo: the whole process of ``mujoco_rollout_s`` (RK4, h = 0.01, the same
  robot, plant only) for ``N_STEPS`` steps less the same for 1 step, divided by
  ``N_STEPS - 1`` (start-up and model compilation cancel).

The sweep's overhead (``--sweep``, by instructions):

- Sweep: every instruction of every process of ``python -m spacerobot.sweep``
  on the 10^4-case Monte Carlo's TOML (``benchmarks.__main__.write_mc_paper``, paper
  case, ``plant_only``) cut to ``N1`` and to ``N2`` samples, end to end (start-up,
  load, validation, the run on the CLI's threads, results.csv, sweep.json,
  figures): the difference over
  ``N2 - N1`` is the sweep's cost per case, the rest its fixed cost.  The
  CLI draws all but one figure in forked children; here ``os.fork`` is
  removed so that it draws them all itself, the same work, because a child
  forked under callgrind starts from its parent's counts and would count the
  parent's work twice.
- Engine alone: ``sr_run_n3``'s instructions over the same ``N2`` cases run as
  ``benchmarks.__main__.engine_only`` runs them (every case planned, no
  end-to-end hooks): the target's denominator per case.
- The ratio at 10^4 cases: (fixed + 10^4 x sweep per case) / (10^4 x engine
  per case), the instruction analogue of the bench's wall ratio against the
  engine's CPU time over the cores.

Usage::

    python -m benchmarks.instructions            # both, and the ratio (about 4 min on a 2 GHz core)
    python -m benchmarks.instructions --sweep    # the sweep's overhead (about 10 min)

Needs ``valgrind`` on PATH (Debian: ``apt install valgrind``); valgrind 3.19
has no AVX-512, so the extensions must not be built with ``-march=native``
(setup.py does not).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ENGINE_RUN = """
import numpy as np
from spacerobot.study.config import load
from spacerobot.study.case import build
from spacerobot.sim import _engine
from spacerobot.sim.engine import case_struct
c = next(c for c in load('examples/paper.toml').cases if c.name == 'adc_on')
robot, dz, planner, ctrl = build(c)
s = case_struct(robot, dz, planner, ctrl, c.sim.h, c.sim.n_steps, c.sim.rate_limit, c.actuator, c.disturbance, False)
ws = _engine.Workspace(c.sim.n_steps, c.robot.n_links)
_engine.run(s, np.array(c.initial.q), np.array(c.initial.qd), ws)
print('ROWS', c.sim.n_steps + 1)
"""

MUJOCO_RUN = """
import sys
from benchmarks.__main__ import mujoco_rollout_s, Q0, QD0, TAU
from spacerobot import Robot
mujoco_rollout_s(Robot().params, Q0, QD0, TAU, 1, n_steps=int(sys.argv[1]))
"""


SWEEP_RUN = """
import os, sys, tempfile
from pathlib import Path
del os.fork  # the figures drawn in this process (a forked child's profile would hold the parent's counts too)
from benchmarks.__main__ import write_mc_paper
from spacerobot.sweep.cli import main
tmp = Path(tempfile.mkdtemp())
rc = main([str(write_mc_paper(tmp / 'mc.toml', int(sys.argv[1]))), '--out', str(tmp / 'out'), '--quiet'])
print('EXIT', rc, 'CSV_ROWS', len((tmp / 'out' / 'results.csv').read_text().splitlines()) - 1)
"""

ENGINE_MC = """
import sys, tempfile
from pathlib import Path
from benchmarks.__main__ import engine_only, write_mc_paper
from spacerobot.sweep.spec import load_sweep
cases = [sc.case for sc in load_sweep(write_mc_paper(Path(tempfile.mkdtemp()) / 'mc.toml', int(sys.argv[1]))).cases]
print('CASES', engine_only(cases, 1)['cases'])
"""


def callgrind_total(code: str, *args: str, toggle: str | None = None,
                    inclusive: str | None = None) -> tuple[int, str] | tuple[int, str, int]:
    """Instructions callgrind counts for ``python -c code args`` (only inside ``toggle`` when given), and stdout.

    The run must stay in one process: a child forked under callgrind starts
    from its parent's counts, so no sum over processes is the work done (a
    run that forks is refused).  With ``inclusive`` (a function name), also
    the instructions inside that function and its callees, as a third item.
    """
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/callgrind.out.%p",
               *([f"--toggle-collect={toggle}"] if toggle else []), sys.executable, "-c", code, *args]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                              env={**os.environ, "PYTHONHASHSEED": "0", "PYTHONPATH": str(ROOT)})
        collected = [int(n) for n in re.findall(r"Collected : (\d+)", proc.stderr)]
        if proc.returncode or not collected:
            raise RuntimeError(f"callgrind run failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
        if len(collected) > 1:
            raise RuntimeError(f"the run forked ({len(collected)} profiles): its counts would be counted twice")
        if inclusive is None:
            return collected[0], proc.stdout
        (profile,) = Path(tmp).glob("callgrind.out.*")
        ann = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(profile)],
                             capture_output=True, text=True).stdout  # (its stderr: Perl warnings)
        # one entry per source file the function's lines come from (inlined code); the entry of the
        # function's own file is the inclusive cost of all of it
        inside = max((int(c.replace(",", "")) for c in re.findall(
            rf"^\s*([\d,]+) \([^)]*\)\s+\S*:{re.escape(inclusive)}(?:\s|$)", ann, re.M)), default=0)
        return collected[0], proc.stdout, inside


def measure() -> dict:
    """Closed-loop and MuJoCo-rollout instructions per step, and their ratio."""
    from benchmarks.__main__ import N_STEPS

    total, stdout = callgrind_total(ENGINE_RUN, toggle="sr_run_n3")
    rows = int(re.search(r"ROWS (\d+)", stdout).group(1))
    full, _ = callgrind_total(MUJOCO_RUN, str(N_STEPS))
    one, _ = callgrind_total(MUJOCO_RUN, "1")
    loop = total / rows
    mujoco = (full - one) / (N_STEPS - 1)
    return {"closed_loop_instr_per_step": loop, "mujoco_rollout_instr_per_step": mujoco, "ratio": mujoco / loop,
            "closed_loop_instr": total, "rows": rows, "mujoco_instr_full": full, "mujoco_instr_one_step": one}


def measure_sweep(n1: int = 20, n2: int = 100, at: int = 10_000) -> dict:
    """The sweep's instructions per case and fixed, the engine's per case, and their ratio at ``at`` cases."""
    sweep = {}
    for n in (n1, n2):
        total, stdout, loop = callgrind_total(SWEEP_RUN, str(n), inclusive="sr_run_n3")
        if f"EXIT 0 CSV_ROWS {n}" not in stdout:
            raise RuntimeError(f"the {n}-case sweep did not finish: {stdout.strip()[-300:]}")
        sweep[n] = (total, loop)
    engine, stdout = callgrind_total(ENGINE_MC, str(n2), toggle="sr_run_n3")
    if f"CASES {n2}" not in stdout:
        raise RuntimeError(f"the engine-only run did not finish: {stdout.strip()[-300:]}")
    per_case = (sweep[n2][0] - sweep[n1][0]) / (n2 - n1)
    loop_per_case = (sweep[n2][1] - sweep[n1][1]) / (n2 - n1)
    fixed = sweep[n2][0] - n2 * per_case
    engine_per_case = engine / n2
    return {"n1": n1, "n2": n2, "at_cases": at, "sweep_instr": {str(n): sweep[n][0] for n in sweep},
            "sweep_loop_instr": {str(n): sweep[n][1] for n in sweep},
            "sweep_instr_per_case": per_case, "sweep_loop_instr_per_case": loop_per_case,
            "sweep_outside_loop_instr_per_case": per_case - loop_per_case, "sweep_fixed_instr": fixed,
            "engine_only_instr_per_case": engine_per_case,
            "ratio_per_case": per_case / engine_per_case,
            "ratio_at_cases": (fixed + at * per_case) / (at * engine_per_case)}


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m benchmarks.instructions", description=__doc__.split("\n")[0])
    parser.add_argument("--sweep", action="store_true",
                        help="the sweep's overhead against the engine alone instead of the engine against MuJoCo")
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        print("error: valgrind not found on PATH (Debian: apt install valgrind)", file=sys.stderr)
        return 2
    if args.sweep:
        r = measure_sweep()
        print(f"paper plant_only Monte Carlo, end to end: {r['sweep_instr_per_case'] / 1e6:.2f} M instructions/case "
              f"({r['sweep_loop_instr_per_case'] / 1e6:.2f} M in sr_run_n3, "
              f"{r['sweep_outside_loop_instr_per_case'] / 1e6:.2f} M outside) + {r['sweep_fixed_instr'] / 1e9:.2f} G "
              f"fixed; engine alone {r['engine_only_instr_per_case'] / 1e6:.2f} M/case; ratio per case "
              f"{r['ratio_per_case']:.3f}, at {r['at_cases']:,} cases {r['ratio_at_cases']:.3f} (target <= 1.15)")
        return 0
    r = measure()
    print(f"paper case adc_on closed loop {r['closed_loop_instr_per_step']:,.1f} instructions/step "
          f"({r['closed_loop_instr']:,} over {r['rows']} rows); mujoco.rollout RK4 plant "
          f"{r['mujoco_rollout_instr_per_step']:,.1f} instructions/step; ratio {r['ratio']:.2f}x (target >= 10x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
