"""The NFTSM + ADC law against an independent NumPy transcription of docs/theory.md §4 (eqs. (23), (30), (32), (33), (45)).

``spec_law`` below is written from those equations only: D*, h* by an explicit
Schur complement of ``Robot.mass_matrix`` / ``Robot.bias`` (no project law
helper), then s, R, u1, Gamma, sigma, u2, u and the once-per-step update of
delta_hat, eq. (33).  Both the Python ``NFTSMController`` and the compiled law
(engine_chain.h ``controller`` through ``_engine.control_law``, the code ``sr_run``
calls each step) are held to it at random general states covering every
feasible sign combination of (e, ed, s, sigma) per joint.
"""
import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.sim import _engine
from spacerobot.control.laws import NFTSMController, NFTSMGains
from spacerobot.control.deadzone import DeadZone
from spacerobot.sim.engine import case_struct, simulate_compiled
from spacerobot.plan.rns import RNSPlanner
from spacerobot.control.protocols import Reference

H = 0.01
PAPER_GAINS = {}  # the defaults, theory.md §9
OTHER_GAINS = dict(alpha=(1.5, 2.5, 3.0), beta=(4.0, 6.0, 5.5), mu1=(1.0, 3.0, 2.0), mu2=(2.5, 1.0, 1.5),
                   gamma1=1.8, gamma2=1.3, r1=1.4, r2=0.7, epsilon=0.7)
K_OTHER = (0.8, 1.25, 2.0)


def spec_law(robot, gains, k, q, qd, q_md, qd_md, qdd_md, delta_hat, h):
    """theory.md §4, transcribed: returns (u, u1, u2, s, sigma, delta_hat_next)."""
    D, hv = robot.mass_matrix(q), robot.bias(q, qd)
    D_b, D_bm, D_m = D[:3, :3], D[:3, 3:], D[3:, 3:]
    D_star = D_m - D_bm.T @ np.linalg.solve(D_b, D_bm)
    h_star = hv[3:] - D_bm.T @ np.linalg.solve(D_b, hv[:3])
    alpha, beta, mu1, mu2 = (np.asarray(v, float) for v in (gains.alpha, gains.beta, gains.mu1, gains.mu2))
    g1, g2 = gains.gamma1, gains.gamma2

    def sig(x, a):
        return np.abs(x) ** a * np.sign(x)

    e, ed = q[3:] - q_md, qd[3:] - qd_md
    s = e + sig(e, g1) / alpha + sig(ed, g2) / beta
    R = (mu1 * np.abs(s) ** gains.r1 + mu2 * np.abs(s) ** gains.r2) * (2 + 2 * np.maximum(np.abs(e), np.abs(ed))) * np.sign(s)
    u1 = h_star + D_star @ (qdd_md - beta / g2 * sig(ed, 2 - g2) * (1 + g1 / alpha * np.abs(e) ** (g1 - 1)) - R)
    Gamma = g2 / beta * np.abs(ed) ** (g2 - 1)
    sigma = np.linalg.solve(D_star, Gamma * s)
    if gains.adc:
        phi = gains.boundary_layer
        u2 = -(np.clip(sigma / phi, -1, 1) if phi > 0 else np.sign(sigma)) * delta_hat
        delta_hat_next = delta_hat + h * np.asarray(gains.epsilon) * np.abs(sigma)
    else:
        u2, delta_hat_next = np.zeros(3), delta_hat
    return (u1 + u2) / np.asarray(k, float), u1, u2, s, sigma, delta_hat_next


def random_general_states(n, seed):
    """(q, qd, q_md, qd_md, qdd_md, delta_hat) with e, ed != 0 of both signs over three decades."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 4)]
        qd = rng.uniform(-0.5, 0.5, 6)
        e = rng.choice([-1, 1], 3) * 10 ** rng.uniform(-3, 0, 3)
        ed = rng.choice([-1, 1], 3) * 10 ** rng.uniform(-3, 0, 3)
        yield q, qd, q[3:] - e, qd[3:] - ed, rng.uniform(-0.1, 0.1, 3), rng.uniform(1, 60, 3)


STATES = list(random_general_states(80, seed=7))


def controllers(robot, adc, phi, gains, k):
    """The Python controller and the compiled law's case struct for the same gains."""
    g = NFTSMGains(adc=adc, boundary_layer=phi, **gains)
    ctrl = NFTSMController(robot, g, k=k)
    planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]))
    return g, ctrl, case_struct(robot, DeadZone(k=k), planner, ctrl, H, 1, 1e3)


def close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("adc", [True, False], ids=["adc_on", "adc_off"])
@pytest.mark.parametrize("layer", [False, True], ids=["sgn", "layer"])
@pytest.mark.parametrize("gains,k", [(PAPER_GAINS, (1.0, 1.0, 1.0)), (OTHER_GAINS, K_OTHER)], ids=["paper", "other_k"])
def test_law_matches_spec_transcription(adc, layer, gains, k):
    robot = Robot()
    # phi: the median |sigma| of the states, so that sat(sigma/phi) is taken on both of its pieces
    probe = NFTSMGains(adc=adc, **gains)
    sig_all = np.array([spec_law(robot, probe, k, *st, H)[4] for st in STATES])
    phi = float(np.median(np.abs(sig_all))) if layer else 0.0
    g, ctrl, case = controllers(robot, adc, phi, gains, k)
    signs = set()
    for st in STATES:
        q, qd, q_md, qd_md, qdd_md, dhat = st
        u, u1, u2, s, sigma, dhat_next = spec_law(robot, g, k, *st, H)
        ref = Reference(q_md, qd_md, qdd_md)
        py = ctrl.law(q, qd, ref, dhat)
        for got, want in zip(py, (u, u1, u2, s, sigma)):
            close(got, want)
        py_u, py_next = ctrl(0.0, q, qd, ref, dhat, H)
        close(py_u, u)
        close(py_next, dhat_next)
        c_u, c_next = _engine.control_law(case, q, qd, q_md, qd_md, qdd_md, dhat)
        close(c_u, u)
        close(c_next, dhat_next)
        e, ed = q[3:] - q_md, qd[3:] - qd_md
        signs |= set(zip(np.sign(e), np.sign(ed), np.sign(s), np.sign(sigma)))
    # every feasible sign combination per joint: s has the sign of e when sgn e = sgn ed
    feasible = {(a, b, c, d) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1) for d in (-1, 1) if a != b or c == a}
    assert feasible <= signs
    if layer:
        assert (np.abs(sig_all) < phi).any() and (np.abs(sig_all) > phi).any()
    if adc:
        assert np.abs(sig_all).min() > 0  # every state adapts delta_hat


def test_zero_rate_error_on_one_joint():
    """ed_j = 0: Gamma_j = 0 (g2 - 1 > 0), so joint j's s_j drops out of sigma = D*^-1 Gamma s (eq. (45))."""
    robot = Robot()
    q, qd, q_md, qd_md, qdd_md, dhat = STATES[0]
    qd_md = qd_md.copy()
    qd_md[1] = qd[4]  # ed_2 = 0
    g, ctrl, case = controllers(robot, True, 0.0, PAPER_GAINS, (1.0, 1.0, 1.0))
    u, u1, u2, s, sigma, dhat_next = spec_law(robot, g, (1, 1, 1), q, qd, q_md, qd_md, qdd_md, dhat, H)
    assert s[1] != 0 and np.all(np.isfinite(sigma))
    D_star = robot.reduced_dynamics(q, qd)[0]
    Gamma = g.gamma2 / np.asarray(g.beta) * np.abs(qd[3:] - qd_md) ** (g.gamma2 - 1)
    assert Gamma[1] == 0
    s_without = s.copy()
    s_without[1] = 12.3  # any value: it is multiplied by Gamma_2 = 0
    close(sigma, np.linalg.solve(D_star, Gamma * s_without))
    close(ctrl.law(q, qd, Reference(q_md, qd_md, qdd_md), dhat)[4], sigma)
    c_u, c_next = _engine.control_law(case, q, qd, q_md, qd_md, qdd_md, dhat)
    close(c_u, u)
    close(c_next, dhat_next)


def test_compiled_first_step_is_the_law():
    """The engine's own step 0 (n_steps = 1): u[0] and delta_hat[1] are the law of theory.md §4 at the initial state."""
    robot = Robot()
    g = NFTSMGains(**OTHER_GAINS)
    ctrl = NFTSMController(robot, g, k=K_OTHER)
    planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]), "exact")
    q0 = np.array([0.1, -0.2, -np.pi / 6, 0.8, 1.7, -2.65])
    qd0 = np.array([0.01, 0.02, -0.01, 0.3, -0.2, 0.25])
    res = simulate_compiled(robot, DeadZone(k=K_OTHER), planner, ctrl, q0, qd0, H, 1)
    ref = planner.reference(0.0, q0[3:])
    u, *_, dhat_next = spec_law(robot, g, K_OTHER, q0, qd0, ref.q_md, ref.qd_md, ref.qdd_md, ctrl.initial_state(), H)
    close(res.u[0], u)
    close(res.delta_hat[1], dhat_next)


# ------------------------------------------------------------------ adaptation
# A dead zone wider than delta_hat(0) = (50, 50, 20) of theory.md §9: d = (60, 60, 25).
# With the paper's epsilon (0.5; |sigma| ~ 1e-2 while stalled) delta_hat barely
# moves and the joints stall in the band; epsilon = 1e3 lets delta_hat grow
# towards d and the tracking recovers.
WIDE = DeadZone(d_plus=(60.0, 60.0, 25.0), d_minus=(-60.0, -60.0, -25.0))
EPS_SLOW, EPS_FAST = 0.5, 1e3
T_ADAPT = 20.0


@pytest.fixture(scope="module")
def adaptation_runs():
    robot = Robot()
    q0 = np.array([0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65])
    out = {}
    for eps in (EPS_SLOW, EPS_FAST):
        ctrl = NFTSMController(robot, NFTSMGains(epsilon=eps))
        planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]))
        out[eps] = (simulate_compiled(robot, WIDE, planner, ctrl, q0, np.zeros(6), H, round(T_ADAPT / H)), ctrl, planner)
    return robot, out


def test_epsilon_changes_the_tracking(adaptation_runs):
    _, runs = adaptation_runs
    slow, fast = runs[EPS_SLOW][0], runs[EPS_FAST][0]
    assert slow.status == fast.status == "ok"
    assert np.all(np.asarray(WIDE.d_plus) > slow.delta_hat[0])  # the band is wider than delta_hat(0)
    assert np.all(slow.delta_hat[-1] - slow.delta_hat[0] < 1.0)  # slow: stays inside the band
    assert np.all(fast.delta_hat[-1] - fast.delta_hat[0] > 5.0)  # fast: grows towards d
    late = slow.t >= 15.0
    e_slow = np.abs(slow.q[late, 3:] - slow.q_md[late]).max(axis=0)
    e_fast = np.abs(fast.q[late, 3:] - fast.q_md[late]).max(axis=0)
    assert np.all(e_slow > 0.05)  # stalled
    assert np.all(e_fast < 0.1 * e_slow)


@pytest.mark.parametrize("eps", [EPS_SLOW, EPS_FAST])
def test_delta_hat_follows_the_discrete_law(adaptation_runs, eps):
    """delta_hat_{k+1} = delta_hat_k + h eps |sigma_k| (eq. (33), theory.md §1.4): sigma_k recomputed by spec_law
    from the recorded state and reference, accumulated from delta_hat(0), equals the recorded estimate."""
    robot, runs = adaptation_runs
    res, ctrl, _ = runs[eps]
    sigma = np.array([
        spec_law(robot, ctrl.gains, ctrl.k, res.q[k], res.qd[k], res.q_md[k], res.qd_md[k],
                 res.qdd_md[k], res.delta_hat[k], H)[4]
        for k in range(res.steps)
    ])
    accumulated = res.delta_hat[0] + np.cumsum(H * eps * np.abs(sigma), axis=0)
    np.testing.assert_allclose(res.delta_hat[1:], accumulated, rtol=1e-10)
    assert np.all(accumulated[-1] - res.delta_hat[0] > 1e-4 * eps)  # the increments are not negligible
