"""Studies that tell the truth.

- One model of the robot, ``[model]``, for the RNS and capture planners and the
  built-in laws, in both engines; the plant is ``[robot]`` (docs/theory.md §1.5).
- A capture that misses its ``[target]`` tolerances ends ``status = "missed"``
  (exit 4); sweeps count capture success (theory.md eq. (60a)).
- The paper's attitude row is the default only on the paper's robot (theory.md §3).

The light-base study (examples/light_base.toml): a planar 4-link arm on a base of a fifth of
the paper's mass (286 kg, J0 = 300 kg m^2, links of 8, 6, 4, 3 kg); the plant
has link masses +10 % and base mass and inertia -10 % of that nominal model.
"""
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spacerobot.study.config import load, parse
from spacerobot.study.schema import ConfigError
from spacerobot.model.robot import Robot
from spacerobot.sim.engine import simulate_compiled
from spacerobot.study.case import build, make_controller, run_case
from spacerobot.model.params import RobotParams
from spacerobot.plan.rns import RNSPlanner
from spacerobot.sim.reference import simulate

ROOT = Path(__file__).resolve().parents[1]
LENGTHS = [0.5, 0.6, 0.6, 0.5, 0.4]
NOMINAL = {"lengths": LENGTHS, "masses": [286.0, 8.0, 6.0, 4.0, 3.0], "inertias": [300.0, 0.24, 0.18, 0.0833, 0.04]}
PLANT = {"lengths": LENGTHS, "masses": [286.0 * 0.9] + [m * 1.1 for m in NOMINAL["masses"][1:]],
         "inertias": [300.0 * 0.9] + NOMINAL["inertias"][1:]}
Q0 = [0.0, 0.0, 0.0, 0.5, 0.6, 0.5, 0.4]
XI = [0.03, 0.02, 0.02, 0.02]
NFTSM = {"beta": 5.0, "delta_hat0": 0.6}  # the paper's law with a dead-zone estimate 20 % above the band
# Computed torque with the smooth dead-zone inverse: a Lipschitz loop, so the two engines' rounding
# differences are not amplified (the NFTSM's sgn(sigma) switching on this light base parts them after
# a few tens of steps, by chaos rather than by a difference in the law).
SMOOTH_CT = {"type": "computed_torque", "kp": 4.0, "kd": 4.0, "dz_inverse": "smooth", "width": 0.01,
             "delta_hat0": 0.5}


def light_base(model=True, T=66.0, controller=None, **sections):
    doc = {"robot": PLANT, "deadzone": {"d_plus": 0.5}, "planner": {"xi": XI}, "controller": controller or NFTSM,
           "initial": {"q": Q0}, "sim": {"T": T}}
    if model:
        doc["model"] = NOMINAL
    for sec, values in sections.items():
        doc[sec] = {**doc.get(sec, {}), **values}
    return doc


# ----------------------------------------------------------------- config
def test_model_section_is_the_plant_unless_set():
    plain = parse(light_base(model=False)).cases[0]
    assert plain.model == plain.robot and plain.model_matches_plant
    case = parse(light_base()).cases[0]
    assert case.model.masses == tuple(NOMINAL["masses"]) and case.robot.masses == tuple(PLANT["masses"])
    assert case.model.lengths == case.robot.lengths  # an unset key follows the plant
    with pytest.raises(ConfigError, match=r"^model\.masses\[1\]: must be > 0"):
        parse({"model": {"masses": [1430, -1, 22.5, 21.9]}})


def test_controller_model_is_an_unknown_key():
    """The model is ``[model]`` only: a ``[controller.model]`` table is refused like any unknown key."""
    doc = light_base(model=False)
    doc["controller"] = {**NFTSM, "model": NOMINAL}
    with pytest.raises(ConfigError, match=r"^controller\.model: unknown key$"):
        parse(doc)
    with pytest.raises(ConfigError, match=r"^controller\.model: unknown key$"):
        parse({**doc, "model": NOMINAL})
    with pytest.raises(ConfigError, match=r"^cases\.light\.controller\.model: unknown key$"):
        parse({**light_base(), "cases": {"light": {"controller": {"model": NOMINAL}}}})


def test_cli_refuses_controller_model_in_one_line(tmp_path):
    """``[controller.model]``: exit 2, one error line naming the key, nothing written; as ``[model]`` it runs."""
    cfg = tmp_path / "old.toml"
    cfg.write_text("[sim]\nT = 0.5\n[output]\nfigures = false\n[controller.model]\nmasses = [1430, 35, 22.5, 20]\n")
    p = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2, p.stderr
    assert p.stderr.splitlines() == [f"error: {cfg}: controller.model: unknown key"]
    assert not (tmp_path / "o").exists()
    cfg.write_text(cfg.read_text().replace("[controller.model]", "[model]"))
    p = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())["cases"]["default"]
    assert s["model_matches_plant"] is False
    assert s["model_relative_difference"]["m3"] == pytest.approx(20 / 21.9 - 1, rel=1e-12)


def test_planner_and_controller_share_the_model():
    robot, _, planner, controller = build(parse(light_base()).cases[0])
    assert robot.params.masses == tuple(PLANT["masses"])
    assert planner.robot.params.masses == controller.robot.params.masses == tuple(NOMINAL["masses"])
    cap = parse(light_base(planner={"mode": "capture"}, target=CAPTURE_TARGET, sim={"T": 20.0})).cases[0]
    assert build(cap)[2].robot.params.masses == tuple(NOMINAL["masses"])


def test_summary_states_how_the_model_differs_and_the_row_used():
    s = run_case(parse(light_base(T=1.0)).cases[0]).summary
    d = s["model_relative_difference"]
    assert list(d) == list(RobotParams.names(4))
    # (model - plant) / plant: the plant's base is 10 % lighter than the model's, its links 10 % heavier
    assert d["m0"] == pytest.approx(1 / 0.9 - 1, rel=1e-12) and d["J0"] == pytest.approx(1 / 0.9 - 1, rel=1e-12)
    for i in range(1, 5):
        assert d[f"m{i}"] == pytest.approx(1 / 1.1 - 1, rel=1e-12)
        assert d[f"J{i}"] == 0.0 and d[f"l{i}"] == 0.0 and d[f"b{i}"] == 0.0
    assert s["model_matches_plant"] is False
    assert s["planner_mode"] == s["planner_attitude_row"] == "exact"
    same = run_case(parse(light_base(model=False, T=1.0)).cases[0]).summary
    assert set(same["model_relative_difference"].values()) == {0.0} and same["model_matches_plant"]


def test_comparison_report_shows_the_model_difference(tmp_path):
    doc = light_base(T=0.5, output={"figures": False, "timeseries": False})
    doc["cases"] = {"nominal_model": {}, "exact_model": {"model": PLANT}}
    cfg = tmp_path / "cmp.toml"
    from spacerobot._validate import toml_value

    lines = []
    for sec, table in doc.items():
        if sec == "cases":
            continue
        lines += [f"[{sec}]"] + [f"{k} = {toml_value(v)}" for k, v in table.items()]
    lines += ["[cases.nominal_model]", "[cases.exact_model.model]"] + [f"{k} = {toml_value(v)}" for k, v in PLANT.items()]
    cfg.write_text("\n".join(lines) + "\n")
    p = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    md = (tmp_path / "o" / "comparison.md").read_text()
    assert "model vs plant" in md
    row = next(line for line in md.splitlines() if line.startswith("| nominal_model |"))
    assert "m0 +11.1 %" in row and "J0 +11.1 %" in row and "m1..m4 −9.09 %" in row
    assert "| = plant |" in next(line for line in md.splitlines() if line.startswith("| exact_model |"))
    csv = (tmp_path / "o" / "comparison.csv").read_text().splitlines()
    assert "model_vs_plant" in csv[0].split(",")


# ---------------------------------------------------- the planner on the model
def _G3(robot, q_m):
    """Row 3 of D_b^-1 D_bm at q_m (an independent NumPy transcription of theory.md eq. (43))."""
    D = robot.mass_matrix(np.concatenate([[0.0, 0.0, 0.0], q_m]))
    return np.linalg.solve(D[:3, :3], D[:3, 3:])[2]


def predicted_drift(model: RobotParams, plant: RobotParams, t: np.ndarray) -> np.ndarray:
    """th0(t) - th0(0) when the joints follow an exact-row plan made on ``model`` and the plant is ``plant``.

    The plan is qd_md = B(g_m) xi with g_m = G3 of the model, so g_m qd_md = 0; with zero momentum the plant's
    base turns at th0' = -G3_plant qd_m (theory.md eqs. (43), (41a)), so the drift is -int G3_plant qd_md dt, i.e.
    -int (G3_plant - G3_model) qd_md dt: zero when the model is the plant, first order in the model error.
    Integrated here with SciPy's RK45 to 1e-11, independent of the planner and both loops.
    """
    m, p, xi = Robot(model), Robot(plant), np.array(XI)

    def f(_, y):
        g = _G3(m, y[:-1])
        qd = xi - g * (g @ xi) / (g @ g)
        return np.concatenate([qd, [-_G3(p, y[:-1]) @ qd]])

    sol = solve_ivp(f, (0.0, t[-1]), np.concatenate([Q0[3:], [0.0]]), rtol=1e-11, atol=1e-14, t_eval=t)
    return sol.y[-1]


@pytest.fixture(scope="module")
def drift_runs():
    case = parse(light_base()).cases[0]
    robot, dz, planner, controller = build(case)
    on_plant = RNSPlanner(robot, planner.xi, planner.mode)
    args = (case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    return case, {
        "model": simulate_compiled(robot, dz, planner, controller, *args),
        "plant": simulate_compiled(robot, dz, on_plant, make_controller(case, planner.robot), *args),
    }


def test_a_planner_on_a_wrong_model_drifts_the_base_by_what_the_model_error_implies(drift_runs):
    """Measured: th0(66 s) - th0(0) = -3.76e-5 rad on the model (predicted -3.77e-5), 5e-8 on the plant."""
    case, runs = drift_runs
    t = runs["model"].t[::100]
    expected = predicted_drift(case.model, case.robot, t)
    got = runs["model"].q[::100, 2] - runs["model"].q[0, 2]
    assert abs(expected[-1]) > 3e-5
    # after the law's start-up transient (joint errors up to 2e-3 rad in the first second, which turn the
    # base by a few 1e-6 rad and back) the drift is the model's to 2 % of its largest value
    late = t >= 5.0
    np.testing.assert_allclose(got[late], expected[late], rtol=0, atol=0.02 * np.abs(expected).max())
    plant = runs["plant"].q[-1, 2] - runs["plant"].q[0, 2]
    assert abs(plant) < 0.01 * abs(expected[-1])


def test_the_prediction_is_zero_without_model_error():
    t = np.linspace(0.0, 20.0, 5)
    p = RobotParams(**PLANT)
    assert np.abs(predicted_drift(p, p, t)).max() < 1e-14


def _every_channel(a, b, rows=201):
    for name in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "joint_work",
                 "parts", "sigma_min", "damping"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None and y is None:
            continue
        x, y = x[:rows], y[:rows]
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        ok = ~np.isnan(y)
        scale = max(1.0, float(np.abs(y[ok]).max())) if ok.any() else 1.0
        np.testing.assert_allclose(x[ok], y[ok], rtol=0, atol=1e-9 * scale, err_msg=name)


CAPTURE_TARGET = {"center": [1.32, 1.64], "velocity": [0.005, 0.0], "spin": 0.02, "grasp_offset": [-0.1, 0.0],
                  "capture_time": 15.0}


SMOOTH_CT_WIDE = {**SMOOTH_CT, "width": 0.1}
"""SMOOTH_CT with a boundary layer as wide as the torques it smooths (see the test below)."""


@pytest.mark.parametrize("mode", ["paper", "exact", "capture"])
def test_engines_agree_on_the_first_200_steps_with_model_not_plant(mode):
    """Both loops, with [model] != [robot], equal to 1e-9 (relative to each channel's scale) on every channel
    over 200 steps, for the RNS planner (both rows) and the capture planner (undamped, threshold 0).

    The tolerance is that of the path.  The two loops round differently (libm's and NumPy's per-CPU code,
    another summation order), by a few ulp a step.  The capture plan's KKT solve amplifies a perturbation by
    at most 1 / sigma_min^2 of its row-normalised task rows (sigma_min >= 0.031 here, so 1e3), and the smooth
    dead-zone inverse by its slope d+ / width (5 with width 0.1): 200 steps x 2.2e-16 x 1e3 x 5 = 2e-10 < 1e-9.
    With SMOOTH_CT's width 0.01 the slope is 50: the torques chatter across the dead-zone edge (tau = 0 every
    other step on the capture path) and a one-ulp difference doubles each step, so no tolerance derived from
    the path bounds it.
    """
    extra = {"planner": {"mode": mode}}
    if mode == "capture":
        extra = {"planner": {"mode": "capture", "damping_threshold": 0.0}, "target": CAPTURE_TARGET}
    case = parse(light_base(T=20.0, controller=SMOOTH_CT_WIDE, **extra)).cases[0]
    robot, dz, planner, controller = build(case)
    args = (robot, dz, planner, controller, case.initial.q, case.initial.qd, case.sim.h, 200)
    fast, ref = simulate_compiled(*args), simulate(*args)
    assert fast.status == ref.status == "ok" and fast.steps == ref.steps == 200
    if fast.sigma_min is not None:  # the conditioning the tolerance assumes
        assert np.nanmin(ref.sigma_min[:201]) > 0.03
    _every_channel(fast, ref)
    # and the model really entered the plan: a plan on the plant differs by far more than the tolerance
    on_plant = replace(case, model=case.robot)
    other = simulate_compiled(*build(on_plant), case.initial.q, case.initial.qd, case.sim.h, 200)
    assert np.abs(other.qd_md - fast.qd_md).max() > 1e-7


def test_compiled_loop_honours_a_planner_given_its_own_robot():
    """RNSPlanner(robot=model) with the law on the plant: the compiled loop plans on the model, as sim.simulate."""
    case = parse(light_base(T=2.0, controller=SMOOTH_CT)).cases[0]
    robot, dz, _, _ = build(case)
    planner = RNSPlanner(Robot(case.model), np.array(XI), "exact")
    ctrl = make_controller(case, robot)
    args = (robot, dz, planner, ctrl, case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    _every_channel(simulate_compiled(*args), simulate(*args))


def test_monte_carlo_plant_only_keeps_the_planner_and_controller_on_the_nominal_model(tmp_path):
    from spacerobot.sweep.spec import load_sweep

    sw = tmp_path / "mc.toml"
    sw.write_text(
        '[sim]\nT = 1.0\n[sweep.monte_carlo]\nsamples = 3\nseed = 4\n'
        '[sweep.monte_carlo.vary."robot.masses"]\ndist = "uniform"\nlow = -0.1\nhigh = 0.1\nrelative = true\n'
        'plant_only = true\n')
    nominal = RobotParams().masses
    for sc in load_sweep(sw).cases:
        robot, _, planner, controller = build(sc.case)
        assert robot.params.masses != nominal
        assert planner.robot.params.masses == controller.robot.params.masses == nominal
        assert sc.case.planner.mode == "paper"  # the resolved base names its row: it does not flip per sample


# ----------------------------------------------------------------- capture
@pytest.fixture(scope="module")
def capture_runs():
    cfg = load(ROOT / "examples" / "capture.toml")
    return {c.name: run_case(c, warn=False) for c in cfg.cases if c.name in ("adc_on", "adc_off")}


def test_a_capture_that_misses_its_tolerances_is_missed_by_how_much(capture_runs):
    on, off = capture_runs["adc_on"].summary, capture_runs["adc_off"].summary
    assert on["status"] == "ok" and on["capture_within_tolerance"] is True
    assert on["capture_missed_by_m"] == on["capture_missed_by_m_s"] == 0.0
    assert off["status"] == "missed" and off["capture_within_tolerance"] is False
    assert off["capture_position_tolerance_m"] == 1e-3 and off["capture_speed_tolerance_m_s"] == 0.02
    assert off["capture_missed_by_m"] == pytest.approx(off["capture_position_error_m"] - 1e-3, rel=1e-12)
    assert off["capture_position_error_m"] > 0.05
    assert off["status_message"].startswith("missed the capture at t = 30 s: end effector to grasp point ")
    assert "above target.position_tolerance = 0.001 m" in off["status_message"]


def test_a_target_near_the_workspace_edge_passes_the_reach_check_and_is_missed():
    """A target near the workspace edge: the path stays inside the reach annulus, damping engages near the stretched arm and the
    end effector lags the grasp point (measured 0.120 m at T_c); that used to end "ok" with only a warning."""
    doc = {"planner": {"mode": "capture"}, "sim": {"T": 40.0},
           "target": {"center": [1.90, 0.49], "velocity": [0.0, 0.0], "spin": 0.0, "grasp_offset": [-0.15, 0.0],
                      "capture_time": 30.0}}
    case = parse(doc).cases[0]  # the up-front reach check passes
    s = run_case(case, warn=False).summary
    assert s["plan_damped_steps"] > 0 and s["capture_position_error_m"] > 0.1
    assert s["status"] == "missed" and s["capture_missed_by_m"] > 0.1
    assert s["capture_relative_speed_m_s"] <= 0.02 and s["capture_missed_by_m_s"] == 0.0


def test_tolerances_are_keys_of_target(capture_runs):
    case = next(c for c in load(ROOT / "examples" / "capture.toml").cases if c.name == "adc_off")
    s = capture_runs["adc_off"].summary
    loose = replace(case, target=replace(case.target, position_tolerance=1.0, speed_tolerance=1.0))
    assert run_case(loose, warn=False).summary["status"] == "ok"
    tight = replace(case, target=replace(case.target, speed_tolerance=0.5 * s["capture_relative_speed_m_s"],
                                         position_tolerance=1.0))
    t = run_case(tight, warn=False).summary
    assert t["status"] == "missed" and t["capture_missed_by_m"] == 0.0
    assert t["capture_missed_by_m_s"] == pytest.approx(0.5 * s["capture_relative_speed_m_s"], rel=1e-12)
    with pytest.raises(ConfigError, match=r"^target\.position_tolerance: must satisfy 0.0 < position_tolerance, got 0.0$"):
        parse({"target": {"position_tolerance": 0.0}})


def test_cli_missed_capture_exits_4_with_results_written(tmp_path):
    text = (ROOT / "examples" / "capture.toml").read_text()
    cfg = tmp_path / "capture.toml"
    cfg.write_text(text.split("[cases.paper_row_adc_on.planner]")[0].replace("animation = true", "figures = false"))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "spacerobot.run", str(cfg), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 4, p.stderr
    errors = [line for line in p.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith("error: case adc_off missed the capture at t = 30 s")
    cases = json.loads((out / "summary.json").read_text())["cases"]
    assert cases["adc_on"]["status"] == "ok" and cases["adc_off"]["status"] == "missed"
    assert (out / "timeseries_adc_off.csv").exists()


def test_xi_is_not_required_in_capture_mode():
    doc = light_base(model=False, T=20.0, planner={"mode": "capture"}, target=CAPTURE_TARGET)
    del doc["planner"]["xi"]
    case = parse(doc).cases[0]
    assert case.planner.xi == (0.0,) * 4
    from spacerobot.study.resolved import (  # the resolved config parses back to the same case
        dump_resolved,
        case_tables,
    )
    import tomllib

    again = parse({k: v for k, v in tomllib.loads(dump_resolved(parse(doc), {}))["cases"]["default"].items()})
    assert again.cases[0] == case and case_tables(case)["planner"]["xi"] == (0.0,) * 4


def test_sweep_counts_capture_success_with_wilson_intervals(tmp_path):
    from spacerobot.sweep.results import wilson_interval

    sw = tmp_path / "cap.toml"
    sw.write_text(f'[sweep]\nbase = "{ROOT / "examples" / "capture.toml"}"\ncase = "adc_on"\n'
                  '[sweep.grid]\n"controller.adc" = [true, false]\n"target.speed_tolerance" = [0.02, 0.03]\n'
                  '[sweep.report]\nattitude_rad = 2e-3\n')
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "spacerobot.sweep", str(sw), "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 4, p.stderr
    info = json.loads((out / "sweep.json").read_text())
    rep = info["report"]
    assert info["ok"] == 2 and info["missed"] == 2 and info["statuses"] == {"missed": 2, "ok": 2}
    assert rep["capture"]["within"] == 2 and rep["capture"]["ci95_wilson"] == list(wilson_interval(2, 4))
    assert rep["all"]["within"] <= rep["capture"]["within"]
    # a missed capture ran to the end: its attitude counts (ADC off: 1.2e-3 rad, within 2e-3)
    assert rep["attitude"]["within"] == 4 and rep["tracking"]["within"] == 2
    assert "captured within the target tolerances: 2/4" in p.stderr


# ------------------------------------------------------------ the planner row
def test_the_paper_row_is_the_default_only_on_the_papers_robot():
    assert parse({}).cases[0].planner.mode == "paper"
    assert parse({"robot": {"masses": [1430, 35, 22.5, 21.9]}}).cases[0].planner.mode == "paper"
    assert parse({"robot": {"masses": [1430, 35, 22.5, 20.0]}}).cases[0].planner.mode == "exact"
    assert parse(light_base()).cases[0].planner.mode == "exact"
    assert parse(light_base(planner={"mode": "paper"})).cases[0].planner.mode == "paper"
    assert RNSPlanner(Robot(), np.zeros(3)).mode == "paper"
    assert RNSPlanner(Robot(RobotParams(**NOMINAL)), np.zeros(4)).mode == "exact"


def test_on_the_light_base_the_default_row_holds_the_attitude_the_paper_row_does_not():
    """Measured: max |th0 - th0(0)| = 4.8e-5 rad (exact, the default here) against 6.7e-4 (paper row)."""
    default = run_case(parse(light_base()).cases[0]).summary
    paper = run_case(parse(light_base(planner={"mode": "paper"})).cases[0], warn=False).summary
    assert default["planner_attitude_row"] == "exact" and paper["planner_attitude_row"] == "paper"
    assert paper["base_attitude_max_deviation"] > 10 * default["base_attitude_max_deviation"]


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.toml")), ids=lambda p: p.name)
def test_examples_name_their_planner_row(path):
    """No example relies on the default row: each RNS example names [planner] mode (the paper's ones "paper")."""
    import tomllib

    doc = tomllib.loads(path.read_text())
    if "sweep" in doc:
        return  # a sweep's base is one of the configs checked here
    assert "mode" in doc.get("planner", {}), f"{path.name}: [planner] mode is not set"
    cfg = load(path)
    if all(c.robot == RobotParams() for c in cfg.cases):
        assert doc["planner"]["mode"] in ("paper", "capture")


def test_light_base_example_gives_the_readme_numbers():
    """examples/light_base.toml (README "The model and the plant"): max |th0 - th0(0)| = 4.76e-5 rad with the
    nominal model, 2.02e-5 without model error, 6.66e-4 with the paper's row."""
    runs = {c.name: run_case(c, warn=False).summary for c in load(ROOT / "examples" / "light_base.toml").cases}
    dev = {k: s["base_attitude_max_deviation"] for k, s in runs.items()}
    assert dev["nominal_model"] == pytest.approx(4.76e-5, rel=0.01)
    assert dev["no_model_error"] == pytest.approx(2.02e-5, rel=0.01)
    assert dev["paper_row"] == pytest.approx(6.66e-4, rel=0.01)
    assert not runs["nominal_model"]["model_matches_plant"] and runs["no_model_error"]["model_matches_plant"]
