"""The Monte Carlo random streams (spacerobot/sweep/draws.py) give NumPy's ``default_rng([seed, s])`` draws bit for bit.

The sweep drew each sample with ``np.random.default_rng([seed, s])`` and
``Generator.uniform`` / ``Generator.normal``; the pure-Python stream must give
the same floats for every seed and sample, so the same config and seed give
the same cases (and ids) as before (house rule: determinism).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spacerobot.sweep import draws
from spacerobot.sweep.spec import _nominal, parse_sweep

SEEDS = (0, 1, 2022, 2**32 - 1, 2**32, 2**40 + 7, 2**70 + 3, 12345678901234567890123, 2**100 + 3)
"""Seeds of one to four 32-bit words (``SeedSequence`` hashes each word; the pool is four words, so a
four-word seed and its sample word go through the late-entropy mixing)."""


@pytest.mark.parametrize("seed", SEEDS)
def test_stream_doubles_are_numpys(seed):
    streams = draws.Streams(seed, ["uniform"], samples=200, block=64)  # samples across block edges
    for s in [*range(0, 140), 199]:
        assert streams(s).random(7) == np.random.default_rng([seed, s]).random(7).tolist(), (seed, s)


def test_stream_of_a_late_sample_is_numpys():
    for s in (4095, 2**31, 2**32 - 1):  # one entropy word each
        streams = draws.Streams(2022, ["uniform"], samples=s + 1)
        assert streams(s).random(5) == np.random.default_rng([2022, s]).random(5).tolist()


def test_a_stream_starts_afresh_and_continues():
    streams = draws.Streams(7, ["uniform"], samples=3)
    a, b = streams(2), streams(2)
    first = a.random(3)
    assert b.random(2) + b.random(1) == first  # two calls continue one stream
    assert a.random(2) == np.random.default_rng([7, 2]).random(5).tolist()[3:]


@pytest.mark.parametrize("seed", (0, 2022, 2**64 + 5))
def test_uniform_is_numpys_uniform(seed):
    lows = [(-0.1, -0.1, -0.1), (0.0, 2.5, -3.0), (1e-300, -1e300, 5.0)]
    highs = [(0.1, 0.1, 0.1), (0.0, 7.5, 1e-3), (2e-300, 1e300, 5.0)]  # zero widths, huge and tiny ranges
    streams = draws.Streams(seed, ["uniform"] * 3, samples=50)
    for s in range(50):
        rng, ref = streams(s), np.random.default_rng([seed, s])
        for lo, hi in zip(lows, highs):
            assert draws.uniform(rng, lo, hi) == ref.uniform(lo, hi).tolist()


def test_uniform_refuses_an_overflowing_range_as_numpy():
    with pytest.raises(OverflowError), np.errstate(over="ignore"):  # NumPy warns on the subtraction, then raises
        np.random.default_rng(0).uniform((-1.7e308,), (1.7e308,))
    with pytest.raises(OverflowError):
        draws.uniform(draws.Streams(0, ["uniform"], samples=1)(0), (-1.7e308,), (1.7e308,))


def test_a_normal_draw_takes_numpys_generator():
    streams = draws.Streams(3, ["uniform", "normal"], samples=4)
    assert not streams.pure
    for s in range(4):
        rng, ref = streams(s), np.random.default_rng([3, s])
        assert draws.uniform(rng, (0.0, 1.0), (2.0, 3.0)) == ref.uniform((0.0, 1.0), (2.0, 3.0)).tolist()
        assert draws.normal(rng, (1.0, -2.0), (0.5, 0.0)) == ref.normal((1.0, -2.0), (0.5, 0.0)).tolist()


def _numpy_inputs(seed, s, vary, nominals):
    """The inputs the sweep drew before the pure stream: NumPy's generator, ``uniform`` / ``normal`` of the
    parsed (broadcast) parameters and ``nominal * (1 + d)`` in float64 (the previous ``spec._draw``)."""
    rng = np.random.default_rng([seed, s])
    out = {}
    for v in vary:
        n, nominal = len(v.a), nominals[v.key]
        d = rng.uniform(v.a, v.b) if v.dist == "uniform" else rng.normal(v.a, v.b)
        d = np.asarray(d, float).reshape(n)
        if v.relative:
            d = np.asarray(nominal, float).reshape(n) * (1.0 + d)
        vals = [float(x) for x in d]
        out[v.key] = vals if isinstance(nominal, list) else vals[0]
    return out


PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


@pytest.mark.parametrize("with_normal", (False, True))
def test_sweep_inputs_are_the_numpy_draws(tmp_path, with_normal):
    vary = {
        "robot.masses": {"dist": "uniform", "low": -0.1, "high": 0.1, "relative": True, "plant_only": True},
        "robot.inertias": {"dist": "uniform", "low": [-0.1, -0.2, 0.0, 0.0], "high": [0.1, 0.05, 0.3, 0.0], "relative": True},
        "robot.tip_mass": {"dist": "uniform", "low": 0.25, "high": 1.5},
    }
    if with_normal:
        vary["deadzone.k"] = {"dist": "normal", "mean": 1.0, "std": 0.05}
    data = {"sweep": {"base": str(PAPER), "case": "adc_on",
                      "monte_carlo": {"samples": 40, "seed": 2**33 + 11, "vary": vary}}}
    sw = parse_sweep(data, tmp_path / "sweep.toml")
    nominals = {key: _nominal(sw.base_tables, tuple(key.split("."))) for key in vary}
    assert len(nominals["robot.masses"]) == 4
    for sc in sw.cases:
        assert sc.inputs == _numpy_inputs(sw.seed, sc.sample, sw.vary, nominals), sc.sample


def test_the_last_one_word_samples_and_beyond_are_numpys():
    """A block reaching past the last one-word sample number stops there; the samples beyond take NumPy's generator."""
    streams = draws.Streams(11, ["uniform"], samples=2**33, block=8)
    for s in (2**32 - 3, 2**32 - 1, 2**32, 2**32 + 5):
        assert streams(s).random(3) == np.random.default_rng([11, s]).random(3).tolist(), s
