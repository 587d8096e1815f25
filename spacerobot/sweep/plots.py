"""Figures of a sweep (``python -m spacerobot.sweep``).

* one grid axis: ``grid_<key>.png``, the tracking error after ``metrics.settle_after`` and the base
  attitude deviation against the axis (with Monte Carlo: median and 5-95 %
  band over the samples of each grid point);
* two grid axes: ``heatmap.png``, the same two metrics as heatmaps (median
  over samples);
* Monte Carlo: ``mc_histograms.png`` and ``mc_ecdf.png`` of the tracking
  error, the attitude deviation and the peak ``|u|``, with the thresholds and the
  fraction of cases within them (Wilson 95 % interval).

Diverged cases are left out of the metric plots and count as outside the
thresholds.  Grids of three or more axes get no grid figure.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

METRICS = (
    ("tracking_error_after_settle_rad", "max_i |e_i| after metrics.settle_after [rad]", "tracking_rad"),
    ("base_attitude_max_deviation_rad", "max base attitude deviation [rad]", "attitude_rad"),
    ("peak_abs_u_Nm", "max_i peak |u_i| [N m]", None),
)


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


def _label(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def _per_point(sw, metrics, name):
    """Values of metric ``name`` grouped by grid point, in grid order."""
    groups: dict[int, list[float]] = {}
    for sc, m in zip(sw.cases, metrics):
        groups.setdefault(sc.grid_point, []).append(m[name])
    return [np.array(groups[g], float) for g in sorted(groups)]


def _median(a: np.ndarray) -> float:
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else math.nan


def grid_1d(sw, metrics, rep, path: Path) -> None:
    """Tracking error and attitude deviation against the single grid axis."""
    key, values = sw.axes[0]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    x = np.array(values, float) if numeric else np.arange(len(values))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (name, label, thr) in zip(axes, METRICS[:2]):
        groups = _per_point(sw, metrics, name)
        med = np.array([_median(g) for g in groups])
        if sw.samples:
            lo = np.array([np.nanpercentile(g, 5) if np.isfinite(g).any() else np.nan for g in groups])
            hi = np.array([np.nanpercentile(g, 95) if np.isfinite(g).any() else np.nan for g in groups])
            ax.fill_between(x, lo, hi, alpha=0.25, label="5-95 %")
        ax.plot(x, med, "o-", label="median" if sw.samples else None)
        ax.axhline(sw.report[thr], color="r", ls="--", lw=1, label=f"threshold {sw.report[thr]:g}")
        if np.isfinite(med).any() and np.nanmin(med) > 0:
            ax.set_yscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        if not numeric:
            ax.set_xticks(x, [_label(v) for v in values], rotation=30, ha="right")
        elif np.all(x > 0) and x.max() / x.min() > 50 and np.isfinite(med).any():
            ax.set_xscale("log")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    _save(fig, path)


def heatmap(sw, metrics, rep, path: Path) -> None:
    """log10 of the tracking error and attitude deviation over the two grid axes (median over samples)."""
    (k1, v1), (k2, v2) = sw.axes[:2]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, (name, label, _) in zip(axes, METRICS[:2]):
        med = np.array([_median(g) for g in _per_point(sw, metrics, name)]).reshape(len(v1), len(v2))
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.log10(med)
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        for i in range(len(v1)):
            for j in range(len(v2)):
                ax.text(j, i, "div." if not np.isfinite(med[i, j]) else f"{med[i, j]:.2g}", ha="center",
                        va="center", fontsize=7, color="w")
        ax.set_xticks(range(len(v2)), [_label(v) for v in v2], rotation=30, ha="right", fontsize=8)
        ax.set_yticks(range(len(v1)), [_label(v) for v in v1], fontsize=8)
        ax.set_xlabel(k2)
        ax.set_ylabel(k1)
        ax.set_title(f"log10 {label}", fontsize=9)
        fig.colorbar(im, ax=ax)
    _save(fig, path)


def _mc_panels(sw, metrics, rep, path: Path, kind: str) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, (name, label, thr) in zip(axes, METRICS):
        a = np.array([m[name] for m in metrics], float)
        a = a[np.isfinite(a)]
        if a.size:
            positive = bool(np.all(a > 0))
            if kind == "hist":
                bins = np.geomspace(a.min(), a.max(), 40) if positive and a.max() > a.min() else 40
                ax.hist(a, bins=bins)
                ax.set_ylabel("cases")
            else:
                s = np.sort(a)
                ax.step(s, np.arange(1, s.size + 1) / len(metrics), where="post")
                ax.set_ylabel("fraction of all cases ≤ x")
                ax.set_ylim(0, 1.02)
            if positive and (a.max() > 10 * a.min() or thr is not None):
                ax.set_xscale("log")
        if thr is not None:
            t = sw.report[thr]
            w = rep["tracking" if thr == "tracking_rad" else "attitude"]
            lo, hi = w["ci95_wilson"]
            ax.axvline(t, color="r", ls="--", lw=1)
            ax.set_title(f"≤ {t:g}: {w['fraction']:.3f} (95 % CI {lo:.3f}-{hi:.3f})", fontsize=9)
        ax.set_xlabel(label)
        ax.grid(True, which="both", alpha=0.3)
    diverged = sum(1 for m in metrics if not np.isfinite(m["base_attitude_max_deviation_rad"]))
    fig.suptitle(f"Monte Carlo, {len(metrics)} cases ({diverged} diverged or missing)", fontsize=10)
    _save(fig, path)


def mc_histograms(sw, metrics, rep, path: Path) -> None:
    """Histograms of the main metrics over all Monte Carlo cases."""
    _mc_panels(sw, metrics, rep, path, "hist")


def mc_ecdf(sw, metrics, rep, path: Path) -> None:
    """Empirical CDFs of the main metrics over all Monte Carlo cases."""
    _mc_panels(sw, metrics, rep, path, "ecdf")


def planned_figures(sw) -> dict:
    """``{file name: draw(sw, metrics, report, path)}`` for this sweep's shape."""
    figs = {}
    if len(sw.axes) == 1:
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in sw.axes[0][0])
        figs[f"grid_{safe}.png"] = grid_1d
    elif len(sw.axes) == 2:
        figs["heatmap.png"] = heatmap
    if sw.samples:
        figs["mc_histograms.png"] = mc_histograms
        figs["mc_ecdf.png"] = mc_ecdf
    return figs
