"""Physical parameters of the free-floating robot (paper.md Table 1, §8.5)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._validate import check_positive_vector, check_vector


@dataclass(frozen=True)
class RobotParams:
    """Lengths, CoM offsets, masses and inertias of base + arm links.

    Field order equals derive's parameter symbol order
    ``l0..ln, b1..bn, m0..mn, J0..Jn`` (see ``PARAM_NAMES``).

    Parameters
    ----------
    lengths : sequence of float, length n+1, [m]
        ``l0`` (base CoM to joint O1), then the link lengths ``l1..ln``.
    com_offsets : sequence of float, length n, [m], optional
        ``b_i``, distance from joint O_i to the CoM of link i; must lie in
        ``[0, l_i]``.  Default ``l_i / 2`` (paper.md §1 [A]).
    masses : sequence of float, length n+1, [kg]
        ``m0..mn``; all > 0.  The paper's m3 = 2.19 is read as 21.9
        (paper.md §6 item 12).
    inertias : sequence of float, length n+1, [kg m^2]
        ``J0..Jn``, planar moments about each CoM; all > 0.

    Raises
    ------
    ValueError
        Naming the offending field, for wrong lengths, non-finite values,
        non-positive lengths/masses/inertias or offsets outside the link.
    """

    lengths: tuple = (0.50, 0.36, 0.86, 0.64)
    com_offsets: tuple | None = None
    masses: tuple = (1430.0, 35.0, 22.5, 21.9)
    inertias: tuple = (7090.0, 0.42, 0.94, 0.63)
    n_links: int = field(init=False)

    def __post_init__(self):
        lengths = check_positive_vector(self.lengths, None, "lengths")
        n = lengths.size - 1
        if n < 1:
            raise ValueError(f"lengths must hold l0 and at least one link length, got {lengths.size} value(s)")
        if self.com_offsets is None:
            com = lengths[1:] / 2
        else:
            com = check_vector(self.com_offsets, n, "com_offsets")
            for i, (b, l) in enumerate(zip(com, lengths[1:]), start=1):
                if not 0.0 <= b <= l:
                    raise ValueError(f"com_offsets: b{i} = {b} lies outside the link [0, l{i} = {l}]")
        masses = check_positive_vector(self.masses, n + 1, "masses")
        inertias = check_positive_vector(self.inertias, n + 1, "inertias")
        for name, value in (("lengths", lengths), ("com_offsets", com), ("masses", masses), ("inertias", inertias)):
            object.__setattr__(self, name, tuple(float(v) for v in value))
        object.__setattr__(self, "n_links", n)

    @property
    def total_mass(self) -> float:
        """``M = sum m_i`` [kg] (paper.md §1, D11 = D22 = M)."""
        return math.fsum(self.masses)

    def as_array(self) -> np.ndarray:
        """Parameters as the kernels' ``p`` array, shape (4n + 3,)."""
        return np.array(self.lengths + self.com_offsets + self.masses + self.inertias, dtype=float)

    @classmethod
    def names(cls, n_links: int = 3) -> tuple[str, ...]:
        """Symbol names in :meth:`as_array` order."""
        r = range(n_links + 1)
        return tuple(
            [f"l{i}" for i in r] + [f"b{i}" for i in r if i] + [f"m{i}" for i in r] + [f"J{i}" for i in r]
        )
