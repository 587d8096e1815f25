"""Figures of a run: the equivalents of the paper's Figs 4-10 and diagnostics.

Per case ``<c>``:

* ``joints_<c>.png``: desired (dashed) vs actual joint angles (Figs 4-6 with
  ADC off, Figs 7-9 with ADC on);
* ``base_attitude_<c>.png``: th0(t) (Fig. 10);
* ``tracking_error_<c>.png``: |e_i(t)| on a log scale;
* ``control_<c>.png``: commanded u and delivered tau;
* ``ee_path_<c>.png``: end-effector path in the inertial frame.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .dynamics import Robot  # noqa: E402
from .sim import SimResult  # noqa: E402

JOINTS = ("θ1", "θ2", "θ3")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def joints(res: SimResult, title: str, path: Path) -> Path:
    """Desired (dashed) vs actual joint angles, one panel per joint (Figs 4-9)."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(res.t, res.q_md[:, i], "k--", lw=1.2, label="desired")
        ax.plot(res.t, res.q[:, 3 + i], "C3", lw=1.0, label="actual")
        ax.set_ylabel(f"{JOINTS[i]} / rad")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best")
    axes[0].set_title(title)
    axes[-1].set_xlabel("t / s")
    return _save(fig, path)


def base_attitude(res: SimResult, title: str, path: Path) -> Path:
    """Base attitude th0(t) against th0(0), at least the ±0.01 rad band of Fig. 10."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(res.t, res.q[:, 2], "C0", label="actual θ0")
    ax.axhline(res.q[0, 2], color="k", ls="--", lw=1, label="θ0(0)")
    dev = np.abs(res.q[:, 2] - res.q[0, 2]).max()
    ax.set_ylim(res.q[0, 2] - max(0.01, 1.5 * dev), res.q[0, 2] + max(0.01, 1.5 * dev))  # Fig. 10 band ±0.01 rad
    ax.set_xlabel("t / s")
    ax.set_ylabel("θ0 / rad")
    ax.set_title(f"{title}: max |θ0 − θ0(0)| = {dev:.2e} rad")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def tracking_error(res: SimResult, title: str, path: Path) -> Path:
    """|q_m - q_md| per joint on a log scale."""
    fig, ax = plt.subplots(figsize=(7, 3.8))
    e = np.abs(res.q[:, 3:] - res.q_md)
    for i in range(3):
        ax.semilogy(res.t, np.maximum(e[:, i], 1e-12), lw=1, label=f"|e{i + 1}|")
    ax.set_xlabel("t / s")
    ax.set_ylabel("|q_m − q_md| / rad")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def control(res: SimResult, title: str, path: Path, zoom_s: float = 0.5) -> Path:
    """u and tau per joint: the whole run (left) and its first ``zoom_s`` seconds (right).

    The ADC's sgn switching chatters every step (paper.md §6 item 10), so the
    whole-run panels show an envelope; the zoom shows the switching itself.
    """
    fig, axes = plt.subplots(3, 2, figsize=(10, 7.5), sharex="col", gridspec_kw={"width_ratios": [2, 1]})
    zoom = res.t <= zoom_s
    for i in range(3):
        for ax, sel in ((axes[i, 0], slice(None)), (axes[i, 1], zoom)):
            ax.plot(res.t[sel], res.u[sel, i], "C0", lw=0.8, label="u (commanded)")
            ax.plot(res.t[sel], res.tau[sel, i], "C1", lw=0.8, label="τ (after dead zone)")
            ax.grid(alpha=0.3)
        axes[i, 0].set_ylabel(f"joint {i + 1} / N·m")
    axes[0, 0].legend(loc="upper right")
    axes[0, 0].set_title(title)
    axes[0, 1].set_title(f"first {zoom_s:g} s")
    axes[-1, 0].set_xlabel("t / s")
    axes[-1, 1].set_xlabel("t / s")
    return _save(fig, path)


def ee_path(robot: Robot, res: SimResult, title: str, path: Path) -> Path:
    """End-effector path: actual, and planned (joints at q_md, measured base pose)."""
    n = robot.n_q
    r, J = np.empty(2), np.empty(2 * n)
    actual = np.empty((res.t.size, 2))
    planned = np.empty((res.t.size, 2))
    for k in range(res.t.size):
        robot.kernels.end_effector(np.ascontiguousarray(res.q[k]), robot.p, r, J)
        actual[k] = r
        robot.kernels.end_effector(np.concatenate([res.q[k, :3], res.q_md[k]]), robot.p, r, J)
        planned[k] = r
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
    return _save(fig, path)


def case_figures(robot: Robot, res: SimResult, case: str, outdir: Path) -> list[Path]:
    """Write every figure of one case into ``outdir``; returns the paths."""
    return [
        joints(res, f"Joint angles, case {case}", outdir / f"joints_{case}.png"),
        base_attitude(res, f"Base attitude, case {case}", outdir / f"base_attitude_{case}.png"),
        tracking_error(res, f"Tracking error, case {case}", outdir / f"tracking_error_{case}.png"),
        control(res, f"Control input and torque, case {case}", outdir / f"control_{case}.png"),
        ee_path(robot, res, f"End-effector path, case {case}", outdir / f"ee_path_{case}.png"),
    ]
