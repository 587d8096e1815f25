"""Bench section ``--only spatial_engine``: the spatial RNS case's compiled closed loop.

- The 7-DoF satellite arm (examples/seven_dof_satellite.urdf) under the 3-D RNS
  planner (exact rows) with NFTSM + ADC and a joint dead zone, 66 s at
  h = 0.01 (6,600 steps), full closed loop in C, against MuJoCo's own C
  rollout (``mujoco.rollout.rollout``, RK4, h = 0.01) of the same robot, plant
  only, under constant joint torques (spacerobot.testing.spatial_peers builds the
  MJCF from the URDF), interleaved in one run, the minimum of ``rep`` runs of
  each.  Target: the closed loop >= 3x faster.  The engine's plant alone
  (``_engine.spatial_plant_run``, the same Lie-group RK4 the loop steps) is
  reported beside it, so the ratio's parts are visible.
- A NumPy user controller on the same case in the compiled loop against the
  built-in law's run time plus the controller's own Python cost (the same
  calls, made 6,600 times from Python on recorded states).  Target: within 3x.

Targets are reported, never asserted (benchmarks/ only).
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
H, N_STEPS = 0.01, 6600
URDF = ROOT / "examples" / "seven_dof_satellite.urdf"
# the satellite case of tests/test_spatial_closed_loop.py: a bent pose of the S-R-S arm, xi moving the joints
# ~80 degrees in 66 s, dead bands in proportion to the joints' reduced inertias
XI = np.array([0.02, -0.015, 0.02, 0.01, -0.02, 0.015, 0.01])  # [rad/s]
THETA0 = np.array([0.3, 0.6, -0.2, 1.2, 0.4, 0.8, -0.3])  # [rad]
DEAD_ZONE = np.array([20.0, 20.0, 10.0, 10.0, 2.0, 2.0, 0.5])  # [N m]
TAU = np.linspace(0.8, -0.4, 7)  # [N m], MuJoCo's constant torques (plant only)


class SpatialPD:
    """u = -Kp e - Kd ed - d sgn(ed + 2 e) on the joints of a spatial state (q[7:], qd[6:]); NumPy only."""

    def __init__(self, kp=4.0, kd=2.0, d=1.1 * DEAD_ZONE):
        self.kp, self.kd, self.d = kp, kd, d

    def initial_state(self):
        return np.zeros(7)

    def __call__(self, t, q, qd, ref, z, h):
        e, ed = q[7:] - ref.q_md, qd[6:] - ref.qd_md
        return -self.kp * e - self.kd * ed - self.d * np.sign(ed + 2.0 * e), z


def spatial_case():
    """``(robot, deadzone, planner, controller, q0, qd0)`` of the bench's spatial RNS case."""
    from spacerobot import Robot
    from spacerobot.control.deadzone import DeadZone
    from spacerobot.control.laws import NFTSMController, NFTSMGains
    from spacerobot.model.urdf import load_urdf
    from spacerobot.plan.rns import RNSPlanner

    robot = Robot(load_urdf(URDF))
    n = robot.n_joints
    gains = NFTSMGains(alpha=(2.0,) * n, beta=(5.0,) * n, mu1=(2.0,) * n, mu2=(2.0,) * n,
                       delta_hat0=tuple(1.2 * DEAD_ZONE), adc=True)
    ctrl = NFTSMController(robot, gains, k=(1.0,) * n)
    dz = DeadZone(k=(1.0,) * n, d_plus=tuple(DEAD_ZONE), d_minus=tuple(-DEAD_ZONE))
    q0 = robot.neutral()
    q0[7:] = THETA0
    return robot, dz, RNSPlanner(robot, XI, "exact"), ctrl, q0, np.zeros(robot.nv)


def mujoco_spatial_rollout_s(robot, q0, tau, n_steps: int = N_STEPS) -> float:
    """Wall time of one MuJoCo C rollout (RK4, h = 0.01) of the URDF's robot from rest at ``q0`` [s]."""
    import mujoco
    from mujoco import rollout

    from spacerobot.testing.spatial_peers import MujocoSpatial

    m = MujocoSpatial(URDF, H)
    assert m.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and m.model.opt.timestep == H
    m.set_state(q0, np.zeros(robot.nv), tau)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty((1, mujoco.mj_stateSize(m.model, spec)))
    mujoco.mj_getState(m.model, m.data, x0[0], spec)
    ctrl = np.tile(np.asarray(tau, float), (1, n_steps, 1))
    state = np.empty((1, n_steps, x0.shape[1]))
    t0 = time.perf_counter()
    rollout.rollout(m.model, m.data, x0, ctrl, nstep=n_steps, state=state)
    return time.perf_counter() - t0


def bench_spatial_engine(rep: int, log) -> dict:
    """The figures of the module docstring; minimum of ``rep`` interleaved runs each."""
    from spacerobot.sim import _engine
    from spacerobot.sim.engine import Workspace, simulate_compiled

    robot, dz, planner, ctrl, q0, qd0 = spatial_case()
    n = robot.n_joints
    out: dict = {"load_average_at_start": os.getloadavg(), "runs_per_figure": rep, "statistic": "min",
                 "case": f"{URDF.name}, RNS xi = {XI.tolist()} rad/s, NFTSM + ADC, dead zone {DEAD_ZONE.tolist()} N m, "
                         f"h = {H}, {N_STEPS} steps"}
    ws = Workspace(N_STEPS, n, True)
    x0 = np.r_[q0, qd0]
    log("spatial RNS closed loop vs mujoco.rollout (RK4, h = 0.01, 6600 steps), interleaved ...")
    eng, roll, plant = [], [], []
    for _ in range(rep):
        res = simulate_compiled(robot, dz, planner, ctrl, q0, qd0, H, N_STEPS, workspace=ws)
        assert res.status == "ok", res.status
        eng.append(res.wall_s)
        roll.append(mujoco_spatial_rollout_s(robot, q0, TAU))
        t0 = time.perf_counter()
        _engine.spatial_plant_run(n, robot.p, x0, TAU, H, N_STEPS)
        plant.append(time.perf_counter() - t0)
    e, r_, p_ = min(eng), min(roll), min(plant)
    out["closed_loop"] = {
        "engine_closed_loop_us_per_step": e / N_STEPS * 1e6, "engine_plant_only_us_per_step": p_ / N_STEPS * 1e6,
        "mujoco_rollout_us_per_step": r_ / N_STEPS * 1e6, "ratio_vs_mujoco_rollout": r_ / e,
        "ratio_plant_only_vs_mujoco_rollout": r_ / p_, "ratio_per_pair_vs_rollout": [b / a for a, b in zip(eng, roll)],
    }
    log("user NumPy controller in the compiled loop vs the built-in law + its own Python cost ...")
    user, builtin, own = [], [], []
    pd = SpatialPD()
    ref_res = simulate_compiled(robot, dz, planner, pd, q0, qd0, H, N_STEPS)
    assert ref_res.status == "ok", ref_res.status
    from spacerobot.control.protocols import Reference

    refs = [Reference(a, b, c) for a, b, c in zip(ref_res.q_md, ref_res.qd_md, ref_res.qdd_md)]
    for _ in range(rep):
        t0 = time.perf_counter()
        simulate_compiled(robot, dz, planner, pd, q0, qd0, H, N_STEPS, workspace=ws)
        user.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        simulate_compiled(robot, dz, planner, ctrl, q0, qd0, H, N_STEPS, workspace=ws)
        builtin.append(time.perf_counter() - t0)
        z = pd.initial_state()
        t0 = time.perf_counter()
        for k in range(N_STEPS + 1):  # the controller's own cost: the same calls from Python
            pd(k * H, ref_res.q[k], ref_res.qd[k], refs[k], z, H)
        own.append(time.perf_counter() - t0)
    u_, b_, o_ = min(user), min(builtin), min(own)
    out["user_controller"] = {
        "user_law_in_engine_s": u_, "builtin_law_engine_s": b_, "controller_own_python_s": o_,
        "ratio_vs_builtin_plus_own": u_ / (b_ + o_),
    }
    out["targets"] = [
        {"target": "spatial RNS closed loop >= 3x mujoco.rollout (RK4, plant only)",
         "measured": out["closed_loop"]["ratio_vs_mujoco_rollout"], "goal": 3.0, "op": ">=",
         "met": bool(out["closed_loop"]["ratio_vs_mujoco_rollout"] >= 3.0)},
        {"target": "user Python controller <= 3x (built-in law run + the controller's own Python cost)",
         "measured": out["user_controller"]["ratio_vs_builtin_plus_own"], "goal": 3.0, "op": "<=",
         "met": bool(out["user_controller"]["ratio_vs_builtin_plus_own"] <= 3.0)},
    ]
    out["load_average_at_end"] = os.getloadavg()
    return out


def print_spatial_engine(r: dict) -> None:
    """Print the table of :func:`bench_spatial_engine`."""
    c, u = r["closed_loop"], r["user_controller"]
    print(f"load average {r['load_average_at_start']} -> {r['load_average_at_end']}; {r['case']}")
    print(f"closed loop {c['engine_closed_loop_us_per_step']:.2f} us/step, plant only "
          f"{c['engine_plant_only_us_per_step']:.2f} us/step, mujoco.rollout {c['mujoco_rollout_us_per_step']:.2f} "
          f"us/step: {c['ratio_vs_mujoco_rollout']:.2f}x (plant only {c['ratio_plant_only_vs_mujoco_rollout']:.2f}x)")
    print(f"user NumPy controller {u['user_law_in_engine_s'] * 1e3:.1f} ms, built-in law {u['builtin_law_engine_s'] * 1e3:.1f} ms "
          f"+ own Python cost {u['controller_own_python_s'] * 1e3:.1f} ms: {u['ratio_vs_builtin_plus_own']:.2f}x")
    for t in r["targets"]:
        print(f"  {t['target']}: {t['measured']:.2f} ({'met' if t['met'] else 'MISSED'})")
