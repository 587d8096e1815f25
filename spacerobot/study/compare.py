"""Side-by-side comparison of the cases of one run: ``comparison.md``, ``comparison.csv`` and overlay figures.

Written by ``python -m spacerobot.run`` whenever a config has two or more
cases (``examples/compare.toml`` compares the built-in controllers).  One
row per case, every window metric of theory.md §8 (worst joint, and per
joint in the CSV), with the figures:

* ``compare_tracking_error``: max_i ``|e_i(t)|`` per case, log scale;
* ``compare_control``: u of joint 1 per case (min/max envelope), and a zoom;
* ``compare_base_attitude``: th0(t) - th0(0) per case.
"""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .metrics import WINDOW_KEYS

SCALAR_KEYS = ("status", "settle_after_s", "base_attitude_max_deviation", "model_vs_plant")
VECTOR_KEYS = ("max_abs_joint_error", *WINDOW_KEYS, "peak_abs_u", "peak_abs_tau", "saturation_fraction")
"""Per-joint summary keys of the comparison, in column order."""


@dataclass
class Trace:
    """What the comparison keeps of one finished case (the time series are let go).

    Attributes
    ----------
    name, description : str
    summary : dict
    t : ndarray, shape (m,), [s]
    err : ndarray, shape (m,), [rad]
        ``max_i |e_i|``.
    u1 : ndarray, shape (m,), [N m]
        Joint 1's command.
    th0_dev : ndarray, shape (m,), [rad]
    """

    name: str
    description: str
    summary: dict
    t: np.ndarray
    err: np.ndarray
    u1: np.ndarray
    th0_dev: np.ndarray
    spatial: bool = False
    """A spatial run: ``th0_dev`` is the angle of R0(0)^T R0(t) (theory.md §10.1)."""

    @classmethod
    def of(cls, run, description: str) -> "Trace":
        """From a :class:`~spacerobot.study.case.CaseRun`."""
        from .spatial_output import attitude_deviation, base_offsets, is_spatial_result

        r = run.result
        e = np.abs(r.q[:, base_offsets(r)[0]:] - r.q_md).max(axis=1) if r.t.size else np.zeros(0)
        return cls(run.case.name, description, run.summary, r.t.copy(), e, r.u[:, 0].copy() if r.t.size else e,
                   attitude_deviation(r), is_spatial_result(r))


def model_difference(summary: dict) -> str:
    """How the case's model differs from its plant, in words (``= plant`` when it does not; theory.md §1).

    From ``model_relative_difference`` ((model - plant) / plant per kernel
    parameter): runs of consecutive parameters with the same difference are
    joined, e.g. ``m0 +11.1 %, m1..m4 −9.09 %``.
    """
    diff = summary.get("model_relative_difference")
    if not diff:
        return "n/a"
    groups = []  # [name of first, name of last, value]
    for name, v in diff.items():
        shown = "differs (plant 0)" if v is None else f"{'+' if v > 0 else '−'}{abs(v) * 100:.3g} %"
        if v == 0.0:
            continue
        last = groups[-1] if groups else None
        if last and last[2] == shown and _consecutive(last[1], name):
            last[1] = name
        else:
            groups.append([name, name, shown])
    if not groups:
        return "= plant"
    return ", ".join(f"{a}{'..' + b if b != a else ''} {v}" for a, b, v in groups)


def _consecutive(a: str, b: str) -> bool:
    """``b`` names the parameter after ``a``: ``m1``, ``m2`` (planar) or ``masses[1]``, ``masses[2]`` (spatial)."""
    ma, mb = re.fullmatch(r"(\D+?)\[?(\d+)\]?", a), re.fullmatch(r"(\D+?)\[?(\d+)\]?", b)
    return bool(ma and mb and ma.group(1) == mb.group(1) and int(mb.group(2)) == int(ma.group(2)) + 1)


def _worst(v):
    vals = [x for x in (v or []) if x is not None]
    return max(vals) if vals else None


def rows(traces: list[Trace]) -> tuple[list[str], list[list]]:
    """Header and rows of ``comparison.csv``: per joint values as ``KEY_1..KEY_n``."""
    n = max(len(t.summary.get("peak_abs_u") or []) for t in traces) or 1
    header = ["case", "description", *SCALAR_KEYS, *[f"{k}_{i}" for k in VECTOR_KEYS for i in range(1, n + 1)]]
    out = []
    for t in traces:
        s = t.summary
        row = [t.name, t.description, *[model_difference(s) if k == "model_vs_plant" else s.get(k) for k in SCALAR_KEYS]]
        for k in VECTOR_KEYS:
            v = s.get(k) or [None] * n
            row += list(v) + [None] * (n - len(v))
        out.append(row)
    return header, out


def markdown(traces: list[Trace]) -> str:
    """``comparison.md``: one row per case, worst joint of each metric."""
    cols = [("max abs e after settle (rad)", "max_abs_joint_error_after_settle"), ("RMS e (rad)", "rms_error_rad"),
            ("IAE (rad s)", "iae_rad_s"), ("∫u² (N²m²s)", "control_energy_u_N2m2s"),
            ("u sign changes /s", "u_sign_changes_per_s"), ("u total variation (N·m/s)", "u_total_variation_N_m_per_s"),
            ("peak abs u (N·m)", "peak_abs_u"), ("at u_max (fraction)", "saturation_fraction")]
    settles = [t.summary.get("settle_after_s") for t in traces]
    same = len(set(settles)) == 1  # else each case's own metrics.settle_after is a column
    window = f"t_s = {settles[0]:g} s" if same else "t_s = each case's metrics.settle_after (column t_s)"
    lines = [
        "# Comparison",
        "",
        f"Window metrics over [t_s, T] with {window} (docs/theory.md §8); each cell is the worst joint "
        "(comparison.csv has every joint). \"model vs plant\" is (model - plant) / plant of each parameter that "
        "differs ([model] against [robot]: the planner and the controller work on the model, docs/theory.md §1).",
        "",
        "| case | what | status | " + ("" if same else "t_s (s) | ") + " | ".join(c for c, _ in cols)
        + " | base attitude dev (rad) | model vs plant |",
        "|---|---|---|" + ("" if same else "---|") + "---|" * len(cols) + "---|---|",
    ]
    for t, settle in zip(traces, settles):
        s = t.summary
        cells = ([] if same else [f"{settle:g}"]) + [_fmt(_worst(s.get(k))) for _, k in cols]
        lines.append(f"| {t.name} | {t.description} | {s['status']} | " + " | ".join(cells)
                     + f" | {_fmt(s.get('base_attitude_max_deviation'))} | {model_difference(s)} |")
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.3g}"


def write(traces: list[Trace], outdir: Path, figs, figures: bool = True) -> list[Path]:
    """Write ``comparison.md``, ``comparison.csv`` and (with ``figures``) the overlays into ``outdir``."""
    header, body = rows(traces)
    with open(outdir / "comparison.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows([["" if v is None else (repr(v) if isinstance(v, float) else v) for v in r] for r in body])
    (outdir / "comparison.md").write_text(markdown(traces))
    paths = [outdir / "comparison.csv", outdir / "comparison.md"]
    if figures:
        paths += overlay_figures(traces, outdir, figs)
    return paths


def _legend_beside(ax, traces: list[Trace]):
    """One entry per case, named by the case, to the right of ``ax`` (off the data; the canvas grows to hold it)."""
    handles = ax.get_legend_handles_labels()[0]
    return ax.legend(handles, [t.name for t in traces], loc="upper left", bbox_to_anchor=(1.02, 1.0),
                     borderaxespad=0.0, fontsize=8, title="case", title_fontsize=8)


def _color(i: int) -> str:
    """A distinct colour per case (tab10, then tab20's lighter shades): more than ten cases stay apart."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if i < 10 else "tab20"]
    return matplotlib.colors.to_hex(cmap(i if i < 10 else 2 * (i - 10) % 20 + 1))


def overlay_figures(traces: list[Trace], outdir: Path, figs) -> list[Path]:
    """The three overlay figures (see the module docstring); the legends name the cases, beside the axes."""
    import matplotlib.pyplot as plt

    from .plots import _trace, wrap_title

    fig, ax = plt.subplots(figsize=(8, 4.2))
    for i, t in enumerate(traces):
        ax.semilogy(t.t, np.maximum(t.err, 1e-12), lw=1, color=_color(i), label=t.name)
    ax.set_xlabel("t / s")
    ax.set_ylabel("max_i |e_i| / rad")
    wrap_title(ax, "Tracking error per case")
    ax.grid(alpha=0.3, which="both")
    _legend_beside(ax, traces)
    paths = [figs.save(fig, outdir / "compare_tracking_error", outside=True)]

    fig, (ax, az) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [2, 1]})
    for i, t in enumerate(traces):
        _trace(ax, t.t, t.u1, _color(i), t.name, steps=True, lw=0.8)
        z = t.t <= 0.5
        az.plot(t.t[z], t.u1[z], color=_color(i), lw=0.8, drawstyle="steps-post", label=t.name)
    ax.set_xlabel("t / s")
    ax.set_ylabel("u1 / N·m")
    wrap_title(ax, "Control input, joint 1 (held steps; bands are min/max envelopes)")
    az.set_title("first 0.5 s")
    az.set_xlabel("t / s")
    for a in (ax, az):
        a.grid(alpha=0.3)
    _legend_beside(az, traces)
    paths.append(figs.save(fig, outdir / "compare_control", outside=True))

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, t in enumerate(traces):
        ax.plot(t.t, t.th0_dev, lw=1, color=_color(i), label=t.name)
    ax.set_xlabel("t / s")
    spatial = any(t.spatial for t in traces)
    ax.set_ylabel("angle of R0(0)ᵀR0(t) / rad" if spatial else "θ0 − θ0(0) / rad")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    wrap_title(ax, "Base attitude deviation")
    ax.grid(alpha=0.3)
    _legend_beside(ax, traces)
    paths.append(figs.save(fig, outdir / "compare_base_attitude", outside=True))
    return paths
