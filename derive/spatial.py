"""Staged recursive dynamics of a spatial free-floating chain (docs/theory.md §10).

A free-flying base B0 and ``n`` revolute joints in series.  Every algorithm
here is written once, as Featherstone writes it, but evaluated on SymPy
symbols: each body quantity of each step gets a fresh symbol, kept as an
assignment (:class:`Program`), so nothing is expanded and the code grows
linearly in n.  CSE then runs over the whole straight-line program
(:func:`emit`).  A recursive pass evaluated symbolically *is* Lagrange's
equations organised recursively (docs/theory.md §10.3, eq. (64));
tests/test_spatial_derive.py checks D and h against a direct Lagrange
derivation at n <= 3.

Conventions (docs/theory.md §10.1)
----------------------------------
- ``q = [r0 (3), quat (x, y, z, w), th1..thn]``, ``n_q = 7 + n``;
- ``nu = [v_b (3), w_b (3), dth1..dthn]``, both base velocities in the base
  frame, ``n_v = 6 + n``; spatial vectors are [linear; angular] as in
  Pinocchio, so D and h equal ``pinocchio.crba`` / ``nle`` (gravity off).

Kernel frames
-------------
Joint i turns body i about the z axis of its *aligned* frame.  The run-time
parameters (spacerobot.model.spatial_params) place that frame in the aligned
frame of body i-1 by a constant rotation ``R_i`` and translation ``p_i``,
so ``X_{i-1,i}(th_i) = [R_i Rz(th_i) | p_i]``; the URDF's general axis is
folded into ``R_i`` and the body's inertia when the array is built.

Parameter array ``p`` (all in SI units)
---------------------------------------
``[body 0 (10)], [joint i: R_i (9, row-major), p_i (3), body i (10)] for i = 1..n,
[tip: R_E (9), p_E (3)], [U_i (9) for i = 1..n]``, where a body is
``[m, m c (3), I_O (xx, xy, xz, yy, yz, zz)]``: mass, first moment and the
rotational inertia about the frame origin, in the aligned frame;
``(R_E, p_E)`` is the end-effector frame in the last aligned frame and
``U_i`` the rotation from body i's aligned frame to its URDF link frame.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import sympy as sp

BODY = 10
"""Parameters per body: mass, first moment (3), inertia about the frame origin (6)."""
JOINT = 12
"""Parameters per joint placement: R (9, row-major), p (3)."""


def n_params(n: int) -> int:
    """Length of the parameter array of an n-joint spatial chain."""
    return BODY + n * (JOINT + BODY) + JOINT + 9 * n


def param_names(n: int) -> tuple[str, ...]:
    """Symbol names of ``p`` in array order (see the module docstring)."""
    def body(i):
        return [f"m{i}", f"hx{i}", f"hy{i}", f"hz{i}"] + [f"I{c}{i}" for c in ("xx", "xy", "xz", "yy", "yz", "zz")]

    def placement(tag):
        return [f"R{tag}_{a}{b}" for a in range(3) for b in range(3)] + [f"p{tag}_{c}" for c in "xyz"]

    names = body(0)
    for i in range(1, n + 1):
        names += placement(i) + body(i)
    names += placement("E")
    for i in range(1, n + 1):
        names += [f"U{i}_{a}{b}" for a in range(3) for b in range(3)]
    assert len(names) == n_params(n)
    return tuple(names)


# ----------------------------------------------------------------- program
@dataclass
class Program:
    """A straight-line program: assignments ``symbol = expr`` in order.

    :meth:`let` gives every non-trivial expression a fresh symbol, so later
    steps see only symbols; that is the staging that keeps the recursion
    from swelling.
    """

    tag: str = "a"
    assigns: list = field(default_factory=list)
    _count: int = 0

    def let(self, expr) -> sp.Expr:
        """``expr`` itself if it is a number, a symbol or minus a symbol; else a fresh symbol bound to it."""
        expr = sp.sympify(expr)
        if expr.is_Atom or (expr.is_Mul and len(expr.args) == 2 and expr.args[0] == -1 and expr.args[1].is_Symbol):
            return expr
        sym = sp.Symbol(f"{self.tag}{self._count}")
        self._count += 1
        self.assigns.append((sym, expr))
        return sym

    def vec(self, exprs) -> list:
        return [self.let(e) for e in exprs]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def matvec(R, x):
    """``R x`` for R a 3x3 nested list."""
    return [sum(R[i][k] * x[k] for k in range(3)) for i in range(3)]


def matTvec(R, x):
    """``R^T x``."""
    return [sum(R[k][i] * x[k] for k in range(3)) for i in range(3)]


def sym33(I6):
    """A symmetric 3x3 nested list from ``(xx, xy, xz, yy, yz, zz)``."""
    xx, xy, xz, yy, yz, zz = I6
    return [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]


@dataclass
class Inertia:
    """A spatial inertia: mass m, first moment h = m c, rotational inertia I about the frame origin."""

    m: object
    h: list
    I: list  # 3x3 nested, symmetric

    def times(self, v, w):
        """``I [v; w]`` = [m v - h x w ; I w + h x v] (momentum of the body moving with twist [v; w])."""
        hw, hv = cross(self.h, w), cross(self.h, v)
        Iw = matvec(self.I, w)
        return [self.m * v[i] - hw[i] for i in range(3)], [Iw[i] + hv[i] for i in range(3)]


class SpatialChain:
    """Symbols and staged algorithms of an n-joint spatial free-floating chain.

    Parameters
    ----------
    n : int
        Revolute joints, >= 1.
    """

    def __init__(self, n: int):
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.n = n
        self.nq, self.nv = 7 + n, 6 + n
        self.q = sp.symbols(["x0", "y0", "z0", "qx", "qy", "qz", "qw"] + [f"th{i}" for i in range(1, n + 1)], real=True)
        self.v = sp.symbols(["vx", "vy", "vz", "wx", "wy", "wz"] + [f"dth{i}" for i in range(1, n + 1)], real=True)
        self.p = sp.symbols(param_names(n), real=True)
        self.cos = sp.symbols([f"c{i}" for i in range(1, n + 1)], real=True)
        self.sin = sp.symbols([f"s{i}" for i in range(1, n + 1)], real=True)
        it = iter(self.p)

        def take(k):
            return [next(it) for _ in range(k)]

        def body():
            m, h, I6 = take(1)[0], take(3), take(6)
            return Inertia(m, h, sym33(I6))

        def placement():
            R9, p = take(9), take(3)
            return [R9[0:3], R9[3:6], R9[6:9]], p

        self.bodies = [body()]
        self.R, self.pos = [None], [None]
        for _ in range(n):
            R, p = placement()
            self.R.append(R)
            self.pos.append(p)
            self.bodies.append(body())
        self.R_E, self.p_E = placement()
        self.U = [None] + [[u[0:3], u[3:6], u[6:9]] for u in (take(9) for _ in range(n))]

    # ----------------------------------------------------------- kinematics
    def joint_rotations(self, P: Program) -> list:
        """``Q_i = R_i Rz(th_i)`` (body i -> body i-1), i = 1..n; index 0 unused."""
        Q = [None]
        for i in range(1, self.n + 1):
            c, s = self.cos[i - 1], self.sin[i - 1]
            R = self.R[i]
            # R Rz: columns x' = c Rx + s Ry, y' = -s Rx + c Ry, z' = Rz
            rows = [[P.let(c * r[0] + s * r[1]), P.let(-s * r[0] + c * r[1]), r[2]] for r in R]
            Q.append(rows)
        return Q

    def velocities(self, P: Program, Q) -> list:
        """Body twists ``(v_i, w_i)`` in body frames, i = 0..n (nu of the module docstring)."""
        v, w = list(self.v[:3]), list(self.v[3:6])
        out = [(v, w)]
        for i in range(1, self.n + 1):
            # v_i = Q^T (v + w x p),  w_i = Q^T w + e_z dth_i
            vp = P.vec([v[k] + c for k, c in enumerate(cross(w, self.pos[i]))])
            v = P.vec(matTvec(Q[i], vp))
            wz = matTvec(Q[i], w)
            w = P.vec([wz[0], wz[1], wz[2] + self.v[5 + i]])
            out.append((v, w))
        return out

    def rnea_bias(self, P: Program, Q, twists) -> list:
        """h = RNEA(q, nu, 0) without gravity: [base force (6); joint torques (n)]."""
        n = self.n
        a_lin, a_ang = [0, 0, 0], [0, 0, 0]
        forces = []
        for i in range(n + 1):
            v, w = twists[i]
            if i > 0:
                # a_i = X a_{i-1} + [v_i; w_i] x_m [0; e_z dth_i]
                al = matTvec(Q[i], [a_lin[k] + c for k, c in enumerate(cross(a_ang, self.pos[i]))])
                aa = matTvec(Q[i], a_ang)
                dth = self.v[5 + i]
                a_lin = P.vec([al[0] + v[1] * dth, al[1] - v[0] * dth, al[2]])
                a_ang = P.vec([aa[0] + w[1] * dth, aa[1] - w[0] * dth, aa[2]])
            body = self.bodies[i]
            # f_i = I a + v x_f (I v) = I a + [w x P; v x P + w x L]
            Pm, L = body.times(v, w)
            Pm, L = P.vec(Pm), P.vec(L)
            Fa, Na = body.times(a_lin, a_ang)
            wP, vP, wL = cross(w, Pm), cross(v, Pm), cross(w, L)
            forces.append((P.vec([Fa[k] + wP[k] for k in range(3)]), P.vec([Na[k] + vP[k] + wL[k] for k in range(3)])))
        tau = [None] * (n + 1)
        for i in range(n, 0, -1):
            F, N = forces[i]
            tau[i] = N[2]
            # f_{i-1} += X^T f_i = [Q F; Q N + p x Q F]
            QF = P.vec(matvec(Q[i], F))
            QN = matvec(Q[i], N)
            pQF = cross(self.pos[i], QF)
            F0, N0 = forces[i - 1]
            forces[i - 1] = (P.vec([F0[k] + QF[k] for k in range(3)]), P.vec([N0[k] + QN[k] + pQF[k] for k in range(3)]))
        F, N = forces[0]
        return list(F) + list(N) + tau[1:]

    def to_parent(self, P: Program, Q, i: int, I: Inertia) -> Inertia:
        """Inertia of body-i frame ``I`` expressed about the origin of frame i-1 (3-D parallel-axis rule).

        ``h' = Q h + m p``,
        ``I' = Q I Q^T - [p]x[Qh]x - [Qh]x[p]x - m [p]x[p]x``.
        """
        p = self.pos[i]
        Qh = P.vec(matvec(Q[i], I.h))
        QI = [P.vec(matvec(Q[i], [I.I[r][c] for r in range(3)])) for c in range(3)]  # columns of Q I
        QIQt = [[P.let(sum(QI[k][r] * Q[i][c][k] for k in range(3))) if c >= r else None for c in range(3)] for r in range(3)]
        h2 = P.vec([Qh[k] + I.m * p[k] for k in range(3)])

        def skew_sym(a, b):  # -[a]x[b]x - [b]x[a]x = 2 (a.b) 1 - a b^T - b a^T ... symmetric
            ab = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
            return lambda r, c: (2 * ab if r == c else 0) - a[r] * b[c] - b[r] * a[c]

        cross_term = skew_sym(p, Qh)
        pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        out = [[None] * 3 for _ in range(3)]
        for r in range(3):
            for c in range(r, 3):
                # -m [p]x[p]x = m (|p|^2 1 - p p^T)
                mass_term = I.m * ((pp if r == c else 0) - p[r] * p[c])
                out[r][c] = out[c][r] = P.let(QIQt[r][c] + cross_term(r, c) + mass_term)
        return Inertia(I.m, h2, out)

    def add(self, P: Program, A: Inertia, B: Inertia) -> Inertia:
        I = [[None] * 3 for _ in range(3)]
        for r in range(3):
            for c in range(r, 3):
                I[r][c] = I[c][r] = P.let(A.I[r][c] + B.I[r][c])
        return Inertia(P.let(A.m + B.m), P.vec([A.h[k] + B.h[k] for k in range(3)]), I)

    def crba(self, P: Program, Q) -> sp.Matrix:
        """D(th) by the composite-rigid-body algorithm, (n_v, n_v) symmetric."""
        n, nv = self.n, self.nv
        D = [[0] * nv for _ in range(nv)]
        Ic = self.bodies[n]
        for i in range(n, 0, -1):
            # F = Ic S_i, S_i = [0; e_z]: [-h x e_z ; I e_z] = [-h_y, h_x, 0 ; I_xz, I_yz, I_zz]
            F, N = [-Ic.h[1], Ic.h[0], 0], [Ic.I[0][2], Ic.I[1][2], Ic.I[2][2]]
            D[5 + i][5 + i] = N[2]
            for j in range(i, 0, -1):
                QF = P.vec(matvec(Q[j], F))
                QN = matvec(Q[j], N)
                pQF = cross(self.pos[j], QF)
                F, N = QF, P.vec([QN[k] + pQF[k] for k in range(3)])
                if j > 1:
                    D[5 + i][4 + j] = D[4 + j][5 + i] = N[2]
            for k in range(3):
                D[k][5 + i] = D[5 + i][k] = F[k]
                D[3 + k][5 + i] = D[5 + i][3 + k] = N[k]
            Ic = self.add(P, self.bodies[i - 1], self.to_parent(P, Q, i, Ic))
        m, h, I = Ic.m, Ic.h, Ic.I
        # D_b = [[m 1, -[h]x], [[h]x, I]]
        hx = [[0, -h[2], h[1]], [h[2], 0, -h[0]], [-h[1], h[0], 0]]
        for r in range(3):
            D[r][r] = m
            for c in range(3):
                D[r][3 + c] = -hx[r][c]
                D[3 + r][c] = hx[r][c]
                D[3 + r][3 + c] = I[r][c]
        return sp.Matrix(D)

    def base_rotation(self, P: Program) -> list:
        """R(quat) of the base, quat = (x, y, z, w) unit: R = 1 + 2 w [u]x + 2 [u]x^2."""
        x, y, z, w = self.q[3:7]
        xx, yy, zz = P.let(2 * x * x), P.let(2 * y * y), P.let(2 * z * z)
        xy, xz, yz = P.let(2 * x * y), P.let(2 * x * z), P.let(2 * y * z)
        wx, wy, wz = P.let(2 * w * x), P.let(2 * w * y), P.let(2 * w * z)
        return [
            [P.let(1 - yy - zz), P.let(xy - wz), P.let(xz + wy)],
            [P.let(xy + wz), P.let(1 - xx - zz), P.let(yz - wx)],
            [P.let(xz - wy), P.let(yz + wx), P.let(1 - xx - yy)],
        ]

    def world_frames(self, P: Program, Q) -> list:
        """World poses ``(o_i, R_i)`` of the aligned frames of bodies 0..n."""
        R = self.base_rotation(P)
        o = list(self.q[:3])
        out = [(o, R)]
        for i in range(1, self.n + 1):
            Rp = matvec(R, self.pos[i])
            o = P.vec([o[k] + Rp[k] for k in range(3)])
            R = [[P.let(sum(R[r][k] * Q[i][k][c] for k in range(3))) for c in range(3)] for r in range(3)]
            out.append((o, R))
        return out

    def end_effector_frame(self, P: Program, frames) -> tuple:
        o, R = frames[-1]
        Rp = matvec(R, self.p_E)
        oE = P.vec([o[k] + Rp[k] for k in range(3)])
        RE = [[P.let(sum(R[r][k] * self.R_E[k][c] for k in range(3))) for c in range(3)] for r in range(3)]
        return oE, RE

    def jacobian(self, P: Program, frames, oE) -> sp.Matrix:
        """6 x n_v Jacobian of the end effector: [v_E; w_E] (inertial frame) = J nu."""
        o0, R0 = frames[0]
        J = [[0] * self.nv for _ in range(6)]
        d = P.vec([oE[k] - o0[k] for k in range(3)])
        for c in range(3):
            col = [R0[r][c] for r in range(3)]
            dxc = cross(col, d)  # w_b column c: v_E = (R e_c) x d
            for r in range(3):
                J[r][c] = col[r]
                J[r][3 + c] = P.let(dxc[r])
                J[3 + r][3 + c] = col[r]
        for i in range(1, self.n + 1):
            o, R = frames[i]
            a = [R[r][2] for r in range(3)]
            lin = cross(a, [oE[k] - o[k] for k in range(3)])
            for r in range(3):
                J[r][5 + i] = P.let(lin[r])
                J[3 + r][5 + i] = a[r]
        return sp.Matrix(J)

    def momentum_energy(self, P: Program, Q, twists, R0) -> sp.Matrix:
        """[linear momentum (3), angular momentum about the inertial origin (3), both inertial; T]."""
        T = 0
        F, N = [0, 0, 0], [0, 0, 0]
        for i in range(self.n, -1, -1):
            v, w = twists[i]
            Pm, L = self.bodies[i].times(v, w)
            Pm, L = P.vec(Pm), P.vec(L)
            T = P.let(T + sum(v[k] * Pm[k] + w[k] * L[k] for k in range(3)))
            F = P.vec([F[k] + Pm[k] for k in range(3)])
            N = P.vec([N[k] + L[k] for k in range(3)])
            if i > 0:
                QF = P.vec(matvec(Q[i], F))
                QN = matvec(Q[i], N)
                pQF = cross(self.pos[i], QF)
                F, N = QF, P.vec([QN[k] + pQF[k] for k in range(3)])
        Pw = P.vec(matvec(R0, F))
        Lw = matvec(R0, N)
        rP = cross(self.q[:3], Pw)
        return sp.Matrix(Pw + [Lw[k] + rP[k] for k in range(3)] + [T / 2])


def derivative(P: Program, outputs, seeds: dict) -> list:
    """Forward-mode derivative of ``outputs`` through the assignments of ``P``.

    Parameters
    ----------
    P : Program
        Extended in place with the derivative assignments.
    outputs : list of sympy.Expr
    seeds : dict
        ``{symbol: d symbol}`` for the independent inputs (e.g. ``c_k: -s_k``).

    Returns
    -------
    list of sympy.Expr
        d output, in terms of P's symbols.
    """
    d = dict(seeds)

    def of(expr):
        """d expr by the sum and product rules (the assignments are polynomials)."""
        if expr.is_Symbol:
            return d.get(expr, sp.S.Zero)
        if expr.is_Number:
            return sp.S.Zero
        if not any(s in d for s in expr.free_symbols):
            return sp.S.Zero
        if expr.is_Add:
            return sp.Add(*[of(a) for a in expr.args])
        if expr.is_Mul:
            args, terms = expr.args, []
            for i, a in enumerate(args):
                da = of(a)
                if da != 0:
                    terms.append(sp.Mul(*args[:i], da, *args[i + 1 :]))
            return sp.Add(*terms)
        if expr.is_Pow and expr.exp.is_Integer:
            return expr.exp * expr.base ** (expr.exp - 1) * of(expr.base)
        return sp.Add(*[sp.diff(expr, s) * d[s] for s in expr.free_symbols if s in d])

    for sym, expr in list(P.assigns):
        if any(s in d for s in expr.free_symbols):
            ds = P.let(of(expr))
            if ds != 0:
                d[sym] = ds
    return [of(e) for e in outputs]


# ----------------------------------------------------------------- kernels
KERNELS = (
    ("mass_matrix", "D(th), (n_v x n_v) row-major, composite-rigid-body algorithm"),
    ("bias", "h(th, nu) = RNEA(q, nu, 0) without gravity, (n_v,)"),
    ("mass_bias", "D and h together (shared CSE)"),
    ("mass_matrix_partials", "dD/dth_k for k = 1..n, each (n_v x n_v) row-major"),
    ("base_rows_rate", "rows 1..6 of D, [D_b D_bm] (6 x n_v), and their rate along dth = nu[6:], sum_k dD/dth_k dth_k "
     "(one forward-mode pass)"),
    ("body_poses", "world pose of the base and of every link frame: [o (3), R (9 row-major)] per body"),
    ("end_effector", "end-effector pose [o (3), R (9)] and its 6 x n_v Jacobian (inertial frame, linear rows first)"),
    ("momentum_energy", "[linear momentum (3), angular momentum about the inertial origin (3)] (inertial frame) and T"),
)
"""Kernel names and what they compute, in emission order."""


@dataclass
class KernelProgram:
    name: str
    doc: str
    inputs: tuple  # names among q, v, p
    outputs: list  # (name, doc, list of exprs)
    program: Program


def kernel_programs(n: int) -> list[KernelProgram]:
    """The staged programs of every kernel of an n-joint chain (:data:`KERNELS`)."""
    ch = SpatialChain(n)
    out = []

    def new(tag="a"):
        return Program(tag)

    def flat(M):
        return [M[r, c] for r in range(M.rows) for c in range(M.cols)]

    docs = dict(KERNELS)
    P = new()
    D = ch.crba(P, ch.joint_rotations(P))
    out.append(KernelProgram("mass_matrix", docs["mass_matrix"], ("q", "p"), [("D", "D [kg, kg m, kg m^2]", flat(D))], P))
    P = new()
    Q = ch.joint_rotations(P)
    h = ch.rnea_bias(P, Q, ch.velocities(P, Q))
    out.append(KernelProgram("bias", docs["bias"], ("q", "v", "p"), [("h", "h [N, N m]", h)], P))
    P = new()
    Q = ch.joint_rotations(P)
    D = ch.crba(P, Q)
    h = ch.rnea_bias(P, Q, ch.velocities(P, Q))
    out.append(KernelProgram("mass_bias", docs["mass_bias"], ("q", "v", "p"), [("D", "D", flat(D)), ("h", "h", h)], P))
    P = new()
    D = flat(ch.crba(P, ch.joint_rotations(P)))
    dD = []
    for k in range(n):
        dD += derivative(P, D, {ch.cos[k]: -ch.sin[k], ch.sin[k]: ch.cos[k]})
    out.append(KernelProgram("mass_matrix_partials", docs["mass_matrix_partials"], ("q", "p"), [("dD", "dD/dth_k, k = 1..n", dD)], P))
    # the planner's rows only (theory.md eqs. (65), (67)-(68)): Ddot = sum_k dD/dth_k dth_k is the derivative
    # along the direction dth, so a single forward-mode pass with d c_k = -s_k dth_k, d s_k = c_k dth_k
    P = new()
    Dr = flat(ch.crba(P, ch.joint_rotations(P)))[: 6 * ch.nv]
    dth = ch.v[6:]
    Drd = derivative(P, Dr, {s: e for k in range(n) for s, e in ((ch.cos[k], -ch.sin[k] * dth[k]), (ch.sin[k], ch.cos[k] * dth[k]))})
    out.append(KernelProgram("base_rows_rate", docs["base_rows_rate"], ("q", "v", "p"),
                             [("Dr", "rows 1..6 of D", Dr), ("Drd", "their rate [kg/s, kg m/s, kg m^2/s]", Drd)], P))
    P = new()
    frames = ch.world_frames(P, ch.joint_rotations(P))
    poses = []
    for i, (o, R) in enumerate(frames):
        if i > 0:  # the URDF link frame: R_aligned U_i
            R = [[P.let(sum(R[r][k] * ch.U[i][k][c] for k in range(3))) for c in range(3)] for r in range(3)]
        poses += list(o) + [R[r][c] for r in range(3) for c in range(3)]
    out.append(KernelProgram("body_poses", docs["body_poses"], ("q", "p"), [("X", "poses [m, -]", poses)], P))
    P = new()
    frames = ch.world_frames(P, ch.joint_rotations(P))
    oE, RE = ch.end_effector_frame(P, frames)
    J = ch.jacobian(P, frames, oE)
    pose = list(oE) + [RE[r][c] for r in range(3) for c in range(3)]
    out.append(KernelProgram("end_effector", docs["end_effector"], ("q", "p"), [("X", "pose [m, -]", pose), ("J", "J [m, -]", flat(J))], P))
    P = new()
    Q = ch.joint_rotations(P)
    mom = ch.momentum_energy(P, Q, ch.velocities(P, Q), ch.base_rotation(P))
    out.append(KernelProgram("momentum_energy", docs["momentum_energy"], ("q", "v", "p"), [("out", "[N s, N m s, J]", list(mom))], P))
    return out, ch


def emit(kp: KernelProgram, ch: SpatialChain) -> tuple[list, int]:
    """Dead-code elimination and CSE of one kernel's program.

    Returns
    -------
    statements : list of (Symbol, Expr)
        Straight-line code in dependency order, then the outputs as
        ``(None, expr)`` entries (one per output element, in order).
    ops : int
        Operation count (``sympy.count_ops``) of the emitted code.
    """
    outs = [e for _, _, exprs in kp.outputs for e in exprs]
    outs = [sp.sympify(e) for e in outs]
    defs = dict(kp.program.assigns)
    needed, stack = set(), [s for e in outs for s in e.free_symbols]
    while stack:
        s = stack.pop()
        if s in defs and s not in needed:
            needed.add(s)
            stack.extend(defs[s].free_symbols)
    live = [(s, e) for s, e in kp.program.assigns if s in needed]
    exprs = [e for _, e in live] + outs
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), order="none")
    rdefs = dict(repl)
    emitted, stmts = set(), []

    def need(expr):
        for s in sorted(expr.free_symbols, key=lambda x: x.name):
            if s in rdefs and s not in emitted:
                need(rdefs[s])
                emitted.add(s)
                stmts.append((s, rdefs[s]))

    for (s, _), e in zip(live, reduced[: len(live)]):
        need(e)
        stmts.append((s, e))
    for e in reduced[len(live):]:
        need(e)
        stmts.append((None, e))
    ops = sum(sp.count_ops(e) for _, e in stmts)
    return stmts, int(ops)


def derive_spatial(n: int) -> tuple[list, SpatialChain, float]:
    """Every kernel of an n-joint chain, emitted: ``[(KernelProgram, statements, ops)]``, chain, seconds."""
    t0 = time.perf_counter()
    kps, ch = kernel_programs(n)
    done = [(kp, *emit(kp, ch)) for kp in kps]
    return done, ch, time.perf_counter() - t0
