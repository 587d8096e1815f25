"""Argument checks shared by the public API: one-line ``ValueError`` naming the argument."""
from __future__ import annotations

import numpy as np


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
        If the value is not numeric, not 1-D, has the wrong length, or holds
        NaN or Inf.
    """
    try:
        arr = np.ascontiguousarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric vector, got {value!r}") from None
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size) or arr.size == 0:
        want = f"shape ({size},)" if size is not None else "a non-empty 1-D vector"
        raise ValueError(f"{name} must have {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_positive_vector(value, size: int | None, name: str) -> np.ndarray:
    """Like :func:`check_vector`, and every entry must be > 0."""
    arr = check_vector(value, size, name)
    bad = np.flatnonzero(arr <= 0)
    if bad.size:
        raise ValueError(f"{name} must be > 0, got {name}[{bad[0]}] = {arr[bad[0]]}")
    return arr
