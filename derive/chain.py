"""Symbolic description of a planar free-floating serial chain.

A chain is a free-floating base B0 followed by ``n_links`` revolute links
B1..Bn (docs/theory.md §1.1).  Everything here is data: the paper's 3-link robot is
``PlanarChain(n_links=3)``, an N-link arm is ``PlanarChain(n_links=N)``.

Symbol order (the contract between ``derive`` and the runtime)
--------------------------------------------------------------
state ``q``   : x0, y0, th0, th1, ..., thn          (docs/theory.md §1.1)
rates ``qd``  : dx0, dy0, dth0, dth1, ..., dthn
params ``p``  : l0..ln, b1..bn, m0..mn, J0..Jn      (docs/theory.md §1.1; §9 the paper's values)
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp


@dataclass(frozen=True)
class PlanarChain:
    """A planar free-floating base with ``n_links`` revolute links.

    Parameters
    ----------
    n_links : int
        Number of arm links (3 in the paper).

    Notes
    -----
    Geometry (docs/theory.md §1.1; the readings of the paper in §9): joint angles are relative,
    ``phi_i = th0 + th1 + ... + thi``; the CoM ``C_i`` of link ``i`` lies on
    its x axis at distance ``b_i`` from joint ``O_i``; ``O_1`` lies on the base
    x axis at distance ``l0`` from the base CoM; the end effector is the tip
    of the last link.
    """

    n_links: int = 3

    def __post_init__(self):
        if self.n_links < 1:
            raise ValueError(f"n_links must be >= 1, got {self.n_links}")

    # ----------------------------------------------------------------- symbols
    @property
    def n_q(self) -> int:
        """Number of generalized coordinates, 3 base + ``n_links`` joints."""
        return 3 + self.n_links

    @cached_property
    def q(self) -> tuple[sp.Symbol, ...]:
        """Generalized coordinates ``[x0, y0, th0, th1..thn]``."""
        return sp.symbols(["x0", "y0"] + [f"th{i}" for i in range(self.n_links + 1)], real=True)

    @cached_property
    def qd(self) -> tuple[sp.Symbol, ...]:
        """Generalized rates, same order as :attr:`q` with a ``d`` prefix."""
        return sp.symbols([f"d{s.name}" for s in self.q], real=True)

    @cached_property
    def lengths(self) -> tuple[sp.Symbol, ...]:
        """``l0`` (base CoM to O1) and the link lengths ``l1..ln`` [m]."""
        return sp.symbols([f"l{i}" for i in range(self.n_links + 1)], positive=True)

    @cached_property
    def com_offsets(self) -> tuple[sp.Symbol, ...]:
        """``b1..bn``: distance from joint O_i to the CoM C_i [m]."""
        return sp.symbols([f"b{i}" for i in range(1, self.n_links + 1)], positive=True)

    @cached_property
    def masses(self) -> tuple[sp.Symbol, ...]:
        """``m0..mn`` [kg]."""
        return sp.symbols([f"m{i}" for i in range(self.n_links + 1)], positive=True)

    @cached_property
    def inertias(self) -> tuple[sp.Symbol, ...]:
        """``J0..Jn``, planar moments of inertia about each CoM [kg m^2]."""
        return sp.symbols([f"J{i}" for i in range(self.n_links + 1)], positive=True)

    @cached_property
    def params(self) -> tuple[sp.Symbol, ...]:
        """All parameters in run-time array order."""
        return self.lengths + self.com_offsets + self.masses + self.inertias

    # --------------------------------------------------------------- geometry
    @cached_property
    def joint_angles(self) -> tuple[sp.Symbol, ...]:
        """``th0..thn``: the angle coordinates (base attitude, then joints)."""
        return self.q[2:]

    def relative_angle(self, k: int, j: int) -> sp.Expr:
        """``phi_k - phi_j = th_{j+1} + ... + th_k`` for ``k >= j``."""
        return sp.Add(*self.joint_angles[j + 1 : k + 1])

    def absolute_angle(self, k: int) -> sp.Expr:
        """``phi_k = th0 + ... + thk`` (docs/theory.md §1.1)."""
        return sp.Add(*self.joint_angles[: k + 1])

    def point_lever_arms(self, point: str, i: int = 0) -> tuple[sp.Expr, ...]:
        """Coefficients ``a_k`` with ``r = r_C0 + sum_k a_k u(phi_k)``.

        Parameters
        ----------
        point : {"com", "joint", "tip"}
            ``"com"``: C_i (i = 0..n); ``"joint"``: O_i (i = 1..n);
            ``"tip"``: the end effector E.
        i : int
            Body or joint index.

        Returns
        -------
        tuple of sympy.Expr, length n_links + 1
            ``a_k`` for ``k = 0..n`` (docs/theory.md §1.1, the position chain).
        """
        n = self.n_links
        l, b = self.lengths, self.com_offsets
        if point == "com":
            return tuple(l[k] if k < i else (b[i - 1] if k == i and i > 0 else 0) for k in range(n + 1))
        if point == "joint":
            return tuple(l[k] if k < i else 0 for k in range(n + 1))
        if point == "tip":
            return tuple(l[k] for k in range(n + 1))
        raise ValueError(f"unknown point kind {point!r}")

    def position(self, arms: tuple[sp.Expr, ...]) -> sp.Matrix:
        """Inertial position ``r_C0 + sum_k a_k u(phi_k)``, shape (2, 1)."""
        x0, y0 = self.q[:2]
        return sp.Matrix(
            [
                x0 + sum(a * sp.cos(self.absolute_angle(k)) for k, a in enumerate(arms)),
                y0 + sum(a * sp.sin(self.absolute_angle(k)) for k, a in enumerate(arms)),
            ]
        )

    def points(self) -> list[tuple[str, tuple[sp.Expr, ...]]]:
        """Named points emitted by the ``points`` kernel, in output order.

        CoMs ``C0..Cn``, joints ``O1..On``, then the tip ``E``.
        """
        n = self.n_links
        named = [(f"C{i}", self.point_lever_arms("com", i)) for i in range(n + 1)]
        named += [(f"O{i}", self.point_lever_arms("joint", i)) for i in range(1, n + 1)]
        named.append(("E", self.point_lever_arms("tip")))
        return named

    def squared_speed(self, arms: tuple[sp.Expr, ...]) -> sp.Expr:
        """``|r_dot|^2`` of the point ``r = r_C0 + sum_k a_k u(phi_k)``.

        With ``u'(phi) = [-sin phi, cos phi]`` and ``phi_k_dot = sum_{j<=k}
        dth_j`` the velocity is ``[dx0, dy0] + sum_k a_k phi_k_dot u'(phi_k)``.
        The dot products are written with the identity
        ``u'(phi_k) . u'(phi_j) = cos(phi_k - phi_j)`` so the result is already
        in relative-angle form; no ``simplify`` is needed afterwards.
        """
        dx0, dy0 = self.qd[:2]
        rates = self.qd[2:]
        phid = [sp.Add(*rates[: k + 1]) for k in range(self.n_links + 1)]
        terms = [a * phid[k] for k, a in enumerate(arms)]
        v2 = dx0**2 + dy0**2
        for k, w in enumerate(terms):
            if w == 0:
                continue
            phi = self.absolute_angle(k)
            v2 += 2 * w * (-dx0 * sp.sin(phi) + dy0 * sp.cos(phi))
            v2 += w**2
            for j in range(k):
                if terms[j] != 0:
                    v2 += 2 * w * terms[j] * sp.cos(self.relative_angle(k, j))
        return v2

    def kinetic_energy(self) -> sp.Expr:
        """``T = 1/2 sum_i (m_i |r_dot_Ci|^2 + J_i phi_i_dot^2)`` (docs/theory.md §1.2)."""
        rates = self.qd[2:]
        T = 0
        for i in range(self.n_links + 1):
            phid = sp.Add(*rates[: i + 1])
            T += self.masses[i] * self.squared_speed(self.point_lever_arms("com", i))
            T += self.inertias[i] * phid**2
        return T / 2
