"""The light-base model-error study (examples/light_base.toml; docs/theory.md §1.5, eq. (41a)), in both engines.

For the case ``nominal_model`` (plant: link masses +10 %, base mass and
inertia -10 % of the model) it runs the closed loop with the controller on the
model and the RNS planner either on the model (what ``[model]`` gives) or on
the plant (``RNSPlanner(robot=plant)``, a planner that knows the true robot),
in the compiled engine and the Python reference loop, and prints the base
attitude drift of each.

Usage::

    python tools/model_error_study.py [CONFIG] [--case NAME]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from spacerobot.study.config import load  # noqa: E402
from spacerobot.sim.engine import simulate_compiled  # noqa: E402
from spacerobot.study.case import build  # noqa: E402
from spacerobot.plan.rns import RNSPlanner  # noqa: E402
from spacerobot.sim.reference import simulate  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "examples" / "light_base.toml"))
    ap.add_argument("--case", default="nominal_model")
    args = ap.parse_args(argv)
    case = next(c for c in load(args.config).cases if c.name == args.case)
    robot, dz, planner, controller = build(case)
    on_plant = RNSPlanner(robot, planner.xi, planner.mode, planner.accel_limit_deg_s2)
    print(f"{args.config}, case {case.name}: planner row {planner.mode}, T = {case.sim.T:g} s, "
          f"model matches plant: {case.model_matches_plant}")
    print(f"{'planner on':12s} {'engine':9s} {'max |th0 - th0(0)| / rad':>25s} {'th0(T) - th0(0) / rad':>22s} "
          f"{'max |e| / rad':>14s} {'wall / s':>9s}")
    for label, pl in (("the model", planner), ("the plant", on_plant)):
        for engine, run in (("compiled", simulate_compiled), ("python", simulate)):
            _, _, _, ctrl = build(case)  # a fresh law on the model for every run
            t0 = time.perf_counter()
            r = run(robot, dz, pl, ctrl, case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
            dev = r.q[:, 2] - r.q[0, 2]
            print(f"{label:12s} {engine:9s} {np.abs(dev).max():25.4g} {dev[-1]:22.4g} "
                  f"{np.abs(r.q[:, 3:] - r.q_md).max():14.3g} {time.perf_counter() - t0:9.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
