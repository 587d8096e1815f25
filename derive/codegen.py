"""Emit C kernels (with CSE) and their Cython wrappers from :class:`ChainDynamics`.

Every kernel is a fixed-size C function that reads ``const double`` input
arrays and writes only caller-owned output arrays; parameters are a run-time
array (never baked in).  One ``cse`` call covers all outputs of one kernel.

One kernel set per chain size n is emitted, with the prefix ``sr<n>_``
(``sr<n>_kernels.{h,c}``, :func:`render`).  The files shared by all sets
(:func:`render_shared`) are the C table ``sr_kernel_set(n)`` of function
pointers, the 3-link compatibility names ``sr_*`` / ``SR_*`` used by
``spacerobot/sim/engine.c``, and the Cython wrapper ``spacerobot.model._kernels``.
Each set's header records a SHA-256 of its own two files, so a set can be
checked without re-deriving it (:func:`read_meta`).
"""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter

from .chain import PlanarChain
from .hoist import Hoister
from .lagrange import ChainDynamics

LEGACY_N_LINKS = 3
"""The chain size behind the unprefixed ``sr_*`` / ``SR_*`` names (``spacerobot/sim/engine.c``)."""
LEGACY_HEADER = "spacerobot_kernels.h"
TABLE_HEADER = "sr_kernel_table.h"
TABLE_SOURCE = "sr_kernel_table.c"
PXD_NAME = "sr_kernels.pxd"
PYX_NAME = "_kernels.pyx"
CONTENT_PLACEHOLDER = "@CONTENT_SHA256@"
DIMENSIONS = ("n", "nq", "np", "npoints")
"""Names an :class:`Argument` shape may use: links, coordinates, parameters, named points."""


def prefix(n_links: int) -> str:
    """C name prefix of the kernel set of an ``n_links`` chain, ``sr<n>_``."""
    return f"sr{n_links}_"


def set_files(n_links: int) -> tuple[str, str]:
    """File names ``(header, source)`` of the kernel set of an ``n_links`` chain."""
    return f"sr{n_links}_kernels.h", f"sr{n_links}_kernels.c"


@dataclass(frozen=True)
class Argument:
    """One array argument of a kernel.

    Attributes
    ----------
    name : str
        C parameter name.
    shape : str
        Element count as an expression in :data:`DIMENSIONS`, e.g. ``"nq*nq"``.
    size : int
        That count for this chain.
    symbols : tuple of sympy.Symbol, optional
        For inputs: the symbol bound to each element, in order.
    expr : sympy.Matrix, optional
        For outputs: the expressions, flattened row-major.
    doc : str
        What the array holds, with units.
    """

    name: str
    shape: str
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
    prefix: str
    hoisted: bool = False
    cse_per_output: bool = False
    """CSE each output array on its own (one body, the trigonometric defs shared): each output's expressions
    then come out as those of the kernel that has it alone, so the same numbers bit for bit."""

    @property
    def c_name(self) -> str:
        """C function name, ``sr<n>_<name>``."""
        return self.prefix + self.name

    def signature(self, trig_input: bool = False, constants: bool = False) -> str:
        """C prototype; with ``trig_input`` the ``_sc`` variant taking ``sc`` first; with
        ``constants`` the ``_k`` variant, ``sc`` first and the set's constants ``k`` after ``p``."""
        args = [f"const double {a.name}[{a.size}]" for a in self.inputs]
        if constants:
            args.append(f"const double k[{self.prefix.upper()}NK]")
        args += [f"double {a.name}[{a.size}]" for a in self.outputs]
        if constants:
            return f"void {self.c_name}_k(const double sc[{self.prefix.upper()}NSC], {', '.join(args)})"
        if trig_input:
            return f"void {self.c_name}_sc(const double sc[{self.prefix.upper()}NSC], {', '.join(args)})"
        return f"void {self.c_name}({', '.join(args)})"

    def render(self, angles: tuple, hoister: Hoister | None = None) -> tuple[str, int]:
        """C source of the kernel and its op count after CSE.

        Two functions are emitted (three if ``hoister`` is given and the kernel is
        :attr:`hoisted`).  ``sr<n>_<name>_sc(sc, ...)`` takes
        ``sc = [cos th0, sin th0, cos th1, sin th1, ...]`` from the caller
        (the compiled engine updates it incrementally); ``sr<n>_<name>(...)``
        computes the ``sin``/``cos`` it needs from ``q`` and calls it.
        Trigonometric functions of angle sums are never called: they are
        built from single angles by the addition theorems
        (:func:`angle_sums`).  ``sr<n>_<name>_k(sc, ..., p, k, ...)`` is the
        ``_sc`` body with its parameter-only subexpressions read from the
        set's constants ``k`` (:mod:`derive.hoist`): the same outputs bit for
        bit, for the compiled loop, which computes ``k`` once per run.

        Parameters
        ----------
        angles : tuple of sympy.Symbol
            The angle coordinates ``th0..thn``, in ``sc`` order.
        hoister : Hoister, optional
            The set's constants, which the ``_k`` variant adds to.
        """
        exprs = [e for a in self.outputs for e in a.expr]
        trig_defs, trig_subs = angle_sums(exprs)
        exprs_t = [e.xreplace(trig_subs) for e in exprs]
        if self.cse_per_output:
            names, replacements, reduced, at = sp.numbered_symbols("t"), [], [], 0
            for a in self.outputs:
                rep_a, red_a = sp.cse(exprs_t[at:at + a.size], symbols=names, order="canonical")
                replacements, reduced, at = replacements + rep_a, reduced + red_a, at + a.size
        else:
            replacements, reduced = sp.cse(exprs_t, symbols=sp.numbered_symbols("t"), order="canonical")
        ops = sum(sp.count_ops(r) for _, r in trig_defs + replacements) + sum(sp.count_ops(r) for r in reduced)
        printer = C99CodePrinter()
        single = {sym: f for sym, f in trig_defs if isinstance(f, (sp.sin, sp.cos))}
        composite = [(sym, r) for sym, r in trig_defs if sym not in single]
        used = set().union(*(e.free_symbols for e in exprs_t + [r for _, r in composite])) if exprs else set()
        loads = [(sym.name, f"{a.name}[{i}]") for a in self.inputs for i, sym in enumerate(a.symbols) if sym in used]
        q_arg = next((a for a in self.inputs if a.name == "q"), None)
        slots = {}  # the sc slot of each single angle's sin or cos, and the call that fills it from q
        for sym, f in single.items():
            slot = 2 * angles.index(f.args[0]) + (1 if isinstance(f, sp.sin) else 0)
            slots[str(sym)] = slot, f"{type(f).__name__}({q_arg.name}[{q_arg.symbols.index(f.args[0])}])"
            loads.append((str(sym), f"sc[{slot}]"))
        lines = [f"    const double {name} = {e};" for name, e in loads]
        n_inputs = len(lines)
        defs = [(str(sym), printer.doprint(r)) for sym, r in composite + replacements]
        outs, k = [], 0
        for a in self.outputs:
            for i in range(a.size):
                outs.append((f"{a.name}[{i}]", printer.doprint(reduced[k])))
                k += 1
        # the _sc body holds only what an output reads: a sum angle's cos (or sin) that no output needs is
        # built for the sums above it or not at all, and its load or definition would be dead code
        live = live_definitions(loads + defs, outs)
        body = [f"    const double {name} = {e};" for name, e in live] + [f"    {lhs} = {e};" for lhs, e in outs]
        live_names = {name for name, _ in live}
        wrapper = [f"    double sc[{self.prefix.upper()}NSC] = {{0}};"]
        wrapper += [f"    sc[{slot}] = {call};" for name, (slot, call) in slots.items() if name in live_names]
        call = ", ".join(["sc"] + [a.name for a in self.inputs + self.outputs])
        wrapper.append(f"    {self.c_name}_sc({call});")
        text = "\n".join(
            [f"/* {self.doc}; sin/cos of single angles from sc. Total ops: {ops} */", self.signature(True), "{"]
            + body
            + ["}", "", f"/* {self.doc}. Total ops: {ops} + the sin/cos calls */", self.signature(), "{"]
            + wrapper
            + ["}", ""]
        )
        if hoister is not None and self.hoisted:
            hdefs, houts = hoister.kernel(defs, outs)
            body = [f"    const double {name} = {e};" for name, e in hdefs] + [f"    {lhs} = {e};" for lhs, e in houts]
            used = set(re.findall(r"[A-Za-z_]\w*", "\n".join(body)))
            loads = [ln for ln in lines[:n_inputs] if ln.split()[2] in used]
            load_defs = [(ln.split()[2], ln.split("=", 1)[1].strip().rstrip(";")) for ln in loads]
            text += "\n".join(
                [f"/* {self.doc}; sin/cos from sc, parameter-only subexpressions from k = {self.prefix}constants(p)"
                 f" (the _sc outputs bit for bit) */", self.signature(constants=True), "{"]
                + demand_order(load_defs + hdefs, houts) + ["}", ""]
            )
        return text, int(ops)


def live_definitions(defs: list[tuple[str, str]], outs: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """The definitions some output reads, directly or through other definitions, in their given order.

    Parameters
    ----------
    defs : list of (name, expr)
        ``const double name = expr;`` in a valid order.
    outs : list of (lhs, expr)
        ``lhs = expr;``.
    """
    ident = re.compile(r"[A-Za-z_]\w*")
    known = dict(defs)
    live: set[str] = set()
    pending = [t for _, e in outs for t in ident.findall(e) if t in known]
    while pending:
        name = pending.pop()
        if name not in live:
            live.add(name)
            pending += [t for t in ident.findall(known[name]) if t in known]
    return [(name, e) for name, e in defs if name in live]


def demand_order(defs: list[tuple[str, str]], outs: list[tuple[str, str]]) -> list[str]:
    """The statements of a kernel body in demand order.

    Each output is written as soon as the definitions it reads exist, and a
    definition is emitted (depth first) just before the first output that
    needs it, outputs taken in their order.  The statements are the same, so
    are the numbers bit for bit; the live ranges are shorter, so the compiler
    spills fewer registers.

    Parameters
    ----------
    defs : list of (name, expr)
        ``const double name = expr;`` in a valid order (inputs' loads included).
    outs : list of (lhs, expr)
        ``lhs = expr;``.

    Returns
    -------
    list of str
        The C lines.
    """
    ident = re.compile(r"[A-Za-z_]\w*")
    known = dict(defs)
    needs = {name: [t for t in ident.findall(e) if t in known] for name, e in defs}
    out_needs = [[t for t in ident.findall(e) if t in known] for _, e in outs]
    emitted: set[str] = set()
    written = [False] * len(outs)
    lines: list[str] = []

    def define(name: str) -> None:
        if name in emitted:
            return
        for t in needs[name]:
            define(t)
        emitted.add(name)
        lines.append(f"    const double {name} = {known[name]};")

    def write_ready() -> None:
        for i, (lhs, e) in enumerate(outs):
            if not written[i] and all(t in emitted for t in out_needs[i]):
                written[i] = True
                lines.append(f"    {lhs} = {e};")

    write_ready()
    for i in range(len(outs)):
        if not written[i]:
            for t in out_needs[i]:
                define(t)
            write_ready()
    return lines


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


def kernels(chain: PlanarChain, dyn: ChainDynamics | None = None) -> list[Kernel]:
    """The kernel set the runtime uses, in emission order.

    Parameters
    ----------
    chain : PlanarChain
    dyn : ChainDynamics, optional
        The derived expressions of ``chain``; without them the outputs carry
        names, shapes and sizes only (enough for the shared files).

    Returns
    -------
    list of Kernel
    """
    c = chain
    dims = {"n": c.n_links, "nq": c.n_q, "np": len(c.params), "npoints": 2 * (c.n_links + 1)}

    def arg(name, shape, doc, symbols=(), build=None):
        size = eval(shape, {"__builtins__": {}}, dims)  # shape: integer arithmetic on DIMENSIONS
        expr = None if dyn is None or build is None else build(dyn)
        return Argument(name, shape, size, doc, symbols=symbols, expr=expr)

    def th0_rows(d):
        # Base rows [D_b D_bm] at zero base attitude: the planner's coupling row g
        # (docs/theory.md §3) is invariant to the base pose, so th0 = 0 is exact there.
        return d.D[:3, :].subs(c.joint_angles[0], 0)

    def stack(mats):
        return sp.Matrix.vstack(*[m.reshape(m.shape[0] * m.shape[1], 1) for m in mats])

    joints = c.joint_angles[1:]
    q = arg("q", "nq", "generalized coordinates [m, m, rad, ...]", c.q)
    qd = arg("qd", "nq", "generalized rates [m/s, m/s, rad/s, ...]", c.qd)
    p = arg("p", "np", "parameters, see PARAM_NAMES", c.params)
    D = arg("D", "nq*nq", "inertia matrix D(q), row-major [kg, kg m, kg m^2]", build=lambda d: stack([d.D]))
    h = arg("h", "nq", "H(q, qd) qd, Coriolis/centrifugal [N, N m]", build=lambda d: d.h)
    dD = arg("dD", "(n+1)*nq*nq", "dD/dth_k for k = 0..n, each row-major", build=lambda d: stack(d.dD))
    pts = arg("r", "2*npoints", "[x, y] of C0..Cn, O1..On, E [m]", build=lambda d: d.points)
    ee = arg("r", "2", "end-effector position [m]", build=lambda d: d.ee)
    jac = arg("J", "2*nq", "d r_E / d q, row-major 2 x n_q", build=lambda d: stack([d.ee_jacobian]))
    mom = arg(
        "out",
        "4",
        "[p_x, p_y, L, T]: momentum [N s, N s, N m s] and kinetic energy [J]",
        build=lambda d: sp.Matrix.vstack(d.momentum, sp.Matrix([d.T])),
    )
    rows = arg("Dr", "3*nq", "rows 1-3 of D at th0 = 0: [D_b D_bm], row-major", build=lambda d: stack([th0_rows(d)]))
    # the tip Jacobian at th0 = 0, with rows: the planned end-effector speed (engine_chain.h ee_speed2)
    jac0 = arg("J", "2*nq", "d r_E / d q at th0 = 0, row-major 2 x n_q",
               build=lambda d: stack([d.ee_jacobian.subs(c.joint_angles[0], 0)]))
    rows_d = arg(
        "dDr",
        "n*3*nq",
        "d/dth_k (k = 1..n) of rows 1-3 of D at th0 = 0",
        build=lambda d: stack([th0_rows(d).diff(th) for th in joints]),
    )
    # eq. (9): the attitude row of D_bm, the 'paper' planner's g
    g = arg("g", "n", "row 3 of D_bm at th0 = 0 (eq. 9)", build=lambda d: stack([th0_rows(d)[2, 3:]]))
    dg = arg(
        "dg",
        "n*n",
        "dg/dth_k (k = 1..n), each a row",
        build=lambda d: stack([th0_rows(d)[2, 3:].diff(th) for th in joints]),
    )
    specs = [
        ("mass_matrix", "D(q), eq. (1)", (q, p), (D,)),
        ("bias", "h = H(q, qd) qd, eq. (1)", (q, qd, p), (h,)),
        ("mass_bias", "D(q) and H(q, qd) qd together (shared CSE)", (q, qd, p), (D, h)),
        ("mass_matrix_partials", "dD/dth_k for the angle coordinates", (q, p), (dD,)),
        ("points", "CoM, joint and tip positions", (q, p), (pts,)),
        ("end_effector", "tip position and its Jacobian", (q, p), (ee, jac)),
        ("base_rows", "rows 1-3 of D at zero base attitude (planner)", (q, p), (rows,)),
        ("base_rows_partials", "joint-angle partials of base_rows (planner)", (q, p), (rows_d,)),
        ("coupling_row", "attitude coupling row g of the 'paper' planner", (q, p), (g,)),
        ("coupling_row_partials", "joint-angle partials of coupling_row", (q, p), (dg,)),
        ("momentum_energy", "momentum about the inertial origin and kinetic energy, docs/theory.md eq. (41)", (q, qd, p), (mom,)),
        ("ee_speed_rows", "base_rows and end_effector's J at th0 = 0 in one call (the planned EE speed)", (q, p),
         (rows, jac0)),
    ]
    return [Kernel(name, doc, ins, outs, prefix(c.n_links), name in HOISTED, name in CSE_PER_OUTPUT)
            for name, doc, ins, outs in specs]


HOISTED = ("mass_bias", "end_effector", "base_rows", "base_rows_partials", "coupling_row", "coupling_row_partials",
           "ee_speed_rows")
"""The kernels with a ``_k`` variant (:meth:`Kernel.render`): those the compiled loop calls every step."""

CSE_PER_OUTPUT = ("ee_speed_rows",)
"""Kernels whose outputs are CSE'd one by one (:attr:`Kernel.cse_per_output`): ``ee_speed_rows`` gives base_rows'
numbers and end_effector's J at th0 = 0 bit for bit (the sin/cos of th0 = 0 being 1 and 0 exactly)."""


PLANAR_SOURCES = ("__init__.py", "chain.py", "codegen.py", "hoist.py", "lagrange.py")
"""The derive sources a planar set depends on (the spatial ones, derive/spatial*.py, have their own hash)."""


def inputs_hash(chain: PlanarChain) -> str:
    """SHA-256 over the planar derive sources (:data:`PLANAR_SOURCES`), the sympy version and the chain size."""
    digest = hashlib.sha256()
    for path in (Path(__file__).parent / name for name in PLANAR_SOURCES):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    digest.update(sp.__version__.encode())
    digest.update(str(chain.n_links).encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class SetMeta:
    """What the shared files need to know of one derived kernel set.

    Attributes
    ----------
    n_links : int
    ops : dict
        Kernel name -> op count after CSE.
    inputs_sha256 : str
        :func:`inputs_hash` of the chain when the set was derived.
    content_sha256 : str
        SHA-256 of the set's header and source, each with this hash replaced
        by :data:`CONTENT_PLACEHOLDER`.
    nk : int
        Entries of the set's constants ``k`` (``sr<n>_NK``, :mod:`derive.hoist`).
    """

    n_links: int
    ops: dict
    inputs_sha256: str
    content_sha256: str
    nk: int


def _sha256(texts) -> str:
    digest = hashlib.sha256()
    for text in texts:
        digest.update(text.encode())
    return digest.hexdigest()


def _banner(comment: str, lines: list[str]) -> str:
    lines = ["Generated by derive/ (python -m derive); DO NOT EDIT. Run `make derive`."] + lines
    return "\n".join(comment + (" " + ln if ln else "") for ln in lines) + "\n"


def _c_banner(lines: list[str]) -> list[str]:
    return ["/*", _banner(" *", lines).rstrip("\n"), " */"]


def render(dyn: ChainDynamics) -> tuple[dict[str, str], SetMeta]:
    """Render the kernel set of one chain: ``sr<n>_kernels.h`` and ``sr<n>_kernels.c``.

    Returns
    -------
    files : dict
        File name -> file text.
    meta : SetMeta
    """
    chain = dyn.chain
    n = chain.n_links
    ks = kernels(chain, dyn)
    hoister = Hoister(s.name for s in chain.params)
    bodies = {k.name: k.render(chain.joint_angles, hoister) for k in ks}
    nk = max(1, len(hoister.entries))
    ops = {k.name: bodies[k.name][1] for k in ks}
    pre, PRE = prefix(n), prefix(n).upper()
    header_name, source_name = set_files(n)
    banner = _c_banner(
        [
            f"sympy {sp.__version__}; inputs sha256 {inputs_hash(chain)}",
            f"content sha256 {CONTENT_PLACEHOLDER} (of {header_name} and {source_name}, with this hash blanked)",
            f"planar free-floating chain, n_links = {n}",
            "state q  = [" + ", ".join(s.name for s in chain.q) + "]",
            "rates qd = [" + ", ".join(s.name for s in chain.qd) + "]",
            "params p = [" + ", ".join(s.name for s in chain.params) + "]",
        ]
        + [f"{pre}{k}: Total ops: {v}" for k, v in ops.items()]
    )
    guard = f"{PRE}KERNELS_H"
    h = banner + [f"#ifndef {guard}", f"#define {guard}", ""]
    h += [f"#define {PRE}NQ {chain.n_q}", f"#define {PRE}NP {len(chain.params)}", f"#define {PRE}NA {n + 1}"]
    h += [f"#define {PRE}NPOINTS {len(chain.points())}"]
    h += [f"#define {PRE}NSC (2 * {PRE}NA) /* sc = [cos th0, sin th0, ..., cos thn, sin thn] */"]
    h += [f"#define {PRE}NK {nk} /* k = {pre}constants(p): the parameter-only subexpressions of the _k kernels */", ""]
    for k in ks:
        h.append(f"/* {k.doc}.")
        for a in k.inputs + k.outputs:
            h.append(f" *   {a.name}[{a.size}]: {a.doc}")
        h.append(" */")
        h.append(k.signature() + ";")
        h.append(k.signature(True) + ";")
        if k.hoisted:
            h.append(k.signature(constants=True) + ";")
        h.append("")
    h += [
        "/* The per-robot constants k of the _k kernels (derive/hoist.py), computed once per parameter vector.",
        f" *   p[{len(chain.params)}]: parameters, see PARAM_NAMES",
        f" *   k[{nk}]: parameter-only subexpressions",
        " */",
        f"void {pre}constants(const double p[{len(chain.params)}], double k[{PRE}NK]);",
        "",
        "#endif",
    ]
    c = banner + ["#include <math.h>", f'#include "{header_name}"', ""]
    c += [bodies[k.name][0] for k in ks]
    used = set(re.findall(r"[A-Za-z_]\w*", "\n".join(hoister.entries)))
    c += [f"/* The per-robot constants of the _k kernels, {len(hoister.entries)} entries. */",
          f"void {pre}constants(const double p[{len(chain.params)}], double k[{PRE}NK])", "{"]
    c += [f"    const double {sym.name} = p[{i}];" for i, sym in enumerate(chain.params) if sym.name in used]
    c += [f"    k[{i}] = {e};" for i, e in enumerate(hoister.entries)] + (["    k[0] = 0;"] if not hoister.entries else [])
    c += ["}", ""]
    texts = ["\n".join(h) + "\n", "\n".join(c)]
    digest = _sha256(texts)
    files = {name: text.replace(CONTENT_PLACEHOLDER, digest) for name, text in zip((header_name, source_name), texts)}
    return files, SetMeta(n, ops, inputs_hash(chain), digest, nk)


def read_meta(outdir: Path, n_links: int) -> SetMeta:
    """The :class:`SetMeta` of a committed kernel set, checked against its recorded hashes.

    Parameters
    ----------
    outdir : Path
        The directory holding ``sr<n>_kernels.{h,c}``.
    n_links : int

    Returns
    -------
    SetMeta

    Raises
    ------
    ValueError
        If a file is missing, differs from the content hash recorded in its
        header (a hand edit), or was derived from other derive sources or
        another sympy (stale).
    """
    names = set_files(n_links)
    paths = [Path(outdir) / name for name in names]
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        raise ValueError(f"kernel set n = {n_links}: missing {', '.join(missing)}; run `make derive`")
    texts = [p.read_text() for p in paths]
    found = re.search(r"content sha256 ([0-9a-f]{64})", texts[0])
    recorded = found.group(1) if found else CONTENT_PLACEHOLDER
    if _sha256([t.replace(recorded, CONTENT_PLACEHOLDER) for t in texts]) != recorded:
        raise ValueError(f"{' / '.join(names)} differ from the content sha256 in their header (a hand edit?); run `make derive`")
    found = re.search(r"inputs sha256 ([0-9a-f]{64})", texts[0])
    if not found or found.group(1) != inputs_hash(PlanarChain(n_links)):
        raise ValueError(f"{names[0]} was derived from other derive/ sources or another sympy (stale); run `make derive`")
    ops = {m.group(1): int(m.group(2)) for m in re.finditer(rf"\* {prefix(n_links)}(\w+): Total ops: (\d+)", texts[0])}
    nk = re.search(rf"#define {prefix(n_links).upper()}NK (\d+)", texts[0])
    return SetMeta(n_links, ops, found.group(1), recorded, int(nk.group(1)) if nk else 1)


def _table_fields(ks: list[Kernel]) -> list[tuple[str, str, str]]:
    """``(field, C pointer declaration, comment)`` for every kernel pointer of the table."""
    rows = []
    for k in ks:
        args = [f"const double *{a.name}" for a in k.inputs] + [f"double *{a.name}" for a in k.outputs]
        shapes = ", ".join(f"{a.name}[{a.shape}]" for a in k.inputs + k.outputs)
        rows.append((k.name, f"void (*{k.name})({', '.join(args)})", f"{k.doc}: {shapes}"))
        rows.append((k.name + "_sc", f"void (*{k.name}_sc)(const double *sc, {', '.join(args)})", "the same, sin/cos from sc[nsc]"))
        if k.hoisted:
            kargs = [f"const double *{a.name}" for a in k.inputs] + ["const double *k"] + [f"double *{a.name}" for a in k.outputs]
            rows.append((k.name + "_k", f"void (*{k.name}_k)(const double *sc, {', '.join(kargs)})",
                         "the same, sin/cos from sc[nsc], constants from k[nk] (bit for bit)"))
    rows.append(("constants", "void (*constants)(const double *p, double *k)", "k[nk] of the _k kernels from p[np]"))
    return rows


def _render_pyx(lines: list[str], metas: list[SetMeta], ks: list[Kernel]) -> str:
    """The Cython wrapper ``spacerobot.model._kernels`` over the table."""
    meta = {}
    for m in metas:
        c = PlanarChain(m.n_links)
        meta[m.n_links] = {
            "state_names": tuple(s.name for s in c.q),
            "rate_names": tuple(s.name for s in c.qd),
            "param_names": tuple(s.name for s in c.params),
            "point_names": tuple(name for name, _ in c.points()),
            "op_counts": m.ops,
            "inputs_sha256": m.inputs_sha256,
            "content_sha256": m.content_sha256,
        }
    text = (Path(__file__).parent / "kernels.pyx.in").read_text()
    text = text.replace("@MAX_LINKS@", str(metas[-1].n_links))
    text = text.replace("@SHIPPED@", repr(tuple(meta)))
    text = text.replace("@INPUTS_SHA256@", repr(_sha256(m.inputs_sha256 for m in metas)))
    text = text.replace("@KERNELS_SHA256@", repr(_sha256(m.content_sha256 for m in metas)))
    text = text.replace("@META@", "{\n" + "".join(f"    {n}: {v!r},\n" for n, v in meta.items()) + "}")
    pyx = [_banner("#", lines) + text.rstrip("\n")]
    for k in ks:
        args = [f"cnp.ndarray {a.name} not None" for a in k.inputs + k.outputs]
        shapes = ", ".join(f"{a.name}[{a.shape}]" for a in k.inputs + k.outputs)
        pyx += ["", f"    def {k.name}(self, {', '.join(args)}):"]
        pyx.append(f'        """{k.doc}; {shapes}; writes into {", ".join(a.name for a in k.outputs)}."""')
        for a in k.inputs + k.outputs:
            size = re.sub(r"\b(%s)\b" % "|".join(DIMENSIONS), r"self.\1", a.shape)
            pyx.append(f"        cdef double* {a.name}_ = _data({a.name}, {size}, {a.name!r}, {a in k.outputs})")
        call = ", ".join(f"{a.name}_" for a in k.inputs + k.outputs)
        pyx += ["        with nogil:", f"            self.ks.{k.name}({call})"]
        if not k.hoisted:
            continue
        pyx += ["", f"    def {k.name}_hoisted(self, {', '.join(args)}):"]
        pyx.append(f'        """{k.name} through its _k variant (constants from p computed first); the same outputs bit for bit."""')
        for a in k.inputs + k.outputs:
            size = re.sub(r"\b(%s)\b" % "|".join(DIMENSIONS), r"self.\1", a.shape)
            pyx.append(f"        cdef double* {a.name}_ = _data({a.name}, {size}, {a.name!r}, {a in k.outputs})")
        pyx += ["        cdef double sc[2 * (K.SR_MAX_LINKS + 1)]", "        cdef double kc[K.SR_MAX_NK]", "        cdef int i"]
        q_arg = next(a for a in k.inputs if a.name == "q")
        pyx += ["        for i in range(self.n + 1):", f"            sc[2 * i] = cos({q_arg.name}_[2 + i])",
                f"            sc[2 * i + 1] = sin({q_arg.name}_[2 + i])"]
        kcall = ", ".join(["sc"] + [f"{a.name}_" for a in k.inputs] + ["kc"] + [f"{a.name}_" for a in k.outputs])
        pyx += ["        with nogil:", "            self.ks.constants(p_, kc)", f"            self.ks.{k.name}_k({kcall})"]
    return "\n".join(pyx) + "\n"


def render_shared(metas: list[SetMeta]) -> dict[str, str]:
    """Render the files shared by every kernel set.

    ``sr_kernel_table.{h,c}`` (the C table), ``spacerobot_kernels.h`` (the
    3-link names of the engine), ``sr_kernels.pxd`` and ``_kernels.pyx`` (the
    Python wrapper).

    Parameters
    ----------
    metas : list of SetMeta
        One per shipped chain size, n = 1..N_MAX in order.

    Returns
    -------
    dict
        File name -> file text.
    """
    sizes = [m.n_links for m in metas]
    if sizes != list(range(1, len(sizes) + 1)) or LEGACY_N_LINKS not in sizes:
        raise ValueError(f"kernel sets must be n = 1..N_MAX with N_MAX >= {LEGACY_N_LINKS}, got {sizes}")
    n_max = sizes[-1]
    ks = kernels(PlanarChain(1))
    fields = _table_fields(ks)
    lines = [f"kernel sets n = 1..{n_max}"] + [f"n = {m.n_links}: content sha256 {m.content_sha256}" for m in metas]
    files = {}

    th = _c_banner(lines) + ["#ifndef SR_KERNEL_TABLE_H", "#define SR_KERNEL_TABLE_H", ""]
    th += [
        f"#define SR_MAX_LINKS {n_max} /* kernel sets shipped: n_links = 1..SR_MAX_LINKS */",
        "#define SR_MAX_NQ (3 + SR_MAX_LINKS)",
        "#define SR_MAX_NP (4 * SR_MAX_LINKS + 3)",
        "#define SR_MAX_NSC (2 * (SR_MAX_LINKS + 1))",
        f"#define SR_MAX_NK {max(m.nk for m in metas)} /* the largest sr<n>_NK */",
        "",
        "/* The kernels of one chain size.  Array sizes are in n = n_links, nq = 3 + n,",
        " * np = 4n + 3, npoints = 2n + 2; symbol orders as in sr<n>_kernels.h.  Every",
        " * kernel reads const inputs and writes only its caller-owned outputs. */",
        "typedef struct {",
        "    int n_links; /* n: revolute links */",
        "    int nq;      /* 3 + n: q = [x0, y0, th0, th1..thn] */",
        "    int np;      /* 4n + 3: p = [l0..ln, b1..bn, m0..mn, J0..Jn] */",
        "    int na;      /* n + 1: angles th0..thn */",
        "    int nsc;     /* 2 na: sc = [cos th0, sin th0, ..., cos thn, sin thn] */",
        "    int npoints; /* 2n + 2: C0..Cn, O1..On, E */",
        "    int nk;      /* sr<n>_NK: the constants of the _k kernels */",
    ]
    th += [f"    {decl}; /* {doc} */" for _, decl, doc in fields]
    th += [
        "} sr_kernel_set_t;",
        "",
        "/* The kernel set of an n_links chain, or NULL unless 1 <= n_links <= SR_MAX_LINKS. */",
        "const sr_kernel_set_t *sr_kernel_set(int n_links);",
        "",
        "#endif",
    ]
    files[TABLE_HEADER] = "\n".join(th) + "\n"

    tc = _c_banner(lines) + ["#include <stddef.h>", "", f'#include "{TABLE_HEADER}"']
    tc += [f'#include "{set_files(n)[0]}"' for n in sizes] + ["", "static const sr_kernel_set_t SETS[SR_MAX_LINKS] = {"]
    for n in sizes:
        PRE = prefix(n).upper()
        tc.append(f"    {{.n_links = {n}, .nq = {PRE}NQ, .np = {PRE}NP, .na = {PRE}NA, .nsc = {PRE}NSC, .npoints = {PRE}NPOINTS, .nk = {PRE}NK,")
        tc += [f"     .{f} = {prefix(n)}{f}," for f, _, _ in fields]
        tc.append("    },")
    tc += [
        "};",
        "",
        "const sr_kernel_set_t *sr_kernel_set(int n_links)",
        "{",
        "    return (n_links >= 1 && n_links <= SR_MAX_LINKS) ? &SETS[n_links - 1] : NULL;",
        "}",
        "",
    ]
    files[TABLE_SOURCE] = "\n".join(tc)

    legacy = prefix(LEGACY_N_LINKS)
    lh = _c_banner([f"unprefixed names of the n = {LEGACY_N_LINKS} set, for the 3-link engine (spacerobot/sim/engine.c)"])
    lh += ["#ifndef SPACEROBOT_KERNELS_H", "#define SPACEROBOT_KERNELS_H", ""]
    lh += [f'#include "{TABLE_HEADER}"', f'#include "{set_files(LEGACY_N_LINKS)[0]}"', ""]
    lh += [f"#define SR_{m} {legacy.upper()}{m}" for m in ("NQ", "NP", "NA", "NPOINTS", "NSC")] + [""]
    lh += [f"#define sr_{f} {legacy}{f}" for f, _, _ in fields] + ["", "#endif"]
    files[LEGACY_HEADER] = "\n".join(lh) + "\n"

    pxd = [_banner("#", lines) + f'cdef extern from "{TABLE_HEADER}" nogil:', "    enum: SR_MAX_LINKS", "    enum: SR_MAX_NK"]
    pxd += ["    ctypedef struct sr_kernel_set_t:"]
    pxd += [f"        int {f}" for f in ("n_links", "nq", "np", "na", "nsc", "npoints", "nk")]
    pxd += [f"        {decl.replace('double *', 'double* ')} noexcept nogil" for _, decl, _ in fields]
    pxd += ["    const sr_kernel_set_t* sr_kernel_set(int n_links)", ""]
    files[PXD_NAME] = "\n".join(pxd)

    files[PYX_NAME] = _render_pyx(lines, metas, ks)
    return files
