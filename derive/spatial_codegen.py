"""Emit the spatial kernels (derive/spatial.py) as C, with their table and Cython wrapper.

One kernel set per joint count n, prefix ``ss<n>_`` (``ss<n>_kernels.{h,c}``);
the shared files are the C table ``ss_kernel_set(n)`` (``ss_kernel_table.{h,c}``),
``ss_kernels.pxd`` and the wrapper ``_spatial_kernels.pyx`` (module
``spacerobot.model._spatial_kernels``).  Each set's header records a SHA-256 of its
derive inputs and of its own two files, as for the planar sets (derive/codegen.py).
"""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter

from .codegen import CONTENT_PLACEHOLDER, _banner, _c_banner, _sha256
from .spatial import KERNELS, derive_spatial, n_params, param_names

TABLE_HEADER = "ss_kernel_table.h"
TABLE_SOURCE = "ss_kernel_table.c"
PXD_NAME = "ss_kernels.pxd"
PYX_NAME = "_spatial_kernels.pyx"
N_MAX = 7
"""Largest joint count shipped by default."""

# Array arguments: name -> (C size expression in n, doc).  Inputs first.
INPUTS = {
    "q": ("7 + n", "q = [r0 (3) m, quat (x, y, z, w), th1..thn rad]"),
    "v": ("6 + n", "nu = [v_b (3) m/s, w_b (3) rad/s, both base frame; dth1..dthn rad/s]"),
    "p": ("np", "parameters, see PARAM_NAMES in derive/spatial.py"),
}
OUTPUTS = {
    "mass_matrix": (("D", "(6 + n) * (6 + n)"),),
    "bias": (("h", "6 + n"),),
    "mass_bias": (("D", "(6 + n) * (6 + n)"), ("h", "6 + n")),
    "mass_matrix_partials": (("dD", "n * (6 + n) * (6 + n)"),),
    "base_rows_rate": (("Dr", "6 * (6 + n)"), ("Drd", "6 * (6 + n)")),
    "body_poses": (("X", "12 * (n + 1)"),),
    "end_effector": (("X", "12"), ("J", "6 * (6 + n)")),
    "momentum_energy": (("out", "7"),),
}
KERNEL_INPUTS = {
    "mass_matrix": ("q", "p"),
    "bias": ("q", "v", "p"),
    "mass_bias": ("q", "v", "p"),
    "mass_matrix_partials": ("q", "p"),
    "base_rows_rate": ("q", "v", "p"),
    "body_poses": ("q", "p"),
    "end_effector": ("q", "p"),
    "momentum_energy": ("q", "v", "p"),
}


def prefix(n: int) -> str:
    return f"ss{n}_"


def set_files(n: int) -> tuple[str, str]:
    return f"ss{n}_kernels.h", f"ss{n}_kernels.c"


def _size(expr: str, n: int) -> int:
    return eval(expr, {"__builtins__": {}}, {"n": n, "np": n_params(n)})


def inputs_hash(n: int) -> str:
    """SHA-256 over the spatial derive sources, the sympy version and n."""
    digest = hashlib.sha256()
    here = Path(__file__).parent
    for name in ("spatial.py", "spatial_codegen.py", "codegen.py"):
        digest.update(name.encode())
        digest.update((here / name).read_bytes())
    digest.update(sp.__version__.encode())
    digest.update(str(n).encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class SpatialMeta:
    """Op counts and hashes of one derived spatial set."""

    n: int
    ops: dict
    inputs_sha256: str
    content_sha256: str
    seconds: float = 0.0


def signature(name: str, n: int) -> str:
    args = [f"const double {a}[{_size(INPUTS[a][0], n)}]" for a in KERNEL_INPUTS[name]]
    args += [f"double {o}[{_size(s, n)}]" for o, s in OUTPUTS[name]]
    return f"void {prefix(n)}{name}({', '.join(args)})"


def render(n: int) -> tuple[dict[str, str], SpatialMeta]:
    """Derive and render ``ss<n>_kernels.{h,c}``."""
    done, ch, seconds = derive_spatial(n)
    printer = C99CodePrinter()
    ops = {kp.name: o for kp, _, o in done}
    bodies = []
    for kp, stmts, o in done:
        used = set()
        for _, e in stmts:
            used |= e.free_symbols
        lines = [f"/* {kp.doc}. Total ops: {o} + the sin/cos calls */", signature(kp.name, n), "{"]
        for name, syms in (("q", ch.q), ("v", ch.v), ("p", ch.p)):
            if name in KERNEL_INPUTS[kp.name]:
                lines += [f"    const double {s.name} = {name}[{i}];" for i, s in enumerate(syms) if s in used]
        for k in range(n):
            if ch.cos[k] in used:
                lines.append(f"    const double c{k + 1} = cos(q[{7 + k}]);")
            if ch.sin[k] in used:
                lines.append(f"    const double s{k + 1} = sin(q[{7 + k}]);")
        k = 0
        outs = [(o_name, i) for o_name, size in OUTPUTS[kp.name] for i in range(_size(size, n))]
        for sym, e in stmts:
            if sym is None:
                o_name, i = outs[k]
                lines.append(f"    {o_name}[{i}] = {printer.doprint(e)};")
                k += 1
            else:
                lines.append(f"    const double {sym.name} = {printer.doprint(e)};")
        assert k == len(outs), (kp.name, k, len(outs))
        bodies.append("\n".join(lines + ["}", ""]))
    pre = prefix(n).upper()
    header_name, source_name = set_files(n)
    banner = _c_banner(
        [
            f"sympy {sp.__version__}; inputs sha256 {inputs_hash(n)}",
            f"content sha256 {CONTENT_PLACEHOLDER} (of {header_name} and {source_name}, with this hash blanked)",
            f"spatial free-floating chain (docs/theory.md §10), n = {n} revolute joints",
            "q  = [" + ", ".join(s.name for s in ch.q) + "]",
            "nu = [" + ", ".join(s.name for s in ch.v) + "]",
            f"p  = {n_params(n)} values, see derive/spatial.py",
        ]
        + [f"{prefix(n)}{k}: Total ops: {v}" for k, v in ops.items()]
    )
    h = banner + [f"#ifndef {pre}KERNELS_H", f"#define {pre}KERNELS_H", ""]
    h += [f"#define {pre}NQ {7 + n}", f"#define {pre}NV {6 + n}", f"#define {pre}NP {n_params(n)}", ""]
    docs = dict(KERNELS)
    for name, _ in KERNELS:
        h += [f"/* {docs[name]} */", signature(name, n) + ";", ""]
    h.append("#endif")
    c = banner + ["#include <math.h>", f'#include "{header_name}"', ""] + bodies
    texts = ["\n".join(h) + "\n", "\n".join(c)]
    digest = _sha256(texts)
    files = {nm: t.replace(CONTENT_PLACEHOLDER, digest) for nm, t in zip((header_name, source_name), texts)}
    return files, SpatialMeta(n, ops, inputs_hash(n), digest, seconds)


def read_meta(outdir: Path, n: int) -> SpatialMeta:
    """The :class:`SpatialMeta` of a committed set, checked against its recorded hashes (ValueError if not)."""
    names = set_files(n)
    paths = [Path(outdir) / name for name in names]
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        raise ValueError(f"spatial kernel set n = {n}: missing {', '.join(missing)}; run `make derive`")
    texts = [p.read_text() for p in paths]
    found = re.search(r"content sha256 ([0-9a-f]{64})", texts[0])
    recorded = found.group(1) if found else CONTENT_PLACEHOLDER
    if _sha256([t.replace(recorded, CONTENT_PLACEHOLDER) for t in texts]) != recorded:
        raise ValueError(f"{' / '.join(names)} differ from the content sha256 in their header (a hand edit?); run `make derive`")
    found = re.search(r"inputs sha256 ([0-9a-f]{64})", texts[0])
    if not found or found.group(1) != inputs_hash(n):
        raise ValueError(f"{names[0]} was derived from other derive/ sources or another sympy (stale); run `make derive`")
    ops = {m.group(1): int(m.group(2)) for m in re.finditer(rf"\* {prefix(n)}(\w+): Total ops: (\d+)", texts[0])}
    return SpatialMeta(n, ops, found.group(1), recorded)


def _pointer(name: str) -> str:
    args = [f"const double *{a}" for a in KERNEL_INPUTS[name]] + [f"double *{o}" for o, _ in OUTPUTS[name]]
    return f"void (*{name})({', '.join(args)})"


def render_shared(metas: list[SpatialMeta]) -> dict[str, str]:
    """``ss_kernel_table.{h,c}``, ``ss_kernels.pxd`` and ``_spatial_kernels.pyx`` over sets n = 1..N."""
    sizes = [m.n for m in metas]
    if sizes != list(range(1, len(sizes) + 1)):
        raise ValueError(f"spatial kernel sets must be n = 1..N, got {sizes}")
    n_max = sizes[-1]
    lines = [f"spatial kernel sets n = 1..{n_max}"] + [f"n = {m.n}: content sha256 {m.content_sha256}" for m in metas]
    names = [k for k, _ in KERNELS]
    files = {}
    th = _c_banner(lines) + ["#ifndef SS_KERNEL_TABLE_H", "#define SS_KERNEL_TABLE_H", ""]
    th += [f"#define SS_MAX_JOINTS {n_max}", "", "/* The spatial kernels of one joint count n (nq = 7 + n, nv = 6 + n). */", "typedef struct {"]
    th += ["    int n;", "    int nq;", "    int nv;", "    int np;"]
    th += [f"    {_pointer(k)};" for k in names]
    th += ["} ss_kernel_set_t;", "", "/* The set of an n-joint chain, or NULL unless 1 <= n <= SS_MAX_JOINTS. */",
           "const ss_kernel_set_t *ss_kernel_set(int n);", "", "#endif"]
    files[TABLE_HEADER] = "\n".join(th) + "\n"
    tc = _c_banner(lines) + ["#include <stddef.h>", "", f'#include "{TABLE_HEADER}"']
    tc += [f'#include "{set_files(n)[0]}"' for n in sizes] + ["", "static const ss_kernel_set_t SETS[SS_MAX_JOINTS] = {"]
    for n in sizes:
        pre = prefix(n)
        tc.append(f"    {{.n = {n}, .nq = {pre.upper()}NQ, .nv = {pre.upper()}NV, .np = {pre.upper()}NP,")
        tc += [f"     .{k} = {pre}{k}," for k in names]
        tc.append("    },")
    tc += ["};", "", "const ss_kernel_set_t *ss_kernel_set(int n)", "{",
           "    return (n >= 1 && n <= SS_MAX_JOINTS) ? &SETS[n - 1] : NULL;", "}", ""]
    files[TABLE_SOURCE] = "\n".join(tc)
    pxd = [_banner("#", lines) + f'cdef extern from "{TABLE_HEADER}" nogil:', "    enum: SS_MAX_JOINTS", "    ctypedef struct ss_kernel_set_t:"]
    pxd += [f"        int {f}" for f in ("n", "nq", "nv", "np")]
    pxd += [f"        {_pointer(k).replace('double *', 'double* ')} noexcept nogil" for k in names]
    pxd += ["    const ss_kernel_set_t* ss_kernel_set(int n)", ""]
    files[PXD_NAME] = "\n".join(pxd)
    meta = {m.n: {"op_counts": m.ops, "inputs_sha256": m.inputs_sha256, "content_sha256": m.content_sha256,
                  "param_names": param_names(m.n)} for m in metas}
    text = (Path(__file__).parent / "spatial_kernels.pyx.in").read_text()
    text = text.replace("@MAX_JOINTS@", str(n_max)).replace("@SHIPPED@", repr(tuple(sizes)))
    text = text.replace("@META@", "{\n" + "".join(f"    {n}: {v!r},\n" for n, v in meta.items()) + "}")
    pyx = [_banner("#", lines) + text.rstrip("\n")]
    for k, doc in KERNELS:
        ins, outs = KERNEL_INPUTS[k], [o for o, _ in OUTPUTS[k]]
        sizes_ = {a: INPUTS[a][0] for a in ins} | dict(OUTPUTS[k])
        args = [f"cnp.ndarray {a} not None" for a in (*ins, *outs)]
        pyx += ["", f"    def {k}(self, {', '.join(args)}):"]
        pyx.append(f'        """{doc}; writes into {", ".join(outs)}."""')
        for a in (*ins, *outs):
            size = re.sub(r"\b(n|np)\b", r"self.\1", sizes_[a])
            pyx.append(f"        cdef double* {a}_ = _data({a}, {size}, {a!r}, {a in outs})")
        call = ", ".join(f"{a}_" for a in (*ins, *outs))
        pyx += ["        with nogil:", f"            self.ks.{k}({call})"]
    files[PYX_NAME] = "\n".join(pyx) + "\n"
    return files
