"""Argument checks shared by the public API and the config: one-line ``ValueError`` naming the argument.

Every message has the form ``NAME[: or [i]:] what is wrong, got VALUE``, with
values written as TOML would write them (:func:`show`), so the config layer
reports exactly the same text behind its ``section.`` prefix.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
from pathlib import Path

import numpy as np

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029\udc80-\udcff]")
SHOW_MAX = 80
"""Longest echoed value in a message [characters]; longer ones are cut with '...'."""


def read_limited(path: Path, limit: int, what: str) -> bytes:
    """The bytes of ``path``, refusing a file over ``limit`` bytes (or an endless one, ``/dev/zero``) unread.

    Raises
    ------
    OSError
        The file cannot be opened or read.
    ValueError
        ``PATH: larger than ... (the limit of WHAT)``.
    """
    with open(path, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{path}: larger than {limit >> 20} MiB, the limit of {what}")
    return data


class Interrupt(BaseException):
    """Base of the exceptions that stop a run from outside it (SIGTERM, a sweep's stop flag).

    Never caught as an error of user code: a controller that is running when
    one arrives lets it through, as it does :class:`KeyboardInterrupt`.
    """


def one_line(text: str) -> str:
    """``text`` with newlines and other control characters escaped (``\\n``, ``\\x1b``, ...).

    A byte of a file name that is not UTF-8 (decoded by ``os.fsdecode`` as a
    lone surrogate, U+DC80..U+DCFF) is written ``\\xNN``, the byte itself.
    """
    def esc(m):
        c = m.group(0)
        if "\udc80" <= c <= "\udcff":
            return f"\\x{ord(c) - 0xdc00:02x}"
        return {"\n": "\\n", "\r": "\\r", "\t": "\\t"}.get(c, f"\\x{ord(c):02x}" if ord(c) < 256 else f"\\u{ord(c):04x}")

    return _CONTROL.sub(esc, text)


def path_text(path) -> str:
    """``path`` as text any file can hold: a byte that is not UTF-8 is written ``\\xNN`` (see :func:`one_line`)."""
    return os.fsencode(path).decode("utf-8", "backslashreplace")


def toml_value(value) -> str:
    """``value`` written as a TOML value (``true``, ``"text"``, ``1.5``, ``[1.0, 2.0]``, ``{a = 1}``).

    Raises
    ------
    TypeError
        For a value TOML cannot hold (e.g. ``None``).
    """
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # round-trips; 'inf', '-inf', 'nan' are TOML too
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def show(value) -> str:
    """``value`` as TOML would write it (``true``, ``"text"``, ``[1.0, 2.0]``), on one line, at most :data:`SHOW_MAX` chars."""
    try:
        text = one_line(toml_value(value))
    except TypeError:
        text = one_line(repr(value))
    return text if len(text) <= SHOW_MAX else text[: SHOW_MAX - 3] + "..."


def _as_real_array(value, name: str) -> np.ndarray:
    if value is None or isinstance(value, (str, bytes, dict)):
        raise ValueError(f"{name}: must be a real number or numeric vector, got {show(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a real number or numeric vector, got {show(value)}") from None
    if raw.dtype.kind not in "iuf":
        what = "real (not complex)" if raw.dtype.kind == "c" else "numeric"
        raise ValueError(f"{name}: must be {what}, got {show(value)}")
    return np.array(raw, dtype=float)  # a contiguous copy; 0-d stays 0-d


def check_vector(value, size: int | None, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size``.

    Parameters
    ----------
    value : array_like
    size : int or None
        Required length; ``None`` accepts any non-empty length.
    name : str
        Argument name used in the error message.

    Raises
    ------
    ValueError
        If the value is ``None``, a string, boolean, complex or otherwise not
        real numbers, not 1-D, has the wrong length, or holds NaN or Inf.
    """
    arr = _as_real_array(value, name)
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size) or arr.size == 0:
        want = f"shape ({size},)" if size is not None else "a non-empty 1-D vector"
        raise ValueError(f"{name}: must have {want}, got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}]: must be finite, got {show(arr[bad[0]])}")
    return arr


def check_positive_vector(value, size: int | None, name: str, allow_zero: bool = False) -> np.ndarray:
    """Like :func:`check_vector`, and every entry must be > 0 (>= 0 with ``allow_zero``)."""
    arr = check_vector(value, size, name)
    bad = np.flatnonzero(arr < 0 if allow_zero else arr <= 0)
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}]: must be {'>=' if allow_zero else '>'} 0, got {show(arr[bad[0]])}")
    return arr


def check_scalar(value, name: str, low: float | None = None, high: float | None = None,
                 low_open: bool = True, high_open: bool = True) -> float:
    """Return ``value`` as a finite float inside the given bounds.

    Parameters
    ----------
    value : float
    name : str
    low, high : float, optional
        Bounds; ``None`` for none.
    low_open, high_open : bool
        Exclude the bound itself (``>`` / ``<``) when true.

    Raises
    ------
    ValueError
        ``name: must be ..., got VALUE``.
    """
    arr = _as_real_array(value, name)
    if arr.ndim != 0:
        raise ValueError(f"{name}: must be a single number, got {show(value)}")
    v = float(arr)
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {show(v)}")
    lo_ok = low is None or (v > low if low_open else v >= low)
    hi_ok = high is None or (v < high if high_open else v <= high)
    if not (lo_ok and hi_ok):
        parts = []
        if low is not None:
            parts.append(f"{show(float(low))} {'<' if low_open else '<='} {name}")
        if high is not None:
            parts.append(f"{'<' if high_open else '<='} {show(float(high))}")
        cond = " ".join(parts) if low is not None else f"{name} {parts[0]}"
        raise ValueError(f"{name}: must satisfy {cond}, got {show(v)}")
    return v


class CLIParser(argparse.ArgumentParser):
    """``argparse`` whose usage errors are one line, ``error: ... (see --help)``, and exit 2."""

    def error(self, message):  # noqa: D102 - argparse's hook
        sys.stderr.write(one_line(f"error: {message} (see {self.prog} --help)") + "\n")
        sys.exit(2)
