"""Closed loops of n != 3 links: engine against the reference loop, RNS attitude drift, momentum.

The cases are the shipped examples (``examples/{two,four,five}_link.toml``)
and a 6-link chain written here, so the tests run what users run.
"""
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spacerobot.study.config import parse
from spacerobot.sim.engine import simulate_compiled
from spacerobot.study.case import build, run_case
from spacerobot.sim.rk4 import integrate_fixed
from spacerobot.sim.reference import simulate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
CHANNELS = ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "joint_work",
            "parts")  # parts: the law's u_eq, u_sw, s, sigma

SIX = {  # a 6-link arm on the paper's base, lighter links outwards, a tip body
    "robot": {"lengths": [0.5, 0.5, 0.5, 0.45, 0.4, 0.35, 0.3], "masses": [1430.0, 30, 26, 22, 18, 14, 10],
              "inertias": [7090.0, 0.63, 0.54, 0.37, 0.24, 0.14, 0.075], "tip_mass": 3.0, "tip_inertia": 0.01},
    "deadzone": {"d_plus": [40.0, 35.0, 30.0, 20.0, 15.0, 10.0]},
    "planner": {"mode": "paper", "xi": [0.01, 0.01, 0.015, 0.015, 0.02, 0.02]},  # the row named (exact is the default here)
    "controller": {"beta": 5.0, "delta_hat0": [42.0, 37.0, 31.5, 21.0, 16.0, 10.5]},
    "initial": {"q": [0.0, 0.0, 0.2, 0.4, 0.5, 0.4, 0.3, 0.3, 0.2]},
}


def example_case(stem: str, case: str, **sections):
    """One case of ``examples/<stem>.toml``, with top-level sections updated (e.g. a shorter ``sim.T``)."""
    path = EXAMPLES / f"{stem}.toml"
    data = tomllib.loads(path.read_text())
    for sec, values in sections.items():
        data.setdefault(sec, {}).update(values)
    cfg = parse(data, str(path), str(path.parent))
    return next(c for c in cfg.cases if c.name == case)


def both_loops(case):
    args = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    return simulate(*args), simulate_compiled(*args)


@pytest.mark.parametrize("n, mode, case", [
    (2, "paper", lambda: example_case("two_link", "adc_on", sim={"T": 10.0})),
    (2, "paper", lambda: example_case("two_link", "adc_off", sim={"T": 10.0})),
    (4, "exact", lambda: example_case("four_link", "exact_adc_on", sim={"T": 10.0})),
    (6, "paper", lambda: parse({**SIX, "sim": {"T": 0.2}}).cases[0]),
    (6, "exact", lambda: parse({**SIX, "planner": {**SIX["planner"], "mode": "exact"}, "sim": {"T": 0.2}}).cases[0]),
    (6, "paper", lambda: parse({**SIX, "controller": {**SIX["controller"], "adc": False}, "sim": {"T": 0.2}}).cases[0]),
])
def test_engine_matches_python_reference_on_every_channel(n, mode, case):
    """The C loop of chain length n reproduces the reference loop to 1e-9 (relative to each channel's scale, when above 1).

    n = 2 and 4 over 10 s (1000 steps).  The 6-link loop amplifies rounding:
    the switching law chatters hard on its light outer links (joint rates
    up to 0.4 rad/s against a 0.02 rad/s plan) and the two loops' 1e-16
    differences grow about 10x every 20 steps (measured: u differs by 1e-12
    at step 2, 8e-11 at step 20, 1e-9 at step 40, O(10) N m by step 300), as
    they would between any two correct implementations.  So n = 6 is compared
    over the first 20 steps, where the difference is 1e-10 (paper row) to
    4e-9 N m on |u| ~ 50 N m (exact row); the switching is in both signs on
    every joint from the first step.
    """
    case = case()
    assert case.robot.n_links == n and case.planner.mode == mode
    ref, fast = both_loops(case)
    assert ref.status == fast.status == "ok"
    assert ref.steps == fast.steps == case.sim.n_steps
    for f in CHANNELS:
        a, b = getattr(ref, f), getattr(fast, f)
        assert a.shape == b.shape, f
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(a).max()), f  # 1e-9 of the channel's scale
    assert ref.q.shape[1] == fast.u.shape[1] + 3 == n + 3
    assert np.abs(ref.q_md[-1] - ref.q_md[0]).max() > 1e-3  # the plan moves (ADC off: the joints stall in the dead zone)
    assert np.abs(fast.u).max() > 1.0  # and the law drives them
    if case.controller.adc:  # the switching term takes both signs on every joint
        assert ((fast.u[:-1] > 0).any(axis=0) & (fast.u[:-1] < 0).any(axis=0)).all()


# ----------------------------------------------------------- RNS attitude drift, n = 4
def momentum_constrained_plan(case, h=0.05):
    """The plan alone, kinematically: joints at qd_md, base at -D_b^-1 D_bm qd_md (zero momentum, theory.md eq. (43))."""
    robot, _, planner, _ = build(case)

    def f(t, q):
        D = robot.mass_matrix(q)
        qd_m = planner.rate(q[3:])
        return np.r_[-np.linalg.solve(D[:3, :3], D[:3, 3:] @ qd_m), qd_m]

    return integrate_fixed(f, np.array(case.initial.q), h, round(case.sim.T / h))


def test_rns_plan_attitude_drift_n4_both_modes():
    """The four_link.urdf arm over its 60 s plan.

    Measured (h = 0.05 s; the same at 0.01 s): exact mode 0.0 rad (the attitude
    rate G3 B xi is rounding noise, ~1e-20 rad/s, below one ulp of th0 per
    step); paper mode 1.0e-4 rad, the cost of dropping the base-translation
    coupling in row 3 of D_bm (theory.md eq. (9a)).  The exact bound, 1e-12
    rad, allows 10^4 ulps of th0 of accumulated rounding and still sits eight
    orders below the paper-mode drift.
    """
    drift = {}
    for mode in ("paper", "exact"):
        qs = momentum_constrained_plan(example_case("four_link", "adc_on", planner={"mode": mode}))
        drift[mode] = np.abs(qs[:, 2] - qs[0, 2]).max()
        assert np.abs(qs[:, :2] - qs[0, :2]).max() > 1e-3  # the base does translate (momentum conservation)
        assert np.abs(qs[-1, 3:] - qs[0, 3:]).min() > 0.1  # every joint travels
    assert drift["exact"] <= 1e-12
    assert 1e-5 < drift["paper"] < 1e-3  # small (the paper's band is 0.01 rad) but real


def test_closed_loop_attitude_n4_both_modes():
    """The same arm under NFTSM + ADC with the dead zone (examples/four_link.toml).

    Measured: exact mode 3.5e-7 rad, all of it from the start-up tracking
    transient (|e| up to 1.7e-3 rad times coupling ratios J_i/J0 ~ 1e-4);
    paper mode 1.0e-4 rad, the plan's own drift.  The exact bound, 3e-6 rad,
    leaves ~10x for a larger transient and is still 30x below paper mode.
    """
    dev = {c: run_case(example_case("four_link", c)).summary["base_attitude_max_deviation"]
           for c in ("adc_on", "exact_adc_on")}
    assert dev["exact_adc_on"] <= 3e-6
    assert 3e-5 < dev["adc_on"] < 1e-3
    assert dev["adc_on"] > 30 * dev["exact_adc_on"]


# ------------------------------------------------------- momentum conservation, n = 5
def test_momentum_conserved_in_closed_loop_n5():
    """examples/five_link.toml (adc_on, 60 s) started with the base drifting and spinning and the joints moving.

    Joint torques are internal, so p_x, p_y and L keep their (non-zero)
    initial values while the controller does work on the arm.  Measured:
    momenta (30.2, -14.5, 34.1) kg m/s, kg m^2/s drift by at most 1.7e-7,
    5e-9 relative (RK4 truncation); bound 1e-6 relative, 200x above that and
    far below any real leak (a lost internal torque of 1 mN m would move L
    by 0.06 in 60 s).
    """
    qd0 = (0.02, -0.01, 0.005, 0.01, -0.02, 0.015, 0.0, -0.01)
    case = example_case("five_link", "adc_on", initial={"qd": list(qd0)})
    res = simulate_compiled(*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    assert res.status == "ok" and res.steps == 6000
    m0 = res.momentum[0]
    assert np.abs(m0).min() > 1.0  # far from the trivial zero-momentum case
    drift = np.abs(res.momentum - m0).max(axis=0)
    assert (drift <= 1e-6 * np.abs(m0)).all(), drift
    assert np.ptp(res.energy) > 1e-3  # the torques do work: energy is not conserved, momentum is
    assert np.abs(res.q[-1, :2] - res.q[0, :2]).min() > 0.1  # the base did drift


def test_closed_loop_energy_balance_n5():
    """T(t) - T(0) equals the work of the joint torques, integral of tau . dq_m (summary residual)."""
    run = run_case(example_case("five_link", "adc_on", sim={"T": 20.0}))
    assert run.summary["energy_balance_max_residual_J"] <= 1e-6
    assert np.abs(run.result.joint_work).max() > 1e3 * run.summary["energy_balance_max_residual_J"]
