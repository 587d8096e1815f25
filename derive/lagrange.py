"""Lagrange's equations of the second kind for a :class:`PlanarChain`.

For ``T(q, qd) = 1/2 qd^T D(q) qd`` and no potential energy (docs/theory.md §1.2),

    d/dt (dT/dqd) - dT/dq = D(q) qdd + h(q, qd) = [0; tau]          eq. (1)

with ``D_ij = d^2 T / dqd_i dqd_j`` (read off the terms of T) and

    h_k = sum_j d(D qd)_k / dq_j * qd_j - dT/dq_k
        = sum_ij (dD_ki/dq_j - 1/2 dD_ij/dq_k) qd_i qd_j,

which equals ``H(q, qd) qd`` for the Christoffel matrix ``H`` (docs/theory.md eq. (1a)).
The second form reuses the partials ``dD/dth_k`` that are emitted anyway and
needs no derivative of the large sums ``D qd`` and ``T`` (for n = 1..5 it gives
expressions structurally identical to the first, ``tests/test_derive.py``).
Nothing is inverted or simplified symbolically; every expression is built
already in relative-angle form (see :meth:`PlanarChain.squared_speed`) and
only ``expand`` is used to put it in a canonical polynomial form.  Terms are
then grouped on the rate monomials by :func:`group_on_rates` (the result of
``sympy.collect`` on those monomials, found in linear time).
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .chain import PlanarChain


@dataclass(frozen=True)
class ChainDynamics:
    """Symbolic dynamics of a chain, every output the runtime needs.

    Attributes
    ----------
    chain : PlanarChain
    T : sympy.Expr
        Kinetic energy [J].
    D : sympy.Matrix, (n_q, n_q)
        Inertia matrix, eq. (1); partitions D_b, D_bm, D_m of eq. (7) are its
        3x3 blocks.
    h : sympy.Matrix, (n_q, 1)
        ``H(q, qd) qd``, Coriolis and centrifugal vector.
    dD : list of sympy.Matrix, each (n_q, n_q)
        ``dD/dth_k`` for the angle coordinates ``th0..thn`` (D does not
        depend on x0, y0).
    momentum : sympy.Matrix, (3, 1)
        ``[p_x, p_y, L]``: linear momentum and angular momentum about the
        inertial origin, ``L = p_3 + x0 p_2 - y0 p_1`` with ``p = D qd``
        (docs/theory.md eq. (41)).
    points : sympy.Matrix, (2 * n_points, 1)
        Positions of C0..Cn, O1..On, E, stacked ``[x, y]`` per point.
    ee : sympy.Matrix, (2, 1)
        End-effector position.
    ee_jacobian : sympy.Matrix, (2, n_q)
        ``d r_E / d q``.
    """

    chain: PlanarChain
    T: sp.Expr
    D: sp.Matrix
    h: sp.Matrix
    dD: list
    momentum: sp.Matrix
    points: sp.Matrix
    ee: sp.Matrix
    ee_jacobian: sp.Matrix


def derive(chain: PlanarChain) -> ChainDynamics:
    """Apply Lagrange's equations to ``chain``.

    Parameters
    ----------
    chain : PlanarChain

    Returns
    -------
    ChainDynamics
    """
    q, qd = chain.q, chain.qd
    n = chain.n_q
    T = sp.expand(chain.kinetic_energy())

    # D_ij = d^2 T / dqd_i dqd_j (eq. (1)): T is a quadratic form in qd, so each
    # term c qd_i qd_j of the expanded T adds c to D_ij and D_ji (2c to D_ii).
    entries: dict[tuple[int, int], list] = {}
    slot = {v: i for i, v in enumerate(qd)}
    for term in sp.Add.make_args(T):
        coeff, monomial = term.as_independent(*qd, as_Add=False)
        i, j = sorted(slot[v] for v in monomial.free_symbols) * (2 if monomial.is_Pow else 1)
        for key in {(i, j), (j, i)}:
            entries.setdefault(key, []).append(2 * coeff if i == j else coeff)
    D = sp.Matrix(n, n, lambda i, j: sp.expand(sp.Add(*entries.get((i, j), []))))
    dD = [D.diff(th).applyfunc(sp.expand) for th in chain.joint_angles]

    # h = H(q, qd) qd from the Christoffel symbols of D (Lagrange's equations
    # expanded): h_k = sum_ij (dD_ki/dq_j - 1/2 dD_ij/dq_k) qd_i qd_j, where only
    # the angles th0..thn (q_2..) appear in D.  Grouped on the rate monomials
    # sum_{i<=j} c_kij(q) qd_i qd_j: ~30% fewer ops after CSE.
    h_terms = [[] for _ in range(n)]
    for a, j in enumerate(range(2, n)):
        for k in range(n):
            h_terms[k] += [dD[a][k, i] * qd[i] * qd[j] for i in range(n)]
            if k == j:
                h_terms[k] += [-dD[a][r, c] * qd[r] * qd[c] / 2 for r in range(n) for c in range(n)]
    h = sp.Matrix([group_on_rates(sp.expand(sp.Add(*terms)), qd) for terms in h_terms])

    p = D * sp.Matrix(qd)
    x0, y0 = q[:2]
    momentum = sp.Matrix([group_on_rates(sp.expand(e), qd) for e in (p[0], p[1], p[2] + x0 * p[1] - y0 * p[0])])

    named = chain.points()
    points = sp.Matrix([c for _, arms in named for c in chain.position(arms)])
    ee = chain.position(chain.point_lever_arms("tip"))
    ee_jacobian = ee.jacobian(sp.Matrix(q))
    T = group_on_rates(T, qd)
    return ChainDynamics(chain, T, D, h, dD, momentum, points, ee, ee_jacobian)


def group_on_rates(expr: sp.Expr, rates) -> sp.Expr:
    """``sum_m c_m(q) m`` over the monomials ``m`` of ``rates`` in an expanded ``expr``.

    Each term of the expanded sum is split by ``as_independent`` into its
    rate monomial and a coefficient free of the rates; coefficients of the
    same monomial are added.  For a polynomial in the rates this is what
    ``sympy.collect(expr, monomials)`` returns, in one pass over the terms.

    Parameters
    ----------
    expr : sympy.Expr
        Expanded polynomial in ``rates``.
    rates : sequence of sympy.Symbol

    Returns
    -------
    sympy.Expr
    """
    groups: dict[sp.Expr, list] = {}
    for term in sp.Add.make_args(expr):
        coeff, monomial = term.as_independent(*rates, as_Add=False)
        groups.setdefault(monomial, []).append(coeff)
    return sp.Add(*[sp.Add(*coeffs) * monomial for monomial, coeffs in groups.items()])
