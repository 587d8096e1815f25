"""``python -m benchmarks [--quick] [--out benchmarks/results.json]``: throughput against peers.

Everything is measured in this one process run (peak RSS in child processes);
each figure is the median of repeated runs.  Prints a table and writes JSON.
Targets (the project's speed goals) are reported as met or missed with the measured ratio; they
are never asserted in tests.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
H, N_STEPS = 0.01, 6600
Q0 = np.array([0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65])
QD0 = np.array([0.0, 0.0, 0.01, 0.02, -0.03, 0.04])
TAU = np.array([0.5, -0.3, 0.2])


def median_time(fn, repeat: int) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs [s]."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def per_call(fn, calls: int, repeat: int) -> float:
    """Median time per call of ``fn()`` [s], ``calls`` calls per sample."""
    def loop():
        for _ in range(calls):
            fn()

    return median_time(loop, repeat) / calls


def rk4_python(f, x0, h, n):
    """Classical RK4 (the tableau of spacerobot.sim.rk4) written out lean.

    Deliberately not ``integrate.rk4_step``: its generic tableau loop costs
    more per step, which would slow the peers and flatter our ratios.
    """
    x = x0.copy()
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def chain_params(n: int):
    """The chain of the per-n table: a Table-1-like base, n equal links and a 5 kg tip body."""
    from spacerobot import RobotParams

    return RobotParams(
        lengths=(0.5,) + (0.6,) * n,
        masses=(1430.0,) + (30.0,) * n,
        inertias=(7090.0,) + (0.6,) * n,
        tip_mass=5.0,
        tip_inertia=0.02,
    )


def chain_case(n: int):
    """A closed-loop case on :func:`chain_params`: the paper's law and 66 s at h = 0.01, dead bands 20 N m."""
    from spacerobot.study.config import parse

    p = chain_params(n)
    return parse({
        "robot": {"lengths": list(p.lengths), "masses": list(p.masses), "inertias": list(p.inertias),
                  "tip_mass": p.tip_mass, "tip_inertia": p.tip_inertia},
        "deadzone": {"d_plus": 20.0},
        "planner": {"xi": 0.02},
        "controller": {"beta": 5.0, "delta_hat0": 21.0},
        "initial": {"q": [0.0, 0.0, -np.pi / 6, *np.linspace(0.8, -0.6, n)]},
    }).cases[0]


def closed_loop_s(case, rep: int) -> float:
    """Median wall time of the compiled closed loop of ``case`` [s], buffers allocated once."""
    from spacerobot.sim.engine import Workspace, simulate_compiled
    from spacerobot.study.case import build

    args = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    ws = Workspace(case.sim.n_steps, case.robot.n_links)
    return statistics.median([simulate_compiled(*args, workspace=ws).wall_s for _ in range(rep)])


def mujoco_plant_loop_s(params, rep: int):
    """Median wall time of 6600 MuJoCo ``mj_step`` (RK4) driven from Python for the 3-link robot, and the final state."""
    import mujoco

    from spacerobot.testing.peers import mujoco_model

    mm, md = mujoco_model(params, H)

    def mj_loop():
        mujoco.mj_resetData(mm, md)
        md.qpos[:], md.qvel[:], md.ctrl[:] = Q0, QD0, TAU
        for _ in range(N_STEPS):
            mujoco.mj_step(mm, md)

    mj_loop()
    final = np.r_[md.qpos, md.qvel].copy()
    return median_time(mj_loop, rep), final


def closed_loop_min_s(case, rep: int) -> float:
    """Minimum wall time of the compiled closed loop of ``case`` over ``rep`` runs [s], buffers allocated once."""
    from spacerobot.sim.engine import Workspace, simulate_compiled
    from spacerobot.study.case import build

    args = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    ws = Workspace(case.sim.n_steps, case.robot.n_links)
    return min(simulate_compiled(*args, workspace=ws).wall_s for _ in range(rep))


def mujoco_rollout_s(params, q0, qd0, tau, rep: int, n_steps: int = N_STEPS):
    """Minimum wall time of MuJoCo's own C rollout (``mujoco.rollout.rollout``, RK4, h = 0.01) [s], and the final state.

    One trajectory of ``n_steps`` under the constant joint torques ``tau``,
    the state of every step written to a preallocated array (as the engine
    records every step); one thread, so it is one core against one core.
    """
    import mujoco
    from mujoco import rollout

    from spacerobot.testing.peers import mujoco_model

    mm, md = mujoco_model(params, H)
    md.qpos[:], md.qvel[:], md.ctrl[:] = q0, qd0, tau
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty((1, mujoco.mj_stateSize(mm, spec)))
    mujoco.mj_getState(mm, md, x0[0], spec)
    ctrl = np.tile(np.asarray(tau, float), (1, n_steps, 1))
    state = np.empty((1, n_steps, x0.shape[1]))
    times = []
    for _ in range(rep):
        t0 = time.perf_counter()
        rollout.rollout(mm, md, x0, ctrl, nstep=n_steps, state=state)
        times.append(time.perf_counter() - t0)
    nq = mm.nq
    return min(times), state[0, -1, 1:1 + 2 * nq].copy()  # FULLPHYSICS: [time, qpos, qvel, ...]


def bench_engine(rep: int, quick: bool, log) -> dict:
    """``--only engine``: the paper case's closed loop against MuJoCo's own C rollout.

    Minimum of ``rep`` runs of each, interleaved so a change of load on the
    shared machine hits both; then the same for the chains n = 1..N_MAX of
    :func:`chain_case`, with MuJoCo's ``mj_step`` loop from Python beside.
    Ratios > 1: the engine's closed loop is faster than MuJoCo's plant alone.
    """
    from spacerobot import Robot
    from spacerobot.model import _kernels
    from spacerobot.study.config import load

    out: dict = {"load_average_at_start": os.getloadavg(), "runs_per_figure": rep, "statistic": "min"}
    paper = next(c for c in load(ROOT / "examples" / "paper.toml").cases if c.name == "adc_on")
    params = Robot().params
    log("paper case adc_on closed loop vs mujoco.rollout (RK4, h = 0.01, 6600 steps), interleaved ...")
    eng, roll, py = [], [], []
    for _ in range(rep):
        eng.append(closed_loop_min_s(paper, 1))
        roll.append(mujoco_rollout_s(params, Q0, QD0, TAU, 1)[0])
        py.append(mujoco_plant_loop_s(params, 1)[0])
    e, r_, p_ = min(eng), min(roll), min(py)
    out["paper"] = {
        "engine_closed_loop_s": e, "mujoco_rollout_s": r_, "mujoco_python_mj_step_s": p_,
        "engine_us_per_step": e / N_STEPS * 1e6, "mujoco_rollout_us_per_step": r_ / N_STEPS * 1e6,
        "mujoco_python_us_per_step": p_ / N_STEPS * 1e6,
        "ratio_vs_mujoco_rollout": r_ / e, "ratio_vs_mujoco_python": p_ / e,
        "ratio_per_pair_vs_rollout": [b / a for a, b in zip(eng, roll)],
    }
    rows = {}
    for n in _kernels.SHIPPED_N_LINKS:
        log(f"  n = {n} ...")
        case = chain_case(n)
        q0 = np.r_[0.0, 0.0, -np.pi / 6, np.linspace(0.8, -0.6, n)]
        qd0 = np.r_[0.0, 0.0, 0.01, np.linspace(0.02, -0.03, n)]
        tau = np.linspace(0.5, -0.3, n)
        eng, roll = [], []
        for _ in range(max(2, rep // 2) if quick else rep):
            eng.append(closed_loop_min_s(case, 1))
            roll.append(mujoco_rollout_s(chain_params(n), q0, qd0, tau, 1)[0])
        e, r_ = min(eng), min(roll)
        row = {"engine_closed_loop_us_per_step": e / case.sim.n_steps * 1e6,
               "mujoco_rollout_us_per_step": r_ / N_STEPS * 1e6}
        import mujoco

        from spacerobot.testing.peers import mujoco_model

        mm, md = mujoco_model(chain_params(n), H)

        def mj_loop():
            mujoco.mj_resetData(mm, md)
            md.qpos[:], md.qvel[:], md.ctrl[:] = q0, qd0, tau
            for _ in range(N_STEPS):
                mujoco.mj_step(mm, md)

        row["mujoco_python_us_per_step"] = min(median_time(mj_loop, 1) for _ in range(2 if quick else 3)) / N_STEPS * 1e6
        row["ratio_vs_mujoco_rollout"] = row["mujoco_rollout_us_per_step"] / row["engine_closed_loop_us_per_step"]
        rows[n] = row
    out["chains"] = {"closed_loop": "chain_case(n) (see --only chains); MuJoCo: chain_params(n) under constant torques",
                     "rows": rows}
    out["target"] = {"target": "paper case closed loop >= 10x mujoco.rollout (RK4, plant only)",
                     "measured": out["paper"]["ratio_vs_mujoco_rollout"], "goal": 10.0, "op": ">=",
                     "met": bool(out["paper"]["ratio_vs_mujoco_rollout"] >= 10.0)}
    out["load_average_at_end"] = os.getloadavg()
    return out


def print_engine(r: dict) -> None:
    """Print the table of :func:`bench_engine`."""
    p = r["paper"]
    print(f"load average {r['load_average_at_start']} -> {r['load_average_at_end']}; minimum of {r['runs_per_figure']} runs")
    print(f"paper case adc_on closed loop {p['engine_us_per_step']:.3f} us/step; mujoco.rollout RK4 plant "
          f"{p['mujoco_rollout_us_per_step']:.3f} us/step; MuJoCo mj_step from Python {p['mujoco_python_us_per_step']:.3f} us/step")
    print(f"  ratio vs rollout {p['ratio_vs_mujoco_rollout']:.2f}x (per pair "
          + ", ".join(f"{v:.1f}" for v in p["ratio_per_pair_vs_rollout"]) + f"); vs Python loop {p['ratio_vs_mujoco_python']:.2f}x")
    print("   n  engine closed loop us/step  mujoco.rollout us/step  mj_step from Python us/step  ratio vs rollout")
    for n, v in r["chains"]["rows"].items():
        print(f"  {n:2d}  {v['engine_closed_loop_us_per_step']:26.3f}  {v['mujoco_rollout_us_per_step']:22.3f}"
              f"  {v['mujoco_python_us_per_step']:27.3f}  {v['ratio_vs_mujoco_rollout']:15.2f}x")
    t = r["target"]
    print(f"  [{'met' if t['met'] else 'MISSED'}] {t['target']}: measured {t['measured']:.3g}")


def bench_chains(rep: int, quick: bool, log) -> dict:
    """``--only chains``: the per-n table and the paper case's closed loop against MuJoCo's plant loop, in one run."""
    from spacerobot import Robot
    from spacerobot.study.config import parse

    out = {"load_average_at_start": os.getloadavg()}
    log("paper case closed loop and MuJoCo plant loop, interleaved ...")
    paper = parse({}).cases[0]
    engine, mj = [], []
    for _ in range(rep):  # alternating, so a change of load on the shared machine hits both
        engine.append(closed_loop_s(paper, 1))
        try:
            mj.append(mujoco_plant_loop_s(Robot().params, 1)[0])
        except ImportError:
            pass
    out["paper_closed_loop_engine_s"] = statistics.median(engine)
    if mj:
        out["mujoco_rk4_plant_6600_s"] = statistics.median(mj)
        out["ratio_engine_closed_loop_vs_mujoco_rk4_plant_only"] = out["mujoco_rk4_plant_6600_s"] / out["paper_closed_loop_engine_s"]
        out["ratio_per_pair"] = [m / e for m, e in zip(mj, engine)]
    else:
        log("mujoco not installed: no ratio (pip install '.[bench]')")
    out["chains"] = chain_table(rep, quick, log)
    out["load_average_at_end"] = os.getloadavg()
    return out


def growth_exponent(ns, values) -> float:
    """Least-squares slope of log(value) against log(n): ``value ~ n^k``."""
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


def chain_table(rep: int, quick: bool, log) -> dict:
    """Per chain size n: op counts, D+h in a C loop, Pinocchio and MuJoCo from Python, for the same chain."""
    from spacerobot import Robot
    from spacerobot.model import _kernels

    rows = {}
    n_c = 100_000 if quick else 1_000_000
    for n in _kernels.SHIPPED_N_LINKS:
        log(f"  n = {n} ...")
        robot = Robot(chain_params(n))
        ks, p = robot.kernels, robot.p
        q0 = np.r_[0.0, 0.0, -np.pi / 6, np.linspace(0.8, -0.6, n)]
        qd0 = np.r_[0.0, 0.0, 0.01, np.linspace(0.02, -0.03, n)]
        tau = np.linspace(0.5, -0.3, n)
        row = {"op_counts": {k: ks.op_counts[k] for k in ("mass_bias", "mass_matrix", "bias")}}
        row["Dh_c_loop_ns"] = median_time(lambda: ks.bench_mass_bias(q0, qd0, p, n_c), rep) / n_c * 1e9
        try:
            import pinocchio as pin

            from spacerobot.testing.peers import pinocchio_model

            pm = pinocchio_model(robot.params)
            pd = pm.createData()
            tau_full = np.r_[0.0, 0.0, 0.0, tau]
            row["pinocchio_crba_nle_us"] = per_call(lambda: (pin.crba(pm, pd, q0), pin.nonLinearEffects(pm, pd, q0, qd0)), 20_000, rep) * 1e6
            row["pinocchio_aba_us"] = per_call(lambda: pin.aba(pm, pd, q0, qd0, tau_full), 20_000, rep) * 1e6
            row["ratio_pinocchio_crba_nle_vs_generated_Dh"] = row["pinocchio_crba_nle_us"] * 1e3 / row["Dh_c_loop_ns"]
        except ImportError:
            pass
        try:
            import mujoco

            from spacerobot.testing.peers import mujoco_model

            mm, md = mujoco_model(robot.params)
            md.qpos[:], md.qvel[:], md.ctrl[:] = q0, qd0, tau
            row["mujoco_mj_forward_us"] = per_call(lambda: mujoco.mj_forward(mm, md), 20_000, rep) * 1e6
        except ImportError:
            pass
        case = chain_case(n)
        row["closed_loop_us_per_step"] = closed_loop_s(case, rep) / case.sim.n_steps * 1e6
        rows[n] = row
    ns = list(rows)
    fits = {"Dh_c_loop_ns": growth_exponent(ns, [rows[n]["Dh_c_loop_ns"] for n in ns])}
    fits["mass_bias_ops"] = growth_exponent(ns, [rows[n]["op_counts"]["mass_bias"] for n in ns])
    for key in ("closed_loop_us_per_step", "pinocchio_crba_nle_us", "pinocchio_aba_us", "mujoco_mj_forward_us"):
        if key in rows[ns[0]]:
            fits[key] = growth_exponent(ns, [rows[n][key] for n in ns])
    return {"chain": "l0 = 0.5, l_i = 0.6 m; m0 = 1430, m_i = 30 kg; J0 = 7090, J_i = 0.6 kg m^2; tip 5 kg, 0.02 kg m^2",
            "closed_loop": "chain_case(n): paper law (beta 5), dead bands 20 N m, delta_hat0 21 N m, xi 0.02 rad/s, 6600 steps",
            "rows": rows, "growth_exponents_n1_to_nmax": fits}


def peak_rss_mb(code: str) -> float:
    """Peak RSS [MB] of a fresh ``python -c code``: the child's own VmHWM.

    ``getrusage`` is not used: on Linux a child's ``ru_maxrss`` keeps the
    parent's RSS at fork time across exec, and this parent is large.
    """
    probe = (
        "\nfor _l in open('/proc/self/status'):\n"
        "    if _l.startswith('VmHWM:'): print('PEAK_RSS_KB', _l.split()[1])"
    )
    out = subprocess.run([sys.executable, "-c", code + probe], cwd=ROOT, capture_output=True, text=True)
    for line in out.stdout.splitlines():
        if line.startswith("PEAK_RSS_KB"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"RSS probe failed: {out.stderr.strip()[-300:]}")


MC_PAPER = """
[sweep]
base = "{base}"
case = "adc_on"
[sweep.monte_carlo]
samples = {n}
seed = 2022
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
plant_only = true
[sweep.monte_carlo.vary."robot.inertias"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
plant_only = true
"""


def write_mc_paper(path: Path, n: int) -> Path:
    """Write :data:`MC_PAPER` for ``n`` samples to ``path``; returns ``path``."""
    path.write_text(MC_PAPER.format(base=ROOT / "examples" / "paper.toml", n=n))
    return path


def engine_only(cases, threads: int, replay: bool = False) -> dict:
    """The compiled loop alone over ``cases``: each case's ``sr_run`` on a reused workspace, on ``threads`` threads.

    The case structs are built first (not timed); each thread takes every
    ``threads``-th case and times its own runs with ``time.thread_time`` (CPU
    of that thread) as well as the wall of the whole.  With ``replay``, each
    thread keeps a :class:`~spacerobot.sim.plan_cache.PlanCache` as a sweep's
    thread does and the loop replays the plans it holds (the keys are computed
    before the timed call): the engine's own work in a sweep.

    Returns
    -------
    dict
        ``wall_s`` (all threads), ``cpu_s`` (sum over cases of the loop's
        thread CPU time) and ``cases``.
    """
    import threading

    from spacerobot.sim import _engine
    from spacerobot.sim.engine import case_struct
    from spacerobot.sim.plan_cache import PlanCache, plan_key
    from spacerobot.study.case import _plant_and_plan, make_controller

    structs = []
    for c in cases:
        robot, planner, model = _plant_and_plan(c)
        ctrl = make_controller(c, model)
        structs.append((case_struct(robot, c.deadzone, planner, ctrl, c.sim.h, c.sim.n_steps, c.sim.rate_limit,
                                    c.actuator, c.disturbance, False), np.array(c.initial.q), np.array(c.initial.qd)))
    cpu = [0.0] * threads

    def work(i):
        ws = _engine.Workspace(cases[0].sim.n_steps, cases[0].robot.n_links)
        plans = PlanCache() if replay else None
        for s, q0, qd0 in structs[i::threads]:
            key = plan_key(s, q0) if replay else None
            plan = plans.get(key) if replay else None
            t0 = time.thread_time()
            rows, fault = _engine.run(s, q0, qd0, ws, None, None, None, False, plan)
            cpu[i] += time.thread_time() - t0
            if replay and plan is None:
                plans.keep_run(key, ws, s["n_steps"], rows, fault)

    t0 = time.perf_counter()
    pool = [threading.Thread(target=work, args=(i,)) for i in range(threads)]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    return {"wall_s": time.perf_counter() - t0, "cpu_s": sum(cpu), "cases": len(cases)}


def sweep_cli(sweep: Path, out: Path) -> dict:
    """``python -m spacerobot.sweep SWEEP --out OUT --quiet`` in a child: wall, CPU (user + sys), peak RSS, sweep.json."""
    import resource

    probe = ("import sys\nfrom spacerobot.sweep.cli import main\nrc = main(sys.argv[1:])\n"
             "for _l in open('/proc/self/status'):\n"
             "    if _l.startswith('VmHWM:'): print('PEAK_RSS_KB', _l.split()[1])\nsys.exit(rc)")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", probe, str(sweep), "--out", str(out), "--quiet"], cwd=ROOT,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    rss = next((int(line.split()[1]) / 1024.0 for line in proc.stdout.splitlines() if line.startswith("PEAK_RSS_KB")),
               float("nan"))
    info = json.loads((out / "sweep.json").read_text()) if (out / "sweep.json").is_file() else {}
    return {"exit": proc.returncode, "wall_s": wall, "peak_rss_mb": rss, "stderr": proc.stderr.strip()[-300:],
            "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "run_wall_s": info.get("run_wall_s"), "report": info.get("report"), "figures": info.get("figures")}


def bench_sweep(quick: bool) -> dict:
    """Sweep throughput: a 10^4-case Monte Carlo end to end against the engine alone, its memory.

    Rates are of the case-running phase (``run_wall_s`` of ``sweep.json``);
    the Monte Carlo of the paper case (``plant_only``, ±10 % masses and
    inertias) is timed end to end as ``python -m spacerobot.sweep`` in a child
    (load, validate, run on threads over the cores, table, figures), against
    the engine-only time of the same cases on as many threads (target
    <= 1.15 x).  Peak RSS of the same command for 10^3 and 10^4 cases (target:
    within 20 %).  The machine's load average is recorded at the start
    and the end (the session shares its cores).
    """
    from spacerobot.study.batch import run_batch
    from spacerobot.sweep.spec import load_sweep
    from spacerobot.sweep.cli import main as sweep_main

    log = lambda *a: print(*a, file=sys.stderr, flush=True)  # noqa: E731
    out: dict = {"load_average_at_start": list(os.getloadavg())}
    cores = len(os.sched_getaffinity(0))
    out["plant_only"] = True  # MC_PAPER draws the plant's masses and inertias; the model keeps the nominal values
    n = 200 if quick else 600
    n_mc = 2000 if quick else 10_000
    n_small = n_mc // 10
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sw = tmp / "mc.toml"
        write_mc_paper(sw, n)
        cases = [sc.case for sc in load_sweep(sw).cases]
        log(f"sweep: single case rate ({n} cases, 1 thread) ...")
        t0 = time.perf_counter()
        run_batch(cases, threads=1)
        single = n / (time.perf_counter() - t0)

        def sweep_rate(name, *extra):
            assert sweep_main([str(sw), "--out", str(tmp / name), "--quiet", *extra]) == 0
            info = json.loads((tmp / name / "sweep.json").read_text())
            return info["cases_per_s"], info["total_wall_s"]

        log(f"sweep: threads ({cores}) ...")
        threads, _ = sweep_rate("threads")
        log("sweep: dask local ...")
        dask_rate, dask_total = sweep_rate("dask", "--scheduler", "local")
        sw_mc = tmp / "mc10k.toml"
        write_mc_paper(sw_mc, n_mc)
        log(f"sweep: engine only, {n_mc} cases on {cores} threads ...")
        mc_cases = [sc.case for sc in load_sweep(sw_mc).cases]
        eng = engine_only(mc_cases, cores)
        log(f"sweep: engine only with the plans replayed (as a sweep's threads do), {n_mc} cases ...")
        eng_replay = engine_only(mc_cases, cores, replay=True)
        del mc_cases
        log(f"sweep: {n_mc}-case Monte Carlo, end to end (python -m spacerobot.sweep) ...")
        mc = sweep_cli(sw_mc, tmp / "mc10k")
        sw_small = tmp / "mc1k.toml"
        write_mc_paper(sw_small, n_small)
        log(f"sweep: {n_small}-case Monte Carlo, end to end (peak RSS) ...")
        small = sweep_cli(sw_small, tmp / "mc1k")
        out.update({
            "cores": cores, "cases": n, "single_case_per_s": single, "threads_cases_per_s": threads,
            "threads_vs_cores_x_single": threads / (cores * single),
            "dask_local_cases_per_s": dask_rate, "dask_local_total_wall_s_incl_cluster_start": dask_total,
            "dask_local_vs_threads": dask_rate / threads,
            "mc_cases": n_mc, "mc_exit": mc["exit"], "mc_wall_s": mc["wall_s"], "mc_run_wall_s": mc["run_wall_s"],
            "mc_cpu_s": mc["cpu_s"], "mc_figures": mc["figures"], "mc_report": mc["report"],
            "engine_only_wall_s": eng["wall_s"], "engine_only_cpu_s": eng["cpu_s"],
            "engine_only_cpu_per_case_ms": eng["cpu_s"] / n_mc * 1e3,
            "engine_only_cpu_over_cores_s": eng["cpu_s"] / cores,
            "mc_wall_vs_engine_only_cpu_over_cores": mc["wall_s"] / (eng["cpu_s"] / cores),
            "mc_wall_vs_engine_only_wall": mc["wall_s"] / eng["wall_s"],
            "mc_cpu_vs_engine_only_cpu": mc["cpu_s"] / eng["cpu_s"],
            "engine_replayed_wall_s": eng_replay["wall_s"], "engine_replayed_cpu_s": eng_replay["cpu_s"],
            "engine_replayed_cpu_per_case_ms": eng_replay["cpu_s"] / n_mc * 1e3,
            "mc_wall_vs_engine_replayed_cpu_over_cores": mc["wall_s"] / (eng_replay["cpu_s"] / cores),
            "mc_cpu_vs_engine_replayed_cpu": mc["cpu_s"] / eng_replay["cpu_s"],
            "small_cases": n_small, "small_exit": small["exit"], "small_wall_s": small["wall_s"],
            "peak_rss_mb_small": small["peak_rss_mb"], "peak_rss_mb_mc": mc["peak_rss_mb"],
            "peak_rss_mc_vs_small": mc["peak_rss_mb"] / small["peak_rss_mb"],
            "load_average_at_end": list(os.getloadavg()),
        })
        if mc["exit"] or small["exit"]:
            log(f"sweep: the Monte Carlo exited {mc['exit']} / {small['exit']}: {mc['stderr']} {small['stderr']}")
    log(f"sweep: threads {threads:.0f}/s = {out['threads_vs_cores_x_single'] * 100:.0f}% of {cores} x {single:.0f}/s; "
        f"dask local {dask_rate:.0f}/s = {out['dask_local_vs_threads'] * 100:.0f}% of threads; "
        f"{n_mc}-case MC {mc['wall_s']:.1f} s end to end (run {mc['run_wall_s'] or float('nan'):.1f} s, CPU "
        f"{mc['cpu_s']:.1f} s); engine only {eng['wall_s']:.1f} s on {cores} threads (CPU {eng['cpu_s']:.1f} s, "
        f"{out['engine_only_cpu_per_case_ms']:.2f} ms/case): ratio {out['mc_wall_vs_engine_only_cpu_over_cores']:.3f} "
        f"(wall / (engine CPU / cores)), {out['mc_wall_vs_engine_only_wall']:.3f} (wall / engine wall), "
        f"{out['mc_cpu_vs_engine_only_cpu']:.3f} (CPU / engine CPU); engine with the plans replayed CPU "
        f"{eng_replay['cpu_s']:.1f} s ({out['engine_replayed_cpu_per_case_ms']:.2f} ms/case): ratio "
        f"{out['mc_wall_vs_engine_replayed_cpu_over_cores']:.3f}, CPU {out['mc_cpu_vs_engine_replayed_cpu']:.3f}; "
        f"peak RSS {n_small} cases "
        f"{small['peak_rss_mb']:.0f} MB, {n_mc} cases {mc['peak_rss_mb']:.0f} MB; load {out['load_average_at_start']} "
        f"-> {out['load_average_at_end']}")
    out["targets"] = [
        {"target": "sweep threads >= 90% of cores x single-case rate", "measured": out["threads_vs_cores_x_single"] * 100,
         "goal": 90.0, "op": ">="},
        {"target": "sweep Dask local >= 70% of threads rate", "measured": out["dask_local_vs_threads"] * 100,
         "goal": 70.0, "op": ">="},
        {"target": f"{n_mc}-case Monte Carlo with figures <= 60 s", "measured": mc["wall_s"], "goal": 60.0, "op": "<="},
        {"target": f"{n_mc}-case Monte Carlo end to end <= 1.15 x engine-only time / cores",
         "measured": out["mc_wall_vs_engine_only_cpu_over_cores"], "goal": 1.15, "op": "<="},
        {"target": f"peak RSS of {n_mc} vs {n_small} cases < 1.2 x",
         "measured": out["peak_rss_mc_vs_small"], "goal": 1.2, "op": "<"},
    ]
    for t in out["targets"]:
        op, v, g = t["op"], t["measured"], t["goal"]
        t["met"] = bool(v >= g if op == ">=" else v <= g if op == "<=" else v < g)
    return out


def print_chains(chains: dict) -> None:
    """Print the per-n table of :func:`chain_table`."""
    print(f"per chain size ({chains['chain']}); D+h in a C loop through sr_kernel_set(n), peers from Python:")
    print("   n   ops D+h  D+h ns  pin crba+nle us  pin aba us  mj_forward us  pin/generated  closed loop us/step")
    for n, v in chains["rows"].items():
        print(f"  {n:2d}  {v['op_counts']['mass_bias']:8d}  {v['Dh_c_loop_ns']:6.0f}  {v.get('pinocchio_crba_nle_us', float('nan')):15.2f}"
              f"  {v.get('pinocchio_aba_us', float('nan')):10.2f}  {v.get('mujoco_mj_forward_us', float('nan')):13.2f}"
              f"  {v.get('ratio_pinocchio_crba_nle_vs_generated_Dh', float('nan')):12.1f}x  {v['closed_loop_us_per_step']:8.2f}")
    print("  growth exponents (value ~ n^k, fitted over n = 1..N_MAX): "
          + ", ".join(f"{k} {v:.2f}" for k, v in chains["growth_exponents_n1_to_nmax"].items()))


def provenance(command: str) -> dict:
    """What produced a result file: the command, the machine (CPU model, cores, OS), the versions, the time, the
    commit and the engine's build kind."""
    from spacerobot import __version__
    from spacerobot.sim import _engine

    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else \
        platform.processor()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    return {"command": command, "machine": f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}",
            "python": platform.python_version(), "spacerobot": __version__, "engine_build": _engine.BUILD,
            "time": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "commit": commit.strip() or None,
            "load_average": list(os.getloadavg())}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (smoke test)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results.json")
    parser.add_argument("--only", choices=["sweep", "chains", "controllers", "spatial", "engine", "spatial_engine",
                                           "builds"],
                        default=None,
                        help="run one section (writes its own JSON)")
    args = parser.parse_args(argv)
    rep = 3 if args.quick else 7
    log = lambda *a: print(*a, file=sys.stderr, flush=True)  # noqa: E731
    if args.only is not None:
        from benchmarks.controllers import bench_controllers

        if args.only == "sweep":
            r = {"sweep": bench_sweep(args.quick)}
        elif args.only == "spatial":
            from benchmarks.spatial import bench_spatial

            r = {"spatial": bench_spatial(rep, args.quick, log)}
        elif args.only == "controllers":
            r = {"controllers": bench_controllers(rep)}
        elif args.only == "engine":
            r = bench_engine(rep, args.quick, log)
        elif args.only == "spatial_engine":
            from benchmarks.spatial_engine import bench_spatial_engine

            r = {"spatial_engine": bench_spatial_engine(rep, log)}
        elif args.only == "builds":
            from benchmarks.builds import bench_builds

            r = {"builds": bench_builds(rep, log)}
        else:
            r = bench_chains(rep, args.quick, log)
        out = args.out.with_name(f"results_{args.only}.json") if args.out.name == "results.json" else args.out
        r["provenance"] = provenance(f"python -m benchmarks --only {args.only}{' --quick' if args.quick else ''}")
        out.write_text(json.dumps(r, indent=2) + "\n")
        if args.only == "chains":
            print(f"load average {r['load_average_at_start']} -> {r['load_average_at_end']}; paper case closed loop "
                  f"{r['paper_closed_loop_engine_s'] * 1e3:.2f} ms, MuJoCo RK4 plant loop "
                  f"{r.get('mujoco_rk4_plant_6600_s', float('nan')) * 1e3:.1f} ms, ratio "
                  f"{r.get('ratio_engine_closed_loop_vs_mujoco_rk4_plant_only', float('nan')):.1f}x")
            print_chains(r["chains"])
        if args.only == "engine":
            print_engine(r)
        if args.only == "sweep":
            for t in r["sweep"]["targets"]:
                print(f"  [{'met' if t['met'] else 'MISSED'}] {t['target']}: measured {t['measured']:.4g}")
        if args.only == "spatial":
            from benchmarks.spatial import print_spatial

            print_spatial(r["spatial"])
        if args.only == "spatial_engine":
            from benchmarks.spatial_engine import print_spatial_engine

            print_spatial_engine(r["spatial_engine"])
        if args.only == "builds":
            from benchmarks.builds import print_builds

            print_builds(r["builds"])
        print(f"wrote {out}")
        return 0

    from spacerobot import Robot
    from spacerobot.sim import _engine
    from spacerobot.study.batch import run_batch
    from spacerobot.study.config import parse
    from spacerobot.study.case import build
    from spacerobot.sim.reference import simulate

    robot = Robot()
    p = robot.p
    r: dict = {"machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                           "processor": platform.processor() or platform.machine()}, "median_of": rep}

    # ---------------------------------------------------------------- derive
    log("derive ...")
    derive_logs = []
    with tempfile.TemporaryDirectory() as tmp:
        r["derive_s"] = median_time(
            lambda: derive_logs.append(
                subprocess.run([sys.executable, "-m", "derive", tmp], check=True, cwd=ROOT, capture_output=True, text=True).stderr
            ),
            3,
        )
    # per-set wall times of the last run ("derive: n = 4: 1.52 s ..."), sets running two at a time
    r["derive_set_s"] = {int(m[0]): float(m[1]) for m in re.findall(r"n = (\d+): ([0-9.]+) s", derive_logs[-1])}
    r["op_counts"] = dict(robot.kernels.op_counts)

    # --------------------------------------------------------------- kernels
    log("kernels ...")
    n_c = 200_000 if args.quick else 2_000_000
    r["Dh_c_loop_ns"] = median_time(lambda: _engine.bench_mass_bias(3, Q0, QD0, p, n_c), rep) / n_c * 1e9
    D, hv = np.empty(36), np.empty(6)
    r["Dh_python_call_us"] = per_call(lambda: robot.kernels.mass_bias(Q0, QD0, p, D, hv), 20_000, rep) * 1e6
    r["Dh_public_api_us"] = per_call(lambda: (robot.mass_matrix(Q0), robot.bias(Q0, QD0)), 5_000, rep) * 1e6

    import sympy as sp

    from derive.chain import PlanarChain
    from derive.lagrange import derive

    dyn = derive(PlanarChain(3))
    c = dyn.chain
    syms = list(c.q) + list(c.qd) + list(c.params)
    lam_D = sp.lambdify(syms, dyn.D, "numpy")
    lam_h = sp.lambdify(syms, dyn.h, "numpy")

    def lam_Dh(q, qd):
        args_ = (*q, *qd, *p)
        return np.asarray(lam_D(*args_), float), np.asarray(lam_h(*args_), float).ravel()

    r["Dh_lambdify_us"] = per_call(lambda: lam_Dh(Q0, QD0), 2_000, rep) * 1e6

    peers_ok = {}
    try:
        import pinocchio as pin

        from spacerobot.testing.peers import pinocchio_model

        pm = pinocchio_model(robot.params)
        pd = pm.createData()
        r["Dh_pinocchio_us"] = per_call(lambda: (pin.crba(pm, pd, Q0), pin.nonLinearEffects(pm, pd, Q0, QD0)), 20_000, rep) * 1e6
        r["aba_pinocchio_us"] = per_call(lambda: pin.aba(pm, pd, Q0, QD0, np.r_[0, 0, 0, TAU]), 20_000, rep) * 1e6
        peers_ok["pinocchio"] = True
    except ImportError:
        log("pinocchio not installed: skipping its rows (pip install '.[bench]')")

    # ------------------------------------------------- plant-only RK4, 6600 steps
    log("plant-only RK4 loops ...")
    x0 = np.r_[Q0, QD0]
    plant = {}
    finals = {}
    finals["spacerobot_c"] = _engine.plant_run(3, p, x0, TAU, H, N_STEPS)
    plant["spacerobot_c"] = median_time(lambda: _engine.plant_run(3, p, x0, TAU, H, N_STEPS), rep)

    def f_lambdify(x):
        Dm, hh = lam_Dh(x[:6], x[6:])
        return np.r_[x[6:], np.linalg.solve(Dm, np.r_[0, 0, 0, TAU] - hh)]

    n_slow = 660 if args.quick else N_STEPS
    finals["lambdify_numpy"] = rk4_python(f_lambdify, x0, H, N_STEPS) if not args.quick else None
    plant["lambdify_numpy"] = median_time(lambda: rk4_python(f_lambdify, x0, H, n_slow), 1 if not args.quick else 1) * N_STEPS / n_slow

    if "pinocchio" in peers_ok:
        tau6 = np.r_[0, 0, 0, TAU]

        def f_pin(x):
            return np.r_[x[6:], pin.aba(pm, pd, x[:6], x[6:], tau6)]

        finals["pinocchio_aba"] = rk4_python(f_pin, x0, H, N_STEPS)
        plant["pinocchio_aba"] = median_time(lambda: rk4_python(f_pin, x0, H, N_STEPS), max(1, rep // 2))
    try:
        plant["mujoco_rk4"], finals["mujoco_rk4"] = mujoco_plant_loop_s(robot.params, rep)
        peers_ok["mujoco"] = True
    except ImportError:
        log("mujoco not installed: skipping its row (pip install '.[bench]')")
    r["plant_rk4_6600_s"] = plant
    r["plant_rk4_steps_per_s"] = {k: N_STEPS / v for k, v in plant.items()}
    ref = finals["spacerobot_c"]
    r["plant_final_state_max_abs_diff_vs_spacerobot"] = {
        k: float(np.abs(v - ref).max()) for k, v in finals.items() if v is not None and k != "spacerobot_c"
    }

    # ------------------------------------------------------------ closed loop
    log("closed loop ...")
    case = parse({}).cases[0]
    args_ = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    r["closed_loop_engine_s"] = closed_loop_s(case, rep)
    r["closed_loop_python_s"] = statistics.median([simulate(*args_).wall_s for _ in range(1 if args.quick else 3)])
    r["closed_loop_steps_per_s"] = {
        "engine": N_STEPS / r["closed_loop_engine_s"],
        "python_reference": N_STEPS / r["closed_loop_python_s"],
    }

    # ------------------------------------------------------ per chain size n
    log("chains n = 1..N_MAX ...")
    r["chains"] = chain_table(rep, args.quick, log)
    from benchmarks.spatial import bench_spatial, print_spatial

    r["spatial"] = bench_spatial(rep, args.quick, log)

    # ------------------------------------------------------------------ batch
    log("batch ...")
    n_batch = 16 if args.quick else 64
    cases = [parse({"deadzone": {"d_plus": [20.0 + i * 0.5, 45.0, 15.0]}}).cases[0] for i in range(n_batch)]
    t1 = median_time(lambda: run_batch(cases, threads=1), 3)
    nt = os.cpu_count() or 1
    tn = median_time(lambda: run_batch(cases, threads=nt), 3)
    r["batch"] = {"cases": n_batch, "threads": nt, "serial_s": t1, "parallel_s": tn,
                  "cases_per_s_serial": n_batch / t1, "cases_per_s_parallel": n_batch / tn,
                  "parallel_efficiency": t1 / (nt * tn)}

    # -------------------------------------------------------------------- RSS
    log("peak RSS ...")
    r["peak_rss_mb"] = {
        "paper_case_engine": peak_rss_mb(
            "from spacerobot.study.config import parse; from spacerobot.study.case import run_case; run_case(parse({}).cases[0])"
        ),
    }
    with tempfile.TemporaryDirectory() as tmp:
        r["peak_rss_mb"]["cli_paper_toml_3_cases_with_figures"] = peak_rss_mb(
            f"from spacerobot.run import main; assert main(['examples/paper.toml', '--out', r'{tmp}/o', '--quiet']) == 0"
        )

    # ----------------------------------------------------------------- sweeps
    r["sweep"] = bench_sweep(args.quick)
    log("controllers ...")
    from benchmarks.controllers import bench_controllers

    r["controllers"] = bench_controllers(rep)
    log("engine vs mujoco.rollout ...")
    r["engine"] = bench_engine(rep, args.quick, log)
    log("spatial engine vs mujoco.rollout ...")
    from benchmarks.spatial_engine import bench_spatial_engine

    r["spatial_engine"] = bench_spatial_engine(rep, log)

    # ----------------------------------------------------------------- ratios
    eng_sps = r["closed_loop_steps_per_s"]["engine"]
    r["ratios"] = {f"engine_closed_loop_vs_{k}_plant_only": eng_sps / v for k, v in r["plant_rk4_steps_per_s"].items()}
    r["ratios"]["engine_vs_python_reference_closed_loop"] = r["closed_loop_python_s"] / r["closed_loop_engine_s"]
    if "Dh_pinocchio_us" in r:
        r["ratios"]["Dh_python_call_vs_pinocchio"] = r["Dh_pinocchio_us"] / r["Dh_python_call_us"]
    targets = [
        ("closed-loop paper case wall <= 15 ms", r["closed_loop_engine_s"] * 1e3, 15.0, "<="),
        ("closed-loop steps/s >= 440k", eng_sps, 440e3, ">="),
        ("engine >= 10x MuJoCo RK4 plant loop", r["ratios"].get("engine_closed_loop_vs_mujoco_rk4_plant_only", float("nan")), 10.0, ">="),
        ("engine >= 100x Python reference", r["ratios"]["engine_vs_python_reference_closed_loop"], 100.0, ">="),
        ("D+h in C <= 150 ns", r["Dh_c_loop_ns"], 150.0, "<="),
        ("D+h from Python <= 1 us", r["Dh_python_call_us"], 1.0, "<="),
        ("D+h from Python >= 2x Pinocchio", r["ratios"].get("Dh_python_call_vs_pinocchio", float("nan")), 2.0, ">="),
        ("batch parallel efficiency >= 80%", r["batch"]["parallel_efficiency"] * 100, 80.0, ">="),
        ("peak RSS paper case <= 150 MB", r["peak_rss_mb"]["paper_case_engine"], 150.0, "<="),
        *[(t["target"], t["measured"], t["goal"], t["op"]) for t in r["sweep"]["targets"]],
        tuple(r["controllers"]["target"][k] for k in ("target", "measured", "goal", "op")),
        tuple(r["engine"]["target"][k] for k in ("target", "measured", "goal", "op")),
        *[tuple(t[k] for k in ("target", "measured", "goal", "op")) for t in r["spatial_engine"]["targets"]],
        ("make derive (planar n = 1..6 + spatial n = 1..7, 2 cores) <= 120 s", r["derive_s"], 120.0, "<="),
        ("generated spatial D+h faster than Pinocchio C++ crba+nle at every n <= 7",
         min((v.get("ratio_pinocchio_cpp_vs_generated", float("nan")) for v in r["spatial"]["rows"].values())), 1.0, ">"),
        ("generated D+h >= 4x Pinocchio crba+nle (from Python) at every n",
         min((v.get("ratio_pinocchio_crba_nle_vs_generated_Dh", float("nan")) for v in r["chains"]["rows"].values())), 4.0, ">="),
    ]
    r["targets"] = []
    for name, value, goal, op in targets:
        met = bool(value <= goal if op == "<=" else value >= goal if op == ">=" else value > goal if op == ">" else value < goal)
        r["targets"].append({"target": name, "measured": value, "goal": goal, "met": met})

    # ------------------------------------------------------------------ print
    rows = [
        ("derive (make derive equivalent)", f"{r['derive_s']:.2f} s"),
        ("op counts", ", ".join(f"{k} {v}" for k, v in r["op_counts"].items())),
        ("D+h, C loop", f"{r['Dh_c_loop_ns']:.0f} ns/call"),
        ("D+h, from Python (kernel wrapper)", f"{r['Dh_python_call_us']:.2f} us/call"),
        ("D+h, public Robot API (validated)", f"{r['Dh_public_api_us']:.2f} us/call"),
        ("D+h, sympy.lambdify (NumPy)", f"{r['Dh_lambdify_us']:.1f} us/call"),
    ]
    if "Dh_pinocchio_us" in r:
        rows += [("D+h, Pinocchio crba+nonLinearEffects", f"{r['Dh_pinocchio_us']:.2f} us/call"),
                 ("Pinocchio aba", f"{r['aba_pinocchio_us']:.2f} us/call")]
    for k, v in plant.items():
        rows.append((f"plant RK4 6600 steps: {k}", f"{v * 1e3:.1f} ms  ({N_STEPS / v / 1e3:.1f}k steps/s)"))
    rows += [
        ("closed loop 6600 steps: engine", f"{r['closed_loop_engine_s'] * 1e3:.2f} ms  ({eng_sps / 1e3:.0f}k steps/s)"),
        ("closed loop 6600 steps: Python reference", f"{r['closed_loop_python_s']:.2f} s  ({N_STEPS / r['closed_loop_python_s']:.0f} steps/s)"),
        (f"batch {n_batch} cases, 1 thread / {nt} threads", f"{t1:.3f} s / {tn:.3f} s, efficiency {r['batch']['parallel_efficiency'] * 100:.0f}%"),
        ("peak RSS: paper case (engine) / CLI paper.toml", f"{r['peak_rss_mb']['paper_case_engine']:.0f} MB / {r['peak_rss_mb']['cli_paper_toml_3_cases_with_figures']:.0f} MB"),
    ]
    rows += [(f"ratio {k}", f"{v:.1f}x") for k, v in r["ratios"].items()]
    rows.append(("derive per set (2 at a time)", ", ".join(f"n={n} {t:.1f} s" for n, t in r["derive_set_s"].items())))
    width = max(len(a) for a, _ in rows)
    print(f"spacerobot benchmarks (medians of {rep}; {r['machine']['cpu_count']} cores, {r['machine']['platform']})")
    for a, b in rows:
        print(f"  {a:<{width}}  {b}")
    print_chains(r["chains"])
    print_spatial(r["spatial"])
    print_engine(r["engine"])
    print("targets:")
    for t in r["targets"]:
        print(f"  [{'met' if t['met'] else 'MISSED'}] {t['target']}: measured {t['measured']:.4g}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = args.out.with_suffix(".json.tmp")
    r["provenance"] = provenance(f"python -m benchmarks{' --quick' if args.quick else ''}")
    tmp_out.write_text(json.dumps(r, indent=2) + "\n")
    os.replace(tmp_out, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
