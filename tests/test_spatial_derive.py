"""The staged recursive kernels are Lagrange's equations (docs/theory.md "Spatial chains"), n <= 3.

A direct derivation, sharing nothing with derive/spatial.py: the kinetic
energy T(th, v) of the chain is written from the rotation matrices
(Rodrigues about the URDF axis, no aligned frames, no spatial algebra), then

    D = d^2 T / dv^2,
    h = sum_k dD/dth_k dth_k v + [v_b x* (D v)_b ; 0] - [0 ; dT/dth],

Lagrange's equations for the joints and their quasi-velocity (Euler-Poincare)
form for the base, whose velocities [v_b, w_b] are body-frame, not the time
derivatives of coordinates; ``x*`` is the force cross product
``[v; w] x* [P; L] = [w x P; v x P + w x L]``.

The derivatives in th are taken two ways: symbolically by SymPy (n = 1; at
n = 3 SymPy's ``diff`` of the expanded D takes minutes), and for n = 1..3 by
truncated Taylor series at the test point (:class:`Jet`: th = th0 + eps,
polynomials in eps to second order, exact to rounding).
"""
import numpy as np
import pytest
import sympy as sp

from spacerobot import Robot
from spacerobot.model import SpatialBody, SpatialLink, SpatialParams
from spacerobot.model.spatial_params import inertia_matrix
from spatial_cases import random_inertia, random_state, rel_err


def random_params(n: int, seed: int) -> SpatialParams:
    rng = np.random.default_rng(seed)
    links = []
    for _ in range(n):
        axis = rng.normal(size=3)
        m = rng.uniform(2, 20)
        links.append(
            SpatialLink(m, rng.uniform(-0.3, 0.3, 3), random_inertia(rng, m, 0.5), origin_xyz=rng.uniform(-0.6, 0.6, 3),
                        origin_rpy=rng.uniform(-np.pi, np.pi, 3), axis=axis / np.linalg.norm(axis))
        )
    tip = SpatialBody(8.0, rng.uniform(-0.1, 0.1, 3), random_inertia(rng, 8.0, 0.2))
    base = SpatialBody(400.0, rng.uniform(-0.2, 0.2, 3), random_inertia(rng, 400.0, 1.5))
    return SpatialParams(base, tuple(links), tip_xyz=rng.uniform(-0.4, 0.4, 3), tip_rpy=rng.uniform(-1, 1, 3), tip_body=tip)


def rodrigues(axis, th) -> sp.Matrix:
    k = sp.Matrix(axis)
    K = sp.Matrix([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return sp.eye(3) + sp.sin(th) * K + (1 - sp.cos(th)) * K * K


def lagrange(params: SpatialParams):
    """``(D, h)`` as functions of (th, v), from T alone (module docstring).

    T is quadratic in v: with the CoM velocity ``v_c = A_i v`` and the angular
    velocity ``w_i = B_i v`` of every body, ``T = 1/2 v^T (sum m_i A_i^T A_i +
    B_i^T I_i B_i) v``, so that sum is the Hessian of T in v exactly; the
    partials ``dD/dth_k`` are taken symbolically and ``dT/dth_k = 1/2 v^T dD/dth_k v``.
    """
    n = params.n_links
    th = sp.symbols(f"th1:{n + 1}", real=True)

    def vee(S):
        return sp.Matrix([S[2, 1], S[0, 2], S[1, 0]])

    def skew(c):
        return sp.Matrix([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])

    bodies = [params.base] + list(params.lumped_links())
    R, o = sp.eye(3), sp.zeros(3, 1)
    D = sp.zeros(6 + n, 6 + n)
    for i, b in enumerate(bodies):
        if i:
            link = params.links[i - 1]
            o = o + R * sp.Matrix(link.origin_xyz)
            R = R * sp.Matrix(link.origin_rotation) * rodrigues(link.axis, th[i - 1])
        c = o + R * sp.Matrix(b.com)  # CoM in the base frame
        # v_c = v_b + w_b x c + sum_k dc/dth_k dth_k;  w = w_b + sum_k vee(dR/dth_k R^T) dth_k
        A = sp.Matrix.hstack(sp.eye(3), -skew(c), *[c.diff(t) for t in th])
        B = sp.Matrix.hstack(sp.zeros(3, 3), sp.eye(3), *[vee(R.diff(t) * R.T) for t in th])
        Ic = R * sp.Matrix(inertia_matrix(b.inertia)) * R.T
        D += b.mass * A.T * A + B.T * Ic * B
    dD = [D.diff(t) for t in th]
    fD = sp.lambdify([th], [D] + dD, "numpy", cse=True)

    def D_and_h(th_value, v):
        D_, *dD_ = (np.array(M, float) for M in fD(th_value))
        dth = v[6:]
        mu = D_ @ v
        P, L = mu[:3], mu[3:6]
        vb, wb = v[:3], v[3:6]
        h = sum(dDk * dk for dDk, dk in zip(dD_, dth)) @ v  # d/dt (dT/dv) beyond D dv/dt
        h[:6] += np.r_[np.cross(wb, P), np.cross(vb, P) + np.cross(wb, L)]  # base: quasi-velocity transport
        h[6:] -= [0.5 * v @ dDk @ v for dDk in dD_]  # joints: - dT/dth_k
        return D_, h

    return D_and_h


class Jet:
    """A truncated Taylor series in eps (n variables) to total degree 2: ``{exponents: coefficient}``."""

    ORDER = 2

    def __init__(self, terms):
        self.t = terms

    @staticmethod
    def const(x, n):
        return Jet({(0,) * n: float(x)})

    def __add__(self, o):
        if not isinstance(o, Jet):
            o = Jet.const(o, len(next(iter(self.t))))
        out = dict(self.t)
        for m, c in o.t.items():
            out[m] = out.get(m, 0.0) + c
        return Jet(out)

    __radd__ = __add__

    def __neg__(self):
        return Jet({m: -c for m, c in self.t.items()})

    def __sub__(self, o):
        return self + (-o)

    def __rsub__(self, o):
        return (-self) + o

    def __mul__(self, o):
        if not isinstance(o, Jet):
            return Jet({m: c * o for m, c in self.t.items()})
        out = {}
        for m1, c1 in self.t.items():
            for m2, c2 in o.t.items():
                m = tuple(a + b for a, b in zip(m1, m2))
                if sum(m) <= Jet.ORDER:
                    out[m] = out.get(m, 0.0) + c1 * c2
        return Jet(out)

    __rmul__ = __mul__

    def d(self, k):
        """d/d eps_k (one degree lower)."""
        out = {}
        for m, c in self.t.items():
            if m[k]:
                mm = list(m)
                mm[k] -= 1
                out[tuple(mm)] = out.get(tuple(mm), 0.0) + c * m[k]
        return Jet(out) if out else Jet.const(0.0, len(m))

    def at(self, k=None):
        """The value at eps = 0 (k None) or the first partial d/d eps_k there."""
        n = len(next(iter(self.t)))
        m = (0,) * n if k is None else tuple(int(i == k) for i in range(n))
        return self.t.get(m, 0.0)


def lagrange_jets(params: SpatialParams, th0):
    """``(D, [dD/dth_k])`` at th0 from T = 1/2 v^T (sum m A^T A + B^T I B) v, by :class:`Jet` arithmetic."""
    n = params.n_links

    def mat(M):
        return [[Jet.const(x, n) for x in row] for row in np.asarray(M, float)]

    def mul(X, Y):
        return [[sum((X[i][k] * Y[k][j] for k in range(len(Y))), Jet.const(0, n)) for j in range(len(Y[0]))] for i in range(len(X))]

    def add(X, Y):
        return [[a + b for a, b in zip(r, s)] for r, s in zip(X, Y)]

    def T_(X):
        return [list(r) for r in zip(*X)]

    def rot(axis, k):
        # Rodrigues at th0_k + eps_k: cos, sin to second order
        e = Jet({tuple(int(i == k) for i in range(n)): 1.0})
        c, s_ = np.cos(th0[k]), np.sin(th0[k])
        cos = Jet.const(c, n) - s_ * e - 0.5 * c * (e * e)
        sin = Jet.const(s_, n) + c * e - 0.5 * s_ * (e * e)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        I, K1, K2 = mat(np.eye(3)), mat(K), mat(K @ K)
        return [[I[i][j] + sin * K1[i][j] + (1 - cos) * K2[i][j] for j in range(3)] for i in range(3)]

    bodies = [params.base] + list(params.lumped_links())
    R, o = mat(np.eye(3)), mat(np.zeros((3, 1)))
    D = mat(np.zeros((6 + n, 6 + n)))
    for i, b in enumerate(bodies):
        if i:
            link = params.links[i - 1]
            o = add(o, mul(R, mat(np.reshape(link.origin_xyz, (3, 1)))))
            R = mul(mul(R, mat(link.origin_rotation)), rot(link.axis, i - 1))
        c = add(o, mul(R, mat(np.reshape(b.com, (3, 1)))))
        cc = [r[0] for r in c]
        skew_c = [[Jet.const(0, n), -cc[2], cc[1]], [cc[2], Jet.const(0, n), -cc[0]], [-cc[1], cc[0], Jet.const(0, n)]]
        A = [[Jet.const(float(r == j), n) for j in range(3)] + [-x for x in skew_c[r]] + [cc[r].d(k) for k in range(n)] for r in range(3)]
        W = [mul([[x.d(k) for x in row] for row in R], T_(R)) for k in range(n)]  # dR/dth_k R^T = [w_k]x
        vee = [[W[k][2][1], W[k][0][2], W[k][1][0]] for k in range(n)]
        B = [[Jet.const(0, n)] * 3 + [Jet.const(float(r == j), n) for j in range(3)] + [vee[k][r] for k in range(n)] for r in range(3)]
        Ic = mul(mul(R, mat(inertia_matrix(b.inertia))), T_(R))
        D = add(D, add([[b.mass * x for x in row] for row in mul(T_(A), A)], mul(mul(T_(B), Ic), B)))
    value = np.array([[x.at() for x in row] for row in D])
    return value, [np.array([[x.at(k) for x in row] for row in D]) for k in range(n)]


def lagrange_h(D, dD, v):
    """h of the module docstring from D and its partials."""
    n = len(dD)
    mu = D @ v
    P, L, vb, wb = mu[:3], mu[3:6], v[:3], v[3:6]
    h = sum(dDk * dk for dDk, dk in zip(dD, v[6:])) @ v  # d/dt (dT/dv) beyond D dv/dt
    h[:6] += np.r_[np.cross(wb, P), np.cross(vb, P) + np.cross(wb, L)]  # base: quasi-velocity transport
    h[6:] -= [0.5 * v @ dDk @ v for dDk in dD]  # joints: - dT/dth_k
    assert h.size == 6 + n
    return h


@pytest.mark.parametrize("n", [1, 2, 3])
def test_generated_D_and_h_equal_lagrange_taylor(n):
    params = random_params(n, seed=n)
    robot = Robot(params)
    rng = np.random.default_rng(n)
    for _ in range(3):
        q, v = random_state(rng, n)
        D, dD = lagrange_jets(params, q[7:])
        assert rel_err(robot.mass_matrix(q), D) <= 1e-11
        assert rel_err(robot.bias(q, v), lagrange_h(D, dD, v)) <= 1e-11
        assert rel_err(robot.mass_matrix_partials(q), np.array(dD)) <= 1e-11


def test_generated_D_and_h_equal_symbolic_lagrange():
    n = 1
    params = random_params(n, seed=n)
    robot = Robot(params)
    D_and_h = lagrange(params)
    rng = np.random.default_rng(n)
    for _ in range(3):
        q, v = random_state(rng, n)
        D, h = D_and_h(q[7:], v)
        assert rel_err(robot.mass_matrix(q), D) <= 1e-11
        assert rel_err(robot.bias(q, v), h) <= 1e-11


def test_staged_program_grows_linearly():
    """Staging keeps D + h linear in n (no expression swell): ops(n=7) < 7/3 ops(n=3) x 1.2."""
    from spacerobot.model import _spatial_kernels

    ops = {n: _spatial_kernels.kernel_set(n).op_counts["mass_bias"] for n in (3, 7)}
    assert ops[7] < 7 / 3 * ops[3] * 1.2
