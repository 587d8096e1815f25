"""The derive stage: generated/ is fresh, the C equals sympy, textbook reductions hold."""
import difflib
import itertools
import shutil

import numpy as np
import pytest
import sympy as sp

from derive.__main__ import derive_sets
from derive.chain import PlanarChain
from derive.codegen import kernels, read_meta, render_shared
from derive.lagrange import derive, group_on_rates
from pathlib import Path

from spacerobot.model import _kernels

GENERATED = Path(__file__).resolve().parents[1] / "generated"
REDERIVED = (1, 2, 3)
"""Sets re-derived by the freshness check; the others are checked by their recorded hashes."""


@pytest.fixture(scope="module")
def dyn():
    return derive(PlanarChain(3))


def stale_files(directory: Path, fresh: dict[int, tuple]) -> list[str]:
    """Diffs of ``directory`` against freshly derived sets and the shared files rebuilt from all sets."""
    problems, expected, metas = [], {}, []
    for n in _kernels.SHIPPED_N_LINKS:
        if n in fresh:
            files, meta, _ = fresh[n]
            expected.update(files)
        else:
            try:
                meta = read_meta(directory, n)
            except ValueError as exc:
                problems.append(str(exc))
                continue
        metas.append(meta)
    if not problems:
        expected.update(render_shared(metas))
    for name, text in sorted(expected.items()):
        committed = (directory / name).read_text() if (directory / name).exists() else ""
        if committed != text:
            diff = difflib.unified_diff(committed.splitlines(), text.splitlines(), f"generated/{name}", f"fresh/{name}", lineterm="")
            problems.append("\n".join(list(diff)[:40]))
    return problems


@pytest.fixture(scope="module")
def fresh_sets():
    return derive_sets(REDERIVED, jobs=2)


def test_generated_is_fresh(fresh_sets):
    """Sets n = 1..3 re-derived and diffed, the rest checked by hash, the shared files rebuilt and diffed."""
    stale = stale_files(GENERATED, fresh_sets)
    assert not stale, "generated/ is stale; run `make derive`:\n" + "\n".join(stale)


@pytest.mark.parametrize("name", ["sr5_kernels.c", "sr6_kernels.h", "sr2_kernels.c", "sr_kernel_table.c", "_kernels.pyx"])
def test_hand_edit_fails_freshness(tmp_path, fresh_sets, name):
    """An edit anywhere in generated/, even in a set that is not re-derived, is caught."""
    shutil.copytree(GENERATED, tmp_path, dirs_exist_ok=True)
    path = tmp_path / name
    path.write_text(path.read_text().replace("0.5", "0.25", 1) + "\n")
    assert stale_files(tmp_path, fresh_sets)


def test_compiled_module_matches_derive():
    for n in _kernels.SHIPPED_N_LINKS:
        c, ks = PlanarChain(n), _kernels.kernel_set(n)
        assert ks.state_names == tuple(s.name for s in c.q) and ks.nq == c.n_q
        assert ks.param_names == tuple(s.name for s in c.params) and ks.np == len(c.params)
        text = (GENERATED / f"sr{n}_kernels.h").read_text()
        assert ks.inputs_sha256 in text and ks.content_sha256 in text and f"sympy {sp.__version__}" in text


def test_christoffel_h_equals_lagrange_collected():
    """h from the Christoffel symbols of dD, grouped by as_independent, is today's collected Lagrange h, term by term."""
    c = PlanarChain(2)
    dyn = derive(c)
    q, qd, T = c.q, c.qd, sp.expand(c.kinetic_energy())
    p = dyn.D * sp.Matrix(qd)
    monomials = [a * b for a, b in itertools.combinations_with_replacement(qd, 2)]
    for k in range(c.n_q):
        lagrange = sp.expand(sum(sp.diff(p[k], q[j]) * qd[j] for j in range(c.n_q)) - sp.diff(T, q[k]))
        assert dyn.h[k] == sp.collect(lagrange, monomials) == group_on_rates(lagrange, qd)
        for j in range(c.n_q):
            assert dyn.D[k, j] == sp.expand(sp.diff(T, qd[k], qd[j]))


@pytest.mark.parametrize("n_links", [1, 3])
@pytest.mark.parametrize("kernel_index", range(len(kernels(PlanarChain(3)))))
def test_c_kernels_equal_lambdify(n_links, kernel_index):
    """Each generated C kernel, called through the table, equals sympy.lambdify of the same expressions."""
    c = PlanarChain(n_links)
    k = kernels(c, derive(c))[kernel_index]
    ks = _kernels.kernel_set(n_links)
    syms = [s for a in k.inputs for s in a.symbols]
    exprs = [e for a in k.outputs for e in a.expr]
    f = sp.lambdify(syms, exprs, "numpy")
    rng = np.random.default_rng(kernel_index)
    n = n_links
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, c.n_q), rng.uniform(-1, 1, c.n_q)
        p = np.concatenate([rng.uniform(0.2, 1.0, 2 * n + 1), rng.uniform(1.0, 50.0, n + 1), rng.uniform(0.1, 10.0, n + 1)])
        values = {"q": q, "qd": qd, "p": p}
        args = [values[a.name] for a in k.inputs]
        outs = [np.empty(a.size) for a in k.outputs]
        getattr(ks, k.name)(*args, *outs)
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
    from spacerobot.testing.peers import pinocchio_model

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


# ------------------------------------------------------------ spatial sets (docs/theory.md §10)
SPATIAL_REDERIVED = (1, 2, 3)
"""Spatial sets re-derived by the freshness check; the others are checked by their recorded hashes."""


@pytest.fixture(scope="module")
def fresh_spatial_sets():
    from derive.__main__ import derive_spatial_sets

    return derive_spatial_sets(SPATIAL_REDERIVED, jobs=2)


def spatial_stale_files(directory: Path, fresh: dict) -> list[str]:
    """Diffs of the spatial files of ``directory`` against fresh sets and the shared files rebuilt from all sets."""
    from derive import spatial_codegen
    from spacerobot.model import _spatial_kernels

    problems, expected, metas = [], {}, []
    for n in _spatial_kernels.SHIPPED_N_JOINTS:
        if n in fresh:
            files, meta, _ = fresh[n]
            expected.update(files)
        else:
            try:
                meta = spatial_codegen.read_meta(directory, n)
            except ValueError as exc:
                problems.append(str(exc))
                continue
        metas.append(meta)
    if not problems:
        expected.update(spatial_codegen.render_shared(metas))
    for name, text in sorted(expected.items()):
        committed = (directory / name).read_text() if (directory / name).exists() else ""
        if committed != text:
            diff = difflib.unified_diff(committed.splitlines(), text.splitlines(), f"generated/{name}", f"fresh/{name}", lineterm="")
            problems.append("\n".join(list(diff)[:40]))
    return problems


def test_spatial_generated_is_fresh(fresh_spatial_sets):
    """Spatial sets n = 1..3 re-derived and diffed, n = 4..7 checked by hash, the shared spatial files rebuilt and diffed."""
    from spacerobot.model import _spatial_kernels

    assert _spatial_kernels.SHIPPED_N_JOINTS == tuple(range(1, 8))
    stale = spatial_stale_files(GENERATED, fresh_spatial_sets)
    assert not stale, "generated/ is stale; run `make derive`:\n" + "\n".join(stale)


@pytest.mark.parametrize("name", ["ss7_kernels.c", "ss5_kernels.h", "ss2_kernels.c", "ss_kernel_table.c", "_spatial_kernels.pyx"])
def test_spatial_hand_edit_fails_freshness(tmp_path, fresh_spatial_sets, name):
    shutil.copytree(GENERATED, tmp_path, dirs_exist_ok=True)
    path = tmp_path / name
    text = path.read_text()
    edited = text.replace("+", "-", 1) if "+" in text else text + "\n"
    path.write_text(edited + "\n")
    assert spatial_stale_files(tmp_path, fresh_spatial_sets)


def test_compiled_spatial_module_matches_derive():
    from derive.spatial import n_params, param_names
    from spacerobot.model import _spatial_kernels

    for n in _spatial_kernels.SHIPPED_N_JOINTS:
        ks = _spatial_kernels.kernel_set(n)
        assert (ks.nq, ks.nv, ks.np) == (7 + n, 6 + n, n_params(n)) and ks.param_names == param_names(n)
        text = (GENERATED / f"ss{n}_kernels.h").read_text()
        assert ks.inputs_sha256 in text and ks.content_sha256 in text
