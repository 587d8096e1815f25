"""Batch runs: N independent cases on all cores.

The compiled engine releases the GIL for the whole closed loop, so a thread
pool scales across cores without pickling.  Every case is independent and
deterministic: results equal running the cases one by one, in any order and
with any thread count (tests/test_batch.py).

Example
-------
>>> from spacerobot.study.config import parse
>>> from spacerobot.study.batch import run_batch
>>> cases = [parse({"deadzone": {"d_plus": [d, 45, 15]}}).cases[0] for d in (20.0, 35.0, 50.0)]
>>> results = run_batch(cases, threads=2)          # doctest: +SKIP
>>> [r.summary["max_abs_joint_error_after_settle"] for r in results]   # doctest: +SKIP
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .schema import CaseConfig
from .case import run_case
from ..sim.reference import SimResult


@dataclass
class BatchResult:
    """One case of a batch: its name, summary record and (optionally) time series."""

    name: str
    summary: dict
    result: SimResult | None


def run_batch(
    cases: Sequence[CaseConfig], threads: int | None = None, keep_timeseries: bool = False
) -> list[BatchResult]:
    """Run independent cases concurrently.

    Parameters
    ----------
    cases : sequence of CaseConfig
        E.g. from :func:`spacerobot.study.config.parse` or ``dataclasses.replace``
        of one case with other parameters, gains, dead zones or initial states.
    threads : int, optional
        Worker threads; default ``os.cpu_count()``.  ``1`` runs serially.
    keep_timeseries : bool
        Keep each case's :class:`~spacerobot.sim.reference.SimResult` (memory: ~2 MB per 6600-step case).

    Returns
    -------
    list of BatchResult
        In the order of ``cases``.

    Raises
    ------
    TypeError
        ``threads`` is not an integer, or an item of ``cases`` is not a
        :class:`~spacerobot.study.schema.CaseConfig` (the message names its index).

    Notes
    -----
    Cases whose ``sim.engine`` is ``"python"`` also work but hold the GIL,
    so they do not run in parallel.
    """
    if threads is None:
        threads = os.cpu_count() or 1
    elif isinstance(threads, bool) or not isinstance(threads, (int, np.integer)):
        raise TypeError(f"threads: must be an integer, got {type(threads).__name__} {threads!r}")
    threads = int(threads)
    if threads < 1:
        raise ValueError(f"threads: must be >= 1, got {threads}")
    cases = list(cases) if not isinstance(cases, CaseConfig) else None
    if cases is None:
        raise TypeError("cases: must be a sequence of CaseConfig, got a single CaseConfig")
    for i, c in enumerate(cases):
        if not isinstance(c, CaseConfig):
            raise TypeError(f"cases[{i}]: must be a CaseConfig, got {type(c).__name__}")
    def one(case: CaseConfig) -> BatchResult:
        # the plan check is reported in summary["plan_accel_within_limit"] instead of a warning
        run = run_case(case, warn=False)
        return BatchResult(case.name, run.summary, run.result if keep_timeseries else None)

    if threads == 1:
        return [one(c) for c in cases]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(one, cases))

