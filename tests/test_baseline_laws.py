"""Baseline laws, actuator, sensor and disturbance (docs/theory.md §4, §6): both loops, every branch.

The laws are checked against an independent NumPy transcription of
docs/theory.md eqs. (47)-(49) written here (D*, h* by an explicit Schur complement of the
public Robot API), and the compiled engine against the Python reference loop
on every branch of the law, the dead-zone inverse, saturation, noise and the
disturbance.
"""
import json

import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.control.actuation import DisturbanceConfig
from spacerobot.study.batch import run_batch
from spacerobot.study.config import parse
from spacerobot.control.laws import BaselineController, ComputedTorqueGains, SMCGains
from spacerobot.sim.engine import simulate_compiled
from spacerobot.study.case import build, run_case
from spacerobot.study.metrics import window_metrics
from spacerobot.control.protocols import Reference
from spacerobot.study.run import main
from spacerobot.sim.reference import simulate

Q = np.array([0.1, -0.2, -np.pi / 6, 0.8, 1.7, -2.65])


def reduced(robot, q, qd):
    """D*, h* by the Schur complement of D over the base block (theory.md eq. (40))."""
    D, h = robot.mass_matrix(q), robot.bias(q, qd)
    Db, Dbm, Dm = D[:3, :3], D[:3, 3:], D[3:, 3:]
    return Dm - Dbm.T @ np.linalg.solve(Db, Dbm), h[3:] - Dbm.T @ np.linalg.solve(Db, h[:3])


def transcription(g, robot, q, qd, ref, dhat, k):
    """theory.md eqs. (47)-(49), with the dead-zone inverse opposing s (see BaselineGains' note)."""
    Ds, hs = reduced(robot, q, qd)
    e, ed = q[3:] - ref.q_md, qd[3:] - ref.qd_md
    lam = np.array(g.lam)
    s = ed + lam * e
    if isinstance(g, ComputedTorqueGains):
        a = ref.qdd_md - np.array(g.kd) * ed - np.array(g.kp) * e
    else:
        a = ref.qdd_md - lam * ed - np.array(g.reach_gain) * np.clip(s / g.phi, -1, 1)
    u_dz = {"none": 0 * s, "switching": -dhat * np.sign(s), "smooth": -dhat * np.tanh(s / g.width)}[g.dz_inverse]
    return (Ds @ a + hs + u_dz) / k, s


GAINS = [
    ComputedTorqueGains(dz_inverse=d, kp=(9.0, 4.0, 1.0), kd=(6.0, 4.0, 2.0), lam=(3.0, 2.0, 1.0), width=0.02)
    for d in ("none", "switching", "smooth")
] + [SMCGains(dz_inverse=d, reach_gain=(0.3, 0.2, 0.1), phi=0.05, lam=(3.0, 2.0, 1.0), width=0.02)
     for d in ("none", "switching", "smooth")]


@pytest.mark.parametrize("g", GAINS, ids=[f"{type(g).__name__}-{g.dz_inverse}" for g in GAINS])
def test_python_law_matches_the_transcription_at_random_states(g):
    robot = Robot()
    k = np.array([1.0, 0.8, 1.3])
    ctrl = BaselineController(robot, g, k)
    rng = np.random.default_rng(7)
    signs = set()
    for _ in range(40):
        qd = np.r_[rng.normal(0, 0.02, 3), rng.normal(0, 0.05, 3)]
        ref = Reference(Q[3:] + rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3), rng.normal(0, 0.01, 3))
        dhat = rng.uniform(5, 50, 3)
        u, _, _, s = ctrl.law(Q, qd, ref, dhat)
        u_ref, s_ref = transcription(g, robot, Q, qd, ref, dhat, k)
        np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(s, s_ref, rtol=1e-12, atol=1e-15)
        signs.add(tuple(np.sign(s)))
        # inside and outside the SMC boundary layer both occur
    assert len(signs) >= 6


BRANCHES = {
    "ct_none": {"controller": {"type": "computed_torque", "dz_inverse": "none"}},
    "ct_switching_adapt": {"controller": {"type": "computed_torque", "adapt": True, "epsilon": 50.0, "delta_hat0": [30, 30, 10]},
                           "deadzone": {"k": [1.0, 0.8, 1.2], "d_plus": [35, 45, 15], "d_minus": [-20, -30, -25]}},
    # a narrow smooth inverse (delta_hat / w ~ 5e3 N m s) amplifies rounding ~2x per step under the
    # ZOH, so the loops drift apart at 1e-9 after ~150 steps although each step agrees; w = 0.5 does not
    "ct_smooth": {"controller": {"type": "computed_torque", "dz_inverse": "smooth", "width": 0.5}},
    "smc_switching": {"controller": {"type": "smc", "phi": 0.002, "reach_gain": 0.5}, "planner": {"mode": "exact"}},
    "smc_smooth_adapt": {"controller": {"type": "smc", "dz_inverse": "smooth", "width": 0.5, "adapt": True}},
    "nftsm_saturated": {"actuator": {"u_max": [40.0, 48.0, 18.0]}},
    "nftsm_noisy": {"sensor": {"q_noise_std": 1e-5, "qd_noise_std": 1e-4, "seed": 3}},
    "ct_disturbed": {"controller": {"type": "computed_torque"},
                     "disturbance": {"amplitude": [10.0, 0.0, 5.0], "frequency": [0.5, 0.0, 2.0], "phase": [0.0, 0.0, 1.0]}},
    "smc_model_error_noise": {"controller": {"type": "smc"}, "model": {"masses": [1500, 30, 25, 20]},
                              "sensor": {"qd_noise_std": [1e-4, 2e-4, 1e-4], "seed": 11}, "initial": {"qd": [0, 0, 0, 0.01, -0.01, 0.02]}},
}


@pytest.mark.parametrize("name", list(BRANCHES))
def test_engine_equals_reference_loop_on_every_branch(name):
    case = parse({"sim": {"T": 4.0}, **BRANCHES[name]}).cases[0]
    robot, dz, planner, ctrl = build(case)
    extra = dict(actuator=case.actuator, disturbance=case.disturbance,
                 noise=case.sensor.draw(case.sim.n_steps + 1) if case.sensor.active else None)
    args = (robot, dz, planner, ctrl, case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    a = simulate_compiled(*args, **extra)
    b = simulate(*args, **extra)
    assert a.status == b.status == "ok"
    for ch in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "parts"):
        x, y = getattr(a, ch), getattr(b, ch)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * max(1.0, np.abs(y).max()), err_msg=f"{name}: {ch}")
    # the branch named is really exercised
    if "saturated" in name:
        assert np.any(np.abs(a.u) == np.array(case.actuator.u_max))
    if "adapt" in name:
        assert np.all(a.delta_hat[-1] > a.delta_hat[0])
    if name == "ct_switching_adapt":
        assert (a.tau > 0).any() and (a.tau < 0).any() and (a.tau == 0).any()
    if "disturbed" in name:
        dist = np.array([case.disturbance(t) for t in a.t])
        np.testing.assert_allclose(a.tau - dz(a.u), dist, atol=1e-12)


def test_the_inverse_must_oppose_s():
    """A dead-zone inverse +delta_hat sgn(s) would feed the error (e = q_m - q_md): (49) opposes s (theory.md §4)."""
    case = parse({"sim": {"T": 20.0}, "controller": {"type": "computed_torque"}}).cases[0]
    robot, dz, planner, ctrl = build(case)

    class PlusSign(BaselineController):
        def law(self, q, qd, ref, delta_hat):
            u, u_eq, u_sw, s = super().law(q, qd, ref, delta_hat)
            return (u_eq - u_sw) / self.k, u_eq, -u_sw, s

    plus = PlusSign(robot, ctrl.gains, ctrl.k)
    args = (robot, dz, planner)
    good = simulate_compiled(*args, ctrl, case.initial.q, case.initial.qd, 0.01, case.sim.n_steps)
    bad = simulate_compiled(*args, plus, case.initial.q, case.initial.qd, 0.01, case.sim.n_steps)
    e_good = np.abs(good.q[-500:, 3:] - good.q_md[-500:]).max()
    e_bad = np.abs(bad.q[-500:, 3:] - bad.q_md[-500:]).max() if bad.status == "ok" else np.inf
    assert e_good < 5e-4 and e_bad > 20 * e_good


def test_saturation_bounds_u_and_costs_tracking():
    free = run_case(parse({"sim": {"T": 10.0}}).cases[0])
    sat = run_case(parse({"sim": {"T": 10.0}, "actuator": {"u_max": [40.0, 40.0, 40.0]}}).cases[0])
    assert max(free.summary["peak_abs_u"]) > 50  # the paper law peaks at ~53 N m (theory.md §9)
    assert max(sat.summary["peak_abs_u"]) == 40.0
    assert np.abs(sat.result.u).max() <= 40.0
    assert max(sat.summary["max_abs_joint_error"]) > max(free.summary["max_abs_joint_error"])


def test_the_same_seed_reproduces_and_another_seed_differs(tmp_path, capsys):
    text = "[sim]\nT = 5.0\n[output]\nfigures = false\n[sensor]\nq_noise_std = 1e-5\nqd_noise_std = 1e-4\nseed = {}\n"
    outs = []
    for i, seed in enumerate((1, 1, 2)):
        cfg = tmp_path / f"c{i}.toml"
        cfg.write_text(text.format(seed))
        assert main([str(cfg), "--out", str(tmp_path / f"o{i}"), "--quiet"]) == 0
        outs.append(tmp_path / f"o{i}")
    csv = [(o / "timeseries_default.csv").read_bytes() for o in outs]
    assert csv[0] == csv[1] and csv[0] != csv[2]
    prov = json.loads((outs[0] / "summary.json").read_text())["provenance"]
    assert prov["sensor_seeds"] == {"default": 1}
    clean = run_case(parse({"sim": {"T": 5.0}}).cases[0]).summary
    noisy = json.loads((outs[0] / "summary.json").read_text())["cases"]["default"]
    assert noisy["max_abs_joint_error"] != clean["max_abs_joint_error"]


def test_a_disturbance_changes_the_run_by_exactly_its_torque():
    d = DisturbanceConfig(amplitude=(8.0, 0.0, 0.0), frequency=(0.25, 0.0, 0.0))
    case = parse({"sim": {"T": 6.0}, "disturbance": {"amplitude": [8.0, 0, 0], "frequency": [0.25, 0, 0]}}).cases[0]
    run = run_case(case)
    base = run_case(parse({"sim": {"T": 6.0}}).cases[0])
    np.testing.assert_allclose(run.result.tau - case.deadzone(run.result.u), [d(t) for t in run.result.t], atol=1e-12)
    assert np.abs(run.result.q - base.result.q).max() > 1e-6


def test_chattering_metrics_on_known_signals():
    """theory.md §8: A sgn(sin 2 pi f t) gives 2 f sign changes and 4 A f total variation per second."""
    h, T, A, f = 0.001, 30.0, 7.0, 1.3
    t = np.arange(round(T / h) + 1) * h
    u = np.column_stack([A * np.sign(np.sin(2 * np.pi * f * t + 0.1)), np.full(t.size, 3.0)])
    e = np.column_stack([0.01 * np.ones(t.size), np.sin(t)])
    m = window_metrics(t, e, u, u, settle_after=10.0)
    assert m["u_sign_changes_per_s"][0] == pytest.approx(2 * f, rel=0.01)
    assert m["u_total_variation_N_m_per_s"][0] == pytest.approx(4 * A * f, rel=0.01)
    assert m["u_sign_changes_per_s"][1] == 0 and m["u_total_variation_N_m_per_s"][1] == 0
    assert m["iae_rad_s"][0] == pytest.approx(0.01 * 20.0, rel=1e-9)
    assert m["rms_error_rad"][0] == pytest.approx(0.01, rel=1e-9)
    assert m["control_energy_u_N2m2s"][1] == pytest.approx(9.0 * 20.0, rel=1e-9)
    assert m["max_abs_joint_error_after_settle"][1] == pytest.approx(1.0, abs=1e-6)
    assert window_metrics(t[:100], e[:100], u[:100], u[:100], settle_after=10.0) == {}


USER = '''
import numpy as np

class PD:
    def __init__(self, robot, kp, kd, d):
        self.robot, self.kp, self.kd, self.d = robot, kp, kd, np.asarray(d, float)

    def initial_state(self):
        return np.zeros(3)

    def __call__(self, t, q, qd, ref, z, h):
        Ds, hs = self.robot.reduced_dynamics(q, qd)
        e, ed = q[3:] - ref.q_md, qd[3:] - ref.qd_md
        return Ds @ (ref.qdd_md - self.kd * ed - self.kp * e) + hs - self.d * np.sign(ed + 2 * e), z + h * np.abs(e)
'''


def test_a_python_controller_from_toml_runs_in_the_compiled_loop_and_in_run_batch(tmp_path):
    (tmp_path / "mine.py").write_text(USER)
    cfg = {"sim": {"T": 3.0}, "controller": {"type": "python", "class": "mine.py:PD",
                                             "options": {"kp": 4.0, "kd": 4.0, "d": [50.0, 50.0, 20.0]}}}
    compiled = parse(cfg, base_dir=str(tmp_path)).cases[0]
    python = parse({**cfg, "sim": {"T": 3.0, "engine": "python"}}, base_dir=str(tmp_path)).cases[0]
    a, b = run_case(compiled), run_case(python)
    np.testing.assert_allclose(a.result.q, b.result.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.result.delta_hat, b.result.delta_hat, rtol=0, atol=1e-12)
    assert a.summary["controller_type"] == "python" and a.summary["status"] == "ok"
    # the same law as the built-in computed torque with a fixed switching inverse
    ct = run_case(parse({"sim": {"T": 3.0}, "controller": {"type": "computed_torque"}}).cases[0])
    np.testing.assert_allclose(a.result.q, ct.result.q, rtol=0, atol=1e-9)
    batch = run_batch([compiled, compiled], threads=2)
    assert [r.summary["max_abs_joint_error"] for r in batch] == [a.summary["max_abs_joint_error"]] * 2


@pytest.mark.parametrize("text,match", [
    ('[controller]\ntype = "smc"\nkp = 3\n', r'^controller\.kp: not a key of controller type "smc" \(its keys: reach_gain, phi,'),
    ('[controller]\ntype = "pid"\n', r'^controller\.type: must be one of nftsm, computed_torque, smc, python, got "pid"'),
    ('[controller]\ntype = "python"\nclass = "nope.py:X"\n', r"^controller\.class: no file .*nope\.py$"),
    ('[controller]\ntype = "python"\nclass = "mine.py:Missing"\n', r"^controller\.class: mine\.py has no class 'Missing'$"),
    ('[controller]\ntype = "python"\nclass = "mine.py:PD"\noptions = {kp = 1}\n',
     r"^controller\.options: PD\(\*\*options\) failed: TypeError: .*missing 2 required"),
    ('[controller]\ntype = "python"\nclass = "no_colon"\n', r"^controller\.class: must be 'file\.py:Class' or"),
    ('[controller]\ntype = "computed_torque"\ndz_inverse = "magic"\n', r'^controller\.dz_inverse: must be one of none, switching, smooth'),
    ('[actuator]\nu_max = [10, -1, 10]\n', r"^actuator\.u_max\[1\]: must be > 0, got -1\.0$"),
    ('[sensor]\nseed = 1.5\n', r"^sensor\.seed: must be a whole number"),
    ('[disturbance]\nfrequency = -1\n', r"^disturbance\.frequency\[0\]: must be >= 0"),
])
def test_bad_controller_configs_are_one_line_errors(tmp_path, capsys, text, match):
    import re

    (tmp_path / "mine.py").write_text(USER)
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    code = main([str(cfg), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert re.search(match, err[len(f"error: {cfg}: "):]), err
    assert not (tmp_path / "out").exists()


def test_a_case_that_names_its_law_does_not_inherit_the_top_level_keys():
    cfg = parse({"controller": {"adc": False, "epsilon": 2.0},
                 "cases": {"paper": {}, "ct": {"controller": {"type": "computed_torque", "kp": 9.0}}}})
    paper, ct = cfg.cases
    assert paper.controller.adc is False and paper.controller.epsilon == (2.0,) * 3
    assert ct.controller_type == "computed_torque" and ct.controller.kp == (9.0,) * 3 and ct.controller.epsilon == (0.5,) * 3


def test_sign_changes_count_only_strict_reversals():
    """theory.md eq. (59) counts k with u_k u_{k-1} < 0: a command resting at zero (a stalled joint) is no
    chattering, and a reversal through a zero sample (+, 0, -) is not a sign change either."""
    h = 0.01
    t = np.arange(2001) * h  # window [0, 20] s
    rest = np.zeros(t.size)
    # period of 8 samples: +1, +1, 0, 0, -1, -1, 0, 0 (no direct reversal) and +1, -1 alternating (all reversals)
    through_zero = np.tile([1.0, 1.0, 0.0, 0.0, -1.0, -1.0, 0.0, 0.0], t.size // 8 + 1)[: t.size]
    alternating = np.where(np.arange(t.size) % 2 == 0, 2.0, -2.0)
    u = np.column_stack([rest, through_zero, alternating])
    m = window_metrics(t, np.zeros_like(u), u, u, settle_after=0.0)
    assert m["u_sign_changes_per_s"][0] == 0.0
    assert m["u_sign_changes_per_s"][1] == 0.0
    # the held samples are k = 0 .. 1999: 1999 consecutive pairs, all reversals, over 20 s
    assert m["u_sign_changes_per_s"][2] == pytest.approx(1999 / 20.0, rel=1e-12)
    # total variation still sees the through-zero steps (|du| = 1, four per period of 8)
    assert m["u_total_variation_N_m_per_s"][0] == 0.0
    assert m["u_total_variation_N_m_per_s"][1] == pytest.approx(np.abs(np.diff(through_zero[:2000])).sum() / 20.0)
    assert m["u_total_variation_N_m_per_s"][1] == pytest.approx(0.5 * 1999 / 20.0, rel=1e-3)
    assert m["u_total_variation_N_m_per_s"][2] == pytest.approx(4.0 * 1999 / 20.0, rel=1e-12)


def test_sensor_noise_has_the_configured_standard_deviation_per_channel_and_joint():
    """SensorConfig.draw: independent N(0, std^2) for q and qd, each with its own std per joint (a zero std
    gives exactly no noise), reproducible from the seed."""
    from spacerobot.control.actuation import SensorConfig

    cfg = SensorConfig(q_noise_std=(1e-3, 0.0, 4e-3), qd_noise_std=(0.5, 2e-2, 0.0), seed=9)
    n_q, n_qd = cfg.draw(40000)
    assert n_q.shape == n_qd.shape == (40000, 3)
    for drawn, std in ((n_q, cfg.q_noise_std), (n_qd, cfg.qd_noise_std)):
        for j, s in enumerate(std):
            if s == 0.0:
                assert np.all(drawn[:, j] == 0.0)
            else:  # sample std of 40000 draws: within ~4 standard errors (0.35 % each)
                assert drawn[:, j].std() == pytest.approx(s, rel=0.015)
                assert abs(drawn[:, j].mean()) < 4 * s / np.sqrt(40000)
    # q and qd noise are not the same draw rescaled
    assert abs(np.corrcoef(n_q[:, 0], n_qd[:, 0])[0, 1]) < 0.02
    a, b = cfg.draw(100), cfg.draw(100)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_control_energy_of_u_and_tau_are_separate():
    """theory.md eq. (59): sum u_k^2 h and sum tau_k^2 h over the held samples, each from its own channel
    (the dead zone makes them differ)."""
    h = 0.01
    t = np.arange(1001) * h  # [0, 10] s, window [4, 10] s: samples 400 .. 999 held, 600 of them
    u = np.column_stack([np.full(t.size, 3.0), np.where(t < 7.0, 2.0, -1.0)])
    tau = np.column_stack([np.full(t.size, 0.5), np.zeros(t.size)])
    m = window_metrics(t, np.zeros_like(u), u, tau, settle_after=4.0)
    held = (t >= 4.0 - 1e-12) & (t < 10.0)
    assert held.sum() == 600
    np.testing.assert_allclose(m["control_energy_u_N2m2s"], [9.0 * 6.0, (u[held, 1] ** 2).sum() * h], rtol=1e-12)
    np.testing.assert_allclose(m["control_energy_tau_N2m2s"], [0.25 * 6.0, 0.0], rtol=1e-12, atol=0)
    assert m["u_sign_changes_per_s"] == [0.0, pytest.approx(1 / 6.0)]
