"""Emit C kernels (with CSE) and their Cython wrappers from :class:`ChainDynamics`.

Every kernel is a fixed-size C function that reads ``const double`` input
arrays and writes only caller-owned output arrays; parameters are a run-time
array (never baked in).  One ``cse`` call covers all outputs of one kernel.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter

from .chain import PlanarChain
from .lagrange import ChainDynamics

PREFIX = "sr_"
HEADER_NAME = "spacerobot_kernels.h"
SOURCE_NAME = "spacerobot_kernels.c"
PXD_NAME = "sr_kernels.pxd"
PYX_NAME = "_kernels.pyx"


@dataclass(frozen=True)
class Argument:
    """One array argument of a kernel.

    Attributes
    ----------
    name : str
        C parameter name.
    symbols : tuple of sympy.Symbol, optional
        For inputs: the symbol bound to each element, in order.
    expr : sympy.Matrix, optional
        For outputs: the expressions, flattened row-major.
    doc : str
        What the array holds, with units.
    """

    name: str
    size: int
    doc: str
    symbols: tuple = ()
    expr: sp.Matrix | None = None


@dataclass(frozen=True)
class Kernel:
    """A C kernel: inputs, outputs, and the CSE'd body."""

    name: str
    doc: str
    inputs: tuple
    outputs: tuple

    @property
    def c_name(self) -> str:
        return PREFIX + self.name

    def signature(self, trig_input: bool = False) -> str:
        """C prototype; with ``trig_input`` the ``_sc`` variant taking ``sc`` first."""
        args = [f"const double {a.name}[{a.size}]" for a in self.inputs]
        args += [f"double {a.name}[{a.size}]" for a in self.outputs]
        if trig_input:
            return f"void {self.c_name}_sc(const double sc[SR_NSC], {', '.join(args)})"
        return f"void {self.c_name}({', '.join(args)})"

    def render(self, angles: tuple) -> tuple[str, int]:
        """C source of the kernel and its op count after CSE.

        Two functions are emitted.  ``sr_<name>_sc(sc, ...)`` takes
        ``sc = [cos th0, sin th0, cos th1, sin th1, ...]`` from the caller
        (the compiled engine updates it incrementally); ``sr_<name>(...)``
        computes the ``sin``/``cos`` it needs from ``q`` and calls it.
        Trigonometric functions of angle sums are never called: they are
        built from single angles by the addition theorems
        (:func:`angle_sums`).

        Parameters
        ----------
        angles : tuple of sympy.Symbol
            The angle coordinates ``th0..thn``, in ``sc`` order.
        """
        exprs = [e for a in self.outputs for e in a.expr]
        trig_defs, trig_subs = angle_sums(exprs)
        exprs_t = [e.xreplace(trig_subs) for e in exprs]
        replacements, reduced = sp.cse(exprs_t, symbols=sp.numbered_symbols("t"), order="canonical")
        ops = sum(sp.count_ops(r) for _, r in trig_defs + replacements) + sum(sp.count_ops(r) for r in reduced)
        printer = C99CodePrinter()
        single = {sym: f for sym, f in trig_defs if isinstance(f, (sp.sin, sp.cos))}
        composite = [(sym, r) for sym, r in trig_defs if sym not in single]
        used = set().union(*(e.free_symbols for e in exprs_t + [r for _, r in composite])) if exprs else set()
        lines = []
        for a in self.inputs:
            for i, sym in enumerate(a.symbols):
                if sym in used:
                    lines.append(f"    const double {sym.name} = {a.name}[{i}];")
        wrapper = ["    double sc[SR_NSC] = {0};"]
        q_arg = next((a for a in self.inputs if a.name == "q"), None)
        for sym, f in single.items():
            k = angles.index(f.args[0])
            slot = 2 * k + (1 if isinstance(f, sp.sin) else 0)
            lines.append(f"    const double {sym} = sc[{slot}];")
            wrapper.append(f"    sc[{slot}] = {type(f).__name__}({q_arg.name}[{q_arg.symbols.index(f.args[0])}]);")
        for sym, r in composite + replacements:
            lines.append(f"    const double {sym} = {printer.doprint(r)};")
        k = 0
        for a in self.outputs:
            for i in range(a.size):
                lines.append(f"    {a.name}[{i}] = {printer.doprint(reduced[k])};")
                k += 1
        call = ", ".join(["sc"] + [a.name for a in self.inputs + self.outputs])
        wrapper.append(f"    {self.c_name}_sc({call});")
        text = "\n".join(
            [f"/* {self.doc}; sin/cos of single angles from sc. Total ops: {ops} */", self.signature(True), "{"]
            + lines
            + ["}", "", f"/* {self.doc}. Total ops: {ops} + the sin/cos calls */", self.signature(), "{"]
            + wrapper
            + ["}", ""]
        )
        return text, int(ops)


def angle_sums(exprs) -> tuple[list, dict]:
    """Replace ``sin``/``cos`` of angle sums by symbols built from single angles.

    For a sum ``A + th`` (angles ordered as they appear in the state)::

        cos(A + th) = cos(A) cos(th) - sin(A) sin(th)
        sin(A + th) = sin(A) cos(th) + cos(A) sin(th)

    so a kernel evaluates only ``sin``/``cos`` of the single angles it needs.

    Returns
    -------
    defs : list of (Symbol, Expr)
        Definitions in dependency order.
    subs : dict
        ``{sin(...) or cos(...): Symbol}`` for ``xreplace``.
    """
    atoms = set()
    for e in exprs:
        atoms |= e.atoms(sp.sin, sp.cos)
    sums = set()
    for f in atoms:
        terms = sp.Add.make_args(f.args[0])
        if not all(isinstance(t, sp.Symbol) for t in terms):
            raise ValueError(f"trig argument {f.args[0]} is not a sum of angle symbols")
        sums.add(tuple(sorted(terms, key=lambda t: t.name)))
    defs, names = [], {}

    def define(angles: tuple) -> tuple:
        if angles in names:
            return names[angles]
        tag = "_".join(a.name for a in angles)
        c, s_ = sp.Symbol(f"c_{tag}"), sp.Symbol(f"s_{tag}")
        if len(angles) == 1:
            defs.extend([(c, sp.cos(angles[0])), (s_, sp.sin(angles[0]))])
        else:
            cA, sA = define(angles[:-1])
            cB, sB = define(angles[-1:])
            defs.extend([(c, cA * cB - sA * sB), (s_, sA * cB + cA * sB)])
        names[angles] = (c, s_)
        return c, s_

    for angles in sorted(sums, key=lambda a: (len(a), [t.name for t in a])):
        define(angles)
    subs = {}
    for f in atoms:
        c, s_ = names[tuple(sorted(sp.Add.make_args(f.args[0]), key=lambda t: t.name))]
        subs[f] = c if isinstance(f, sp.cos) else s_
    return defs, subs


def kernels(dyn: ChainDynamics) -> list[Kernel]:
    """The kernel set the runtime uses, in emission order."""
    c = dyn.chain
    nq, na = c.n_q, c.n_links + 1
    q = Argument("q", nq, "generalized coordinates [m, m, rad, ...]", symbols=c.q)
    qd = Argument("qd", nq, "generalized rates [m/s, m/s, rad/s, ...]", symbols=c.qd)
    p = Argument("p", len(c.params), "parameters, see PARAM_NAMES", symbols=c.params)
    D = Argument("D", nq * nq, "inertia matrix D(q), row-major [kg, kg m, kg m^2]", expr=dyn.D.reshape(nq * nq, 1))
    h = Argument("h", nq, "H(q, qd) qd, Coriolis/centrifugal [N, N m]", expr=dyn.h)
    dD = Argument(
        "dD",
        na * nq * nq,
        "dD/dth_k for k = 0..n, each row-major",
        expr=sp.Matrix.vstack(*[m.reshape(nq * nq, 1) for m in dyn.dD]),
    )
    npts = dyn.points.shape[0]
    pts = Argument("r", npts, "[x, y] of C0..Cn, O1..On, E [m]", expr=dyn.points)
    ee = Argument("r", 2, "end-effector position [m]", expr=dyn.ee)
    jac = Argument("J", 2 * nq, "d r_E / d q, row-major 2 x n_q", expr=dyn.ee_jacobian.reshape(2 * nq, 1))
    mom = Argument(
        "out",
        4,
        "[p_x, p_y, L, T]: momentum [N s, N s, N m s] and kinetic energy [J]",
        expr=sp.Matrix.vstack(dyn.momentum, sp.Matrix([dyn.T])),
    )
    # Base rows [D_b D_bm] at zero base attitude: the planner's coupling row g
    # (paper.md §8.3) is invariant to the base pose, so th0 = 0 is exact there.
    th0 = c.joint_angles[0]
    rows = dyn.D[:3, :].subs(th0, 0)
    base_rows = Argument("Dr", 3 * nq, "rows 1-3 of D at th0 = 0: [D_b D_bm], row-major", expr=rows.reshape(3 * nq, 1))
    base_rows_d = Argument(
        "dDr",
        c.n_links * 3 * nq,
        "d/dth_k (k = 1..n) of rows 1-3 of D at th0 = 0",
        expr=sp.Matrix.vstack(*[rows.diff(th).reshape(3 * nq, 1) for th in c.joint_angles[1:]]),
    )
    row3 = rows[2, 3:]  # eq. (9): the attitude row of D_bm, the 'paper' planner's g
    coupling = Argument("g", c.n_links, "row 3 of D_bm at th0 = 0 (eq. 9)", expr=row3.reshape(c.n_links, 1))
    coupling_d = Argument(
        "dg",
        c.n_links * c.n_links,
        "dg/dth_k (k = 1..n), each a row",
        expr=sp.Matrix.vstack(*[row3.diff(th).reshape(c.n_links, 1) for th in c.joint_angles[1:]]),
    )
    return [
        Kernel("mass_matrix", "D(q), eq. (1)", (q, p), (D,)),
        Kernel("bias", "h = H(q, qd) qd, eq. (1)", (q, qd, p), (h,)),
        Kernel("mass_bias", "D(q) and H(q, qd) qd together (shared CSE)", (q, qd, p), (D, h)),
        Kernel("mass_matrix_partials", "dD/dth_k for the angle coordinates", (q, p), (dD,)),
        Kernel("points", "CoM, joint and tip positions", (q, p), (pts,)),
        Kernel("end_effector", "tip position and its Jacobian", (q, p), (ee, jac)),
        Kernel("base_rows", "rows 1-3 of D at zero base attitude (planner)", (q, p), (base_rows,)),
        Kernel("base_rows_partials", "joint-angle partials of base_rows (planner)", (q, p), (base_rows_d,)),
        Kernel("coupling_row", "attitude coupling row g of the 'paper' planner", (q, p), (coupling,)),
        Kernel("coupling_row_partials", "joint-angle partials of coupling_row", (q, p), (coupling_d,)),
        Kernel("momentum_energy", "momentum about the inertial origin and kinetic energy, §8.1", (q, qd, p), (mom,)),
    ]


def inputs_hash(chain: PlanarChain) -> str:
    """SHA-256 over the derive sources, the sympy version and the chain size."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    digest.update(sp.__version__.encode())
    digest.update(str(chain.n_links).encode())
    return digest.hexdigest()


def _banner(comment: str, chain: PlanarChain, ops: dict[str, int]) -> str:
    lines = [
        "Generated by derive/ (python -m derive); DO NOT EDIT. Run `make derive`.",
        f"sympy {sp.__version__}; inputs sha256 {inputs_hash(chain)}",
        f"planar free-floating chain, n_links = {chain.n_links}",
        "state q  = [" + ", ".join(s.name for s in chain.q) + "]",
        "rates qd = [" + ", ".join(s.name for s in chain.qd) + "]",
        "params p = [" + ", ".join(s.name for s in chain.params) + "]",
    ]
    lines += [f"{PREFIX}{k}: Total ops: {v}" for k, v in ops.items()]
    return "\n".join(comment + (" " + ln if ln else "") for ln in lines) + "\n"


def render(dyn: ChainDynamics) -> dict[str, str]:
    """Render every generated file.

    Returns
    -------
    dict
        File name -> file text.
    """
    chain = dyn.chain
    ks = kernels(dyn)
    bodies = {k.name: k.render(chain.joint_angles) for k in ks}
    ops = {k.name: bodies[k.name][1] for k in ks}
    nq, np_ = chain.n_q, len(chain.params)
    point_names = [name for name, _ in chain.points()]

    h = ["/*", _banner(" *", chain, ops).rstrip("\n"), " */", "#ifndef SPACEROBOT_KERNELS_H", "#define SPACEROBOT_KERNELS_H", ""]
    h += [f"#define SR_NQ {nq}", f"#define SR_NP {np_}", f"#define SR_NA {chain.n_links + 1}", f"#define SR_NPOINTS {len(point_names)}"]
    h += ["#define SR_NSC (2 * SR_NA) /* sc = [cos th0, sin th0, ..., cos thn, sin thn] */", ""]
    for k in ks:
        h.append(f"/* {k.doc}.")
        for a in k.inputs + k.outputs:
            h.append(f" *   {a.name}[{a.size}]: {a.doc}")
        h.append(" */")
        h.append(k.signature() + ";")
        h.append(k.signature(True) + ";")
        h.append("")
    h.append("#endif")

    c = ["/*", _banner(" *", chain, ops).rstrip("\n"), " */", "#include <math.h>", f'#include "{HEADER_NAME}"', ""]
    for k in ks:
        c.append(bodies[k.name][0])

    pxd = [_banner("#", chain, ops), f'cdef extern from "{HEADER_NAME}" nogil:']
    for name in ("SR_NQ", "SR_NP", "SR_NA", "SR_NPOINTS", "SR_NSC"):
        pxd.append(f"    enum: {name}")
    for k in ks:
        args = [f"const double* {a.name}" for a in k.inputs] + [f"double* {a.name}" for a in k.outputs]
        pxd.append(f"    void {k.c_name}({', '.join(args)})")
        pxd.append(f"    void {k.c_name}_sc(const double* sc, {', '.join(args)})")
    pxd.append("")

    c_text = "\n".join(c)
    pyx = [_banner("#", chain, ops), "# cython: language_level=3, boundscheck=False, wraparound=False"]
    pyx += [
        '"""Private compiled kernels of spacerobot (generated; see derive/)."""',
        "cimport numpy as cnp",
        "cimport sr_kernels as K",
        "",
        "cnp.import_array()",
        "",
        f"N_LINKS = {chain.n_links}",
        f"STATE_NAMES = {tuple(s.name for s in chain.q)!r}",
        f"RATE_NAMES = {tuple(s.name for s in chain.qd)!r}",
        f"PARAM_NAMES = {tuple(s.name for s in chain.params)!r}",
        f"POINT_NAMES = {tuple(point_names)!r}",
        f"INPUTS_SHA256 = {inputs_hash(chain)!r}",
        f"OP_COUNTS = {ops!r}",
        f"KERNELS_SHA256 = {hashlib.sha256(c_text.encode()).hexdigest()!r}  # of {SOURCE_NAME}",
        "",
        "",
        "cdef inline double* _data(cnp.ndarray a, Py_ssize_t n, str name, bint out) except NULL:",
        '    """Pointer to the data of a C-contiguous float64 array of n elements (writable if out)."""',
        "    if (cnp.PyArray_TYPE(a) != cnp.NPY_DOUBLE or not cnp.PyArray_IS_C_CONTIGUOUS(a)",
        "            or cnp.PyArray_SIZE(a) != n or (out and not cnp.PyArray_ISWRITEABLE(a))):",
        "        kind = 'a writable' if out else 'a'",
        "        raise ValueError(f'{name} must be {kind} C-contiguous float64 array of {n} elements')",
        "    return <double*>cnp.PyArray_DATA(a)",
        "",
    ]
    for k in ks:
        args = [f"cnp.ndarray {a.name} not None" for a in k.inputs + k.outputs]
        pyx.append("")
        pyx.append(f"def {k.name}({', '.join(args)}):")
        pyx.append(f'    """{k.doc}; writes into the output arrays {", ".join(a.name for a in k.outputs)}."""')
        for a in k.inputs + k.outputs:
            out = a in k.outputs
            pyx.append(f"    cdef double* {a.name}_ = _data({a.name}, {a.size}, {a.name!r}, {out})")
        call = ", ".join(f"{a.name}_" for a in k.inputs + k.outputs)
        pyx.append("    with nogil:")
        pyx.append(f"        K.{k.c_name}({call})")
    pyx.append("")

    return {
        HEADER_NAME: "\n".join(h) + "\n",
        SOURCE_NAME: c_text,
        PXD_NAME: "\n".join(pxd),
        PYX_NAME: "\n".join(pyx),
    }
