"""A sweep's cases validated once per grid point and per drawn key (issue #20), equal to config.parse's.

Monte Carlo draws of robot, model and deadzone keys are checked by their
section's constructor against the grid point's parsed case
(:class:`spacerobot.sweep.spec._FastSamples`); the cases, ids and inputs must
be exactly those of the full way (every sample through ``config.parse``), and
a refused draw must give the full way's message.
"""
from pathlib import Path

import pytest

from spacerobot.study.schema import ConfigError
from spacerobot.sweep import spec
from spacerobot.sweep.results import wilson_interval

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


def sweep_file(tmp_path, body: str) -> Path:
    path = tmp_path / "sw.toml"
    path.write_text(f'[sweep]\nbase = "{PAPER.as_posix()}"\ncase = "adc_on"\n' + body)
    return path


def full_way(monkeypatch, path):
    with monkeypatch.context() as m:
        m.setattr(spec._FastSamples, "start", classmethod(lambda cls, *a: False))
        return spec.load_sweep(path)


MC = """
[sweep.monte_carlo]
samples = {n}
seed = 7
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
plant_only = {plant_only}
[sweep.monte_carlo.vary."robot.inertias"]
dist = "normal"
mean = 0.0
std = 0.05
relative = true
plant_only = {plant_only}
"""


@pytest.mark.parametrize("body", [
    MC.format(n=40, plant_only="true"),
    MC.format(n=40, plant_only="false"),
    MC.format(n=12, plant_only="true") + '[sweep.grid]\n"controller.epsilon" = [0.3, 0.5]\n',
    MC.format(n=12, plant_only="false") + '[model]\ninertias = [7000.0, 0.4, 0.9, 0.6]\n',
    """
[sweep.monte_carlo]
samples = 30
seed = 3
[sweep.monte_carlo.vary."deadzone.d_plus"]
dist = "uniform"
low = [30.0, 40.0, 10.0]
high = [40.0, 50.0, 20.0]
[sweep.monte_carlo.vary."robot.tip_mass"]
dist = "uniform"
low = 0.0
high = 2.0
""",
], ids=["plant_only", "model follows plant", "with a grid", "model set", "deadzone and a scalar"])
def test_fast_cases_are_the_full_ways(tmp_path, monkeypatch, body):
    path = sweep_file(tmp_path, body)
    taken = []
    real = spec._FastSamples.case

    def spy(self, s):
        out = real(self, s)
        taken.append(out is not None)
        return out

    monkeypatch.setattr(spec._FastSamples, "case", spy)
    fast = spec.load_sweep(path)
    monkeypatch.setattr(spec._FastSamples, "case", real)
    full = full_way(monkeypatch, path)
    assert taken and all(taken), "the fast way was not taken"
    assert len(fast.cases) == len(full.cases)
    for a, b in zip(fast.cases, full.cases):
        assert a == b  # id, grid point, sample, inputs, and the CaseConfig field by field
    assert len({sc.id for sc in fast.cases}) == len(fast.cases)


def test_refused_draw_gives_the_full_ways_message(tmp_path, monkeypatch):
    path = sweep_file(tmp_path, """
[sweep.monte_carlo]
samples = 20
seed = 1
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -1.5
high = 0.1
relative = true
plant_only = true
""")
    with pytest.raises(ConfigError) as fast:
        spec.load_sweep(path)
    with pytest.raises(ConfigError) as full:
        full_way(monkeypatch, path)
    assert str(fast.value) == str(full.value)
    assert "sweep.monte_carlo.vary.\"robot.masses\": sample" in str(fast.value) and "masses" in str(fast.value)


def test_wilson_interval_is_scipys():
    from scipy.stats import binomtest

    for n in (1, 2, 9, 100, 2000, 10_000):
        for k in sorted({0, 1, n // 3, n - 1, n}):
            for level in (0.95, 0.9):
                ci = binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
                assert wilson_interval(k, n, level) == (float(ci.low), float(ci.high))
