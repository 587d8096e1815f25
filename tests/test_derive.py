"""The derive stage: generated/ is fresh, the C equals sympy, textbook reductions hold."""
import difflib
import time

import numpy as np
import pytest
import sympy as sp

from conftest import random_states
from derive.__main__ import generate
from derive.chain import PlanarChain
from derive.codegen import kernels
from derive.lagrange import derive
from pathlib import Path

from spacerobot import _kernels

GENERATED = Path(__file__).resolve().parents[1] / "generated"


@pytest.fixture(scope="module")
def dyn():
    return derive(PlanarChain(3))


def test_generated_is_fresh(tmp_path):
    t0 = time.perf_counter()
    fresh = generate(tmp_path)
    elapsed = time.perf_counter() - t0
    stale = []
    for name, text in fresh.items():
        committed = (GENERATED / name).read_text() if (GENERATED / name).exists() else ""
        if committed != text:
            diff = difflib.unified_diff(committed.splitlines(), text.splitlines(), f"generated/{name}", f"fresh/{name}", lineterm="")
            stale.append("\n".join(list(diff)[:40]))
    assert not stale, "generated/ is stale; run `make derive`:\n" + "\n".join(stale)
    assert elapsed < 15, f"derive took {elapsed:.1f} s (> 15 s budget)"


def test_compiled_module_matches_derive(dyn):
    c = dyn.chain
    assert _kernels.STATE_NAMES == tuple(s.name for s in c.q)
    assert _kernels.PARAM_NAMES == tuple(s.name for s in c.params)
    text = (GENERATED / "spacerobot_kernels.h").read_text()
    assert _kernels.INPUTS_SHA256 in text and "Total ops" in text and f"sympy {sp.__version__}" in text


@pytest.mark.parametrize("kernel_index", range(len(kernels(derive(PlanarChain(3))))))
def test_c_kernels_equal_lambdify(dyn, kernel_index):
    """Each generated C kernel equals sympy.lambdify of the same expressions."""
    k = kernels(dyn)[kernel_index]
    syms = [s for a in k.inputs for s in a.symbols]
    exprs = [e for a in k.outputs for e in a.expr]
    f = sp.lambdify(syms, exprs, "numpy")
    rng = np.random.default_rng(kernel_index)
    for q, qd in random_states(5, seed=kernel_index):
        p = np.concatenate([rng.uniform(0.2, 1.0, 7), rng.uniform(1.0, 50.0, 4), rng.uniform(0.1, 10.0, 4)])
        values = {"q": q, "qd": qd, "p": p}
        args = [values[a.name] for a in k.inputs]
        outs = [np.empty(a.size) for a in k.outputs]
        getattr(_kernels, k.name)(*args, *outs)
        expected = np.array(f(*np.concatenate(args)), dtype=float)
        np.testing.assert_allclose(np.concatenate(outs), expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def test_massless_links_reduce_to_one_rigid_body(dyn):
    """m_i = J_i = 0 for the links: D = diag(m0, m0, J0, 0, 0, 0) and h = 0 (sympy test_lagrange style)."""
    c = dyn.chain
    zero = {s: 0 for s in c.masses[1:] + c.inertias[1:]}
    m0, J0 = c.masses[0], c.inertias[0]
    expected = sp.diag(m0, m0, J0, 0, 0, 0)
    assert sp.simplify(dyn.D.subs(zero) - expected) == sp.zeros(6, 6)
    assert sp.simplify(dyn.h.subs(zero)) == sp.zeros(6, 1)


def test_single_link_pendulum_on_fixed_base():
    """A 1-link chain with a very heavy base: D_m = J1 + m1 b1^2 (compound pendulum)."""
    dyn = derive(PlanarChain(1))
    c = dyn.chain
    assert sp.expand(dyn.D[3, 3] - (c.inertias[1] + c.masses[1] * c.com_offsets[0] ** 2)) == 0
    # coupling to base rotation: J1 + m1 (b1^2 + l0 b1 cos th1)
    l0, b1, m1, J1 = c.lengths[0], c.com_offsets[0], c.masses[1], c.inertias[1]
    assert sp.expand(dyn.D[2, 3] - (J1 + m1 * (b1**2 + l0 * b1 * sp.cos(c.q[3])))) == 0


@pytest.mark.parametrize("n_links", [1, 2, 4])
def test_other_chain_lengths_match_pinocchio(n_links):
    """The derivation is data-driven: an n-link chain (lambdified) equals Pinocchio's model of it."""
    pin = pytest.importorskip("pinocchio")
    from spacerobot import RobotParams
    from spacerobot.reference_models import pinocchio_model

    dyn = derive(PlanarChain(n_links))
    c = dyn.chain
    rng = np.random.default_rng(n_links)
    params = RobotParams(
        lengths=tuple(rng.uniform(0.3, 1.0, n_links + 1)),
        masses=tuple(rng.uniform(1.0, 20.0, n_links + 1)),
        inertias=tuple(rng.uniform(0.1, 3.0, n_links + 1)),
    )
    syms = list(c.q) + list(c.qd) + list(c.params)
    fD = sp.lambdify(syms, dyn.D, "numpy")
    fh = sp.lambdify(syms, dyn.h, "numpy")
    model = pinocchio_model(params)
    data = model.createData()
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, c.n_q)
        qd = rng.uniform(-1, 1, c.n_q)
        args = (*q, *qd, *params.as_array())
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(np.array(fD(*args), float), M, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.array(fh(*args), float).ravel(), pin.nonLinearEffects(model, data, q, qd), rtol=1e-10, atol=1e-12)
