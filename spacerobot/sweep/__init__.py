"""Grid and Monte Carlo sweeps of one base case (docs/guide/sweeps.md; keys in docs/sweep.md).

``python -m spacerobot.sweep SWEEP.toml --out DIR``.  The modules, bottom up: :mod:`.spec`
(sweep files, generated cases, case ids), :mod:`.runners` (chunks on threads or Dask),
:mod:`.chunks` (finished chunks on disk), :mod:`.results` (the table, writers, report
statistics), :mod:`.plots`, :mod:`.cli`.
"""
from .spec import (
    DIST_KEYS,
    MAX_CASES,
    MC_KEYS,
    REPORT_DEFAULTS,
    SWEEP_KEYS,
    Sweep,
    SweepCase,
    URDF_AXES,
    VARY_KEYS,
    Vary,
    canonical_id,
    case_id,
    dump_resolved,
    load_sweep,
    parse_sweep,
    resolved_tables,
)
from .runners import (
    CASE_OVERHEAD_S,
    CHUNK_TARGET_S,
    DaskRunner,
    Interrupted,
    STEP_COST_S,
    STOP_WAIT_S,
    ThreadRunner,
    chunk_size,
    run_chunk,
)
from .chunks import CHUNKS, CHUNK_END, ID_CHARS, MAX_CHUNK_BYTES, read_chunks, scan_chunks
from .results import (
    METRIC_STATUSES,
    TABLE_SKIP,
    csv_text,
    main_metrics,
    parquet_bytes,
    results_table,
    wilson_interval,
    within_report,
)
from .cli import TIMESERIES, check_controllers, execute, export_case, main
