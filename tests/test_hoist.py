"""derive/hoist.py: parameter-only subexpressions moved to the per-robot constants k change no bit.

Two checks: the generated ``_sc`` and ``_k`` bodies, evaluated as written
(Python floats are IEEE doubles and group ``+ - * /`` and unary ``-`` as C
does), agree bit for bit; and the compiled ``_k`` kernels (through
``KernelSet.<name>_hoisted``) equal the plain ones bit for bit for every shipped n.
"""
import math
import re
from pathlib import Path

import numpy as np
import pytest

from derive.chain import PlanarChain
from derive.codegen import HOISTED, kernels
from derive.hoist import Hoister, parse

from spacerobot.model import _kernels

GENERATED = Path(__file__).resolve().parents[1] / "generated"
PARAMS = ("l0", "m1", "m2", "J1", "b1")


def shape(node) -> str:
    """The tree of a parsed expression, fully parenthesised (leaves as ``x``)."""
    if node.kind in ("num", "name", "index"):
        return "x"
    if node.kind == "paren":
        return shape(node.children[0])
    if node.kind == "neg":
        return f"(-{shape(node.children[0])})"
    if node.kind == "call":
        return "f(" + ",".join(shape(c) for c in node.children) + ")"
    return f"({shape(node.children[0])}.{shape(node.children[1])})"


@pytest.mark.parametrize("expr, tree", [
    ("a + b + c", "((x.x).x)"),
    ("a - b*c - d", "((x.(x.x)).x)"),
    ("-a*b", "((-x).x)"),
    ("a*(b + c)/d", "((x.(x.x)).x)"),
    ("-(a + b)*pow(c, 2)", "((-(x.x)).f(x,x))"),
    ("(1.0/2.0)*J1 + D[3]", "(((x.x).x).x)"),
])
def test_parse_groups_as_c(expr, tree):
    """Binary operators associate to the left, unary minus binds tighter than * (C's grammar)."""
    assert shape(parse(expr)) == tree


@pytest.mark.parametrize("expr, hoisted, entries", [
    ("J1 + pow(b1, 2)*m1 + x*m2 + y", "k[0] + x*m2 + y", ["J1 + pow(b1, 2)*m1"]),
    ("x + J1 + m1", "x + J1 + m1", []),  # (x + J1) + m1: no parameter-only subtree
    ("-m1*x - m2*x", "k[0]*x - m2*x", ["-m1"]),
    ("b1*m1*x", "k[0]*x", ["b1*m1"]),
    ("x*b1*m1", "x*b1*m1", []),  # (x*b1)*m1
    ("x*(m1 + m2)", "x*(k[0])", ["m1 + m2"]),
    ("(1.0/2.0)*x + (1.0/2.0)*J1", "(1.0/2.0)*x + k[0]", ["(1.0/2.0)*J1"]),
])
def test_hoister_takes_only_subtrees(expr, hoisted, entries):
    """Only whole subtrees of C's grouping move; bare parameters and numbers stay."""
    h = Hoister(PARAMS)
    _, outs = h.kernel([], [("o[0]", expr)])
    assert outs == [("o[0]", hoisted)]
    assert h.entries == entries


def test_hoister_chains_constant_temporaries():
    """A temporary of parameters only becomes an entry; its uses read k, and later entries build on it."""
    h = Hoister(PARAMS)
    defs, outs = h.kernel([("t0", "b1*m1"), ("t1", "l0*t0"), ("t2", "x*t1")], [("o[0]", "t0"), ("o[1]", "t2 + t1")])
    assert defs == [("t2", "x*k[1]")]
    assert outs == [("o[0]", "k[0]"), ("o[1]", "t2 + k[1]")]
    assert h.entries == ["b1*m1", "l0*k[0]"]


def c_function(text: str, name: str) -> list[str]:
    """The body lines of C function ``name`` in ``text``."""
    m = re.search(rf"^void {name}\(.*?\n\{{\n(.*?)\n\}}\n", text, re.S | re.M)
    assert m, name
    return m.group(1).splitlines()


def run_body(lines: list[str], env: dict) -> dict:
    """Execute C assignment lines as Python (same IEEE doubles, same grouping); returns the namespace."""
    ns = dict(env, pow=lambda x, y: x * x if y == 2 else math.pow(x, y))
    for ln in lines:
        ln = ln.strip().rstrip(";")
        if ln.startswith("const double "):
            ln = ln[len("const double "):]
        exec(ln, ns)  # noqa: S102 - generated C statements of the arithmetic subset
    return ns


@pytest.mark.parametrize("n_links", [1, 3, 6])
def test_generated_k_bodies_equal_sc_bodies(n_links):
    """Each _k body of generated/sr<n>_kernels.c, run as written, equals its _sc body bit for bit."""
    text = (GENERATED / f"sr{n_links}_kernels.c").read_text()
    c = PlanarChain(n_links)
    rng = np.random.default_rng(n_links)
    p = np.concatenate([rng.uniform(0.2, 1.0, 2 * n_links + 1), rng.uniform(1.0, 50.0, n_links + 1),
                        rng.uniform(0.1, 10.0, n_links + 1)])
    th = rng.uniform(-np.pi, np.pi, n_links + 1)
    sc = [f(a) for a in th for f in (math.cos, math.sin)]
    q = np.r_[0.3, -0.2, th]
    qd = rng.uniform(-1, 1, c.n_q)
    k = [0.0] * int(re.search(rf"#define SR{n_links}_NK (\d+)", (GENERATED / f"sr{n_links}_kernels.h").read_text()).group(1))
    run_body(c_function(text, f"sr{n_links}_constants"), {"p": list(p), "k": k})
    for kern in kernels(c):
        if not kern.hoisted:
            continue
        outs = {a.name: [np.nan] * a.size for a in kern.outputs}
        env = {"sc": sc, "q": list(q), "qd": list(qd), "p": list(p)}
        plain = run_body(c_function(text, kern.c_name + "_sc"), dict(env, **{n: list(v) for n, v in outs.items()}))
        hoist = run_body(c_function(text, kern.c_name + "_k"), dict(env, k=k, **{n: list(v) for n, v in outs.items()}))
        for name in outs:
            a, b = np.array(plain[name]), np.array(hoist[name])
            assert a.tobytes() == b.tobytes(), (kern.name, name, a - b)


def test_hoisted_kernels_are_the_engines():
    """Every kernel the compiled loop calls per step has a _k variant (the list is the engine's)."""
    assert set(HOISTED) == {k.name for k in kernels(PlanarChain(3)) if k.hoisted}
    source = (Path(__file__).resolve().parents[1] / "spacerobot" / "sim" / "engine_chain.h").read_text()
    for name in ("mass_bias", "coupling_row", "coupling_row_partials", "base_rows", "base_rows_partials"):
        assert f"KERNEL({name}_k)" in source


@pytest.mark.parametrize("n_links", _kernels.SHIPPED_N_LINKS)
def test_compiled_hoisted_kernels_equal_plain_bit_for_bit(n_links):
    """sr<n>_<name>_k (k from sr<n>_constants) writes the same doubles as sr<n>_<name> for random states and robots."""
    ks = _kernels.kernel_set(n_links)
    c = PlanarChain(n_links)
    rng = np.random.default_rng(100 + n_links)
    checked = 0
    for kern in kernels(c):
        if not kern.hoisted:
            continue
        for _ in range(20):
            p = np.concatenate([rng.uniform(0.2, 1.0, 2 * n_links + 1), rng.uniform(1.0, 2000.0, n_links + 1),
                                rng.uniform(0.1, 8000.0, n_links + 1)])
            values = {"q": np.r_[rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi, n_links + 1)],
                      "qd": rng.uniform(-1, 1, c.n_q), "p": p}
            args = [values[a.name] for a in kern.inputs]
            plain = [np.full(a.size, np.nan) for a in kern.outputs]
            hoist = [np.full(a.size, np.nan) for a in kern.outputs]
            getattr(ks, kern.name)(*args, *plain)
            getattr(ks, kern.name + "_hoisted")(*args, *hoist)
            for a, b in zip(plain, hoist):
                assert np.isfinite(a).all() and a.tobytes() == b.tobytes(), kern.name
            checked += 1
    assert checked == 20 * len(HOISTED)
