"""Tables on disk: time series and sweep results as CSV, Parquet and MATLAB ``.mat`` (``[output] formats``).

- ``csv`` (the default): text, floats as ``%.17g`` (time series) or ``repr``
  (sweep results), so they read back bit for bit.
- ``parquet``: one float64 column per CSV column (pyarrow, the ``parquet``
  extra: ``pip install 'spacerobot[parquet]'``).
- ``mat``: MATLAB 5 files (``scipy.io.savemat``): one struct per case whose
  fields are the CSV's column names; a name that is not a MATLAB identifier
  is made one (:func:`matlab_name`).

All three hold the same numbers: a test reads each back and compares it with
the CSV.
"""
from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

FORMATS = ("csv", "parquet", "mat")
"""Values of ``[output] formats``."""
MATLAB_NAME_MAX = 63
"""Longest MATLAB variable or field name (``namelengthmax``)."""


def have_pyarrow() -> bool:
    """pyarrow is importable (the ``parquet`` format needs it)."""
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def check_formats(formats) -> tuple[str, ...]:
    """``formats`` as a tuple of :data:`FORMATS`, each once.

    Raises
    ------
    ValueError
        ``formats: ...`` for an unknown or repeated format, an empty list, or
        ``parquet`` without pyarrow installed.
    """
    from .._validate import show

    if isinstance(formats, str) or not isinstance(formats, (list, tuple)) or not formats:
        raise ValueError(f"formats: expected a non-empty list of {', '.join(map(repr, FORMATS))}, got {show(formats)}")
    out = []
    for f in formats:
        if f not in FORMATS:
            raise ValueError(f"formats: each must be one of {', '.join(FORMATS)}, got {show(f)}")
        if f in out:
            raise ValueError(f"formats: {show(f)} is listed twice")
        out.append(f)
    if "parquet" in out and not have_pyarrow():
        raise ValueError("formats: 'parquet' needs pyarrow, which is not installed (pip install 'spacerobot[parquet]')")
    return tuple(out)


def matlab_name(name: str, prefix: str = "case_") -> str:
    """A MATLAB identifier for ``name``: other characters become ``_``, ``prefix`` when it does not start with a letter.

    ``adc_on`` stays ``adc_on``; ``3f2a-b`` becomes ``case_3f2a_b``;
    ``controller.options.kp`` becomes ``controller_options_kp``.
    """
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not out[:1].isalpha():
        out = prefix + out
    return out[:MATLAB_NAME_MAX]


def unique_matlab_names(names) -> list[str]:
    """:func:`matlab_name` of each, with ``_2``, ``_3``... appended where two would clash."""
    seen, out = set(), []
    for n in names:
        base = m = matlab_name(n)
        i = 1
        while m in seen:
            i += 1
            m = f"{base[:MATLAB_NAME_MAX - len(str(i)) - 1]}_{i}"
        seen.add(m)
        out.append(m)
    return out


def struct_of(columns: list[str], table: np.ndarray) -> dict:
    """A MATLAB struct (a dict) of a numeric table: field = column name, value = that column (float64, m x 1)."""
    fields = unique_matlab_names(columns)
    return {f: np.ascontiguousarray(table[:, j], dtype=float).reshape(-1, 1) for j, f in enumerate(fields)}


def csv_bytes(columns: list[str], table: np.ndarray) -> bytes:
    """A numeric table as CSV: a header line, then rows with ``%.17g`` (exact round trip)."""
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
    return buf.getvalue().encode()


def parquet_table_bytes(columns: list[str], table: np.ndarray) -> bytes:
    """A numeric table as Parquet: one float64 column per name."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = pa.table({c: pa.array(np.ascontiguousarray(table[:, j], dtype=float)) for j, c in enumerate(columns)})
    buf = pa.BufferOutputStream()
    pq.write_table(data, buf)
    return buf.getvalue().to_pybytes()


def mat_bytes(structs: dict[str, dict]) -> bytes:
    """A ``.mat`` file (MATLAB 5) holding one struct per entry; names made MATLAB identifiers."""
    from scipy.io import savemat

    names = unique_matlab_names(list(structs))
    buf = io.BytesIO()
    savemat(buf, {n: s for n, s in zip(names, structs.values())}, long_field_names=True, do_compression=True,
            oned_as="column")
    return buf.getvalue()


def write_timeseries(directory: Path, stem: str, columns: list[str], table: np.ndarray, formats) -> list[str]:
    """Write ``<stem>.csv`` and/or ``<stem>.parquet`` of one case; returns the file names written.

    The ``mat`` format is written for all cases together by :func:`mat_bytes`.
    """
    written = []
    if "csv" in formats:
        (Path(directory) / f"{stem}.csv").write_bytes(csv_bytes(columns, table))
        written.append(f"{stem}.csv")
    if "parquet" in formats:
        (Path(directory) / f"{stem}.parquet").write_bytes(parquet_table_bytes(columns, table))
        written.append(f"{stem}.parquet")
    return written


def results_struct(columns: list[str], rows: list[list]) -> dict:
    """The sweep's ``results`` struct: a numeric column as float64 (missing: NaN), any other as a cell array of text."""
    out = {}
    for j, f in enumerate(unique_matlab_names(columns)):
        col = [r[j] for r in rows]
        numeric = all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in col)
        if numeric:
            out[f] = np.array([np.nan if v is None else float(v) for v in col], dtype=float).reshape(-1, 1)
        else:
            cells = np.empty((len(col), 1), dtype=object)
            for i, v in enumerate(col):
                cells[i, 0] = "" if v is None else (("true" if v else "false") if isinstance(v, bool) else str(v))
            out[f] = cells
    return out
