"""Figures of a run: the equivalents of the paper's Figs 4-10 and diagnostics, for any chain length.

Per case ``<c>`` (extension from ``[output] format``):

* ``joints_<c>``: desired (dashed) vs actual joint angles, one panel per joint
  (Figs 4-6 with ADC off, Figs 7-9 with ADC on);
* ``base_attitude_<c>``: the deviation th0(t) - th0(0) on its own scale (Fig. 10);
* ``tracking_error_<c>``: |e_i(t)| on a log scale;
* ``control_<c>``: commanded u and delivered tau, drawn as steps (they are
  held over each step, paper.md §8.2), with a zoom on the first 0.5 s;
* ``ee_path_<c>``: end-effector path in the inertial frame.

Dense signals are decimated to a min/max envelope of at most
:data:`ENVELOPE_BINS` bins, so a figure never becomes a solid band and
plotting stays a small share of a run.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .dynamics import N_BASE, Robot  # noqa: E402
from .sim import SimResult  # noqa: E402

ENVELOPE_BINS = 800
"""Above twice this many samples a signal is drawn as its per-bin min/max envelope."""
FORMATS = ("png", "pdf", "svg")


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS):
    """Per-bin minimum and maximum of ``y`` over ``t``.

    Parameters
    ----------
    t, y : ndarray, shape (n,)
    bins : int

    Returns
    -------
    t_bin, y_min, y_max : ndarray, shape (m,)
        ``m = bins`` when ``n > 2 bins``; otherwise the samples themselves
        (``y_min = y_max = y``).  Every sample lies inside its bin's range.
    """
    n = t.size
    if n <= 2 * bins:
        return t, y, y
    edges = np.linspace(0, n, bins + 1).astype(int)
    t_bin = t[edges[:-1]]
    return t_bin, np.minimum.reduceat(y, edges[:-1]), np.maximum.reduceat(y, edges[:-1])


def _trace(ax, t, y, color, label=None, steps=False, **kw):
    """A line, or its min/max band when dense; ``steps`` draws a zero-order hold."""
    tb, lo, hi = envelope(t, y)
    if tb is t:
        ax.plot(t, y, color=color, label=label, drawstyle="steps-post" if steps else "default", **kw)
    else:
        ax.fill_between(tb, lo, hi, color=color, alpha=0.45, lw=0, step="post" if steps else None, label=label)


class Figures:
    """Writes figures in one format and resolution.

    Parameters
    ----------
    fmt : {"png", "pdf", "svg"}
    dpi : float
        Raster resolution (PNG) [dots per inch].
    """

    def __init__(self, fmt: str = "png", dpi: float = 110.0):
        if fmt not in FORMATS:
            raise ValueError(f"format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
        self.fmt, self.dpi = fmt, float(dpi)

    def save(self, fig, path: Path) -> Path:
        """Save ``fig`` as ``path`` plus this object's extension and close it."""
        path = path.with_suffix(f".{self.fmt}")
        fig.tight_layout()
        fig.savefig(path, dpi=self.dpi)
        plt.close(fig)
        return path


def _joint_axes(n: int, width: float = 7.0, cols: int = 1, **kw):
    fig, axes = plt.subplots(n, cols, figsize=(width, 1.0 + 2.1 * n), sharex="col", squeeze=False, **kw)
    return fig, axes


def joints(res: SimResult, title: str, path: Path, figs: Figures) -> Path:
    """Desired (dashed) vs actual joint angles, one panel per joint (Figs 4-9)."""
    n = res.q_md.shape[1]
    fig, axes = _joint_axes(n)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(res.t, res.q_md[:, i], "k--", lw=1.2, label="desired")
        ax.plot(res.t, res.q[:, N_BASE + i], "C3", lw=1.0, label="actual")
        ax.set_ylabel(f"θ{i + 1} / rad")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best")
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t / s")
    return figs.save(fig, path)


def base_attitude(res: SimResult, title: str, path: Path, figs: Figures) -> Path:
    """Base attitude deviation th0(t) - th0(0) on its own scale, with the ±0.01 rad band of Fig. 10 noted."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    dev = res.q[:, 2] - res.q[0, 2]
    worst = float(np.abs(dev).max())
    ax.plot(res.t, dev, "C0", lw=1.0)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("t / s")
    ax.set_ylabel("θ0 − θ0(0) / rad")
    ax.set_title(f"{title}\nmax |θ0 − θ0(0)| = {worst:.2e} rad (paper's band: ±0.01 rad)")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.grid(alpha=0.3)
    return figs.save(fig, path)


def tracking_error(res: SimResult, title: str, path: Path, figs: Figures) -> Path:
    """|q_m - q_md| per joint on a log scale."""
    fig, ax = plt.subplots(figsize=(7, 3.8))
    e = np.abs(res.q[:, N_BASE:] - res.q_md)
    for i in range(e.shape[1]):
        ax.semilogy(res.t, np.maximum(e[:, i], 1e-12), lw=1, label=f"|e{i + 1}|")
    ax.set_xlabel("t / s")
    ax.set_ylabel("|q_m − q_md| / rad")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3, which="both")
    return figs.save(fig, path)


def control(res: SimResult, title: str, path: Path, figs: Figures, zoom_s: float = 0.5) -> Path:
    """u and tau per joint as held steps: the whole run (envelope, left) and its first ``zoom_s`` seconds (right)."""
    n = res.u.shape[1]
    fig, axes = _joint_axes(n, width=10, cols=2, gridspec_kw={"width_ratios": [2, 1]})
    zoom = res.t <= zoom_s
    for i in range(n):
        for ax, sel in ((axes[i, 0], slice(None)), (axes[i, 1], zoom)):
            _trace(ax, res.t[sel], res.u[sel, i], "C0", "u (commanded)", steps=True, lw=0.8)
            _trace(ax, res.t[sel], res.tau[sel, i], "C1", "τ (after dead zone)", steps=True, lw=0.8)
            ax.grid(alpha=0.3)
        axes[i, 0].set_ylabel(f"joint {i + 1} / N·m")
    axes[0, 0].legend(loc="upper right")
    axes[0, 0].set_title(title)
    axes[0, 1].set_title(f"first {zoom_s:g} s")
    axes[-1, 0].set_xlabel("t / s")
    axes[-1, 1].set_xlabel("t / s")
    return figs.save(fig, path)


def ee_path(robot: Robot, res: SimResult, title: str, path: Path, figs: Figures) -> Path:
    """End-effector path: actual, and planned (joints at q_md, measured base pose)."""
    actual = np.array([robot.end_effector(q) for q in res.q])
    planned = np.array([robot.end_effector(np.concatenate([q[:N_BASE], qm])) for q, qm in zip(res.q, res.q_md)])
    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot(planned[:, 0], planned[:, 1], "k--", lw=1.2, label="planned")
    ax.plot(actual[:, 0], actual[:, 1], "C3", lw=1, label="actual")
    ax.plot(*actual[0], "go", label="start")
    ax.plot(*actual[-1], "rs", label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x / m")
    ax.set_ylabel("y / m")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    return figs.save(fig, path)


def case_figures(robot: Robot, res: SimResult, case: str, outdir: Path, description: str | None = None,
                 figs: Figures | None = None) -> list[Path]:
    """Write every figure of one case into ``outdir``; returns the paths.

    Parameters
    ----------
    robot : Robot
    res : SimResult
    case : str
        Case name, used in the file names.
    outdir : Path
    description : str, optional
        What the case is (e.g. "NFTSM + ADC, paper RNS planner"); the
        figure titles use it, and fall back to the case name.
    figs : Figures, optional
        Format and resolution; PNG at 110 dpi by default.
    """
    figs = figs or Figures()
    what = description or f"case {case}"
    return [
        joints(res, f"Joint angles: {what}", outdir / f"joints_{case}", figs),
        base_attitude(res, f"Base attitude: {what}", outdir / f"base_attitude_{case}", figs),
        tracking_error(res, f"Tracking error: {what}", outdir / f"tracking_error_{case}", figs),
        control(res, f"Control input and torque: {what}", outdir / f"control_{case}", figs),
        ee_path(robot, res, f"End-effector path: {what}", outdir / f"ee_path_{case}", figs),
    ]
