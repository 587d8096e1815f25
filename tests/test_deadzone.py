"""Dead-zone identities, docs/theory.md eqs. (2)-(6)."""
import numpy as np
import pytest

from spacerobot.control.deadzone import DeadZone


@pytest.fixture
def dz():
    return DeadZone(k=(1.0, 2.0, 0.5), d_plus=(35.0, 45.0, 15.0), d_minus=(-20.0, -45.0, -30.0))


def test_decomposition_tau_equals_k_u_plus_delta(dz):
    u = np.random.default_rng(0).uniform(-100, 100, (1000, 3))
    for ui in u:
        np.testing.assert_allclose(dz(ui), np.asarray(dz.k) * ui + dz.disturbance(ui), atol=1e-12)
        assert np.all(np.abs(dz.disturbance(ui)) <= dz.delta_max + 1e-12)


def test_band_and_slopes(dz):
    np.testing.assert_array_equal(dz(np.array([34.9, -44.9, 0.0])), 0.0)
    np.testing.assert_array_equal(dz(np.array([35.0, 45.0, 15.0])), 0.0)  # breakpoints are in the band
    np.testing.assert_allclose(dz(np.array([40.0, 50.0, 25.0])), [5.0, 10.0, 5.0])
    np.testing.assert_allclose(dz(np.array([-30.0, -50.0, -40.0])), [-10.0, -10.0, -5.0])
    np.testing.assert_allclose(dz.delta_max, [35.0, 90.0, 15.0])  # max(k d+, -k d-), eq. (6)


@pytest.mark.parametrize(
    "kwargs,match",
    [(dict(k=(1, 0, 1)), r"^k\[1\]: must be > 0"), (dict(d_plus=(35, -1, 15)), r"^d_plus\[1\]: must be > 0"),
     (dict(d_minus=(-35, 0.0, -15)), r"^d_minus\[1\]: must be < 0"),
     (dict(k=(1, 1)), r"^d_plus: must have shape \(2,\)")],
)
def test_invalid(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DeadZone(**kwargs)


def test_nan_command_gives_nan_torque_not_zero(dz):
    """A NaN u must not pass the dead zone as zero torque (theory.md §2)."""
    tau = dz(np.array([np.nan, 50.0, 0.0]))
    assert np.isnan(tau[0]) and tau[1] == 2.0 * (50.0 - 45.0) and tau[2] == 0.0
