"""Instructions per step under callgrind: the paper case's closed loop against MuJoCo's rollout (issue #20).

Wall-clock ratios on a shared or virtual machine swing by 2x from run to run
(README, "Runs on this session's machine"); instruction counts do not depend
on load, so this is the figure engineering decisions are made on.

- Closed loop: ``valgrind --tool=callgrind --toggle-collect=sr_run_n3`` of one
  ``_engine.run`` of ``examples/paper.toml`` case ``adc_on`` (the struct built
  as ``bench_engine`` builds it), divided by the run's rows (``n_steps + 1``).
- MuJoCo: the whole process of ``mujoco_rollout_s`` (RK4, h = 0.01, the same
  robot, plant only) for ``N_STEPS`` steps less the same for 1 step, divided by
  ``N_STEPS - 1`` (start-up and model compilation cancel).

Usage::

    python -m benchmarks.instructions            # both, and the ratio (about 4 min on a 2 GHz core)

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


def callgrind_total(code: str, *args: str, toggle: str | None = None) -> tuple[int, str]:
    """Instructions callgrind counts for ``python -c code args`` (only inside ``toggle`` when given), and stdout."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
               *([f"--toggle-collect={toggle}"] if toggle else []), sys.executable, "-c", code, *args]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                              env={**os.environ, "PYTHONHASHSEED": "0", "PYTHONPATH": str(ROOT)})
        m = re.search(r"Collected : (\d+)", proc.stderr)
        if proc.returncode or m is None:
            raise RuntimeError(f"callgrind run failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
        return int(m.group(1)), proc.stdout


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


def main() -> int:
    if shutil.which("valgrind") is None:
        print("error: valgrind not found on PATH (Debian: apt install valgrind)", file=sys.stderr)
        return 2
    r = measure()
    print(f"paper case adc_on closed loop {r['closed_loop_instr_per_step']:,.1f} instructions/step "
          f"({r['closed_loop_instr']:,} over {r['rows']} rows); mujoco.rollout RK4 plant "
          f"{r['mujoco_rollout_instr_per_step']:,.1f} instructions/step; ratio {r['ratio']:.2f}x (target >= 10x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
