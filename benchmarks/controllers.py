"""Bench section: a NumPy user controller in the compiled loop, beside the built-in law and the reference loop.

The target: the paper case with a NumPy PD user controller takes at
most 150 ms end to end (``python -m spacerobot.run``-style, case built and
summarized), measured here beside the built-in NFTSM engine and the Python
reference loop in the same run.
"""
from __future__ import annotations

import statistics
import time

import numpy as np


class NumpyPD:
    """u = -Kp e - Kd ed - d sgn(ed + 2 e): a plain NumPy law, no dynamics calls."""

    def __init__(self, kp=400.0, kd=40.0, d=(50.0, 50.0, 20.0)):
        self.kp, self.kd, self.d = kp, kd, np.asarray(d, dtype=float)

    def initial_state(self):
        return np.zeros(3)

    def __call__(self, t, q, qd, ref, z, h):
        e, ed = q[3:] - ref.q_md, qd[3:] - ref.qd_md
        return -self.kp * e - self.kd * ed - self.d * np.sign(ed + 2.0 * e), z


def bench_controllers(rep: int) -> dict:
    """Wall times of the paper case (6600 steps) end to end: built-in law, user law, reference loop.

    Returns
    -------
    dict
        Medians [s] and the target check (user law <= 150 ms).
    """
    from spacerobot.study.config import parse
    from spacerobot.study.case import run_case

    case = parse({}).cases[0]
    python_case = parse({"sim": {"engine": "python"}}).cases[0]

    def timed(c, controller=None, n=rep):
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            run = run_case(c, warn=False, controller=controller)
            out.append(time.perf_counter() - t0)
            assert run.summary["status"] == "ok"
        return statistics.median(out)

    r = {
        "builtin_nftsm_engine_s": timed(case),
        "numpy_pd_user_law_in_engine_s": timed(case, NumpyPD()),
        "numpy_pd_user_law_reference_loop_s": timed(python_case, NumpyPD(), n=max(1, rep // 3)),
        "builtin_nftsm_reference_loop_s": timed(python_case, n=max(1, rep // 3)),
    }
    r["user_law_engine_vs_reference_loop"] = r["numpy_pd_user_law_reference_loop_s"] / r["numpy_pd_user_law_in_engine_s"]
    r["target"] = {"target": "paper case with a NumPy PD user controller <= 150 ms end to end",
                   "measured": r["numpy_pd_user_law_in_engine_s"] * 1e3, "goal": 150.0, "op": "<="}
    return r


if __name__ == "__main__":
    import json
    import sys

    json.dump(bench_controllers(int(sys.argv[1]) if len(sys.argv) > 1 else 5), sys.stdout, indent=2)
    print()
