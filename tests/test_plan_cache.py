"""The compiled loop's plan replayed for runs of the same plan inputs (spacerobot/sim/plan_cache.py).

The plan (``q_md``, ``qd_md``, ``qdd_md``, ``plan_info``) is an open-loop function of the planner's fields
of the case struct, ``h``, ``n_steps`` and ``q0`` (engine_chain.h ``plan_init`` / ``plan_reference`` /
``plan_advance``).  Held here:

- the fields :data:`PLAN_FREE_FIELDS` calls free really do not move the plan: every one of them changed at
  once leaves the planned rows bit for bit (planar RNS, capture, spatial RNS and spatial capture);
- every other field, and every bit of ``q0``, keys the plan;
- a replayed run is the planned run bit for bit, every channel, on every planner and chain length;
- only complete runs are kept; the cache stays within its bound;
- a sweep's thread replays plans and its summaries are those of the uncached sweep.
"""
from dataclasses import replace

import numpy as np
import pytest

from spacerobot.sim import _engine
from spacerobot.sim.engine import Workspace, case_struct, simulate_compiled
from spacerobot.sim.plan_cache import PLAN_FREE_FIELDS, PlanCache, plan_key
from spacerobot.study.case import build, initial_velocity
from test_ee_range_engine import RUNS
from test_summary_c import example

SPATIAL = {
    "spatial rns": lambda: example("spatial_rns", "adc_on", sim={"T": 2.0}),
    "spatial capture": lambda: example("spatial_capture", "adc_on", sim={"T": 2.0}, target={"capture_time": 1.5}),
}
PLANNERS = {"paper adc on": RUNS["paper adc on"], "paper exact": RUNS["paper exact"], "capture": RUNS["capture"],
            **SPATIAL}
CHANNELS = ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "joint_work",
            "parts", "attitude", "sigma_min", "damping", "q_meas", "qd_meas")


def setup(case):
    robot, dz, planner, law = build(case)
    qd0 = initial_velocity(case, robot, planner, compiled=True)
    return robot, dz, planner, law, np.asarray(case.initial.q, float), np.ascontiguousarray(qd0, dtype=float)


def run(case, **kw):
    robot, dz, planner, law, q0, qd0 = setup(case)
    noise = case.sensor.draw(case.sim.n_steps + 1) if case.sensor.active else None
    return simulate_compiled(robot, dz, planner, law, q0, qd0, case.sim.h, case.sim.n_steps, actuator=case.actuator,
                             disturbance=case.disturbance, noise=noise, ee_speed_range=True, **kw)


def same_bits(a, b):
    """Every recorded channel of two results equal bit for bit (NaN where NaN), and the same status and range."""
    assert a.status == b.status and a.t.size == b.t.size
    for name in CHANNELS:
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        assert np.array_equal(np.asarray(x).view(np.int64), np.asarray(y).view(np.int64)), name
    assert a.ee_speed_range == b.ee_speed_range or (a.ee_speed_range is not None and
                                                    np.isnan(a.ee_speed_range).all() and np.isnan(b.ee_speed_range).all())


def struct_of(case):
    robot, dz, planner, law, q0, qd0 = setup(case)
    s = case_struct(robot, dz, planner, law, case.sim.h, case.sim.n_steps, case.sim.rate_limit, case.actuator,
                    case.disturbance, False)
    return s, q0, qd0


def planned_rows(s, q0, qd0, noise=None):
    """The plan rows of one ``_engine.run`` of struct ``s`` (all n_steps + 1 rows must be recorded)."""
    ws = Workspace(s["n_steps"], s["n_links"], s["spatial"])
    rows, fault = _engine.run(s, q0, qd0, ws, None, *(noise if noise is not None else (None, None)))
    assert fault is None and rows == s["n_steps"] + 1
    return [np.array(a[:rows]) for a in (ws.q_md, ws.qd_md, ws.qdd_md, ws.plan_info)]


def perturbed(value, field):
    """``value`` moved: floats scaled away from themselves, flags and codes switched."""
    if field == "law":
        return 2 if value != 2 else 1  # another built-in law (SMC / computed torque)
    if field == "dz_inverse":
        return (value + 1) % 3
    if isinstance(value, bool):
        return not value
    if isinstance(value, list):
        return [perturbed(v, field) for v in value]
    if isinstance(value, float):
        return 1.5 if value == float("inf") else value * 1.07 + 0.013
    raise AssertionError(f"{field}: no perturbation for {value!r}")


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_plan_free_fields_do_not_move_the_plan(name):
    """Every field PLAN_FREE_FIELDS lists, changed at once (plant, law, actuator, noise, disturbance, screen):
    the same plan rows bit for bit, so the key may leave them out."""
    s, q0, qd0 = struct_of(PLANNERS[name]())
    s["n_steps"] = min(s["n_steps"], 150)
    base = planned_rows(s, q0, qd0)
    moved = dict(s)
    for field in PLAN_FREE_FIELDS:
        moved[field] = perturbed(s[field], field)
    moved["rate_limit"] = 1e6  # moved, and never reached in 150 steps
    assert moved["noisy"]
    rng = np.random.default_rng(0)
    noise = tuple(np.ascontiguousarray(1e-3 * rng.standard_normal((s["n_steps"] + 1, s["n_links"]))) for _ in "ab")
    again = planned_rows(moved, q0, qd0, noise)
    for a, b in zip(base, again):
        assert np.array_equal(a.view(np.int64), b.view(np.int64))
    ws0 = Workspace(s["n_steps"], s["n_links"], s["spatial"])  # ... while the run itself moved
    _engine.run(moved, q0, qd0, ws0, None, *noise)
    ws1 = Workspace(s["n_steps"], s["n_links"], s["spatial"])
    _engine.run(s, q0, qd0, ws1)
    assert not np.array_equal(ws0.q, ws1.q)


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_every_other_field_and_q0_key_the_plan(name):
    s, q0, _ = struct_of(PLANNERS[name]())
    key = plan_key(s, q0)
    assert plan_key(dict(s), q0.copy()) == key
    keyed = [f for f in s if f not in PLAN_FREE_FIELDS]
    assert {"p_plan", "xi", "planner_exact", "capture", "h", "n_steps", "att_rows", "n_links", "spatial"} <= set(keyed)
    for field in PLAN_FREE_FIELDS:
        assert plan_key({**s, field: perturbed(s[field], field)}, q0) == key, field
    for field in keyed:
        value = s[field]
        if isinstance(value, dict):  # the capture fields, one at a time
            for sub in value:
                v = value[sub]
                moved = [x + 1e-12 * max(1.0, abs(x)) for x in v] if isinstance(v, list) else v + 1e-12 * max(1.0, abs(v))
                assert plan_key({**s, field: {**value, sub: moved}}, q0) != key, (field, sub)
            continue
        if value is None or (isinstance(value, list) and not value):
            continue
        moved = (value + 1 if isinstance(value, int) and not isinstance(value, bool) else not value
                 if isinstance(value, bool) else [x + 1e-12 * max(1.0, abs(x)) if isinstance(x, float) else x + 1
                                                  for x in value] if isinstance(value, list) else
                 value * (1 + 1e-15) + 1e-300)
        assert plan_key({**s, field: moved}, q0) != key, field
    for i in range(q0.size):  # one ulp of any coordinate of q0, the base's included
        q = q0.copy()
        q[i] = np.nextafter(q[i], np.inf)
        assert plan_key(s, q) != key, i
    z = q0.copy()
    z[np.flatnonzero(z == 0.0)[0]] = -0.0  # -0.0 is another bit pattern: another key (never a false share)
    assert plan_key(s, z) != key


@pytest.mark.parametrize("name", sorted({**RUNS, **SPATIAL}))
def test_replayed_run_is_the_planned_run_bit_for_bit(name):
    """A miss keeps the plan, a hit replays it: both equal the run without a cache, every channel."""
    case = {**RUNS, **SPATIAL}[name]()
    cache = PlanCache()
    plain = run(case)
    first = run(case, plan_cache=cache)
    assert (cache.hits, cache.misses, len(cache)) == (0, 1, 1)
    again = run(case, plan_cache=cache)
    assert (cache.hits, cache.misses, len(cache)) == (1, 1, 1)
    same_bits(plain, first)
    same_bits(plain, again)


def test_a_plant_change_replays_the_plan_and_runs_its_own_plant():
    """A plant_only pair: one plan, two runs; the second equals its own uncached run, not the first's."""
    a = RUNS["paper adc on"]()
    b = replace(a, robot=replace(a.robot, masses=tuple(m * 1.05 for m in a.robot.masses)))
    assert plan_key(*struct_of(a)[:2]) == plan_key(*struct_of(b)[:2])
    cache = PlanCache()
    ra = run(a, plan_cache=cache)
    rb = run(b, plan_cache=cache)
    assert cache.hits == 1
    same_bits(rb, run(b))
    assert np.array_equal(ra.q_md, rb.q_md) and not np.array_equal(ra.q, rb.q)


def test_a_planner_change_plans_again():
    a = RUNS["paper adc on"]()
    b = replace(a, planner=replace(a.planner, xi=tuple(x * 1.01 for x in a.planner.xi)))
    cache = PlanCache()
    run(a, plan_cache=cache)
    rb = run(b, plan_cache=cache)
    assert (cache.hits, len(cache)) == (0, 2)
    same_bits(rb, run(b))


def test_only_complete_runs_are_kept():
    """A run that diverges keeps no plan: the next run of the same plan inputs plans itself."""
    case = RUNS["paper adc on"]()
    wild = replace(case, initial=replace(case.initial, qd=(0.0, 0.0, 0.0, 40.0, 0.0, 0.0)))
    cache = PlanCache()
    res = run(wild, plan_cache=cache)
    assert res.status == "diverged" and len(cache) == 0
    again = run(wild, plan_cache=cache)
    assert (cache.hits, len(cache)) == (0, 0)
    same_bits(res, again)


def test_the_cache_stays_within_its_bound():
    rows, n = 101, 3
    plan = [np.full((rows, n), 1.0), np.full((rows, n), 2.0), np.full((rows, n), 3.0), np.full((rows, 2), 4.0)]
    size = sum(a.nbytes for a in plan)
    cache = PlanCache(max_bytes=2 * size + size // 2)
    for key in (b"a", b"b"):
        cache.put(key, *plan, rows)
    assert cache.get(b"a") is not None  # a is now the most recently used
    cache.put(b"c", *plan, rows)
    assert len(cache) == 2 and cache.get(b"b") is None and cache.get(b"a") is not None
    held = cache.get(b"c")
    assert all(np.array_equal(x, y) for x, y in zip(held, plan))
    plan[0][0, 0] = 9.0
    assert held[0][0, 0] == 1.0  # copies, not views of the workspace
    small = PlanCache(max_bytes=size - 1)
    small.put(b"a", *plan, rows)
    assert len(small) == 0


def test_a_cache_that_never_hits_stops_keeping_plans():
    """A study whose cases never share a plan pays a bounded number of copies; one hit keeps the cache going."""
    from spacerobot.sim.plan_cache import MISSES_BEFORE_GIVING_UP

    rows = 11
    plan = [np.zeros((rows, 3)), np.zeros((rows, 3)), np.zeros((rows, 3)), np.zeros((rows, 2))]
    cold, warm = PlanCache(), PlanCache()
    warm.put(b"shared", *plan, rows)
    assert warm.get(b"shared") is not None
    for i in range(MISSES_BEFORE_GIVING_UP + 10):
        for cache in (cold, warm):
            key = b"%d" % i
            assert cache.get(key) is None
            cache.put(key, *plan, rows)
    assert len(cold) == MISSES_BEFORE_GIVING_UP and len(warm) == MISSES_BEFORE_GIVING_UP + 11
    assert cold.get(b"0") is not None  # what it holds is still replayed


def test_a_short_plan_is_refused():
    s, q0, qd0 = struct_of(RUNS["paper adc on"]())
    s["n_steps"] = 20
    plan = [np.array(a[:20]) for a in planned_rows(s, q0, qd0)]  # one row short
    with pytest.raises(ValueError, match="plan: arrays of n_steps"):
        _engine.run(s, q0, qd0, Workspace(20, 3), None, None, None, False, tuple(plan))


def test_a_sweep_thread_replays_and_summarizes_as_without(monkeypatch, tmp_path):
    """run_chunk of a plant_only Monte Carlo: one plan for all; the summaries equal the uncached chunk's."""
    from spacerobot.sweep import runners
    from spacerobot.sweep.spec import load_sweep

    sw = tmp_path / "mc.toml"
    sw.write_text(f"""
[sweep]
base = "{example.__globals__['EXAMPLES'] / 'paper.toml'}"
case = "adc_on"
[sweep.monte_carlo]
samples = 6
seed = 5
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
plant_only = true
""")
    cases = [replace(sc.case, sim=replace(sc.case.sim, T=3.0)) for sc in load_sweep(sw).cases]
    monkeypatch.setattr(runners, "_LOCAL", type(runners._LOCAL)())
    cached = runners.run_chunk(cases)
    cache = runners._plan_cache()
    assert (cache.hits, cache.misses) == (5, 1)
    monkeypatch.setattr(runners, "_plan_cache", lambda: None)
    plain = runners.run_chunk(cases)
    strip = lambda rec: {k: v for k, v in rec["summary"].items() if k != "sim_wall_s"}  # noqa: E731
    assert [strip(r) for r in cached] == [strip(r) for r in plain]
    assert len({r["summary"]["max_abs_joint_error"][0] for r in plain}) == 6  # six plants, six runs
