"""Figures of a run: the equivalents of the paper's Figs 4-10 and diagnostics, for any chain length.

Per case ``<c>`` (extension from ``[output] format``):

* ``joints_<c>``: desired (dashed) vs actual joint angles, one panel per joint
  (Figs 4-6 with ADC off, Figs 7-9 with ADC on);
* ``base_attitude_<c>``: the deviation th0(t) - th0(0) on its own scale (Fig. 10);
* ``tracking_error_<c>``: ``|e_i(t)|`` on a log scale;
* ``control_<c>``: commanded u and delivered tau, drawn as steps (they are
  held over each step, theory.md §1), with a zoom on the first 0.5 s;
* ``ee_path_<c>``: end-effector path in the inertial frame.

Dense signals are decimated to a min/max envelope of at most
:data:`ENVELOPE_BINS` bins, so a figure never becomes a solid band and
plotting stays a small share of a run.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..model.robot import N_BASE, Robot  # noqa: E402
from ..sim.reference import SimResult  # noqa: E402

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

    def save(self, fig, path: Path, outside: bool = False) -> Path:
        """Save ``fig`` as ``path`` plus this object's extension and close it.

        ``outside``: the canvas grows to hold artists placed outside the axes
        (a legend beside the data), so nothing is cut.
        """
        path = path.with_suffix(f".{self.fmt}")
        fig.tight_layout()
        fig.savefig(path, dpi=self.dpi, **({"bbox_inches": "tight", "pad_inches": 0.1} if outside else {}))
        plt.close(fig)
        return path


CHAR_WIDTH_EM = 0.55
"""Mean glyph width of the title font relative to its size (DejaVu Sans runs about 0.55-0.6)."""


def wrap_title(ax, text: str, fontsize: float | None = None):
    """Set ``text`` as the title of ``ax``, wrapped to the axes' width so that nothing is cut.

    Each line of ``text`` is wrapped at spaces to the number of characters
    the axes can hold at ``fontsize`` (default: the axes title size).
    """
    size = fontsize or plt.rcParams["axes.titlesize"]
    if isinstance(size, str):
        size = matplotlib.font_manager.FontProperties(size=size).get_size_in_points()
    fig = ax.get_figure()
    width_pt = ax.get_position().width * fig.get_figwidth() * 72.0
    chars = max(20, int(width_pt / (CHAR_WIDTH_EM * size)))
    lines = [textwrap.fill(line, chars, break_long_words=False) for line in text.split("\n")]
    return ax.set_title("\n".join(lines), fontsize=size)


def _joint_axes(n: int, width: float = 7.0, cols: int = 1, **kw):
    fig, axes = plt.subplots(n, cols, figsize=(width, 1.0 + 2.1 * n), sharex="col", squeeze=False, **kw)
    return fig, axes


def joints(res: SimResult, title: str, path: Path, figs: Figures) -> Path:
    """Desired (dashed) vs actual joint angles, one panel per joint (Figs 4-9)."""
    from .spatial_output import base_offsets

    n, bq = res.q_md.shape[1], base_offsets(res)[0]
    fig, axes = _joint_axes(n)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(res.t, res.q_md[:, i], "k--", lw=1.2, label="desired")
        ax.plot(res.t, res.q[:, bq + i], "C3", lw=1.0, label="actual")
        ax.set_ylabel(f"θ{i + 1} / rad")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best")
    wrap_title(axes[0, 0], title)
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
    wrap_title(ax, f"{title}\nmax |θ0 − θ0(0)| = {worst:.2e} rad (paper's band: ±0.01 rad)")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.grid(alpha=0.3)
    return figs.save(fig, path)


def tracking_error(res: SimResult, title: str, path: Path, figs: Figures) -> Path:
    """``|q_m - q_md|`` per joint on a log scale."""
    from .spatial_output import base_offsets

    fig, ax = plt.subplots(figsize=(7, 3.8))
    e = np.abs(res.q[:, base_offsets(res)[0]:] - res.q_md)
    for i in range(e.shape[1]):
        ax.semilogy(res.t, np.maximum(e[:, i], 1e-12), lw=1, label=f"|e{i + 1}|")
    ax.set_xlabel("t / s")
    ax.set_ylabel("|q_m − q_md| / rad")
    wrap_title(ax, title)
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
    wrap_title(axes[0, 0], title)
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
    wrap_title(ax, title, fontsize=10)  # a narrow figure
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
    from .spatial_output import is_spatial_result

    if is_spatial_result(res):  # the base attitude of R0(0)^T R0(t) and the arm in 3-D (spatial_plots)
        from . import spatial_plots

        return [
            spatial_plots.joints(res, f"Joint angles: {what}", outdir / f"joints_{case}", figs),
            spatial_plots.base_attitude(res, f"Base attitude: {what}", outdir / f"base_attitude_{case}", figs),
            spatial_plots.tracking_error(res, f"Tracking error: {what}", outdir / f"tracking_error_{case}", figs),
            spatial_plots.control(res, f"Control input and torque: {what}", outdir / f"control_{case}", figs),
            spatial_plots.arm3d(robot, res, f"Arm and end-effector path: {what}", outdir / f"arm3d_{case}", figs),
        ]
    return [
        joints(res, f"Joint angles: {what}", outdir / f"joints_{case}", figs),
        base_attitude(res, f"Base attitude: {what}", outdir / f"base_attitude_{case}", figs),
        tracking_error(res, f"Tracking error: {what}", outdir / f"tracking_error_{case}", figs),
        control(res, f"Control input and torque: {what}", outdir / f"control_{case}", figs),
        ee_path(robot, res, f"End-effector path: {what}", outdir / f"ee_path_{case}", figs),
    ]


# ------------------------------------------------------------------ capture
def _arm_lines(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Polyline base CoM -> joints -> tip, shape (n + 2, 2) [m]."""
    pts = robot.points(q)
    return np.array([pts["C0"]] + [pts[f"O{i}"] for i in range(1, robot.n_joints + 1)] + [pts["E"]])


def _base_outline(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Base as a circle of radius l0 about its CoM (joint 1 on the rim) plus a radius to joint 1, shape (66, 2) [m]."""
    a = robot.p[0]
    ang = q[2] + np.linspace(0.0, 2 * np.pi, 64)
    rim = q[:2] + a * np.column_stack([np.cos(ang), np.sin(ang)])
    return np.vstack([rim, q[:2], rim[0]])


def _target_outline(target, t: float) -> np.ndarray:
    """Square target body with the grasp point on its edge, closed, shape (5, 2) [m]."""
    r = np.hypot(*target.grasp_offset) or 0.1
    a = target.spin * t
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * r / np.sqrt(2)
    c0 = np.asarray(target.center) + np.asarray(target.velocity) * t
    phi = np.arctan2(target.grasp_offset[1], target.grasp_offset[0]) - np.pi / 4 + a
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    return c0 + corners @ R.T


def capture_workspace(robot: Robot, res: SimResult, planner, title: str, path: Path, figs: Figures,
                      snapshots: int = 5) -> Path:
    """Workspace view of a capture: base and arm at a few instants, target outline, grasp-point and end-effector paths."""
    tgt = planner.target
    ee = np.array([robot.end_effector(q) for q in res.q])
    pg = tgt.grasp(res.t)[0]
    pd = tgt.desired(res.t, planner.d0)[0]
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(pg[:, 0], pg[:, 1], "C1", lw=1.2, label="grasp point p_g(t)")
    ax.plot(pd[:, 0], pd[:, 1], "k--", lw=1.0, label="desired path p_d(t)")
    ax.plot(ee[:, 0], ee[:, 1], "C3", lw=1.0, label="end effector")
    kc = min(int(round(tgt.capture_time / (res.t[1] - res.t[0]))), res.t.size - 1)
    ks = sorted(set(np.linspace(0, kc, snapshots - 1).astype(int).tolist() + [res.t.size - 1]))
    for i, k in enumerate(ks):
        shade = 0.25 + 0.75 * i / max(len(ks) - 1, 1)
        arm = _arm_lines(robot, res.q[k])
        ax.plot(arm[:, 0], arm[:, 1], "-o", color=(0.1, 0.2, 0.6, shade), ms=3, lw=2)
        ax.plot(*_base_outline(robot, res.q[k]).T, color=(0.3, 0.3, 0.3, shade), lw=1)
        ax.plot(*_target_outline(tgt, res.t[k]).T, color=(0.8, 0.4, 0.0, shade), lw=1)
        ax.annotate(f"{res.t[k]:.0f} s", arm[-1], textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.plot(*pg[kc], "k*", ms=10, label=f"capture, t = {res.t[kc]:.3g} s")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x / m")
    ax.set_ylabel("y / m")
    wrap_title(ax, title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return figs.save(fig, path)


def capture_distance(robot: Robot, res: SimResult, planner, title: str, path: Path, figs: Figures) -> Path:
    """Relative distance ``|r_E - p_g|`` and relative speed ``|v_E - pd_g|`` on a log scale, capture time marked."""
    from .metrics import end_effector_motion

    tgt = planner.target
    ee, vee = end_effector_motion(robot, res.q, res.qd)
    pg, vg, _ = tgt.grasp(res.t)
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for ax, y, lab in ((axes[0], np.linalg.norm(ee - pg, axis=1), "|r_E − p_g| / m"),
                       (axes[1], np.linalg.norm(vee - vg, axis=1), "|v_E − ṗ_g| / (m/s)")):
        ax.semilogy(res.t, np.maximum(y, 1e-12), "C0", lw=1)
        ax.axvline(tgt.capture_time, color="k", ls="--", lw=0.8, label="capture_time")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(loc="best")
    wrap_title(axes[0], title)
    axes[1].set_xlabel("t / s")
    return figs.save(fig, path)


def capture_animation(robot: Robot, res: SimResult, planner, path: Path, fps: float = 5.0,
                      sim_seconds_per_frame: float = 1.0, dpi: float = 80.0) -> Path:
    """``capture_<case>.gif``: every link, the base, the target and the grasp point, one frame per
    ``sim_seconds_per_frame`` of simulated time, through matplotlib's PillowWriter (no external binary).

    Parameters
    ----------
    robot : Robot
    res : SimResult
    planner : CapturePlanner
    path : Path
        Output file (``.gif``).
    fps : float
        Frames per second of the GIF.
    sim_seconds_per_frame : float
        Simulated time between frames [s].
    dpi : float
    """
    from matplotlib.animation import FuncAnimation, PillowWriter
    from .spatial_output import is_spatial_result

    if is_spatial_result(res):
        from . import spatial_plots

        return spatial_plots.capture_animation(robot, res, planner, path, fps, sim_seconds_per_frame, dpi)
    tgt = planner.target
    h = res.t[1] - res.t[0]
    step = max(1, int(round(sim_seconds_per_frame / h)))
    ks = list(range(0, res.t.size, step))
    if ks[-1] != res.t.size - 1:
        ks.append(res.t.size - 1)
    ee = np.array([robot.end_effector(q) for q in res.q[::max(1, step // 10)]])
    pg = tgt.grasp(res.t)[0]
    arms = [_arm_lines(robot, res.q[k]) for k in ks]
    allpts = np.vstack([np.vstack(arms), pg, *[_base_outline(robot, res.q[k]) for k in (0, ks[-1])]])
    lo, hi = allpts.min(axis=0) - 0.3, allpts.max(axis=0) + 0.3
    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.plot(pg[:, 0], pg[:, 1], "C1", lw=0.8, alpha=0.6)
    (trail,) = ax.plot([], [], "C3", lw=0.8)
    (arm_line,) = ax.plot([], [], "-o", color="C0", lw=2.5, ms=4)
    (base_line,) = ax.plot([], [], "k", lw=1.2)
    (tgt_line,) = ax.plot([], [], color="C1", lw=1.5)
    (grasp_pt,) = ax.plot([], [], "C1*", ms=10)
    label = ax.set_title("")

    def draw(i):
        k = ks[i]
        arm_line.set_data(arms[i][:, 0], arms[i][:, 1])
        base_line.set_data(*_base_outline(robot, res.q[k]).T)
        tgt_line.set_data(*_target_outline(tgt, res.t[k]).T)
        grasp_pt.set_data([pg[k, 0]], [pg[k, 1]])
        n_tr = max(1, int(k / max(1, step // 10)))
        trail.set_data(ee[:n_tr, 0], ee[:n_tr, 1])
        label.set_text(f"t = {res.t[k]:5.1f} s  |r_E − p_g| = {np.linalg.norm(arms[i][-1] - pg[k]) * 1e3:.2f} mm")
        return arm_line, base_line, tgt_line, grasp_pt, trail, label

    anim = FuncAnimation(fig, draw, frames=len(ks), blit=False)
    path = Path(path).with_suffix(".gif")
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return path


def capture_figures(robot: Robot, res: SimResult, planner, case: str, outdir: Path, description: str | None = None,
                    figs: Figures | None = None) -> list[Path]:
    """The capture figures of one case: ``capture_workspace_<case>`` and ``capture_distance_<case>``.

    Parameters
    ----------
    robot : Robot
    res : SimResult
    planner : CapturePlanner
    case : str
    outdir : Path
    description : str, optional
    figs : Figures, optional
    """
    figs = figs or Figures()
    what = description or f"case {case}"
    from .spatial_output import is_spatial_result

    if is_spatial_result(res):  # the workspace in 3-D (spatial_plots); the distances are family-independent
        from . import spatial_plots

        return [
            spatial_plots.capture_workspace(robot, res, planner, f"Capture: {what}", outdir / f"capture_workspace_{case}", figs),
            capture_distance(robot, res, planner, f"Relative motion: {what}", outdir / f"capture_distance_{case}", figs),
        ]
    return [
        capture_workspace(robot, res, planner, f"Capture: {what}", outdir / f"capture_workspace_{case}", figs),
        capture_distance(robot, res, planner, f"Relative motion: {what}", outdir / f"capture_distance_{case}", figs),
    ]
