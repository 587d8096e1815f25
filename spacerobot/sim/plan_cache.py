"""Plans of compiled runs, replayed by later runs of the same plan inputs.

The compiled loop's plan (the RNS planner's or the capture planner's rows
``q_md``, ``qd_md``, ``qdd_md`` and ``plan_info``) is an open-loop function of
the planner's fields of ``sr_case_t``, the step ``h``, the number of steps and
the initial state ``q0``: ``plan_init``, ``plan_reference`` and ``plan_advance``
(engine_chain.h) read nothing of the plant's state, its parameters or the law
(theory.md §1: the planner plans on its own model).  The cases of a study that
vary only the plant (a ``plant_only`` Monte Carlo), the law's gains, the
actuator, noise or disturbance therefore share one plan; a sweep's thread
keeps the plans it has run in a :class:`PlanCache` and the loop replays them
(engine.h ``sr_case_t.plan_q_md``), which is the planned run bit for bit: the
same numbers are copied where they would have been computed again.

The key (:func:`plan_key`) is every field of the case struct except those in
:data:`PLAN_FREE_FIELDS`, so a field added to the struct later keys the plan
until someone shows the plan does not read it and lists it there.
"""
from __future__ import annotations

import pickle
from collections import OrderedDict

import numpy as np

PLAN_FREE_FIELDS = frozenset({
    # the plant, and the law's model of it (the planner's model is p_plan)
    "p", "p_model",
    # the actuator and the dead zone
    "dz_k", "dz_plus", "dz_minus", "u_max",
    # the laws (spacerobot.sim.engine._law_fields) and their slopes
    "alpha", "beta", "gamma1", "gamma2", "mu1", "mu2", "r1", "r2", "epsilon", "delta_hat0", "adc",
    "boundary_layer", "law", "kp", "kd", "lam", "reach_gain", "phi", "width", "dz_inverse", "adapt", "k_ctrl",
    # the measurement noise and the joint disturbance
    "noisy", "disturbed", "dist_amp", "dist_freq", "dist_phase",
    # the divergence screen (it ends a run; the rows it keeps are the plan's either way)
    "rate_limit",
})
"""Fields of :func:`spacerobot.sim.engine.case_struct` that the compiled plan never reads (engine_chain.h)."""

PLAN_CACHE_BYTES = 16 * 2**20
"""Default bound of a :class:`PlanCache` [bytes]: about 27 paper-case plans (6,601 rows of 11 numbers each)."""

MISSES_BEFORE_GIVING_UP = 64
"""A :class:`PlanCache` that has missed this many times without one hit keeps no more plans (a study whose cases
never share a plan, such as a Monte Carlo of the model, then pays no copy of the plan's rows per case)."""


def plan_key(case: dict, q0) -> bytes:
    """The exact inputs of a compiled run's plan, as bytes.

    Parameters
    ----------
    case : dict
        The fields of ``sr_case_t`` (:func:`spacerobot.sim.engine.case_struct`).
    q0 : array_like, shape (n_q,)
        The initial configuration (the plan starts at its joints; the capture
        plan at its base pose too).

    Returns
    -------
    bytes
        Equal for two runs exactly when every field outside
        :data:`PLAN_FREE_FIELDS` and every bit of ``q0`` are (floats are
        pickled as their 8 bytes: ``-0.0`` and ``0.0`` differ, so do NaN payloads).
    """
    fields = tuple((name, value) for name, value in case.items() if name not in PLAN_FREE_FIELDS)
    return pickle.dumps((fields, np.ascontiguousarray(q0, dtype=float).tobytes()), protocol=5)


class PlanCache:
    """Plans of complete compiled runs by :func:`plan_key`, the least recently used dropped beyond ``max_bytes``.

    Only a run that recorded every row (no divergence, no failed user
    controller) is kept, so a replayed plan always covers the replaying
    run's rows.  After :data:`MISSES_BEFORE_GIVING_UP` misses without a hit
    it keeps no more (lookups go on).  Not thread-safe: a sweep keeps one
    per thread.

    Parameters
    ----------
    max_bytes : int
        Bound of the plans held [bytes]; a plan larger than it is not kept.
    """

    def __init__(self, max_bytes: int = PLAN_CACHE_BYTES):
        self.max_bytes = int(max_bytes)
        self._plans: OrderedDict[bytes, tuple[np.ndarray, ...]] = OrderedDict()
        self._bytes = 0
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._plans)

    def get(self, key: bytes):
        """The plan ``(q_md, qd_md, qdd_md, plan_info)`` held for ``key``, or ``None``."""
        plan = self._plans.get(key)
        if plan is None:
            self.misses += 1
            return None
        self._plans.move_to_end(key)
        self.hits += 1
        return plan

    def keep_run(self, key: bytes, ws, n_steps: int, rows: int, fault) -> None:
        """After a planned ``_engine.run`` of ``n_steps`` steps into workspace ``ws`` that returned ``rows``
        and ``fault``: keep its plan under ``key`` if it recorded every row (``n_steps + 1``, no fault)."""
        if fault is None and rows == int(n_steps) + 1:
            self.put(key, ws.q_md, ws.qd_md, ws.qdd_md, ws.plan_info, rows)

    def put(self, key: bytes, q_md, qd_md, qdd_md, plan_info, rows: int) -> None:
        """Keep copies of the first ``rows`` rows of a complete run's plan arrays under ``key``."""
        if self.hits == 0 and self.misses > MISSES_BEFORE_GIVING_UP:
            return
        plan = tuple(np.array(a[:rows], dtype=float, order="C") for a in (q_md, qd_md, qdd_md, plan_info))
        size = sum(a.nbytes for a in plan)
        if size > self.max_bytes or key in self._plans:
            return
        while self._plans and self._bytes + size > self.max_bytes:
            _, old = self._plans.popitem(last=False)
            self._bytes -= sum(a.nbytes for a in old)
        self._plans[key] = plan
        self._bytes += size
