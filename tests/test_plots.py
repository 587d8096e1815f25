"""Figures: min/max envelope, formats, titles (issue #9 §4)."""
import numpy as np
import pytest

from spacerobot.config import ConfigError, parse
from spacerobot.experiment import describe, run_case
from spacerobot.plots import ENVELOPE_BINS, Figures, case_figures, envelope


def test_envelope_keeps_every_extreme():
    t = np.arange(10_001) * 0.01
    y = np.sign(np.sin(2 * np.pi * 7.3 * t)) * (1 + 0.1 * t)  # switching, growing
    tb, lo, hi = envelope(t, y)
    assert tb.size == ENVELOPE_BINS
    assert lo.min() == y.min() and hi.max() == y.max()
    edges = np.searchsorted(t, tb)
    for k in range(0, tb.size - 1, 97):
        seg = y[edges[k]:edges[k + 1]]
        assert lo[k] == seg.min() and hi[k] == seg.max()
    t2, lo2, hi2 = envelope(t[:100], y[:100])
    assert t2 is t[:100] or np.array_equal(t2, t[:100])
    assert np.array_equal(lo2, y[:100]) and np.array_equal(hi2, y[:100])


@pytest.mark.parametrize("fmt,magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_formats(tmp_path, fmt, magic):
    case = parse({"sim": {"T": 0.5}, "output": {"format": fmt, "dpi": 60}}).cases[0]
    run = run_case(case)
    paths = case_figures(run.robot, run.result, "c", tmp_path, describe(case), Figures(fmt, 60))
    assert len(paths) == 5
    for p in paths:
        assert p.suffix == f".{fmt}" and p.read_bytes()[:len(magic)] == magic


def test_titles_say_what_the_case_is():
    assert describe(parse({}).cases[0]) == "NFTSM + ADC (ε = 0.5), paper RNS planner"
    off = parse({"controller": {"adc": False}, "planner": {"mode": "exact"}}).cases[0]
    assert describe(off) == "NFTSM, no dead-zone compensation, exact RNS planner"
    assert describe(parse({"output": {"title": "my case"}}).cases[0]) == "my case"
    with pytest.raises(ConfigError, match=r"^output\.format: must be one of png, pdf, svg"):
        parse({"output": {"format": "jpg"}})
    with pytest.raises(ConfigError, match=r"^output\.title: must be one line"):
        parse({"output": {"title": "a\nb"}})
