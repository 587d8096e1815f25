"""The results table of a sweep: rows, CSV / Parquet writers and the report statistics."""
from __future__ import annotations

import csv
import io
import json
import marshal
import math
import os
from pathlib import Path

import numpy as np

from .chunks import SortedJSON
from .spec import Sweep


METRIC_STATUSES = ("ok", "missed")


TABLE_SKIP = ("sim_wall_s",)


class Summaries:
    """``{case id: summary}`` held compactly while a sweep runs, so that its memory grows slowly with the number of cases.

    A summary is a few dozen keys, the same for every case of a status, and
    their numbers: each is kept as its key tuple (one shared tuple per
    shape) and its values in ``marshal`` form (binary floats, exact), about
    a kB instead of the eight of a dict of lists of floats.  Reading one
    gives a fresh dict, equal to the one stored.
    """

    def __init__(self, items: dict | None = None):
        self._shapes: dict[tuple, tuple] = {}
        self._data: dict[str, tuple] = {}
        for cid, summary in (items or {}).items():
            self[cid] = summary

    def __setitem__(self, cid: str, summary: dict) -> None:
        """Keep ``summary`` (a plain JSON-ready record) under the case id ``cid``."""
        self.keep(cid, summary)

    def keep(self, cid: str, summary: dict) -> dict:
        """Keep ``summary`` under ``cid``; returns a dict equal to what reading it gives (``summary``
        itself when it is kept exactly, its JSON read back otherwise), so its reader needs no second read."""
        keys = tuple(summary)
        keys = self._shapes.setdefault(keys, keys)
        values = list(summary.values())
        try:
            blob = marshal.dumps(values)
            exact = marshal.loads(blob) == values  # marshal writes a NumPy scalar as its bytes: refused here
        except ValueError:
            exact = False
        self._data[cid] = (keys, blob) if exact else (None, json.dumps(summary))  # else its JSON text
        return summary if exact else self[cid]

    def __getitem__(self, cid: str) -> dict:
        """A fresh dict equal to the summary kept under ``cid`` (``KeyError`` if none)."""
        keys, blob = self._data[cid]
        return json.loads(blob) if keys is None else dict(zip(keys, marshal.loads(blob)))

    def __contains__(self, cid) -> bool:
        """Whether a summary is kept under ``cid``."""
        return cid in self._data

    def __len__(self) -> int:
        """The number of summaries kept."""
        return len(self._data)

    def __iter__(self):
        """The case ids, in the order their summaries were kept."""
        return iter(self._data)

    def get(self, cid, default=None):
        """The summary under ``cid`` (a fresh dict), or ``default``."""
        return self[cid] if cid in self._data else default


def widen(widths: dict, summary: dict) -> bool:
    """Take one more case's ``summary`` into ``widths`` (:func:`table_widths`' rule); whether they changed."""
    changed = False
    get = widths.get
    for k, v in summary.items():
        w = get(k, widths)  # widths itself: the key is new
        if (type(v) is list and type(w) is int and len(v) <= w) or (type(v) is float and w is None):
            continue  # the common cases: a vector no longer than its column's width, a known scalar
        if k == "status" or k in TABLE_SKIP:
            continue
        if isinstance(v, dict):
            new = "json"
        elif isinstance(v, (list, tuple)):
            new = max(len(v), w if isinstance(w, int) else 0)
        elif w is widths:
            new = None
        else:
            continue
        if new != w or w is widths:
            widths[k] = new
            changed = True
    return changed


def table_widths(sw: Sweep, summaries) -> dict:
    """The flattened width of each summary key over all cases (``None`` scalar, ``"json"`` a table)."""
    widths: dict[str, int | None | str] = {}
    for sc in sw.cases:
        widen(widths, summaries[sc.id])
    return widths


def table_row(sw: Sweep, sc, s: dict, widths: dict, names: bool = True) -> tuple[list | None, list]:
    """``(columns, row)`` of the case ``sc`` with summary ``s`` (see :func:`results_table`).

    ``columns`` is ``None`` when ``names`` is false (a streamed row below the header: the names are
    not built).  A vector is flattened to ``KEY_1..KEY_n`` (its own length; a missing one to the
    width's ``None`` cells), a table (width ``"json"``) is its sorted JSON text.
    """
    cols = ["case_id"] if names else None
    row = _head(sw, sc, s["status"], cols)
    get = s.get
    for k, w in widths.items():
        v = get(k)
        if w == "json":
            row.append(None if v is None else json.dumps(v, sort_keys=True))
            if names:
                cols.append(k)
        else:
            _flat_into(row, cols, k, v, w)
    return cols, row


def _head(sw: Sweep, sc, status, cols: list | None) -> list:
    """The cells of a row before the summary's: id, grid point, sample, swept inputs, status (and their
    names appended to ``cols`` unless ``None``)."""
    row = [sc.id]
    names = cols is not None
    if sw.axes:
        row.append(sc.grid_point)
        if names:
            cols.append("grid_point")
    if sw.samples:
        row.append(sc.sample)
        if names:
            cols.append("sample")
    inputs = sc.inputs
    for k in [k for k, _ in sw.axes] + [v.key for v in sw.vary]:
        v = inputs[k]
        _flat_into(row, cols, k, v, len(v) if isinstance(v, (list, tuple)) else None)
    row.append(status)
    if names:
        cols.append("status")
    return row


def streamed_cells(sw: Sweep, sc, s: dict, texts: dict | None, widths: dict) -> list:
    """``csv_cells(table_row(sw, sc, s', widths, names=False)[1])`` in one pass, where ``s'`` is ``s``
    with the float texts of ``texts`` in (``_with_texts``): a streamed row of :class:`StreamedTable`.

    ``texts`` (``{key: repr text or list of them}``, :func:`~spacerobot.sweep.chunks.record_line`) is
    taken for a scalar or vector column; a ``"json"`` one writes its value's sorted JSON, the
    :class:`~spacerobot.sweep.chunks.SortedJSON` of ``texts`` when there is one (a table's text in a
    vector column gives the ``None`` cells a table gives there).
    """
    cells = csv_cells(_head(sw, sc, s["status"], None))
    get, tget = s.get, (texts or {}).get
    for k, w in widths.items():
        v = get(k)
        t = tget(k)
        if w == "json":  # record_line's SortedJSON when it wrote the table, else its sorted JSON
            cells.append(t if type(t) is SortedJSON else None if v is None else json.dumps(v, sort_keys=True))
            continue
        if t is not None:
            v = t
        if w is None:  # _flat_into's scalar: the value itself, as csv_cells writes it
            cells.append(v if type(v) is float or type(v) is str else _csv_cell(v))
        elif type(v) is list and (t is not None or all(type(x) is float for x in v)):
            cells.extend(v)  # texts or floats: csv_cells keeps both as they are
        elif isinstance(v, (list, tuple)):
            cells.extend(map(_csv_cell, v))
        else:
            cells.extend([None] * w)
    return cells


def _csv_cell(v):
    """One cell of :func:`csv_cells`."""
    return v if type(v) is float else _cell(v) if isinstance(v, (bool, list, tuple)) else v


def _flat_into(row: list, cols: list | None, prefix: str, value, width: int | None) -> None:
    """Append ``value``'s cells to ``row`` (and their names to ``cols`` unless ``None``): itself for
    ``width`` None, else its elements (``width`` ``None`` cells when it is not a vector) as
    ``PREFIX_1..``."""
    if width is None:
        row.append(value)
        if cols is not None:
            cols.append(prefix)
        return
    n = len(row)
    if isinstance(value, (list, tuple)):
        row.extend(value)
    else:
        row.extend([None] * width)
    if cols is not None:
        cols.extend([f"{prefix}_{i + 1}" for i in range(len(row) - n)])


def table_rows(sw: Sweep, summaries, widths: dict):
    """``(columns, row)`` of each case in sweep order (see :func:`results_table`), one summary read at a time."""
    for sc in sw.cases:
        yield table_row(sw, sc, summaries[sc.id], widths)


def csv_cells(row: list) -> list:
    """A row as ``csv.writer`` writes ``results.csv``: it writes a float as its repr, an int or str as str,
    None as "" (``_cell``'s text for those); booleans and vectors are given as ``_cell``'s text."""
    return [_csv_cell(v) for v in row]


def write_csv(path, sw: Sweep, summaries) -> None:
    """``results.csv`` (:func:`csv_text`'s bytes) written row by row, atomically: the table is never all in memory."""
    from ..study.output import temp_name

    widths = table_widths(sw, summaries)
    tmp = temp_name(path)
    try:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            header = True
            for columns, row in table_rows(sw, summaries, widths):
                if header:
                    w.writerow(columns)
                    header = False
                w.writerow(csv_cells(row))
            if header:
                w.writerow([])
            f.flush()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class StreamedTable:
    """``results.csv`` written while the sweep runs, in sweep order, as each case's summary arrives.

    :meth:`advance` writes the rows of the cases whose summaries are in
    (chunks finish nearly in order, so few wait), each with the widths of
    the cases up to it, and keeps what the report and figures need of it
    (:class:`MainMetrics`, status, window).  The widths of all cases are
    the widths of the last (:func:`widen` is monotone); when a case widens
    them, the rows before it were written too narrow, so the table is
    dropped and ``finish`` says so (the caller writes it the whole way,
    :func:`write_csv`).  The file is a temporary name of the output rule
    until :meth:`commit` renames it, so ``results.csv`` is complete or
    absent, as :func:`write_csv`'s.

    Parameters
    ----------
    path : Path
        ``DIR/results.csv``.
    sw : Sweep
    summaries : Summaries
        Filled as chunks finish.
    """

    def __init__(self, path, sw: Sweep, summaries):
        from ..study.output import temp_name

        self.path, self.sw, self.summaries = Path(path), sw, summaries
        self.widths: dict = {}
        self.next = 0
        self.metrics: list[MainMetrics] = []
        self.statuses: list[str] = []
        self.settles: set = set()
        self.tmp = temp_name(self.path)
        self.file = open(self.tmp, "w", newline="", encoding="utf-8")
        self.writer = csv.writer(self.file, lineterminator="\n")

    def advance(self, fresh: dict | None = None, texts: dict | None = None) -> None:
        """Write the rows of the next cases in sweep order whose summaries are in.

        Parameters
        ----------
        fresh : dict, optional
            ``{case id: summary}`` just kept (:meth:`Summaries.keep`'s dicts), read instead of the store.
        texts : dict, optional
            ``{case id: {key: repr text}}`` of those summaries' floats
            (:func:`~spacerobot.sweep.chunks.record_line`), written as the cells of those floats.
        """
        cases, summaries, fresh, texts = self.sw.cases, self.summaries, fresh or {}, texts or {}
        while self.next < len(cases) and cases[self.next].id in summaries:
            sc = cases[self.next]
            s = fresh.get(sc.id)
            if s is None:
                s = summaries[sc.id]
            self.metrics.append(MainMetrics(main_metrics(s)))
            self.statuses.append(s["status"])
            self.settles.add(s.get("settle_after_s"))
            if self.writer is not None:
                if widen(self.widths, s) and self.next:  # the rows above are narrower than the table: drop it
                    self.drop()
                else:
                    if not self.next:  # the header and the first row, with the column names
                        t = texts.get(sc.id)
                        columns, row = table_row(self.sw, sc, s if t is None else _with_texts(s, t, self.widths),
                                                 self.widths)
                        self.writer.writerow(columns)
                        self.writer.writerow(csv_cells(row))
                    else:
                        self.writer.writerow(streamed_cells(self.sw, sc, s, texts.get(sc.id), self.widths))
            self.next += 1

    def complete(self) -> bool:
        """Every case's row is written (none widened the table)."""
        return self.writer is not None and self.next == len(self.sw.cases) and self.next > 0

    def commit(self) -> None:
        """Rename the complete table to ``results.csv`` (:meth:`complete` must hold)."""
        self.file.close()
        os.replace(self.tmp, self.path)
        self.writer = None

    def drop(self) -> None:
        """Close and remove the temporary table (safe to call twice)."""
        self.writer = None
        if not self.file.closed:
            self.file.close()
        self.tmp.unlink(missing_ok=True)


def _with_texts(s: dict, texts: dict, widths: dict) -> dict:
    """``s`` with the floats of ``texts`` given as their ``repr`` texts (what ``csv.writer`` writes for them),
    where their column is a scalar or a vector (a ``"json"`` column writes its value's JSON)."""
    out = dict(s)
    for k, t in texts.items():
        if widths.get(k, "json") != "json":
            out[k] = t
    return out


def results_table(sw: Sweep, summaries: dict[str, dict]) -> tuple[list[str], list[list]]:
    """Columns and rows of ``results.csv``, one row per case in sweep order.

    Columns: ``case_id``, ``grid_point`` and/or ``sample``, every swept input
    (vectors flattened to ``KEY_1..KEY_n``), ``status``, then every summary
    metric flattened the same way (e.g. ``max_abs_joint_error_after_settle_1``);
    dict-valued entries (``diverged_values``, ``notes``) are JSON text.
    ``sim_wall_s`` is left out so that repeated runs give identical tables.
    """
    widths = table_widths(sw, summaries)
    rows, columns = [], None
    for cols, row in table_rows(sw, summaries, widths):
        if columns is None:
            columns = cols
        rows.append(row)
    return columns, rows


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return json.dumps(v)
    return str(v)


def csv_text(columns: list[str], rows: list[list]) -> str:
    """``results.csv`` text: floats as ``repr`` (they read back bit for bit), empty cells for missing values."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(v) for v in r])
    return buf.getvalue()


def parquet_bytes(columns: list[str], rows: list[list]) -> bytes | None:
    """``results.parquet`` contents, or ``None`` when pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for j, c in enumerate(columns):
        col = [r[j] for r in rows]
        if any(isinstance(v, (list, tuple)) for v in col):
            col = [None if v is None else json.dumps(v) for v in col]
        data[c] = col
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(data), buf)
    return buf.getvalue().to_pybytes()


Z_95 = 1.959963984540054
"""``scipy.special.ndtri(0.975)``: the two-sided 95 % normal quantile of :func:`wilson_interval`."""


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (docs/theory.md §9).

    The operations of ``scipy.stats.binomtest``'s
    ``proportion_ci(method="wilson")`` (Newcombe 1998, without continuity
    correction), so its numbers bit for bit (tests/test_sweep_fast.py),
    without importing ``scipy.stats`` (a second of a sweep's start-up):
    ``center = (2 n p + z²) / (2 (n + z²))``, ``delta = z / (2 (n + z²))
    sqrt(4 n p q + z²)``, the bounds ``center ∓ delta``, 0 when ``k = 0``
    and 1 when ``k = n``.

    Parameters
    ----------
    k, n : int
        Successes and trials, ``0 <= k <= n``.
    confidence : float
        Confidence level of the interval (0.95: z = 1.96).

    Returns
    -------
    (float, float)
        Lower and upper bound; ``(0, 1)`` when ``n = 0``.
    """
    if n == 0:
        return 0.0, 1.0
    k, n = int(k), int(n)
    if confidence == 0.95:
        z = Z_95
    else:
        from scipy.special import ndtri

        z = float(ndtri(0.5 + 0.5 * confidence))
    p = k / n
    denom = 2 * (n + z**2)
    center = (2 * n * p + z**2) / denom
    q = 1 - p
    delta = z / denom * math.sqrt(4 * n * p * q + z**2)
    lo = 0.0 if k == 0 else center - delta
    hi = 1.0 if k == n else center + delta
    return float(lo), float(hi)


def largest(v) -> float:
    """``float(np.max(v))`` of a summary vector, NaN for none or an empty one, without NumPy's array.

    Python's ``max`` picks an element of the largest value, NumPy's too: the same float but for a tie
    of 0.0 and -0.0 (NumPy's pick is taken then) and a NaN, which NumPy's max returns.

    Parameters
    ----------
    v : list of float or None

    Returns
    -------
    float
    """
    if not v:
        return math.nan
    m = max(v)
    if m == 0.0:
        return float(np.max(v))
    return math.nan if any(map(math.isnan, v)) else float(m)


def main_metrics(summary: dict) -> dict[str, float]:
    """The metrics the figures and the report use: max over joints of the error after the case's
    ``metrics.settle_after`` (``max_abs_joint_error_after_settle``), base attitude deviation, peak ``|u|``,
    and capture success.

    NaN where a metric is missing or the case did not run to the end (a
    missed capture did: its tracking and attitude count).  ``capture_success``
    is 1.0 for a capture case with ``status = "ok"`` (within the
    ``[target]`` tolerances), 0.0 for any other capture case (missed,
    diverged, ...), NaN for a case without the capture planner.
    """
    ok = summary.get("status") in METRIC_STATUSES
    out = {
        "tracking_error_after_settle_rad": largest(summary.get("max_abs_joint_error_after_settle")),
        "base_attitude_max_deviation_rad": summary.get("base_attitude_max_deviation"),
        "peak_abs_u_Nm": largest(summary.get("peak_abs_u")),
    }
    out = {k: (float(v) if ok and v is not None else math.nan) for k, v in out.items()}
    capture = summary.get("planner_mode") == "capture" or "capture_time_s" in summary
    success = summary.get("status") == "ok" and summary.get("capture_within_tolerance") is True
    out["capture_success"] = (1.0 if success else 0.0) if capture else math.nan
    return out


class MainMetrics:
    """:func:`main_metrics` of one case in four slots (a sweep keeps one per case for the report and figures).

    Read like the dict: ``m["peak_abs_u_Nm"]``, ``m.get("capture_success", nan)``.
    """

    __slots__ = ("tracking_error_after_settle_rad", "base_attitude_max_deviation_rad", "peak_abs_u_Nm",
                 "capture_success")

    def __init__(self, metrics: dict):
        for k in self.__slots__:
            setattr(self, k, metrics[k])

    def __getitem__(self, key: str) -> float:
        """The metric named ``key`` (``KeyError`` for another name)."""
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def get(self, key: str, default=None):
        """The metric named ``key``, or ``default`` for another name."""
        return getattr(self, key, default) if key in self.__slots__ else default


def within_report(metrics: list[dict], report: dict) -> dict:
    """Fractions of cases within the tracking and attitude thresholds, with Wilson 95 % intervals.

    A diverged case, or one whose metric is missing, counts as outside.  When
    the cases use the capture planner, ``capture`` counts the captures within
    the ``[target]`` tolerances (a missed or diverged case counts as outside)
    and ``all`` the cases within all three.
    """
    n = len(metrics)
    tr = np.array([m["tracking_error_after_settle_rad"] for m in metrics], float)
    at = np.array([m["base_attitude_max_deviation_rad"] for m in metrics], float)
    cap = np.array([m.get("capture_success", math.nan) for m in metrics], float)
    tests = {
        "tracking": tr <= report["tracking_rad"],
        "attitude": at <= report["attitude_rad"],
    }
    tests["both"] = tests["tracking"] & tests["attitude"]
    if np.isfinite(cap).any():
        tests["capture"] = cap == 1.0
        tests["all"] = tests["both"] & tests["capture"]
    out = {"thresholds": dict(report), "cases": n}
    for name, ok in tests.items():
        k = int(ok.sum())
        lo, hi = wilson_interval(k, n)
        out[name] = {"within": k, "fraction": k / n if n else math.nan, "ci95_wilson": [lo, hi]}
    return out
