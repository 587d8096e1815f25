"""The sweep's figures drawn beside each other: forked children draw all but the last figure.

The files are those drawn one after the other; a figure that fails in a child is a warning and costs
nothing else; a failed write is exit 2; no temporary file is left behind in any case.
"""
import os
from pathlib import Path

import pytest

from spacerobot.sweep import plots
from spacerobot.sweep.cli import main

MC = ("[sim]\nT = 2.0\n[sweep.monte_carlo]\nsamples = 4\nseed = 3\n"
      '[sweep.monte_carlo.vary."controller.epsilon"]\ndist = "uniform"\nlow = 0.1\nhigh = 0.9\n')


def run(tmp_path: Path, name: str) -> tuple[int, Path]:
    sweep = tmp_path / "mc.toml"
    sweep.write_text(MC)
    out = tmp_path / name
    return main([str(sweep), "--out", str(out), "--quiet"]), out


def leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.rglob("*") if ".tmp-" in p.name)


def test_forked_figures_are_the_serial_ones(tmp_path, monkeypatch):
    rc, forked = run(tmp_path, "forked")
    assert rc == 0
    monkeypatch.delattr(os, "fork")  # the figures one after the other in this process
    rc, serial = run(tmp_path, "serial")
    assert rc == 0
    for name in ("mc_histograms.png", "mc_ecdf.png"):
        assert (forked / name).read_bytes() == (serial / name).read_bytes()
    assert leftovers(forked) == leftovers(serial) == []


def test_a_figure_failing_in_a_child_is_a_warning(tmp_path, monkeypatch, capfd):
    def broken(sw, metrics, rep, path):
        raise RuntimeError("no axes today")

    monkeypatch.setattr(plots, "mc_histograms", broken)  # the first figure: drawn by a forked child
    rc, out = run(tmp_path, "out")
    err = capfd.readouterr().err
    assert rc == 0
    assert "warning: figure mc_histograms.png not drawn: RuntimeError: no axes today" in err
    assert (out / "mc_ecdf.png").is_file() and not (out / "mc_histograms.png").exists()
    assert (out / "results.csv").is_file() and leftovers(out) == []


def test_a_failed_figure_write_in_a_child_is_exit_2(tmp_path, monkeypatch, capfd):
    def full_disk(sw, metrics, rep, path):
        Path(path).write_bytes(b"half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "mc_histograms", full_disk)
    rc, out = run(tmp_path, "out")
    err = capfd.readouterr().err
    assert rc == 2
    assert "No space left on device" in err and err.count("\n") == 1
    assert leftovers(out) == [] and not (out / "mc_histograms.png").exists()


@pytest.mark.parametrize("which", ["mc_ecdf", "mc_histograms"])
def test_an_interrupt_while_drawing_leaves_no_temporary_file(tmp_path, monkeypatch, capfd, which):
    def interrupted(sw, metrics, rep, path):
        Path(path).write_bytes(b"half")
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, which, interrupted)  # mc_ecdf: in this process; mc_histograms: in the child
    rc, out = run(tmp_path, "out")
    if which == "mc_ecdf":
        assert rc == 130
    else:  # a child's interrupt is its own failure: a warning
        assert rc == 0 and "warning: figure mc_histograms.png not drawn: KeyboardInterrupt" in capfd.readouterr().err
    assert leftovers(out) == []
