"""The spatial capture planner's damping threshold default (theory.md eq. (54), §10.11).

The damping rule switches on below s0, a row-normalised smallest singular value of the task matrix.  A
spatial [G_w; J*_v] has six rows (against the planar [g; J*]'s three), so its sigma_min is an order of
magnitude smaller at a comparable pose: over random poses the satellite arm's median is about 0.008
(the planar paper arm's about 0.07), and the planar default s0 = 0.04 would damp nearly every pose of it.
The spatial default :data:`~spacerobot.plan.capture.SPATIAL_DAMPING_THRESHOLD` damps the same share of
random poses (about 30 %) as 0.04 does on the paper arm; planar defaults are unchanged.
"""
import tomllib
from pathlib import Path

import numpy as np

from spacerobot.model.robot import Robot
from spacerobot.model.urdf import load_urdf
from spacerobot.plan.capture import SPATIAL_DAMPING_THRESHOLD
from spacerobot.study.case import _plant_and_plan, run_case
from spacerobot.study.config import load, parse

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
PLANAR_DEFAULT = 0.04


def spatial_capture_data(q_joints=None, offset=None):
    """examples/spatial_capture.toml as tables, with the damping defaults (the example sets no damping key)."""
    data = tomllib.loads((EXAMPLES / "spatial_capture.toml").read_text())
    data["planner"].pop("damping_threshold", None)
    data["planner"].pop("damping_max", None)
    data.pop("cases")
    if q_joints is not None:
        sat = Robot(load_urdf(EXAMPLES / "seven_dof_satellite.urdf"))
        q0 = sat.neutral()
        q0[7:] = q_joints
        data["initial"]["q"] = [0.0] * 6 + [1.0] + list(q_joints)
        data["target"]["center"] = [round(float(x), 4) for x in sat.end_effector(q0) + np.array(offset)]
    return data


def test_the_spatial_default_and_the_planar_default():
    case = parse(spatial_capture_data(), base_dir=str(EXAMPLES)).cases[0]
    assert case.planner.damping_threshold == SPATIAL_DAMPING_THRESHOLD
    assert parse({"planner": {"mode": "capture"}}).cases[0].planner.damping_threshold == PLANAR_DEFAULT
    assert load(EXAMPLES / "capture.toml").cases[0].planner.damping_threshold == PLANAR_DEFAULT
    data = spatial_capture_data()
    data["planner"]["damping_threshold"] = 0.02  # a set value is kept
    assert parse(data, base_dir=str(EXAMPLES)).cases[0].planner.damping_threshold == 0.02


def random_sigmas(planner, z_of, count=300, seed=0):
    rng = np.random.default_rng(seed)
    return np.array([planner._evaluate(0.0, z_of(rng), False)[2][0] for _ in range(count)])


def test_the_spatial_default_damps_the_share_of_poses_the_planar_default_does():
    _, sp, _ = _plant_and_plan(parse(spatial_capture_data(), base_dir=str(EXAMPLES)).cases[0])
    _, pl, _ = _plant_and_plan(load(EXAMPLES / "capture.toml").cases[0])
    s_sp = random_sigmas(sp, lambda rng: rng.uniform(-np.pi, np.pi, 7))
    s_pl = random_sigmas(pl, lambda rng: np.r_[pl.q0[:3], rng.uniform(-np.pi, np.pi, 3)])
    share_sp, share_pl = (s_sp < SPATIAL_DAMPING_THRESHOLD).mean(), (s_pl < PLANAR_DEFAULT).mean()
    assert 0.2 < share_pl < 0.4 and abs(share_sp - share_pl) < 0.1, (share_sp, share_pl)
    assert (s_sp < PLANAR_DEFAULT).mean() > 0.85  # the planar value would damp almost every spatial pose
    assert 5 < np.median(s_pl) / np.median(s_sp) < 15


def test_the_example_s_path_is_undamped_at_the_default(tmp_path):
    run = run_case(parse(spatial_capture_data(), base_dir=str(EXAMPLES)).cases[0], warn=False)
    s, res = run.summary, run.result
    assert s["status"] == "ok" and s["capture_within_tolerance"]
    assert (res.damping == 0).all() and res.sigma_min.min() > SPATIAL_DAMPING_THRESHOLD
    assert s["capture_position_error_m"] < 1e-6


def test_a_path_through_a_near_singular_pose_is_damped_there_and_meets_the_tolerances():
    """A start near a singular pose of the arm (found by a scan; sigma_min falls to 8e-5 along the path): the plan
    is damped where sigma_min < s0 (64 % of the steps) and exact elsewhere (both branches of eq. (54)), the joints
    stay inside the URDF's limits, and the capture meets the tolerances of (60a) with the attitude held (measured 0.09 mm, 0.16 mm/s,
    4.0e-5 rad)."""
    data = spatial_capture_data([-2.133, -1.081, -1.412, 0.373, -0.61, 1.166, -0.449], [-0.0914, -0.0189, 0.1175])
    run = run_case(parse(data, base_dir=str(EXAMPLES)).cases[0], warn=False)
    s, res = run.summary, run.result
    damped = res.damping > 0
    assert damped.any() and (~damped).any(), damped.mean()
    assert (res.sigma_min[damped] < SPATIAL_DAMPING_THRESHOLD).all()
    assert (res.sigma_min[~damped] >= SPATIAL_DAMPING_THRESHOLD).all()
    assert s["status"] == "ok" and s["capture_within_tolerance"]
    assert s["capture_position_error_m"] <= 1e-3 and s["capture_relative_speed_m_s"] <= 0.02
    assert s["base_attitude_max_deviation"] <= 1e-4
