"""Lagrange's equations of the second kind for a :class:`PlanarChain`.

For ``T(q, qd) = 1/2 qd^T D(q) qd`` and no potential energy (paper.md §1),

    d/dt (dT/dqd) - dT/dq = D(q) qdd + h(q, qd) = [0; tau]          eq. (1)

with ``D_ij = d^2 T / dqd_i dqd_j`` and

    h_k = sum_j d(D qd)_k / dq_j * qd_j - dT/dq_k,

which equals ``H(q, qd) qd`` for the Christoffel matrix ``H`` (paper.md §1 [A]).
Nothing is inverted or simplified symbolically; every expression is built
already in relative-angle form (see :meth:`PlanarChain.squared_speed`) and
only ``expand`` is used to put it in a canonical polynomial form.
"""
from __future__ import annotations

import itertools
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
        (paper.md §8.1).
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

    # D_ij = d^2 T / dqd_i dqd_j                                        eq. (1)
    dT_dqd = [sp.diff(T, v) for v in qd]
    D = sp.Matrix(n, n, lambda i, j: sp.expand(sp.diff(dT_dqd[i], qd[j])))

    # h_k = sum_j d(D qd)_k/dq_j qd_j - dT/dq_k    (Lagrange, 2nd kind), written as
    # sum_{i<=j} c_kij(q) qd_i qd_j (collected on the rate monomials: ~30% fewer ops after CSE)
    p = D * sp.Matrix(qd)
    monomials = [a * b for a, b in itertools.combinations_with_replacement(qd, 2)]
    h = sp.Matrix(
        [
            sp.collect(sp.expand(sum(sp.diff(p[k], q[j]) * qd[j] for j in range(n)) - sp.diff(T, q[k])), monomials)
            for k in range(n)
        ]
    )

    dD = [D.diff(th).applyfunc(sp.expand) for th in chain.joint_angles]

    x0, y0 = q[:2]
    momentum = sp.Matrix([sp.collect(sp.expand(e), qd) for e in (p[0], p[1], p[2] + x0 * p[1] - y0 * p[0])])

    named = chain.points()
    points = sp.Matrix([c for _, arms in named for c in chain.position(arms)])
    ee = chain.position(chain.point_lever_arms("tip"))
    ee_jacobian = ee.jacobian(sp.Matrix(q))
    T = sp.collect(T, monomials)
    return ChainDynamics(chain, T, D, h, dD, momentum, points, ee, ee_jacobian)
