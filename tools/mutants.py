"""Mutation check of the test suite (``make mutants``): does a single wrong sign or term make some test fail?

Each mutation is one exact text replacement in one file of the runtime (Python
and C): a flipped sign, a dropped term, a swapped row or index, a wrong branch.
The working tree is snapshotted once at the start (so it may be edited while
the run goes on, and is never touched); for each mutation the snapshot is
copied into a temporary directory, the replacement is applied there (its search text must occur
exactly once), the extensions are rebuilt in place if a C or Cython file
changed, and the test suite runs in the copy with ``pytest -x``.  A mutation
is *caught* when the suite fails, *survived* when it passes.

The suite runs whole for every mutation; only its order is changed: the files
that hold the law, agreement and planner tests go first, so that ``-x`` stops
early on the usual catch.  A survivor therefore has passed the full suite.

Usage::

    python tools/mutants.py [--only NAME ...] [--list]

A mutation gets no verdict (and counts against the run) when its tree does
not build, pytest ends without a verdict (exit status other than 0 or 1:
an import error in conftest, a usage error, nothing collected) or the run
times out: such a run
says nothing about the tests.  The snapshot's extensions are built once up
front, so every copy imports whatever the state of the source tree's build.

Exit status: 0 when every mutation is caught; 1 when one survives, gets no
verdict, has a search text not found exactly once, or the unmutated copy
fails its own suite; 2 when the build tools are missing.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPY_EXCLUDE = {".venv", ".git", "results", "__pycache__", ".pytest_cache"}
TEST_ORDER = [
    "tests/test_controller_spec.py",
    "tests/test_engine_agreement.py",
    "tests/test_engine_screens.py",
    "tests/test_controller.py",
    "tests/test_deadzone.py",
    "tests/test_planner.py",
    "tests/test_closed_loop.py",
    "tests/test_baseline_laws.py",
    "tests/test_capture.py",
    "tests/test_model_error.py",
]
RUN_TIMEOUT_S = 2400
"""Seconds one suite run may take (the whole suite takes 3-4 min quiet, 10-15 at load 10)."""
BASELINE_TESTS = ("tests/test_baseline_laws.py",)
CAPTURE_TESTS = ("tests/test_capture.py",)
TRUTH_TESTS = ("tests/test_model_truth.py",)
USER_TESTS = ("tests/test_user_controller_parity.py",)
SWEEP_TESTS = ("tests/test_sweep_pieces.py",)
DRAWS_TESTS = ("tests/test_sweep_draws.py",)
FAST_TESTS = ("tests/test_sweep_fast.py",)
PIECES_TESTS = ("tests/test_connecting_pieces.py",)
PLAN_CACHE_TESTS = ("tests/test_plan_cache.py",)
SPATIAL_TESTS = ("tests/test_spatial_urdf.py", "tests/test_spatial_oracles.py", "tests/test_spatial_motion.py")
SPATIAL_LOOP_TESTS = ("tests/test_spatial_closed_loop.py",)
SPATIAL_ENGINE_TESTS = ("tests/test_spatial_engine.py", "tests/test_spatial_engine_agreement.py")
SPATIAL_CAPTURE_TESTS = ("tests/test_spatial_capture.py",)
SUMMARY_TESTS = ("tests/test_summary_c.py",)
EE_RANGE_TESTS = ("tests/test_ee_range_engine.py",)
ERROR_TESTS = ("tests/test_user_code_errors.py", "tests/test_sweep_safety.py")
SCREEN_TESTS = ("tests/test_engine_screens.py", "tests/test_cli_safety.py")
OVERHEAD_TESTS = ("tests/test_sweep_overhead.py", "tests/test_sweep_fast.py")
"""The exact shortcuts of a sweep case's Python against the old paths."""
RK4_STAGE_TESTS = ("tests/test_engine_rk4_stages.py",)
"""The compiled planar plant's RK4 stages against the Python RK4 (small and large angle increments)."""


@dataclass(frozen=True)
class Mutation:
    """One single-point change: replace ``old`` (exactly once) by ``new`` in ``path``."""

    name: str
    path: str
    old: str
    new: str
    first: tuple = ()
    """Test files to run before :data:`TEST_ORDER` (the ones expected to catch it; the suite still runs whole)."""


SPATIAL_STUDY_TESTS = ("tests/test_spatial_output.py", "tests/test_on_plan.py", "tests/test_spatial_examples.py")
"""The spatial studies' outputs, metrics and examples."""


GAIN_TESTS = ("tests/test_gain_transfer.py",)
"""The transfer of the paper's gains to a new robot, the chattering measure and the capture task's margin."""

MUTATIONS = [
    # ---------------------------------------------------------------- gains that transfer (theory.md eq. (33a))
    Mutation("py: epsilon bound linear in D*", "spacerobot/control/laws.py",
             "PAPER_EPSILON * (d / PAPER_LIGHTEST_REDUCED_INERTIA) ** 2", "PAPER_EPSILON * (d / PAPER_LIGHTEST_REDUCED_INERTIA)",
             first=GAIN_TESTS),
    Mutation("py: transferred epsilon above the paper's", "spacerobot/control/laws.py",
             "_down_to_4_digits(min(PAPER_EPSILON, b))", "_down_to_4_digits(max(PAPER_EPSILON, b))", first=GAIN_TESTS),
    Mutation("py: an unset epsilon not transferred", "spacerobot/study/config.py",
             'if kind == "nftsm" and "epsilon" not in ctrl:', 'if False:', first=GAIN_TESTS),
    Mutation("py: the gain check never warns", "spacerobot/study/case.py",
             "over = np.flatnonzero(eps > WARN_FACTOR * bound)", "over = np.flatnonzero(eps > 2 * eps)",
             first=GAIN_TESTS),
    Mutation("C: one epsilon for every joint", "spacerobot/sim/engine_chain.h",
             "dhat[i] + c->h * c->epsilon[i] * fabs(gs[i])", "dhat[i] + c->h * c->epsilon[0] * fabs(gs[i])",
             first=GAIN_TESTS),
    Mutation("py: chattering ratio over the mean plan rate", "spacerobot/study/metrics.py",
             "plan_rate = np.abs(res.qd_md[inside]).max(axis=0)", "plan_rate = np.abs(res.qd_md[inside]).mean(axis=0)",
             first=GAIN_TESTS),
    Mutation("py: the capture margin names the longest column", "spacerobot/study/case.py",
             "joint = int(lengths.argmin())", "joint = int(lengths.argmax())", first=GAIN_TESTS),
    # ---------------------------------------------------------------- controller.py (docs/theory.md §4)
    Mutation("py: epsilon dropped from the delta_hat update", "spacerobot/control/laws.py",
             "z + h * np.asarray(self.gains.epsilon) * np.abs(sigma)", "z + h * np.abs(sigma)"),
    Mutation("py: (1 + a^-1 g1 abs(e)^(g1-1)) factor dropped", "spacerobot/control/laws.py",
             "sig(ed, 2.0 - g.gamma2) * (1.0 + g.gamma1 / self._alpha * ae ** (g.gamma1 - 1.0))",
             "sig(ed, 2.0 - g.gamma2)"),
    Mutation("py: sigma = Gamma s without D*^-1", "spacerobot/control/laws.py",
             "sigma = cho_solve(cho_factor(D_star, check_finite=False), Gamma * s, check_finite=False)",
             "sigma = Gamma * s"),
    Mutation("py: reaching law sign (+R)", "spacerobot/control/laws.py",
             "ref.qdd_md - cancel - R", "ref.qdd_md - cancel + R"),
    Mutation("py: u2 sign (+sgn(sigma) delta_hat)", "spacerobot/control/laws.py",
             "u2 = -switch * delta_hat", "u2 = switch * delta_hat"),
    Mutation("py: sigma*phi instead of sigma/phi", "spacerobot/control/laws.py",
             "np.clip(sigma / g.boundary_layer", "np.clip(sigma * g.boundary_layer"),
    Mutation("py: u*k instead of u/k", "spacerobot/control/laws.py",
             "return (u1 + u2) / self.k,", "return (u1 + u2) * self.k,"),
    Mutation("py: Gamma exponent g2 instead of g2-1", "spacerobot/control/laws.py",
             "aed ** (g.gamma2 - 1.0)", "aed ** g.gamma2"),
    # ---------------------------------------------------------------- deadzone.py (eq. 2)
    Mutation("py: dead zone negative branch uses d+", "spacerobot/control/deadzone.py",
             "k * (u - dm), np.where(np.isnan(u)", "k * (u - dp), np.where(np.isnan(u)"),
    Mutation("py: dead zone positive branch slope dropped", "spacerobot/control/deadzone.py",
             "np.where(u > dp, k * (u - dp)", "np.where(u > dp, (u - dp)"),
    Mutation("py: dead zone hides NaN as zero torque", "spacerobot/control/deadzone.py",
             "np.where(np.isnan(u), u, 0.0)", "np.where(np.isnan(u), 0.0, 0.0)"),
    # ---------------------------------------------------------------- planner.py (docs/theory.md §3)
    Mutation("py: exact planner derivative drops -dD_b G", "spacerobot/plan/rns.py",
             "cho_solve(c, dDj[b, m] - dDj[b, b] @ G, check_finite=False)",
             "cho_solve(c, dDj[b, m], check_finite=False)"),
    Mutation("py: paper planner g = row 2 of D_bm (swapped row)", "spacerobot/plan/rns.py",
             "g = D[2, m].copy()", "g = D[1, m].copy()"),
    Mutation("py: Bdot sign", "spacerobot/plan/rns.py",
             "return -(np.outer(gdot, g) + np.outer(g, gdot)) / n",
             "return (np.outer(gdot, g) + np.outer(g, gdot)) / n"),
    Mutation("py: gdot with dg transposed", "spacerobot/plan/rns.py",
             "gdot = dg.T @ qd_md", "gdot = dg @ qd_md"),
    # ---------------------------------------------------------------- dynamics.py, sim.py
    Mutation("py: h* sign of the base term", "spacerobot/model/robot.py",
             "h[m] - D[b, m].T @ X[:, -1]", "h[m] + D[b, m].T @ X[:, -1]"),
    Mutation("py: reference loop never updates delta_hat", "spacerobot/sim/reference.py",
             "x, z_c = x_next, z_c_next", "x, z_c = x_next, z_c"),
    # ---------------------------------------------------------------- engine.c mass-matrix Cholesky
    Mutation("C: the cached pivot 1/sqrt(m) also taken for a third pivot", "spacerobot/sim/engine.c",
             "fast && j < 2 ? md->inv_sqrt_m", "fast && j < 3 ? md->inv_sqrt_m"),
    # ---------------------------------------------------------------- engine.c controller (docs/theory.md §4)
    Mutation("C: epsilon dropped from the delta_hat update", "spacerobot/sim/engine_chain.h",
             "dhat[i] + c->h * c->epsilon[i] * fabs(gs[i])", "dhat[i] + c->h * fabs(gs[i])"),
    Mutation("C: (1 + a^-1 g1 abs(e)^(g1-1)) factor dropped", "spacerobot/sim/engine_chain.h",
             "* sig_ed_2mg2 * (1.0 + c->gamma1 / c->alpha[i] * pe);", "* sig_ed_2mg2;"),
    Mutation("C: sigma = Gamma s without D*^-1", "spacerobot/sim/engine_chain.h",
             "    reduced_mass_solve(f, gs); /* sigma = D*^-1 Gamma s */\n", "\n"),
    Mutation("C: sigma*phi instead of sigma/phi", "spacerobot/sim/engine_chain.h",
             "sw = gs[i] / c->boundary_layer;", "sw = gs[i] * c->boundary_layer;"),
    Mutation("C: u*k instead of u/k", "spacerobot/sim/engine_chain.h",
             "u[i] = (u[i] + u2) / c->k_ctrl[i];", "u[i] = (u[i] + u2) * c->k_ctrl[i];"),
    Mutation("C: reaching law sign (+R)", "spacerobot/sim/engine_chain.h",
             "a[i] = qdd_md[i] - cancel - R;", "a[i] = qdd_md[i] - cancel + R;"),
    Mutation("C: u2 sign (+sgn(sigma) delta_hat)", "spacerobot/sim/engine_chain.h",
             "u2 = -sw * dhat[i];", "u2 = sw * dhat[i];"),
    Mutation("C: saturation lower branch gives +1", "spacerobot/sim/engine_chain.h",
             "(sw < -1.0 ? -1.0 : sw)", "(sw < -1.0 ? 1.0 : sw)"),
    Mutation("C: boundary layer never taken (wrong branch)", "spacerobot/sim/engine_chain.h",
             "if (c->boundary_layer > 0) {", "if (c->boundary_layer < 0) {"),
    Mutation("C: h* sign of the base term", "spacerobot/sim/engine_chain.h",
             "s -= f->L[(NB + i) * NV + k] * y[k];", "s += f->L[(NB + i) * NV + k] * y[k];"),
    # ------------------------------------------ the LDL^T factor shared by the law and the plant, the law's powers
    Mutation("C: LDL^T cached pivot 1/m also taken for a third pivot", "spacerobot/sim/engine.c",
             "    ldl_columns(A, n, d, 2);\n}", "    ldl_columns(A, n, d, 2);\n    A[2 * n + 2] = inv;\n}"),
    Mutation("C: LDL^T structured column 1 leaves row 2 undivided by m", "spacerobot/sim/engine.c",
             "for (int i = 2; i < n; ++i) A[i * n + 1] *= inv;", "for (int i = 3; i < n; ++i) A[i * n + 1] *= inv;"),
    Mutation("C: RK4 stage cos/sin never fall back to libm for a large increment", "spacerobot/sim/engine_chain.h",
             "    if (large)\n", "    if (0 && large)\n", first=RK4_STAGE_TESTS),
    Mutation("C: RK4 stage large-increment test blind to negative increments", "spacerobot/sim/engine_chain.h",
             "(dv > SMALL_ANGLE) | (dv < -SMALL_ANGLE)", "(dv > SMALL_ANGLE)", first=RK4_STAGE_TESTS),
    Mutation("C: LDL^T solve without the diagonal 1/d", "spacerobot/sim/engine.c",
             "double s = b[i] * L[i * n + i];", "double s = b[i];"),
    Mutation("C: D* a without diag(d_m) (L_mm L_mm^T a)", "spacerobot/sim/engine_chain.h",
             "t[i] = f->d[NB + i] * s;", "t[i] = s;"),
    Mutation("C: D*^-1 b with L_mm^-1 transposed (forward step reads the upper triangle)", "spacerobot/sim/engine_chain.h",
             "for (int k = 0; k < i; ++k) s -= f->L[(NB + i) * NV + NB + k] * b[k];",
             "for (int k = 0; k < i; ++k) s -= f->L[(NB + k) * NV + NB + i] * b[k];"),
    Mutation("C: |s|^r2 computed as |s|^r1 (the shared log)", "spacerobot/sim/engine_chain.h",
             "law_pow_from_log_n(ps, NJ, c->r1, 2 * NJ, c->r2);", "law_pow_from_log_n(ps, NJ, c->r1, 2 * NJ, c->r1);"),
    Mutation("C: law power exp(y ln x) without y", "spacerobot/sim/engine.c",
             "lx[k] = (k < m ? y1 : y2) * lx[k];", "lx[k] = lx[k];"),
    # ------------------------------------------ the four-lane exp, log, sincos (vmath.h) and their callers
    Mutation("C: law powers' second exponent never taken (|ed|^(g1-1), |s|^r1 twice)", "spacerobot/sim/engine.c",
             "(k < m ? y1 : y2)", "(k < m ? y1 : y1)"),
    Mutation("C: the ed = 0 quotient sig(ed)^(2-g2) = ed / |ed|^(g2-1) without its limit 0", "spacerobot/sim/engine_chain.h",
             "const double sig_ed_2mg2 = aed == 0.0 ? 0.0 : ed[i] / ped;", "const double sig_ed_2mg2 = ed[i] / ped;"),
    Mutation("C vmath: exp/log results all from lane 0", "spacerobot/sim/vmath.h",
             "for (int l = 0; l < 4 && k + l < n; ++l) y[k + l] = r[l];",
             "for (int l = 0; l < 4 && k + l < n; ++l) y[k + l] = r[0];", first=("tests/test_vmath.py",)),
    Mutation("C vmath: libmvec sincos writes lanes 0 and 1 swapped", "spacerobot/sim/vmath.h",
             "(long long)&sv[0], (long long)&sv[1]", "(long long)&sv[1], (long long)&sv[0]",
             first=("tests/test_vmath.py",)),
    Mutation("C vmath: sr_sincos_n's cos from the sin lanes", "spacerobot/sim/vmath.h",
             "c[k + l] = cv[l];", "c[k + l] = sv[l];", first=("tests/test_vmath.py",)),
    Mutation("C: planned end-effector speed's q_md cos/sin from scalar libm, not the loop's sincos",
             "spacerobot/sim/engine_chain.h",
             "        angles_cos_sin(q_md + NJ * k, 1, sc_p); /* th1..thn = q_md */\n",
             "        angles_cos_sin(q_md + NJ * k, 1, sc_p); /* th1..thn = q_md */\n"
             "        for (int a = 1; a < NA; ++a) sc_p[2 * a] = cos(q_md[NJ * k + a - 1]), sc_p[2 * a + 1] = sin(q_md[NJ * k + a - 1]);\n",
             first=("tests/test_ee_range_engine.py",)),
    # ------------------------------------------ the divergence screens, the kernels' demand order
    Mutation("C: the recorded channels' screen never sends to the scan", "spacerobot/sim/engine_chain.h",
             "if (!isfinite(screen) && (check_channel(SR_CH_Q_MD", "if (0 && (check_channel(SR_CH_Q_MD", first=SCREEN_TESTS),
    Mutation("C: an overflowing screen of q taken as a divergence without the scan", "spacerobot/sim/engine_chain.h",
             "&& check_channel(SR_CH_Q, x, NQ, 0.0, fault))", "&& (check_channel(SR_CH_Q, x, NQ, 0.0, fault) || 1))", first=SCREEN_TESTS),
    Mutation("C: the rate-limited qd check lets NaN through", "spacerobot/sim/engine.c",
             "bad |= !(fabs(v[i]) <= limit);", "bad |= fabs(v[i]) > limit;", first=SCREEN_TESTS),
    Mutation("derive: demand order writes an output before the definitions it reads", "derive/codegen.py",
             "if not written[i] and all(t in emitted for t in out_needs[i]):", "if not written[i]:", first=("tests/test_derive.py",)),
    # ---------------------------------------------------------------- engine.c dead zone, planner
    Mutation("C: dead zone negative branch uses d+", "spacerobot/sim/engine_chain.h",
             "c->dz_k[i] * (u[i] - c->dz_minus[i])", "c->dz_k[i] * (u[i] - c->dz_plus[i])"),
    Mutation("C: exact planner derivative drops -dD_b G", "spacerobot/sim/engine_chain.h",
             "for (int k = 0; k < NB; ++k) b[i] -= dDj[i * NV + k] * G[k][col];", ""),
    Mutation("C: exact planner g = row 2 of G (swapped row)", "spacerobot/sim/engine_chain.h",
             "g[i] = G[2][i];", "g[i] = G[1][i];"),
    Mutation("C: Bdot sign", "spacerobot/sim/engine_chain.h",
             "qdd_md[i] = -(gdot[i] * g_xi + g[i] * gd_xi) / n", "qdd_md[i] = (gdot[i] * g_xi + g[i] * gd_xi) / n"),
    Mutation("C: gdot with dg transposed", "spacerobot/sim/engine_chain.h",
             "gdot[i] += dg[j][i] * qd_md[j];", "gdot[i] += dg[i][j] * qd_md[j];"),
    Mutation("C: projector sign", "spacerobot/sim/engine_chain.h",
             "v[i] = w[i] - g[i] * gw / n;", "v[i] = w[i] + g[i] * gw / n;"),
    # Not listed: the C dead zone's NaN branch (NaN u -> NaN tau).  It is an
    # equivalent mutant: sr_run checks u before tau and drops the whole row with
    # the first non-finite value, so a NaN tau is never observable; the Python
    # dead zone's NaN branch is listed above and caught.
    Mutation("C: controller model ignored (law uses the plant's D, h)", "spacerobot/sim/engine_chain.h",
             "Dc = Dm, hc = hm;", "Dc = D, hc = hv;"),
    # ---------------------------------------------------------------- _engine.pyx
    Mutation("pyx: ADC flag ignored (always on)", "spacerobot/sim/_engine.pyx",
             'c.adc = 1 if case["adc"] else 0', "c.adc = 1"),
    # ---------------------------------------------------------------- BaselineController.law (docs/theory.md eqs. (47)-(49))
    Mutation("py baseline: CT Kp term sign", "spacerobot/control/laws.py",
             "- np.asarray(g.kd) * ed - np.asarray(g.kp) * e)", "- np.asarray(g.kd) * ed + np.asarray(g.kp) * e)", first=BASELINE_TESTS),
    Mutation("py baseline: CT Kd term dropped", "spacerobot/control/laws.py",
             "(ref.qdd_md - np.asarray(g.kd) * ed - np.asarray(g.kp) * e)", "(ref.qdd_md - np.asarray(g.kp) * e)", first=BASELINE_TESTS),
    Mutation("py baseline: SMC sat(s*phi) instead of sat(s/phi)", "spacerobot/control/laws.py",
             "np.clip(s / g.phi, -1.0, 1.0)", "np.clip(s * g.phi, -1.0, 1.0)", first=BASELINE_TESTS),
    Mutation("py baseline: SMC Lambda ed dropped from u_eq", "spacerobot/control/laws.py",
             "u_eq = h_star + D_star @ (ref.qdd_md - lam * ed)", "u_eq = h_star + D_star @ ref.qdd_md", first=BASELINE_TESTS),
    Mutation("py baseline: Lambda dropped from s", "spacerobot/control/laws.py",
             "s = ed + lam * e", "s = ed + e", first=BASELINE_TESTS),
    Mutation("py baseline: switching inverse sign", "spacerobot/control/laws.py",
             "u_dz = -delta_hat * np.sign(s)", "u_dz = delta_hat * np.sign(s)", first=BASELINE_TESTS),
    Mutation("py baseline: smooth inverse tanh(s*w)", "spacerobot/control/laws.py",
             "np.tanh(s / g.width)", "np.tanh(s * g.width)", first=BASELINE_TESTS),
    Mutation("py baseline: smooth inverse uses sgn", "spacerobot/control/laws.py",
             "u_dz = -delta_hat * np.tanh(s / g.width)", "u_dz = -delta_hat * np.sign(s)", first=BASELINE_TESTS),
    Mutation("py baseline: epsilon dropped from the delta_hat update", "spacerobot/control/laws.py",
             "z + h * np.asarray(self.gains.epsilon) * np.abs(s)", "z + h * np.abs(s)", first=BASELINE_TESTS),
    # ---------------------------------------------------------------- engine_chain.h baseline_law()
    Mutation("C baseline: CT Kp term sign", "spacerobot/sim/engine_chain.h",
             "a_eq[i] = qdd_md[i] - c->kd[i] * ed - c->kp[i] * e;", "a_eq[i] = qdd_md[i] - c->kd[i] * ed + c->kp[i] * e;", first=BASELINE_TESTS),
    Mutation("C baseline: CT Kd term dropped", "spacerobot/sim/engine_chain.h",
             "a_eq[i] = qdd_md[i] - c->kd[i] * ed - c->kp[i] * e;", "a_eq[i] = qdd_md[i] - c->kp[i] * e;", first=BASELINE_TESTS),
    Mutation("C baseline: SMC sat(s*phi) instead of sat(s/phi)", "spacerobot/sim/engine_chain.h",
             "sat1(s[i] / c->phi)", "sat1(s[i] * c->phi)", first=BASELINE_TESTS),
    Mutation("C baseline: Lambda dropped from s", "spacerobot/sim/engine_chain.h",
             "s[i] = ed + c->lam[i] * e;", "s[i] = ed + e;", first=BASELINE_TESTS),
    Mutation("C baseline: switching inverse sign", "spacerobot/sim/engine_chain.h",
             "? -dhat[i] * sgn(s[i])", "? dhat[i] * sgn(s[i])", first=BASELINE_TESTS),
    Mutation("C baseline: smooth inverse tanh(s*w)", "spacerobot/sim/engine_chain.h",
             "tanh(s[i] / c->width)", "tanh(s[i] * c->width)", first=BASELINE_TESTS),
    Mutation("C baseline: epsilon dropped from the delta_hat update", "spacerobot/sim/engine_chain.h",
             "dhat[i] + c->h * c->epsilon[i] * fabs(s[i])", "dhat[i] + c->h * fabs(s[i])", first=BASELINE_TESTS),
    # ---------------------------------------------------------------- actuation.py, sim.py
    Mutation("py actuation: saturation lower side clamps to +u_max", "spacerobot/control/actuation.py",
             "np.where(u < -u_max, -u_max, u)", "np.where(u < -u_max, u_max, u)", first=BASELINE_TESTS),
    Mutation("py actuation: saturation lower side not clamped", "spacerobot/control/actuation.py",
             "np.where(u < -u_max, -u_max, u)", "np.where(u < -u_max, u, u)", first=BASELINE_TESTS),
    Mutation("py actuation: disturbance phase dropped", "spacerobot/control/actuation.py",
             "* t + np.asarray(self.phase))", "* t)", first=BASELINE_TESTS),
    Mutation("py actuation: qd noise drawn with the q std", "spacerobot/control/actuation.py",
             "n_qd = rng.standard_normal((rows, n)) * np.asarray(self.qd_noise_std)",
             "n_qd = rng.standard_normal((rows, n)) * np.asarray(self.q_noise_std)", first=BASELINE_TESTS),
    Mutation("py sim: q noise added to qd", "spacerobot/sim/reference.py",
             "xm[bq:n] += noise[0][k]", "xm[n + bv:] += noise[0][k]", first=BASELINE_TESTS),
    Mutation("py sim: q noise added to the base", "spacerobot/sim/reference.py",
             "xm[bq:n] += noise[0][k]", "xm[:n - bq] += noise[0][k]", first=BASELINE_TESTS),
    # ---------------------------------------------------------------- limits.py (theory.md eqs. (56)-(57)), both loops
    Mutation("py limits: velocity limit on the signed rate", "spacerobot/sim/limits.py",
             "fast = angles < lower, angles > upper, np.abs(rates) > vmax", "fast = angles < lower, angles > upper, rates > vmax",
             first=("tests/test_limits.py",)),
    Mutation("py limits: lower limit compared to the upper", "spacerobot/sim/limits.py",
             "below, above, fast = angles < lower,", "below, above, fast = angles < upper,", first=("tests/test_limits.py",)),
    Mutation("py limits: run not ended at the limit sample", "spacerobot/sim/reference.py",
             "rows, fault = violation.row + 1, None", "fault = None", first=("tests/test_limits.py",)),
    Mutation("py metrics: saturation counted strictly above u_max", "spacerobot/study/metrics.py",
             "(np.abs(u) >= np.asarray(u_max, float))", "(np.abs(u) > np.asarray(u_max, float))",
             first=("tests/test_record.py",)),
    Mutation("py limits: plan check skipped", "spacerobot/sim/limits.py",
             "    v = first_violation(angles, rates, params)\n    return None if v is None",
             "    v = None\n    return None if v is None", first=("tests/test_limits.py",)),
    # the spatial capture planner's damping threshold default (theory.md eq. (54), §10.11)
    Mutation("py capture: a spatial case takes the planar damping threshold", "spacerobot/study/config.py",
             'values["damping_threshold"] = SPATIAL_DAMPING_THRESHOLD', 'values["damping_threshold"] = 0.04',
             first=("tests/test_spatial_damping.py",)),
    # a grid axis over one element of a vector key (docs/sweep.md)
    Mutation("py sweep: element axis sets element 0", "spacerobot/sweep/spec.py",
             "    vector[index] = value\n", "    vector[0] = value\n", first=("tests/test_sweep_element.py",)),
    Mutation("py sweep: element axis reports element 0", "spacerobot/sweep/spec.py",
             "return value if index is None else value[index]", "return value if index is None else value[0]",
             first=("tests/test_sweep_element.py",)),
    # the base attitude deviation, the engine's base-kind hook, and the reference loop's form of it
    Mutation("C attitude hook: spatial angle not doubled", "spacerobot/sim/engine_chain.h",
             "return 2.0 * atan2(sqrt(vx * vx + vy * vy + vz * vz), fabs(w));",
             "return atan2(sqrt(vx * vx + vy * vy + vz * vz), fabs(w));", first=("tests/test_attitude_hook.py",)),
    Mutation("C attitude hook: spatial quat0 not conjugated", "spacerobot/sim/engine_chain.h",
             "const double ax = -q0[3], ay = -q0[4], az = -q0[5], aw = q0[6];",
             "const double ax = q0[3], ay = q0[4], az = q0[5], aw = q0[6];", first=("tests/test_attitude_hook.py",)),
    Mutation("C attitude hook: planar deviation from zero, not th0(0)", "spacerobot/sim/engine_chain.h",
             "{ return fabs(q[2] - q0[2]); }", "{ return fabs(q[2]); }", first=("tests/test_attitude_hook.py",)),
    Mutation("py attitude hook: reference loop records no deviation", "spacerobot/sim/reference.py",
             "attitude[:m] = attitude_deviation(robot, x_rec[:m, :n])", "attitude[:m] = 0.0",
             first=("tests/test_attitude_hook.py",)),
    # spatial joint limits (theory.md §7): the URDF's <limit>, the joint columns of a spatial row, the initial check
    Mutation("py spatial limits: URDF <limit> dropped", "spacerobot/model/spatial_urdf.py",
             "        limits.append(limit)\n", "        limits.append((-math.inf, math.inf, math.inf, math.inf))\n",
             first=("tests/test_spatial_limits.py",)),
    Mutation("py spatial limits: planar joint columns judged on a spatial row", "spacerobot/sim/reference.py",
             "violation = first_violation(channels[\"q\"][:rows, base_q:], channels[\"qd\"][:rows, base_v:], limits)",
             "violation = first_violation(channels[\"q\"][:rows, 3:3 + limits.n_links], "
             "channels[\"qd\"][:rows, 3:3 + limits.n_links], limits)", first=("tests/test_spatial_limits.py",)),
    Mutation("py spatial limits: plan judged from the planar joint offset", "spacerobot/sim/limits.py",
             "z = planner.initial_state(q0[base_q:])", "z = planner.initial_state(q0[3:3 + n])",
             first=("tests/test_spatial_limits.py",)),
    Mutation("py spatial limits: initial state judged on the base entries", "spacerobot/study/config.py",
             "base_q, base_v = (7, 6) if isinstance(r, SpatialChain) else (3, 3)", "base_q, base_v = 3, 3",
             first=("tests/test_spatial_limits.py",)),
    # ---------------------------------------------------------------- engine_chain.h actuate(), measured state
    Mutation("C actuation: saturation lower side not clamped", "spacerobot/sim/engine_chain.h",
             "(u[i] < -c->u_max[i] ? -c->u_max[i] : u[i])", "(u[i] < -c->u_max[i] ? u[i] : u[i])", first=BASELINE_TESTS),
    Mutation("C actuation: disturbance without 2 pi", "spacerobot/sim/engine_chain.h",
             "sin(2.0 * M_PI * c->dist_freq[i] * t + c->dist_phase[i])", "sin(c->dist_freq[i] * t + c->dist_phase[i])", first=BASELINE_TESTS),
    Mutation("C actuation: disturbance phase dropped", "spacerobot/sim/engine_chain.h",
             "* c->dist_freq[i] * t + c->dist_phase[i])", "* c->dist_freq[i] * t)", first=BASELINE_TESTS),
    Mutation("C noise: qd noise added to q", "spacerobot/sim/engine_chain.h",
             "xmeas[NQ + VJ + i] += c->noise_qd[NJ * k + i];", "xmeas[QJ + i] += c->noise_qd[NJ * k + i];", first=BASELINE_TESTS),
    Mutation("C noise: q noise added to the base", "spacerobot/sim/engine_chain.h",
             "xmeas[QJ + i] += c->noise_q[NJ * k + i];", "xmeas[i] += c->noise_q[NJ * k + i];", first=BASELINE_TESTS),
    Mutation("C noise: law's model evaluated at the true angles", "spacerobot/sim/engine_chain.h",
             "xm, c->noisy ? &psm : &ps, Dm, hm", "xm, &ps, Dm, hm", first=BASELINE_TESTS),
    # ---------------------------------------------------------------- metrics.py window_metrics (docs/theory.md eqs. (58)-(59))
    Mutation("py metrics: sign-change counter u_k u_k-1 <= 0", "spacerobot/study/metrics.py",
             "flips = ((u[1:] * u[:-1]) < 0)[pairs]", "flips = ((u[1:] * u[:-1]) <= 0)[pairs]", first=BASELINE_TESTS),
    Mutation("py metrics: trapezoid drops the 0.5", "spacerobot/study/metrics.py",
             "(0.5 * (y[1:] + y[:-1]) * np.diff(t)", "((y[1:] + y[:-1]) * np.diff(t)", first=BASELINE_TESTS),
    Mutation("py metrics: control energy without dt", "spacerobot/study/metrics.py",
             "(uh**2 * dt_held[:, None]).sum(axis=0)", "(uh**2).sum(axis=0)", first=BASELINE_TESTS),
    Mutation("py metrics: the last (unheld) sample counted in energy", "spacerobot/study/metrics.py",
             "held = inside & (t < T)", "held = inside", first=BASELINE_TESTS),
    Mutation("py metrics: tau energy from u", "spacerobot/study/metrics.py",
             "(th**2 * dt_held[:, None])", "(uh**2 * dt_held[:, None])", first=BASELINE_TESTS),
    # ---------------------------------------------------------------- study/_summary.pyx (the same metrics in C)
    Mutation("C summary: trapezoid drops the 0.5", "spacerobot/study/_summary.pyx",
             "a_iae += 0.5 * (ae + fabs(ep)) * dt", "a_iae += (ae + fabs(ep)) * dt", first=SUMMARY_TESTS),
    Mutation("C summary: sign-change counter u_k u_k-1 <= 0", "spacerobot/study/_summary.pyx",
             "if uk * u[k - 1, j] < 0:", "if uk * u[k - 1, j] <= 0:", first=SUMMARY_TESTS),
    Mutation("C summary: saturation counted strictly above u_max", "spacerobot/study/_summary.pyx",
             "if fabs(uk) >= bound:", "if fabs(uk) > bound:", first=SUMMARY_TESTS),
    Mutation("C summary: a joint's peak u and peak tau written to each other's slot", "spacerobot/study/_summary.pyx",
             "= a_e, a_u, a_tau, a_qdd, a_sat", "= a_e, a_tau, a_u, a_qdd, a_sat", first=SUMMARY_TESTS),
    Mutation("C summary: the window's row counter not reset per joint", "spacerobot/study/_summary.pyx",
             "            prev = -1\n            held_prev = 0\n", "            prev = prev if j else -1\n            held_prev = 0\n",
             first=SUMMARY_TESTS),
    Mutation("C summary: pairwise sum's block added in another order (n = 1)", "spacerobot/study/_summary.pyx",
             "res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))",
             "res = (((r[0] + r[1]) + r[2]) + r[3]) + ((r[4] + r[5]) + (r[6] + r[7]))", first=SUMMARY_TESTS),
    # ---------------------------------------------------------------- the loop's planned EE speed range
    Mutation("C ee speed: J at th0 = pi/2 while D_b, D_bm are at th0 = 0", "spacerobot/sim/engine_chain.h",
             "double sc_p[NSC] = {1.0, 0.0}; /* th0 = 0", "double sc_p[NSC] = {0.0, 1.0}; /* th0 = 0",
             first=SUMMARY_TESTS),
    Mutation("C ee speed: D_bm read with D_b's row stride", "spacerobot/sim/engine_chain.h",
             "s += Dr[i * NQ + NB + j] * qd_md[j];", "s += Dr[i * NB + NB + j] * qd_md[j];", first=SUMMARY_TESTS),
    Mutation("C ee speed: a non-finite base angle ignored", "spacerobot/sim/engine_chain.h",
             " + 0.0 * q_b[k * q_b_stride + 2];", ";", first=SUMMARY_TESTS),
    Mutation("C ee speed: the planar D_b's L21 from row 0's a instead of row 1's b", "spacerobot/sim/engine_chain.h",
             "l21 = b * rm;", "l21 = a * rm;", first=SUMMARY_TESTS),
    Mutation("C ee speed: the back substitution's x0 with +L20 x2", "spacerobot/sim/engine_chain.h",
             "x0 = (y0 - l20 * x2) * rm;", "x0 = (y0 + l20 * x2) * rm;", first=SUMMARY_TESTS),
    Mutation("C ee speed: the forward substitution's y2 without L21 y1", "spacerobot/sim/engine_chain.h",
             "y2 = (f[2] - l20 * y0 - l21 * y1) * l22;", "y2 = (f[2] - l20 * y0) * l22;", first=SUMMARY_TESTS),
    Mutation("C ee speed: v_y without J_b's th0 column", "spacerobot/sim/engine_chain.h",
             "v1 = x1 + J[NQ + 2] * x2;", "v1 = x1;", first=SUMMARY_TESTS),
    Mutation("C ee speed: an overflowing row infinite instead of NaN", "spacerobot/sim/engine_chain.h",
             "v1 * v1 + 0.0 * x0 * x1;", "v1 * v1;", first=SUMMARY_TESTS),
    Mutation("C ee range: the hook's constants those of the law's model", "spacerobot/sim/engine_chain.h",
             "ee_range_row(c->p, k_plant, &plan,", "ee_range_row(c->p, k_model, &plan,", first=EE_RANGE_TESTS),
    Mutation("C plan replay: a replayed row one row late", "spacerobot/sim/engine_chain.h",
             "memcpy(qdmd, c->plan_qd_md + NJ * k,", "memcpy(qdmd, c->plan_qd_md + NJ * (k + (k < c->n_steps)),",
             first=PLAN_CACHE_TESTS),
    Mutation("C plan replay: the EE hook's cos/sin left at row 0's", "spacerobot/sim/engine_chain.h",
             "    if (hooks) plan_cos_sin(pl, qmd);\n", "    (void)hooks;\n",
             first=PLAN_CACHE_TESTS),
    Mutation("C plan replay: the replayed rows overwritten by a plan that never advances", "spacerobot/sim/engine_chain.h",
             "            plan_replayed(&plan, qmd, rec->ee_range != NULL);\n",
             "            plan_reference(c, &plan, q0, k * h, qmd, qdmd, qddmd, info);\n", first=PLAN_CACHE_TESTS),
    Mutation("py plan key: xi left out of the key", "spacerobot/sim/plan_cache.py",
             '"noisy", "disturbed",', '"noisy", "disturbed", "xi",', first=PLAN_CACHE_TESTS),
    Mutation("py plan key: q0 left out of the key", "spacerobot/sim/plan_cache.py",
             "pickle.dumps((fields, np.ascontiguousarray(q0, dtype=float).tobytes())", "pickle.dumps((fields, b\"\")",
             first=PLAN_CACHE_TESTS),
    Mutation("py plan cache: a diverged run's plan kept", "spacerobot/sim/plan_cache.py",
             "if fault is None and rows == int(n_steps) + 1:", "if True:", first=PLAN_CACHE_TESTS),
    Mutation("py plan cache: the workspace's arrays kept, not copies", "spacerobot/sim/plan_cache.py",
             'np.array(a[:rows], dtype=float, order="C")', "a[:rows]", first=PLAN_CACHE_TESTS),
    Mutation("py plan cache: a cache that never hits goes on copying", "spacerobot/sim/plan_cache.py",
             "if self.hits == 0 and self.misses > MISSES_BEFORE_GIVING_UP:", "if False:", first=PLAN_CACHE_TESTS),
    Mutation("py plan cache: a cache that has hit gives up too", "spacerobot/sim/plan_cache.py",
             "if self.hits == 0 and self.misses > MISSES_BEFORE_GIVING_UP:",
             "if self.misses > MISSES_BEFORE_GIVING_UP:", first=PLAN_CACHE_TESTS),
    Mutation("py plan cache: the least recently used never dropped", "spacerobot/sim/plan_cache.py",
             "while self._plans and self._bytes + size > self.max_bytes:", "while False:", first=PLAN_CACHE_TESTS),
    Mutation("C ee range: a NaN row ignored", "spacerobot/sim/engine_chain.h",
             "    r->nan |= isnan(s2);\n", "", first=SUMMARY_TESTS),
    Mutation("py: the loop's EE range kept past a joint limit", "spacerobot/sim/engine.py",
             "rows and res.t.size == rows:", "rows:", first=EE_RANGE_TESTS),
    Mutation("py: the loop's EE range kept for replaced plan rows", "spacerobot/sim/reference.py",
             " or r[1] is not self.q_md", "", first=SUMMARY_TESTS),
    Mutation("py metrics: the loop's EE range read as (max, min)", "spacerobot/study/metrics.py",
             "lo, hi = loop if loop", "hi, lo = loop if loop", first=EE_RANGE_TESTS),
    # ---------------------------------------------------------------- capture.py (docs/theory.md §5)
    Mutation("py capture: J* = J_m + J_b G", "spacerobot/plan/capture.py",
             "Js = Jm - Jb @ G", "Js = Jm + Jb @ G", first=CAPTURE_TESTS),
    Mutation("py capture: attitude row from row 2 of G", "spacerobot/plan/capture.py",
             "g = G[2].copy() if self.attitude_row", "g = G[1].copy() if self.attitude_row", first=CAPTURE_TESTS),
    Mutation("py capture: damping rule inverted", "spacerobot/plan/capture.py",
             "if not sigma < sigma0:", "if sigma < sigma0:", first=CAPTURE_TESTS),
    Mutation("py capture: quintic coefficient 6 -> 5", "spacerobot/plan/capture.py",
             "s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)", "s = tau**3 * (10.0 - 15.0 * tau + 5.0 * tau**2)", first=CAPTURE_TESTS),
    Mutation("py capture: grasp-point spin sign", "spacerobot/plan/capture.py",
             "sr = np.stack([-r[..., 1], r[..., 0]], axis=-1)", "sr = np.stack([r[..., 1], -r[..., 0]], axis=-1)", first=CAPTURE_TESTS),
    Mutation("py capture: qdd term -J_b dG sign", "spacerobot/plan/capture.py",
             "Jd[:, :nb] @ G - Jb @ Gd", "Jd[:, :nb] @ G + Jb @ Gd", first=CAPTURE_TESTS),
    Mutation("py capture: dG/dth0 rotation term dropped", "spacerobot/plan/capture.py",
             "dG[0, :2] = S90 @ G[:2]", "dG[0, :2] = 0.0", first=CAPTURE_TESTS),
    Mutation("py capture: feedback K (p - p_d)", "spacerobot/plan/capture.py",
             "v = pd_d + self.gain * (p_d - r)", "v = pd_d + self.gain * (r - p_d)", first=CAPTURE_TESTS),
    # ---------------------------------------------------------------- engine_chain.h / engine.c capture
    Mutation("C capture: J* = J_m + J_b G", "spacerobot/sim/engine_chain.h",
             "for (int k = 0; k < NB; ++k) v -= J[a * NQ + k] * G[k][j];",
             "for (int k = 0; k < NB; ++k) v += J[a * NQ + k] * G[k][j];", first=CAPTURE_TESTS),
    Mutation("C capture: attitude row from row 2 of G", "spacerobot/sim/engine_chain.h",
             "g[j] = c->planner_exact ? G[2][j]", "g[j] = c->planner_exact ? G[1][j]", first=CAPTURE_TESTS),
    Mutation("C capture: damping rule inverted", "spacerobot/sim/engine.c",
             "if (!(sigma < c->damping_threshold)) return;", "if (sigma < c->damping_threshold) return;", first=CAPTURE_TESTS),
    Mutation("C capture: quintic coefficient 6 -> 5", "spacerobot/sim/engine.c",
             "s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);",
             "s = tau * tau * tau * (10.0 - 15.0 * tau + 5.0 * tau * tau);", first=CAPTURE_TESTS),
    Mutation("C capture: grasp-point spin sign", "spacerobot/sim/engine.c",
             "vd[0] = c->target_v[0] - w * ry - sd * d0[0];", "vd[0] = c->target_v[0] + w * ry - sd * d0[0];", first=CAPTURE_TESTS),
    Mutation("C capture: qdd term -J_b dG sign", "spacerobot/sim/engine_chain.h",
             "s -= Jd[a][k] * G[k][j] + J[a * NQ + k] * Gd[k][j];", "s -= Jd[a][k] * G[k][j] - J[a * NQ + k] * Gd[k][j];", first=CAPTURE_TESTS),
    Mutation("C capture: d lambda^2/dt dropped", "spacerobot/sim/engine_chain.h",
             "const double lam2d = dlam2 * sd;", "const double lam2d = 0.0 * sd;", first=CAPTURE_TESTS),
    # ------------------------------------------ the model vs the plant (docs/theory.md §1.5)
    Mutation("C model: exact RNS row from the plant (p_plan -> p)", "spacerobot/sim/engine_chain.h",
             "KERNEL(base_rows_k)(sc, q, c->p_plan, k_plan, Dr);", "KERNEL(base_rows_sc)(sc, q, c->p, Dr);", first=TRUTH_TESTS),
    Mutation("C model: paper RNS row from the plant (p_plan -> p)", "spacerobot/sim/engine_chain.h",
             "KERNEL(coupling_row_k)(sc, q, c->p_plan, k_plan, g);", "KERNEL(coupling_row_sc)(sc, q, c->p, g);", first=TRUTH_TESTS),
    Mutation("C model: capture G from the plant (p_plan -> p)", "spacerobot/sim/engine_chain.h",
             "KERNEL(base_rows)(z, c->p_plan, Dr);", "KERNEL(base_rows)(z, c->p, Dr);", first=TRUTH_TESTS),
    Mutation("pyx model: p_plan filled with the plant's parameters", "spacerobot/sim/_engine.pyx",
             '_fill(c.p_plan, case["p_plan"], npar)', '_fill(c.p_plan, case["p"], npar)', first=TRUTH_TESTS),
    Mutation("py engine: the planner's robot ignored (plans on the plant)", "spacerobot/sim/engine.py",
             '"p_plan": _planner_params(robot, planner),', '"p_plan": robot.p.tolist(),', first=TRUTH_TESTS),
    Mutation("py experiment: RNS planner on the plant, not the model", "spacerobot/study/case.py",
             "planner = RNSPlanner(model, np.array(pc.xi)", "planner = RNSPlanner(robot, np.array(pc.xi)", first=TRUTH_TESTS),
    Mutation("py experiment: capture planner on the plant, not the model", "spacerobot/study/case.py",
             "planner = CapturePlanner(model, case.target.target()", "planner = CapturePlanner(robot, case.target.target()",
             first=TRUTH_TESTS),
    Mutation("py sweep: plant_only lets the model follow the plant", "spacerobot/sweep/spec.py",
             '_set(t, ("model", parts[1]), _nominal(base, ("model", parts[1])))', '_set(t, ("model", parts[1]), inputs[v.key])',
             first=TRUTH_TESTS),
    Mutation("py capture: a miss stays ok", "spacerobot/study/case.py",
             'summary["status"] = "missed"', 'summary["status"] = "ok"', first=TRUTH_TESTS),
    Mutation("py capture: the speed tolerance is not checked", "spacerobot/study/metrics.py",
             "within = bool(dist[kc] <= position_tolerance and speed[kc] <= speed_tolerance)",
             "within = bool(dist[kc] <= position_tolerance)", first=TRUTH_TESTS),
    Mutation("py capture: the position tolerance is not checked", "spacerobot/study/metrics.py",
             "within = bool(dist[kc] <= position_tolerance and speed[kc] <= speed_tolerance)",
             "within = bool(speed[kc] <= speed_tolerance)", first=TRUTH_TESTS),
    Mutation("py config: the paper row is the default on every robot", "spacerobot/study/config.py",
             'values["mode"] = default_mode(built["robot"])', 'values["mode"] = "paper"', first=TRUTH_TESTS),
    # ------------------------------------------- damped task-space form, capture needs n >= 3
    Mutation("py capture: damped B = J* (projector P dropped)", "spacerobot/plan/capture.py",
             "B = Js @ P\n", "B = Js\n", first=CAPTURE_TESTS),
    Mutation("C capture: damped dP/dt dropped", "spacerobot/sim/engine_chain.h",
             "Pd[i][j] = -(ghd[i] * gh[j] + gh[i] * ghd[j]);", "Pd[i][j] = 0.0 * ghd[i] * gh[j];",
             first=CAPTURE_TESTS),
    Mutation("config: capture accepted for n < 3", "spacerobot/study/config.py",
             "if case.robot.n_links < MIN_CAPTURE_LINKS:", "if case.robot.n_links < 0:", first=CAPTURE_TESTS),
    # ------------------------------- the user controller in the compiled loop and the reference loop
    Mutation("C user law: called at t_(k+1)", "spacerobot/sim/engine_chain.h",
             "c->user_law(c->user_ctx, k * h, xm,", "c->user_law(c->user_ctx, (k + 1) * h, xm,", first=USER_TESTS),
    Mutation("C user law: sees the true state, not the measured one", "spacerobot/sim/engine_chain.h",
             "k * h, xm, xm + NQ, qmd, qdmd, qddmd, info,", "k * h, x, x + NQ, qmd, qdmd, qddmd, info,",
             first=USER_TESTS),
    Mutation("engine: user initial state not recorded", "spacerobot/sim/engine.py",
             'case["delta_hat0"] = user.initial_row().tolist()', 'case["delta_hat0"] = [0.0] * robot.n_joints',
             first=USER_TESTS),
    Mutation("py loop: controller gets a view of the plant state", "spacerobot/sim/reference.py",
             "xm = x.copy()\n", "xm = x\n", first=USER_TESTS),
    Mutation("pyx user law: law parts not recorded", "spacerobot/sim/_engine.pyx",
             "        if lp is not None:  # the law's", "        if False:  # the law's", first=USER_TESTS),
    # --------------------------------------------- sweep seeds, ids, resume, reports
    Mutation("sweep: one stream for every sample", "spacerobot/sweep/draws.py",
             "entropy[:, len(words)] = samples", "entropy[:, len(words)] = 0", first=DRAWS_TESTS),
    Mutation("sweep: stream seed + s (shared between seeds)", "spacerobot/sweep/draws.py",
             "entropy[:, len(words)] = samples", "entropy[:, len(words)] = np.asarray(samples) + seed",
             first=DRAWS_TESTS),
    Mutation("sweep: pure stream ignores the seed", "spacerobot/sweep/draws.py",
             "words = _words(seed)", "words = _words(0)", first=DRAWS_TESTS),
    Mutation("draws: a seed's high words dropped", "spacerobot/sweep/draws.py",
             "        n >>= 32\n", "        n = 0\n", first=DRAWS_TESTS),
    Mutation("draws: SeedSequence without the cross mixing", "spacerobot/sweep/draws.py",
             "            if src != dst:", "            if False:", first=DRAWS_TESTS),
    Mutation("draws: SeedSequence without the late entropy words", "spacerobot/sweep/draws.py",
             "    for src in range(_POOL, k):", "    for src in range(k, k):", first=DRAWS_TESTS),
    Mutation("draws: generate_state without the hash shift", "spacerobot/sweep/draws.py",
             "w32.append((v ^ (v >> np.uint32(16))).astype(np.uint64))", "w32.append(v.astype(np.uint64))",
             first=DRAWS_TESTS),
    Mutation("draws: PCG64 seeded without the first step", "spacerobot/sweep/draws.py",
             "out.append(((state * _PCG_MULT + inc) & _M128, inc))", "out.append((state, inc))", first=DRAWS_TESTS),
    Mutation("draws: PCG64 output without the rotation", "spacerobot/sweep/draws.py",
             "x = ((x >> rot) | (x << (64 - rot))) & _M64", "x = x & _M64", first=DRAWS_TESTS),
    Mutation("draws: PCG64 output of the low half only", "spacerobot/sweep/draws.py",
             "x = ((state >> 64) ^ state) & _M64", "x = state & _M64", first=DRAWS_TESTS),
    Mutation("draws: doubles from the low 53 bits", "spacerobot/sweep/draws.py",
             "out.append((x >> 11) * _DOUBLE)", "out.append((x & ((1 << 53) - 1)) * _DOUBLE)", first=DRAWS_TESTS),
    Mutation("draws: a stream's state not kept between calls", "spacerobot/sweep/draws.py",
             "        self._state = state\n", "", first=DRAWS_TESTS),
    Mutation("draws: block of the previous sample reused", "spacerobot/sweep/draws.py",
             "if first != self._first:", "if self._first is None:", first=DRAWS_TESTS),
    Mutation("draws: uniform without the low bound", "spacerobot/sweep/draws.py",
             "[lo + r * u for lo, r, u in", "[r * u for lo, r, u in", first=DRAWS_TESTS),
    Mutation("draws: uniform of an overflowing range not refused", "spacerobot/sweep/draws.py",
             "if not all(math.isfinite(r) for r in span):", "if False:", first=DRAWS_TESTS),
    Mutation("draws: a normal sweep on the pure stream", "spacerobot/sweep/draws.py",
             'all(d == "uniform" for d in dists)', "True", first=DRAWS_TESTS),
    Mutation("sweep chunk line: a vector's floats joined without the space", "spacerobot/sweep/chunks.py",
             "f\"[{', '.join(cell)}]\"", "f\"[{','.join(cell)}]\"", first=FAST_TESTS),
    Mutation("sweep chunk line: a non-finite float or vector written from its reprs", "spacerobot/sweep/chunks.py",
             '(cell is not None and "n" in text)', "(cell is not None and False)", first=FAST_TESTS),
    Mutation("sweep chunk line: a str written as its repr", "spacerobot/sweep/chunks.py",
             "text = _STR_TEXT(sv)", "text = repr(sv)", first=FAST_TESTS),
    Mutation("sweep chunk line: a vector's texts not handed to the table", "spacerobot/sweep/chunks.py",
             "                    cell = None\n", "                    cell = None\n                cell = None\n",
             first=FAST_TESTS),
    Mutation("sweep largest: a zero tie taken as Python's max", "spacerobot/sweep/results.py",
             "    if m == 0.0:\n        return float(np.max(v))\n", "", first=FAST_TESTS),
    Mutation("sweep largest: a NaN not first is skipped", "spacerobot/sweep/results.py",
             "return math.nan if any(map(math.isnan, v)) else float(m)", "return float(m)", first=FAST_TESTS),
    Mutation("sweep table: float texts in a json column", "spacerobot/sweep/results.py",
             'if widths.get(k, "json") != "json":', "if True:", first=FAST_TESTS),
    Mutation("sweep widen: a longer vector taken as fitting", "spacerobot/sweep/results.py",
             "type(w) is int and len(v) <= w)", "type(w) is int)", first=FAST_TESTS),
    Mutation("sweep: relative draw without its nominal", "spacerobot/sweep/spec.py",
             "vals = [float(x) * (1.0 + d) for x, d in", "vals = [(1.0 + d) for x, d in", first=DRAWS_TESTS),
    Mutation("sweep: seed left out of the case id", "spacerobot/sweep/spec.py",
             'obj["monte_carlo"] = {"seed": seed, "sample": sample}', 'obj["monte_carlo"] = {"sample": sample}',
             first=SWEEP_TESTS),
    Mutation("sweep: resume guard against other ids off", "spacerobot/sweep/cli.py",
             "stray = sorted(set(done) - ids)", "stray = []", first=SWEEP_TESTS),
    Mutation("sweep: tracking fraction from the whole run, not the settle window", "spacerobot/sweep/results.py",
             'largest(summary.get("max_abs_joint_error_after_settle"))',
             'largest(summary.get("max_abs_joint_error"))',
             first=SWEEP_TESTS),
    Mutation("sweep: plant_only pins the model to the plant", "spacerobot/sweep/spec.py",
             '_nominal(base, ("model", parts[1])))', "nominal)", first=SWEEP_TESTS),
    Mutation("sweep: python controller id by path", "spacerobot/sweep/spec.py",
             '"class": spec.spec.split(":")[1], "source_sha256": digest}', '"source_sha256": digest}',
             first=SWEEP_TESTS),
    # --------------------------------------- connecting pieces (tests/test_connecting_pieces.py)
    Mutation("C noise: row stride 3 instead of n", "spacerobot/sim/engine_chain.h",
             "xmeas[QJ + i] += c->noise_q[NJ * k + i];", "xmeas[QJ + i] += c->noise_q[3 * k + i];", first=PIECES_TESTS),
    Mutation("reach: CoM without link n", "spacerobot/plan/capture.py",
             'r_cm = sum(m[i] * pts[f"C{i}"] for i in range(n + 1)) / M',
             'r_cm = sum(m[i] * pts[f"C{i}"] for i in range(n)) / M', first=PIECES_TESTS),
    Mutation("reach: CoM offsets b shifted by one", "spacerobot/plan/capture.py",
             "np.concatenate([[0.0], p[n + 1 : 2 * n + 1]])", "np.concatenate([[0.0], p[n : 2 * n]])",
             first=PIECES_TESTS),
    Mutation("config: capture reach checked on the paper robot", "spacerobot/study/config.py",
             "robot, target = Robot(case.model), case.target.target()", "robot, target = Robot(), case.target.target()",
             first=PIECES_TESTS),
    Mutation("py actuation: disturbance before the dead zone", "spacerobot/sim/reference.py",
             "tau = deadzone(u) + (disturbance(t) if disturbed else 0.0)",
             "tau = deadzone(u + (disturbance(t) if disturbed else 0.0))", first=PIECES_TESTS),
    Mutation("C actuation: disturbance before the dead zone", "spacerobot/sim/engine_chain.h",
             "    deadzone(c, u, tau);\n    if (c->disturbed)\n        for (int i = 0; i < NJ; ++i) tau[i] += "
             "c->dist_amp[i] * sin(2.0 * M_PI * c->dist_freq[i] * t + c->dist_phase[i]);",
             "    if (c->disturbed)\n        for (int i = 0; i < NJ; ++i) u[i] += "
             "c->dist_amp[i] * sin(2.0 * M_PI * c->dist_freq[i] * t + c->dist_phase[i]);\n    deadzone(c, u, tau);",
             first=PIECES_TESTS),
    Mutation("params: a tip body of mass or inertia only is not lumped", "spacerobot/model/params.py",
             "if self.tip_mass == 0.0 and self.tip_inertia == 0.0:", "if self.tip_mass == 0.0 or self.tip_inertia == 0.0:",
             first=PIECES_TESTS),
    Mutation("reach: inner radius not checked", "spacerobot/plan/capture.py",
             "out = np.flatnonzero((dist > r_out - margin) | (dist < r_in + margin))",
             "out = np.flatnonzero(dist > r_out - margin)", first=PIECES_TESTS),
    Mutation("reach: inner radius 0", "spacerobot/plan/capture.py",
             "max(0.0, 2 * W1.max() - W1.sum())", "max(0.0, W1.max() - W1.sum())", first=PIECES_TESTS),
    Mutation("reach: checked only up to the capture time", "spacerobot/plan/capture.py",
             "t = np.arange(round(T / h) + 1) * h\n    pd = target.desired(t, d0)[0]",
             "t = np.arange(round(target.capture_time / h) + 1) * h\n    pd = target.desired(t, d0)[0]",
             first=PIECES_TESTS),
    Mutation("urdf: nested fixed offsets not accumulated", "spacerobot/model/urdf.py",
             "stack.append((j.child, body, x + j.x))", "stack.append((j.child, body, j.x))", first=PIECES_TESTS),
    Mutation("urdf: joint on a fixed sub-link placed at the sub-link's own offset", "spacerobot/model/urdf.py",
             "revolute[body] = (j, x + j.x)", "revolute[body] = (j, j.x)", first=PIECES_TESTS),
    Mutation("compare: first case's window for all", "spacerobot/study/compare.py",
             'SCALAR_KEYS = ("status", "settle_after_s", "base_attitude_max_deviation", "model_vs_plant")',
             'SCALAR_KEYS = ("status", "base_attitude_max_deviation", "model_vs_plant")', first=SWEEP_TESTS),
    # ------------------------------------------------------------ spatial model (docs/theory.md §10)
    Mutation("spatial: parallel-axis term subtracted (CoM -> frame origin)", "spacerobot/model/spatial_params.py",
             "IO = Ic + b.mass * (c @ c * np.eye(3) - np.outer(c, c))", "IO = Ic - b.mass * (c @ c * np.eye(3) - np.outer(c, c))",
             first=SPATIAL_TESTS),
    Mutation("spatial: lumping about the frame origin, not the combined CoM", "spacerobot/model/spatial_params.py",
             "        d = ck - c\n", "        d = ck\n", first=SPATIAL_TESTS),
    Mutation("spatial urdf: a fixed-joint link's mass dropped", "spacerobot/model/spatial_urdf.py",
             "            if part is not None:\n", "            if part is not None and name == body[0][0]:\n", first=SPATIAL_TESTS),
    Mutation("spatial: SE(3) exp without the [w]x^2 term of V", "spacerobot/model/spatial_robot.py",
             "(np.eye(3) + c1 * W + c2 * W @ W) @ np.asarray(u, float)", "(np.eye(3) + c1 * W) @ np.asarray(u, float)",
             first=SPATIAL_TESTS),
    Mutation("spatial: RKMK without the dexp^-1 correction", "spacerobot/sim/rk4.py",
             "            k[:6] += 0.5 * b1 + motion_cross(omega[:6], b1) / 12.0", "            k[:6] += 0.0 * b1",
             first=SPATIAL_TESTS),
    Mutation("spatial: RKMK dexp^-1 with the sign of the 1/2 bracket flipped", "spacerobot/sim/rk4.py",
             "            k[:6] += 0.5 * b1 + motion_cross(omega[:6], b1) / 12.0",
             "            k[:6] += -0.5 * b1 + motion_cross(omega[:6], b1) / 12.0", first=SPATIAL_TESTS),
    Mutation("spatial: base velocity taken as world-frame in integrate", "spacerobot/model/spatial_robot.py",
             "out[:3] = q[:3] + quat_to_matrix(q[3:7]) @ p", "out[:3] = q[:3] + p", first=SPATIAL_TESTS),
    # ------------------------------------------- spatial reference loop and planners (theory.md (65)-(70))
    Mutation("spatial rns: G_w from rows 3-5 of G (attitude rows off by one)", "spacerobot/plan/rns.py",
             "SPATIAL_ROWS = (3, 4, 5)", "SPATIAL_ROWS = (2, 3, 4)", first=SPATIAL_LOOP_TESTS),
    Mutation("spatial rns: Pdot without its transposed term", "spacerobot/plan/rns.py",
             "    return -X - X.T\n", "    return -X\n", first=SPATIAL_LOOP_TESTS),
    Mutation("spatial rns: dG_w drops -dD_b G", "spacerobot/plan/rns.py",
             "dD[j][b, m] - dD[j][b, b] @ G", "dD[j][b, m]", first=SPATIAL_LOOP_TESTS),
    Mutation("spatial rns: Gdot_w summed over the wrong index of dG_w", "spacerobot/plan/rns.py",
             "Gw_dot = np.tensordot(qd_md, dGw, axes=1)", "Gw_dot = np.tensordot(dGw, qd_md, axes=1)",
             first=SPATIAL_LOOP_TESTS),
    Mutation("spatial loop: Lie step composes the quaternion on the left (w_b taken in the world frame)",
             "spacerobot/model/spatial_robot.py", "quat = quat_multiply(q[3:7], dq)", "quat = quat_multiply(dq, q[3:7])",
             first=SPATIAL_LOOP_TESTS),
    Mutation("spatial loop: quaternion increment conjugated (scalar-first/-last sign convention)",
             "spacerobot/model/spatial_robot.py", "dq = np.r_[half * np.asarray(w, float), np.cos(a / 2)]",
             "dq = np.r_[-half * np.asarray(w, float), np.cos(a / 2)]", first=SPATIAL_LOOP_TESTS),
    Mutation("spatial loop: the plant stepped with the stage-1 configuration only", "spacerobot/sim/rk4.py",
             "        qi = integrate(q, omega) if c else q\n", "        qi = q\n", first=SPATIAL_LOOP_TESTS),
    Mutation("spatial loop: joint noise also on the last base velocity", "spacerobot/sim/reference.py",
             "                xm[n + bv:] += noise[1][k]", "                xm[n + bv - 1:-1] += noise[1][k]",
             first=SPATIAL_LOOP_TESTS),
    Mutation("spatial laws: D* with a 3-DoF base block", "spacerobot/control/laws.py",
             "self._h, n_base=self._bv)", "self._h, n_base=3)", first=SPATIAL_LOOP_TESTS),
    Mutation("spatial capture: J* without -J_b G (task rows)", "spacerobot/plan/capture.py",
             "Js = (J[:, 6:] - J[:, :6] @ G)[:3]", "Js = J[:3, 6:]", first=SPATIAL_CAPTURE_TESTS),
    Mutation("spatial capture: task rows from the angular rows of J*", "spacerobot/plan/capture.py",
             "Js = (J[:, 6:] - J[:, :6] @ G)[:3]", "Js = (J[:, 6:] - J[:, :6] @ G)[3:]", first=SPATIAL_CAPTURE_TESTS),
    Mutation("spatial capture: attitude rows damped too (B = J* without P)", "spacerobot/plan/capture.py",
             "        Bs = Js @ P\n", "        Bs = Js\n", first=SPATIAL_CAPTURE_TESTS),
    Mutation("spatial capture: Jdot of the joint columns without da_j/dt", "spacerobot/plan/capture.py",
             "Jd[:3, 6 + j] = np.cross(ad, r_E - o[j]) + np.cross(a[j], vE - oj_dot)",
             "Jd[:3, 6 + j] = np.cross(a[j], vE - oj_dot)", first=SPATIAL_CAPTURE_TESTS),
    Mutation("spatial capture: planned base origin held at q0 (CoM not fixed)", "spacerobot/plan/capture.py",
             "q[:3] = self._rcm - self._R0 @ c_b", "q[:3] = self.q0[:3]", first=SPATIAL_CAPTURE_TESTS),
    Mutation("spatial capture: dlambda^2/dt dropped", "spacerobot/plan/capture.py",
             "lam2d = dlam2 * (e @", "lam2d = 0.0 * (e @", first=SPATIAL_CAPTURE_TESTS),
    # ------------------------------- a failing user controller ends the run the same way in both loops
    Mutation("py loop: the failing step's row is kept", "spacerobot/sim/reference.py",
             "                    error, m = exc, k\n", "                    error, m = exc, k + 1\n", first=ERROR_TESTS),
    Mutation("pyx: rows before a controller error are dropped", "spacerobot/sim/_engine.pyx",
             "law.error.rows = rows", "law.error.rows = 0", first=ERROR_TESTS),
    Mutation("user code: u of any 1-d shape accepted", "spacerobot/control/user.py",
             "if u.shape != (n_joints,):", "if u.ndim != 1:", first=ERROR_TESTS),
    Mutation("pyx: the stop flag is not polled", "spacerobot/sim/_engine.pyx",
             "if self.stop is not None and self.stop.is_set():", "if False:", first=ERROR_TESTS),
    Mutation("py loop: the stop flag is not polled", "spacerobot/sim/reference.py",
             "if stop is not None and stop.is_set():", "if False:", first=ERROR_TESTS),
    # ---------------------------------------------------------------- the spatial engine (engine_chain.h spatial hooks, engine.c Lie group)
    Mutation("C spatial: attitude rows G_w taken one row up (rows 3-5 of G)", "spacerobot/sim/engine_chain.h",
             "Gw[a][j] = G[c->att_rows[a]][j];", "Gw[a][j] = G[c->att_rows[a] - 1][j];", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: Gdot_w from the linear rows of Gdot", "spacerobot/sim/engine_chain.h",
             "Gd[r][col] = b[c->att_rows[r]];", "Gd[r][col] = b[c->att_rows[r] - 3];", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: Pdot without the transposed term", "spacerobot/sim/engine_chain.h",
             "double s = w[j];\n        for (int r = 0; r < nr; ++r) s += Gw[r][j] * (a[r] - bw[r]);",
             "double s = 0.0;\n        for (int r = 0; r < nr; ++r) s += Gw[r][j] * a[r];", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: Pdot sign", "spacerobot/sim/engine_chain.h",
             "        qdd_md[j] = -s;\n", "        qdd_md[j] = s;\n", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: Ddot (base_rows_rate) along xi instead of qd_md", "spacerobot/sim/engine_chain.h",
             "v[i] = i < NB ? 0.0 : qd_md[i - NB];", "v[i] = i < NB ? 0.0 : c->xi[i - NB];",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: Gdot without -Ddot_b G", "spacerobot/sim/engine_chain.h",
             "        coupling_partial_rhs(Dd, G, col, b);\n        base_solve(&bi, b);",
             "        coupling_partial_rhs(Dd, G, col, b);\n        for (int i = 0; i < NB; ++i) b[i] = Dd[i * NV + NB + col];\n"
             "        base_solve(&bi, b);", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: closed-form D_b solve with +h x F", "spacerobot/sim/engine_chain.h",
             "double y[3] = {b[3] - (h[1] * b[2] - h[2] * b[1]) / m,", "double y[3] = {b[3] + (h[1] * b[2] - h[2] * b[1]) / m,",
             first=SPATIAL_ENGINE_TESTS),
    # (I_O in place of I_C is an equivalent mutant for the RNS plan: G_w becomes I_O^-1 I_C G_w, the same row space,
    # so P and Pdot are unchanged; no test can catch it, so it is not listed)
    Mutation("C spatial: D_b's first moment read with the sign of -[h]x", "spacerobot/sim/engine_chain.h",
             "bi->h[0] = Dr[1 * NV + 5], bi->h[1] = -Dr[0 * NV + 5], bi->h[2] = Dr[0 * NV + 4];",
             "bi->h[0] = -Dr[1 * NV + 5], bi->h[1] = Dr[0 * NV + 5], bi->h[2] = -Dr[0 * NV + 4];",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: momentum L about the base origin (r0 x P dropped)", "spacerobot/sim/engine_chain.h",
             "    out[3] += q[1] * out[2] - q[2] * out[1];\n", "\n", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: momentum in the base frame (R dropped)", "spacerobot/sim/engine_chain.h",
             "out[3 + i] = R[i][0] * mb[3] + R[i][1] * mb[4] + R[i][2] * mb[5];", "out[3 + i] = mb[3 + i];",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: planner state starts at the base's rates slot (q0 + 6)", "spacerobot/sim/engine_chain.h",
             "memcpy(pl->z, q0 + QJ, sizeof(double) * NJ);", "memcpy(pl->z, q0 + NB, sizeof(double) * NJ);",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: Lie step dexp^-1 with -1/2 [Omega, v]", "spacerobot/sim/engine_chain.h",
             "K[st][i] += 0.5 * b1[i] + b2[i] / 12.0;", "K[st][i] += -0.5 * b1[i] + b2[i] / 12.0;",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: Lie step stages at the step's pose (no exp of Omega_i)", "spacerobot/sim/engine_chain.h",
             "lie_integrate(q, om, NJ, xs);", "memcpy(xs, q, sizeof(double) * NQ);", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: exp without V(w) (r0 += R u)", "spacerobot/sim/engine.c",
             "for (int i = 0; i < 3; ++i) p[i] = V[i][0] * u[0] + V[i][1] * u[1] + V[i][2] * u[2];",
             "for (int i = 0; i < 3; ++i) p[i] = u[i];", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: quaternion not renormalised", "spacerobot/sim/engine.c",
             "out[3 + i] = qn[i] / nrm;", "out[3 + i] = qn[i];", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: quaternion read w first (w, x, y, z)", "spacerobot/sim/engine.c",
             "const double x = qv[0], y = qv[1], z = qv[2], s = qv[3];",
             "const double s = qv[0], x = qv[1], y = qv[2], z = qv[3];", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: quaternion product order (dq quat)", "spacerobot/sim/engine.c",
             "qn[0] = aw * dq[0] + bw * qv[0] + (qv[1] * dq[2] - qv[2] * dq[1]);",
             "qn[0] = aw * dq[0] + bw * qv[0] + (dq[1] * qv[2] - dq[2] * qv[1]);", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: the law reads the joints at the velocity offset", "spacerobot/sim/engine_chain.h",
             "e[i] = q[QJ + i] - q_md[i];", "e[i] = q[VJ + i] - q_md[i];", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial: joint work from the velocity offset", "spacerobot/sim/engine_chain.h",
             "w += tau[i] * (xn[QJ + i] - x[QJ + i]);", "w += tau[i] * (xn[VJ + i] - x[VJ + i]);",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("py engine: spatial plan on all three rows of a planar-staying chain", "spacerobot/sim/engine.py",
             '"att_rows": list(planner.rows) if spatial and not capture else [3, 4, 5] if spatial else [],',
             '"att_rows": [3, 4, 5] if spatial else [],', first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial capture: task rows J*_v without -J_b G", "spacerobot/sim/engine_chain.h",
             "            Js[a][j] = v - s;\n", "            Js[a][j] = v;\n", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial capture: task rows from the angular rows of J_m", "spacerobot/sim/engine_chain.h",
             "double v = J[a * NV + 6 + j], s = 0.0;", "double v = J[(a + 3) * NV + 6 + j], s = 0.0;",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial capture: Jdot base angular columns' sign", "spacerobot/sim/engine_chain.h",
             "Jd[i][3 + k] = -(sdr + srwr);", "Jd[i][3 + k] = sdr + srwr;", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial capture: planned CoM without the base body", "spacerobot/sim/engine_chain.h",
             "    for (int b = 0; b <= NJ; ++b) {\n        const double *o = Xb + 12 * b,",
             "    for (int b = 1; b <= NJ; ++b) {\n        const double *o = Xb + 12 * b,", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial capture: sigma rate dropped from the damping's rate", "spacerobot/sim/engine_chain.h",
             "lam2d = dlam2 * (2.0 * sd) / (2.0 * sigma);", "lam2d = 0.0 * sd;", first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial capture: grasp-point spin sign in the path rate", "spacerobot/sim/engine.c",
             "vd[i] = c->cap_v[i] + wr[i] - sd * c->cap_d0[i];", "vd[i] = c->cap_v[i] - wr[i] - sd * c->cap_d0[i];",
             first=SPATIAL_ENGINE_TESTS),
    Mutation("C spatial capture: Pdot without its transpose", "spacerobot/sim/engine_chain.h",
             "Pd[i][j] = -Xm[i][j] - Xm[j][i];", "Pd[i][j] = -Xm[i][j];", first=SPATIAL_ENGINE_TESTS),
    # ------------------------------- spatial studies (outputs, metrics, the start on the plan)
    Mutation("spatial output: attitude relative to R0(0) without the conjugate", "spacerobot/model/family.py",
             "av, aw = -quat[0, :3], quat[0, 3]", "av, aw = quat[0, :3], quat[0, 3]", first=("tests/test_attitude_hook.py", *SPATIAL_STUDY_TESTS)),
    Mutation("spatial output: attitude angle without the factor 2", "spacerobot/model/family.py",
             "return 2.0 * np.arctan2(np.linalg.norm(d[:, :3], axis=1), d[:, 3])",
             "return np.arctan2(np.linalg.norm(d[:, :3], axis=1), d[:, 3])", first=("tests/test_attitude_hook.py", *SPATIAL_STUDY_TESTS)),
    Mutation("spatial output: end-effector velocity from the angular rows", "spacerobot/study/spatial_output.py",
             "vel[k] = J.reshape(6, nv)[:3] @ v[k]", "vel[k] = J.reshape(6, nv)[3:] @ v[k]", first=SPATIAL_STUDY_TESTS),
    Mutation("spatial metrics: the arm's momentum scale keeps the base velocity", "spacerobot/study/spatial_output.py",
             "w[BASE_V:] = v[k, BASE_V:]", "w[:] = v[k]", first=SPATIAL_STUDY_TESTS),
    Mutation("case: on_plan's base reaction with the wrong sign", "spacerobot/study/case.py",
             "vb = -np.linalg.solve(D[:nb, :nb], D[:nb, nb:] @ w)", "vb = np.linalg.solve(D[:nb, :nb], D[:nb, nb:] @ w)",
             first=SPATIAL_STUDY_TESTS),
    # ------------------------------------------- a sweep case's Python (tests/test_sweep_overhead.py)
    Mutation("overhead: family cached without the robot's type", "spacerobot/model/family.py",
             "key = (type(robot), n)", "key = n", first=OVERHEAD_TESTS),
    Mutation("overhead: family cached without n", "spacerobot/model/family.py",
             "key = (type(robot), n)", "key = type(robot)", first=OVERHEAD_TESTS),
    Mutation("overhead: sample times cached without h", "spacerobot/sim/reference.py",
             "key = (rows, type(h), h)", "key = (rows, type(h))", first=OVERHEAD_TESTS),
    Mutation("overhead: sample times cached without h's type", "spacerobot/sim/reference.py",
             "key = (rows, type(h), h)", "key = (rows, h)", first=OVERHEAD_TESTS),
    Mutation("overhead: sample times cached without rows", "spacerobot/sim/reference.py",
             "key = (rows, type(h), h)", "key = (type(h), h)", first=OVERHEAD_TESTS),
    Mutation("overhead: sample times left writable", "spacerobot/sim/reference.py",
             "        t.setflags(write=False)\n", "", first=OVERHEAD_TESTS),
    Mutation("overhead: names cached for 3 links whatever n", "spacerobot/model/params.py",
             "        return _names(n_links)", "        return _names(3)", first=OVERHEAD_TESTS),
    Mutation("overhead: _floats' fast path for any dtype", "spacerobot/study/metrics.py",
             "a.ndim == 1 and a.dtype == np.float64:", "a.ndim == 1:", first=OVERHEAD_TESTS),
    Mutation("overhead: strict_json keeps a top-level list of non-finite floats", "spacerobot/study/metrics.py",
             "        elif t is list and _finite_floats(v):", "        elif t is list:", first=OVERHEAD_TESTS),
    Mutation("overhead: strict_json's finite check passes a NumPy NaN", "spacerobot/study/metrics.py",
             "and all(map(math.isfinite, v))", "", first=OVERHEAD_TESTS),
    Mutation("overhead: strict_json hands back the record's own list", "spacerobot/study/metrics.py",
             "            out[k] = list(v)", "            out[k] = v", first=OVERHEAD_TESTS),
    Mutation("overhead: relative difference without the plant's zero guard", "spacerobot/model/params.py",
             "(m - p) / p if p != 0.0 else", "(m - p) / p if p != 1e300 else", first=OVERHEAD_TESTS),
    Mutation("overhead: streamed row's JSON cells unsorted", "spacerobot/sweep/results.py",
             "None if v is None else json.dumps(v, sort_keys=True))\n            continue",
             "None if v is None else json.dumps(v))\n            continue", first=OVERHEAD_TESTS),
    Mutation("overhead: streamed row's texts not taken", "spacerobot/sweep/results.py",
             "        if t is not None:\n            v = t\n", "", first=OVERHEAD_TESTS),
    Mutation("overhead: streamed row's vectors of other types kept raw", "spacerobot/sweep/results.py",
             "(t is not None or all(type(x) is float for x in v))", "True", first=OVERHEAD_TESTS),
    Mutation("overhead: streamed row's missing vector one cell short", "spacerobot/sweep/results.py",
             "            cells.extend([None] * w)", "            cells.extend([None] * (w - 1))", first=OVERHEAD_TESTS),
    Mutation("overhead: streamed row's scalar bool written raw", "spacerobot/sweep/results.py",
             "cells.append(v if type(v) is float or type(v) is str else _csv_cell(v))", "cells.append(v)",
             first=OVERHEAD_TESTS),
    Mutation("overhead: a table's sorted text in insertion order", "spacerobot/sweep/chunks.py",
             "for _, t in sorted(items)]", "for _, t in items]", first=OVERHEAD_TESTS),
    Mutation("overhead: a table's NaN written from its repr", "spacerobot/sweep/chunks.py",
             '            if "n" in text:  # nan, inf', '            if False:  # nan, inf', first=OVERHEAD_TESTS),
    Mutation("overhead: a table's None written as None", "spacerobot/sweep/chunks.py",
             'text = "null"', 'text = "None"', first=OVERHEAD_TESTS),
    Mutation("overhead: a table with an int key written from its reprs", "spacerobot/sweep/chunks.py",
             "        if type(k) is not str:\n            return None, None\n", "", first=OVERHEAD_TESTS),
    Mutation("overhead: streamed row's table cell not the sorted text", "spacerobot/sweep/results.py",
             "cells.append(t if type(t) is SortedJSON else None", "cells.append(None", first=OVERHEAD_TESTS),
]


def copy_tree(src: Path, dst: Path) -> None:
    """``src`` without the venv, git metadata, results and caches (mtimes kept, so unchanged extensions are not rebuilt)."""
    shutil.copytree(src, dst, ignore=lambda d, names: [n for n in names if n in COPY_EXCLUDE], symlinks=True)


def apply(m: Mutation, tree: Path) -> int:
    """Apply ``m`` in ``tree``; returns how often its search text occurs in the original (1 to apply)."""
    f = tree / m.path
    text = f.read_text()
    n = text.count(m.old)
    if n == 1:
        f.write_text(text.replace(m.old, m.new))
    return n


def build(tree: Path, log: Path, changed: str | None = None, force: bool = False) -> bool:
    """Rebuild the extensions in place (only those whose sources are newer than the .so, or all with ``force``).

    setup.py lists no header dependencies, so a changed header touches the
    engine's C source to have its extension rebuilt."""
    if changed is not None and changed.endswith(".h"):
        (tree / "spacerobot" / "sim" / "engine.c").touch()
    with open(log, "w") as fh:
        r = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace", *(["--force"] if force else [])],
                           cwd=tree, stdout=fh, stderr=subprocess.STDOUT)
    return r.returncode == 0


def test_files(tree: Path, first=()) -> list[str]:
    """Every test file of ``tree``: ``first``, then :data:`TEST_ORDER`, then the rest sorted.

    Files are passed one by one (pytest keeps the order of file arguments, but
    a directory argument would collect everything in alphabetical order)."""
    rest = sorted(str(p.relative_to(tree)) for p in (tree / "tests").glob("test_*.py"))
    order = [f for f in dict.fromkeys([*first, *TEST_ORDER]) if f in rest]
    return order + [f for f in rest if f not in order]


class SuiteDidNotRun(RuntimeError):
    """pytest ended without running the suite to a verdict (exit status other than 0 or 1)."""


def run_suite(tree: Path, first=()) -> tuple[bool, str]:
    """``pytest -x`` over the whole suite in ``tree``; returns (passed, first failing test id or reason)."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-rf", "-p", "no:cacheprovider", *test_files(tree, first)]
    try:
        r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        # A loaded machine can take this long on a survivor too: no verdict, not a catch.
        raise SuiteDidNotRun(f"timeout after {RUN_TIMEOUT_S} s") from None
    if r.returncode == 0:
        return True, ""
    if r.returncode != 1:
        # pytest exits 1 only when tests ran and one failed; 2-5 mean the suite did not run
        # (interrupted, internal error, usage or conftest import error, nothing collected),
        # which says nothing about the mutation and must not count as "caught".
        tail = (r.stdout + r.stderr).strip().splitlines()[-3:]
        raise SuiteDidNotRun(f"pytest exit {r.returncode}: {' | '.join(tail)}")
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", r.stdout, re.M)
    return False, failed[0] if failed else f"pytest exit {r.returncode}: {r.stdout.strip().splitlines()[-1:]}"


def main(argv=None) -> int:
    """Run the mutations; print the table; 0 when all are caught."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="substrings of mutation names to run")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    ap.add_argument("--shard", metavar="K/N", help="run only every N-th selected mutation from the K-th "
                    "(1-based), e.g. 1/2 and 2/2 in two processes")
    args = ap.parse_args(argv)
    muts = [m for m in MUTATIONS if not args.only or any(s in m.name for s in args.only)]
    if args.shard:
        k, _, n = args.shard.partition("/")
        if not (k.isdigit() and n.isdigit() and 1 <= int(k) <= int(n)):
            ap.error(f"--shard {args.shard!r}: expected K/N with 1 <= K <= N")
        muts = muts[int(k) - 1::int(n)]
    if args.list:
        for m in muts:
            print(f"{m.path:28s} {m.name}")
        return 0
    missing = [mod for mod in ("Cython", "setuptools") if importlib.util.find_spec(mod) is None]
    if missing and any(m.path.endswith((".c", ".h", ".pyx")) for m in muts):
        # Without the build tools every C mutation's rebuild fails, and no mutation would get a verdict.
        print(f"mutants: {', '.join(missing)} not installed in {sys.executable}; the C mutations cannot be "
              "rebuilt (`make mutants` installs them)", file=sys.stderr)
        return 2
    bad = 0
    with tempfile.TemporaryDirectory(prefix="spacerobot-mutants-") as tmp:
        snapshot = Path(tmp) / "snapshot"
        copy_tree(ROOT, snapshot)
        # Build the extensions once in the snapshot, so every copy (Python mutations included)
        # has them whatever the state of the source tree's in-place build.
        if not build(snapshot, Path(tmp) / "snapshot-build.log", force=True):
            print("mutants: the unmutated tree does not build; see setup.py build_ext", file=sys.stderr)
            return 1
        if not args.no_baseline:
            base = Path(tmp) / "baseline"
            copy_tree(snapshot, base)
            try:
                ok, why = run_suite(base)
            except SuiteDidNotRun as e:
                ok, why = False, str(e)
            print(f"baseline (unmutated copy): {'passes' if ok else 'FAILS: ' + why}", flush=True)
            if not ok:
                return 1
            shutil.rmtree(base)
        rows = []
        for i, m in enumerate(muts):
            tree = Path(tmp) / f"m{i:02d}"
            copy_tree(snapshot, tree)
            t0 = time.perf_counter()
            n = apply(m, tree)
            if n != 1:
                status, by = "NOT APPLIED", f"search text found {n} times"
            elif m.path.endswith((".c", ".h", ".pyx")) and not build(tree, Path(tmp) / f"m{i:02d}-build.log", m.path):
                status, by = "NO VERDICT", "the mutated tree does not build"
            else:
                try:
                    passed, by = run_suite(tree, m.first)
                    status = "SURVIVED" if passed else "caught"
                except SuiteDidNotRun as e:
                    status, by = "NO VERDICT", str(e)
            bad += status != "caught"
            rows.append((m.name, m.path, status, by, time.perf_counter() - t0))
            print(f"[{i + 1:2d}/{len(muts)}] {status:8s} {m.name}  ({by}, {rows[-1][4]:.0f} s)", flush=True)
            shutil.rmtree(tree)
    w = max(len(r[0]) for r in rows)
    print()
    print(f"| {'mutation':{w}s} | file | result | caught by |")
    print(f"|{'-' * (w + 2)}|---|---|---|")
    for name, path, status, by, _ in rows:
        print(f"| {name:{w}s} | {path} | {status} | {by} |")
    print(f"\n{len(rows) - bad}/{len(rows)} caught")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
