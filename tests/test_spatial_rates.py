"""The planner's rate kernel base_rows_rate (docs/theory.md eqs. (67)-(68)) against the partials and Pinocchio.

``base_rows_rate(q, nu)`` gives rows 1..6 of D and their rate along the joint
rates dth = nu[6:], Ddot = sum_k dD/dth_k dth_k, in one forward-mode pass.  It
must equal D's rows (``mass_matrix``), the partials summed along dth
(``mass_matrix_partials``) and Pinocchio's Ddot = C + C^T
(``computeCoriolisMatrix``; D depends on th only, so the base velocity in nu
must not enter), n = 1..7, random chains and states.
"""
import numpy as np
import pytest

from spatial_cases import random_state, random_urdf, rel_err
from spacerobot import Robot
from spacerobot.model.urdf import load_urdf

SIZES = range(1, 8)


@pytest.fixture(scope="module")
def chains(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rates")
    return {n: random_urdf(folder / f"r{n}.urdf", n, seed=700 + n) for n in SIZES}


def base_rows_rate(robot, q, v):
    Dr, Drd = np.zeros(6 * robot.nv), np.zeros(6 * robot.nv)
    robot.kernels.base_rows_rate(np.asarray(q, float), np.asarray(v, float), robot.p, Dr, Drd)
    return Dr.reshape(6, robot.nv), Drd.reshape(6, robot.nv)


@pytest.mark.parametrize("n", SIZES)
def test_base_rows_rate_equals_the_partials_along_dth(chains, n):
    robot = Robot(load_urdf(chains[n]))
    rng = np.random.default_rng(70 + n)
    for _ in range(5):
        q, v = random_state(rng, n)
        Dr, Drd = base_rows_rate(robot, q, v)
        assert rel_err(Dr, robot.mass_matrix(q)[:6]) <= 1e-12
        Ddot = np.tensordot(v[6:], robot.mass_matrix_partials(q), axes=1)
        assert rel_err(Drd, Ddot[:6]) <= 1e-12
        # D depends on th only: the base velocity does not enter, and the rate is linear in dth
        w = v.copy()
        w[:6] = 0.0
        assert rel_err(base_rows_rate(robot, q, w)[1], Drd) <= 1e-14
        assert rel_err(base_rows_rate(robot, q, -2.5 * w)[1], -2.5 * Drd) <= 1e-14


@pytest.mark.parametrize("n", SIZES)
def test_base_rows_rate_matches_pinocchio(chains, n):
    pin = pytest.importorskip("pinocchio")
    from spacerobot.testing.spatial_peers import pinocchio_spatial_model

    robot = Robot(load_urdf(chains[n]))
    model, data = pinocchio_spatial_model(chains[n])
    rng = np.random.default_rng(170 + n)
    for _ in range(4):
        q, v = random_state(rng, n)
        C = pin.computeCoriolisMatrix(model, data, q, np.r_[np.zeros(6), v[6:]]).copy()
        _, Drd = base_rows_rate(robot, q, v)
        assert rel_err(Drd, (C + C.T)[:6]) <= 1e-9
