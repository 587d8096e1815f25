"""Figures: min/max envelope, formats, titles."""
import numpy as np
import pytest

from spacerobot.study.schema import ConfigError
from spacerobot.study.config import parse
from spacerobot.study.case import describe, run_case
from spacerobot.study.plots import ENVELOPE_BINS, Figures, case_figures, envelope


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


def _captured(monkeypatch):
    """Figures.save replaced by one that draws and keeps the figure (to measure its artists)."""
    kept = []

    def save(self, fig, path, outside=False):
        fig.tight_layout()
        fig.canvas.draw()
        kept.append((path.name, fig, outside))
        return path

    monkeypatch.setattr(Figures, "save", save)
    return kept


def test_long_titles_are_wrapped_inside_the_figure(tmp_path, monkeypatch):
    """A long title ("4-link ar..." was cut) is wrapped: every title fits its figure."""
    case = parse({"sim": {"T": 0.2}, "controller": {"boundary_layer": 3e-4}, "actuator": {"u_max": 10.0},
                  "sensor": {"q_noise_std": 1e-6, "seed": 1}, "disturbance": {"amplitude": 1.0, "frequency": 0.1}}).cases[0]
    run = run_case(case)
    what = describe(case, run.summary)
    assert len(what) >= 120  # a long description: law, planner, saturation, noise, disturbance
    kept = _captured(monkeypatch)
    case_figures(run.robot, run.result, "c", tmp_path, what, Figures("png", 60))
    assert len(kept) == 5
    for name, fig, _ in kept:
        renderer = fig.canvas.get_renderer()
        box = fig.bbox
        for ax in fig.axes:
            title = ax.title
            if not title.get_text():
                continue
            ext = title.get_window_extent(renderer)
            assert ext.x0 >= box.x0 - 1 and ext.x1 <= box.x1 + 1, (name, title.get_text())
            assert "\n" in title.get_text() or ext.width <= box.width
        assert " ".join(t for ax in fig.axes for t in [ax.title.get_text().replace("\n", " ")]).count(what) == 1, name


def test_comparison_legends_name_the_cases_and_stay_off_the_data(tmp_path, monkeypatch):
    from spacerobot.study import compare
    from spacerobot.study.case import run_case as rc

    cases = parse({"sim": {"T": 0.5}, "cases": {"with_adc": {}, "without_adc": {"controller": {"adc": False}},
                                                "exact_row": {"planner": {"mode": "exact"}}}}).cases
    traces = [compare.Trace.of(rc(c), describe(c)) for c in cases]
    kept = _captured(monkeypatch)
    compare.overlay_figures(traces, tmp_path, Figures("png", 60))
    assert [k[0] for k in kept] == ["compare_tracking_error", "compare_control", "compare_base_attitude"]
    for name, fig, outside in kept:
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert len(legends) == 1, name
        leg = legends[0]
        assert [t.get_text() for t in leg.get_texts()] == ["with_adc", "without_adc", "exact_row"]
        renderer = fig.canvas.get_renderer()
        lb = leg.get_window_extent(renderer)
        for ax in fig.axes:  # beside every axes, overlapping none of them
            ab = ax.get_window_extent(renderer)
            assert lb.x0 >= ab.x1 or lb.x1 <= ab.x0 or lb.y0 >= ab.y1 or lb.y1 <= ab.y0, name
        assert outside  # saved with the canvas grown to hold it
