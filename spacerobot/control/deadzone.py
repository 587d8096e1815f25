"""Joint dead-zone actuator (theory.md eqs. (2)-(6))."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import check_positive_vector, check_vector, show


@dataclass(frozen=True)
class DeadZone:
    """Per-joint dead zone ``tau = DZ(u)``, eq. (2), with equal slopes.

    Parameters
    ----------
    k : array_like, shape (3,)
        Slopes ``k_i = k_ri = k_li > 0`` [-].
    d_plus : array_like, shape (3,), [N m]
        Right breakpoints ``d_i+ > 0``.
    d_minus : array_like, shape (3,), [N m]
        Left breakpoints ``d_i- < 0``.
    """

    k: tuple = (1.0, 1.0, 1.0)
    d_plus: tuple = (35.0, 45.0, 15.0)
    d_minus: tuple = (-35.0, -45.0, -15.0)

    def __post_init__(self):
        k = check_positive_vector(self.k, None, "k")
        d_plus = check_positive_vector(self.d_plus, k.size, "d_plus")
        d_minus = check_vector(self.d_minus, k.size, "d_minus")
        bad = np.flatnonzero(d_minus >= 0)
        if bad.size:
            raise ValueError(f"d_minus[{bad[0]}]: must be < 0, got {show(d_minus[bad[0]])}")
        for name, v in (("k", k), ("d_plus", d_plus), ("d_minus", d_minus)):
            object.__setattr__(self, name, tuple(float(x) for x in v))

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Delivered torque ``tau = DZ(u)``, eq. (2).

        Parameters
        ----------
        u : ndarray, shape (3,), [N m]
            Commanded input.

        Returns
        -------
        ndarray, shape (3,), [N m]
            A NaN entry of ``u`` gives NaN (never a silent zero torque).
        """
        k, dp, dm = (np.asarray(a) for a in (self.k, self.d_plus, self.d_minus))
        u = np.asarray(u, dtype=float)
        return np.where(u > dp, k * (u - dp), np.where(u < dm, k * (u - dm), np.where(np.isnan(u), u, 0.0)))

    def disturbance(self, u: np.ndarray) -> np.ndarray:
        """``delta(u)`` in ``tau = k u + delta(u)``, eqs. (3)-(4)."""
        k, dp, dm = (np.asarray(a) for a in (self.k, self.d_plus, self.d_minus))
        return np.where(u > dp, -k * dp, np.where(u < dm, -k * dm, -k * u))

    @property
    def delta_max(self) -> np.ndarray:
        """Bound ``|delta_i| <= max(k_i d_i+, -k_i d_i-)``, eq. (6) [N m]."""
        k = np.asarray(self.k)
        return np.maximum(k * np.asarray(self.d_plus), -k * np.asarray(self.d_minus))
