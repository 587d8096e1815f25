"""Figures of a spatial run (docs/theory.md §10): the arm in 3-D, the base attitude deviation.

Per case ``<c>``, besides the family-independent ``joints_<c>``,
``tracking_error_<c>`` and ``control_<c>`` of :mod:`spacerobot.study.plots`:

* ``arm3d_<c>``: the base (its frame's axes and a box through its CoM) and the
  arm at a few instants, shaded from light (t = 0) to dark (t = T), with the
  end-effector path (actual, and planned: joints at q_md);
* ``base_attitude_<c>``: the angle of ``R0(0)^T R0(t)`` (the base attitude
  deviation) and the components of its rotation vector.

Paths are decimated to at most :data:`PATH_POINTS` samples and the arm is
drawn at :data:`SNAPSHOTS` instants, so the figures of a 66 s case take well
under a second.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import Figures, plt, wrap_title
from .spatial_output import attitude_rotvec, spatial_attitude

SNAPSHOTS = 4
"""Instants at which the arm is drawn in ``arm3d_<case>``."""
PATH_POINTS = 600
"""Most samples of a path drawn in 3-D."""


def arm_points(robot, q: np.ndarray) -> np.ndarray:
    """Polyline base origin -> joint 1 .. joint n -> end effector, shape (n + 2, 3) [m], inertial frame."""
    poses = robot.body_poses(q)
    return np.array([o for o, _ in poses] + [robot.end_effector(q)])


def _decimate(k: int, limit: int = PATH_POINTS) -> np.ndarray:
    return np.unique(np.r_[np.arange(0, k, max(1, k // limit)), k - 1])


def _box(o: np.ndarray, R: np.ndarray, half: float) -> list[np.ndarray]:
    """The 12 edges of a cube of half-width ``half`` centred at ``o``, axes ``R``."""
    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half
    pts = o + c @ R.T
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return [pts[[a, b]] for a, b in edges]


def arm3d(robot, res, title: str, path: Path, figs: Figures, snapshots: int = SNAPSHOTS) -> Path:
    """The arm in 3-D at a few instants, the base and the end-effector path (actual and planned)."""
    m = res.t.size
    idx = _decimate(m)
    ee = np.array([robot.end_effector(res.q[k]) for k in idx])
    planned = np.array([robot.end_effector(np.r_[res.q[k, :7], res.q_md[k]]) for k in idx])
    ks = sorted(set(np.linspace(0, m - 1, snapshots).astype(int).tolist()))
    arms = [arm_points(robot, res.q[k]) for k in ks]
    o0, R0 = robot.body_poses(res.q[0])[0]
    # a box through joint 1's mounting point (joint 1 on its surface when it sits on a face or an edge)
    half = max(float(np.abs(R0.T @ (arms[0][1] - arms[0][0])).max()), 0.05)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for i, (k, arm) in enumerate(zip(ks, arms)):
        shade = 0.3 + 0.7 * i / max(len(ks) - 1, 1)
        ax.plot(arm[:, 0], arm[:, 1], arm[:, 2], "-o", color=(0.1, 0.2, 0.6, shade), ms=3, lw=2,
                label="arm at t = " + ", ".join(f"{res.t[j]:.3g}" for j in ks) + " s" if i == len(ks) - 1 else None)
        o, R = robot.body_poses(res.q[k])[0]
        for edge in _box(o, R, half):
            ax.plot(edge[:, 0], edge[:, 1], edge[:, 2], color=(0.3, 0.3, 0.3, shade), lw=0.8)
    for j, c in enumerate(("r", "g", "b")):  # the base frame at t = 0
        ax.plot(*np.c_[o0, o0 + 1.5 * half * R0[:, j]], color=c, lw=1.5)
    ax.plot(planned[:, 0], planned[:, 1], planned[:, 2], "k--", lw=1.0, label="end effector, planned")
    ax.plot(ee[:, 0], ee[:, 1], ee[:, 2], "C3", lw=1.2, label="end effector, actual")
    ax.plot(*ee[0], "go", ms=5, label="start")
    ax.plot(*ee[-1], "rs", ms=5, label="end")
    _cube_view(ax, np.vstack([*arms, ee]), pad=half)
    ax.legend(loc="upper left", fontsize=7)
    wrap_title(ax, title, fontsize=10)
    return figs.save(fig, path)


def base_attitude(res, title: str, path: Path, figs: Figures) -> Path:
    """The base attitude deviation: the angle of ``R0(0)^T R0(t)`` and its rotation vector's components."""
    angle = spatial_attitude(res)
    rv = attitude_rotvec(res.q[:, 3:7])
    fig, (ax, az) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    ax.plot(res.t, angle, "C0", lw=1.0)
    ax.set_ylabel("angle of R0(0)ᵀR0(t) / rad")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    wrap_title(ax, f"{title}\nmax angle = {float(angle.max()):.2e} rad")
    for j, c in enumerate("xyz"):
        az.plot(res.t, rv[:, j], lw=1.0, label=f"rotation vector {c}")
    az.axhline(0.0, color="k", lw=0.8)
    az.set_ylabel("rad (initial base frame)")
    az.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    az.legend(loc="upper right", fontsize=8)  # a fixed place: "best" searches every sample
    az.set_xlabel("t / s")
    for a in (ax, az):
        a.grid(alpha=0.3)
    return figs.save(fig, path)


def joints(res, title: str, path: Path, figs: Figures) -> Path:
    """Desired (dashed) and actual joint angles, every joint in one panel (a 7-joint arm in 7 panels is slow to draw)."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in range(res.q_md.shape[1]):
        ax.plot(res.t, res.q_md[:, i], "--", color=f"C{i}", lw=1.2)
        ax.plot(res.t, res.q[:, 7 + i], "-", color=f"C{i}", lw=0.9, alpha=0.8, label=f"θ{i + 1}")
    ax.plot([], [], "k--", lw=1.2, label="desired")
    ax.plot([], [], "k-", lw=0.9, label="actual")
    ax.set_xlabel("t / s")
    ax.set_ylabel("θ / rad")
    ax.legend(loc="upper left", fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    wrap_title(ax, title)
    return figs.save(fig, path)


def control(res, title: str, path: Path, figs: Figures, zoom_s: float = 0.5) -> Path:
    """u of every joint (held steps; min/max envelopes when dense) over the run and its first ``zoom_s`` s, and τ − u."""
    from .plots import _trace

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [2, 1]})
    zoom = res.t <= zoom_s
    for i in range(res.u.shape[1]):
        _trace(axes[0], res.t, res.u[:, i], f"C{i}", f"u{i + 1}", steps=True, lw=0.8)
        _trace(axes[1], res.t[zoom], res.u[zoom, i], f"C{i}", None, steps=True, lw=0.8)
        axes[1].plot(res.t[zoom], res.tau[zoom, i], ":", color=f"C{i}", lw=0.8, drawstyle="steps-post")
    axes[0].set_ylabel("u (commanded) / N·m")
    axes[1].set_title(f"first {zoom_s:g} s (dotted: τ after the dead zone)")
    for a in axes:
        a.set_xlabel("t / s")
        a.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    wrap_title(axes[0], title)
    return figs.save(fig, path)


def tracking_error(res, title: str, path: Path, figs: Figures) -> Path:
    """``|q_m - q_md|`` per joint on a log scale, drawn as its per-bin maximum when dense (the upper envelope)."""
    from .plots import envelope

    fig, ax = plt.subplots(figsize=(7, 3.8))
    e = np.abs(res.q[:, 7:] - res.q_md)
    top = float(e.max()) if e.size and np.isfinite(e).all() and e.max() > 0 else 1.0
    floor = top * 1e-8  # eight decades below the worst error: a dozen decades of minor ticks draw slowly
    for i in range(e.shape[1]):
        tb, _, hi = envelope(res.t, e[:, i])
        ax.semilogy(tb, np.maximum(hi, floor), lw=1, label=f"|e{i + 1}|")
    ax.set_ylim(floor, top * 2)
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0e}"))  # plain text: mathtext labels lay out slowly
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("t / s")
    ax.set_ylabel("|q_m − q_md| / rad")
    wrap_title(ax, title)
    ax.legend(loc="lower left", fontsize=7, ncol=4)
    ax.grid(alpha=0.3)
    return figs.save(fig, path)


def _cube_view(ax, pts: np.ndarray, pad: float = 0.2) -> None:
    """Equal-aspect 3-D limits around ``pts`` (m), ``pad`` (m) beyond their largest extent, axes labelled."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, span = (lo + hi) / 2, max(float((hi - lo).max()), 1e-3) / 2 + pad
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_zlim(mid[2] - span, mid[2] + span)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x / m")
    ax.set_ylabel("y / m")
    ax.set_zlabel("z / m")


def capture_workspace(robot, res, planner, title: str, path: Path, figs: Figures, snapshots: int = SNAPSHOTS) -> Path:
    """A spatial capture in 3-D: the arm at a few instants, the grasp point's path p_g(t), the closing path p_d(t) and the end effector."""
    tgt = planner.target
    m = res.t.size
    idx = _decimate(m)
    t = res.t[idx]
    ee = np.array([robot.end_effector(res.q[k]) for k in idx])
    pg = tgt.grasp(t)[0]
    pd = tgt.desired(t, planner.d0)[0]
    kc = min(int(round(tgt.capture_time / (res.t[1] - res.t[0]))), m - 1)
    ks = sorted(set(np.linspace(0, kc, max(snapshots - 1, 1)).astype(int).tolist() + [m - 1]))
    arms = [arm_points(robot, res.q[k]) for k in ks]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for i, arm in enumerate(arms):
        shade = 0.3 + 0.7 * i / max(len(arms) - 1, 1)
        ax.plot(arm[:, 0], arm[:, 1], arm[:, 2], "-o", color=(0.1, 0.2, 0.6, shade), ms=3, lw=2,
                label="arm at t = " + ", ".join(f"{res.t[j]:.3g}" for j in ks) + " s" if i == len(arms) - 1 else None)
    o0, R0 = robot.body_poses(res.q[0])[0]
    half = max(float(np.abs(R0.T @ (arms[0][1] - arms[0][0])).max()), 0.05)  # the base box, as in arm3d
    for edge in _box(o0, R0, half):
        ax.plot(edge[:, 0], edge[:, 1], edge[:, 2], color=(0.3, 0.3, 0.3, 0.6), lw=0.8)
    ax.plot(pg[:, 0], pg[:, 1], pg[:, 2], "C1", lw=1.2, label="grasp point p_g(t)")
    ax.plot(pd[:, 0], pd[:, 1], pd[:, 2], "k--", lw=1.0, label="closing path p_d(t)")
    ax.plot(ee[:, 0], ee[:, 1], ee[:, 2], "C3", lw=1.0, label="end effector")
    gc = tgt.grasp(res.t[kc])[0]
    ax.plot(*np.reshape(gc, 3), "k*", ms=10, label=f"capture, t = {res.t[kc]:.3g} s")
    _cube_view(ax, np.vstack([*arms, pg, ee, o0 + half, o0 - half]), pad=0.1)
    ax.legend(loc="upper left", fontsize=7)
    wrap_title(ax, title, fontsize=10)
    return figs.save(fig, path)


def capture_animation(robot, res, planner, path: Path, fps: float = 5.0, sim_seconds_per_frame: float = 1.0,
                      dpi: float = 70.0) -> Path:
    """``capture_<case>.gif`` of a spatial capture: the arm in 3-D, the grasp point and the end-effector trail,
    one frame per ``sim_seconds_per_frame`` of simulated time (matplotlib's PillowWriter)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    tgt = planner.target
    h = res.t[1] - res.t[0]
    step = max(1, int(round(sim_seconds_per_frame / h)))
    ks = list(range(0, res.t.size, step))
    if ks[-1] != res.t.size - 1:
        ks.append(res.t.size - 1)
    arms = [arm_points(robot, res.q[k]) for k in ks]
    trail_idx = _decimate(res.t.size)
    ee = np.array([robot.end_effector(res.q[k]) for k in trail_idx])
    pg = tgt.grasp(res.t[trail_idx])[0]
    fig = plt.figure(figsize=(5.5, 5))
    ax = fig.add_subplot(projection="3d")
    _cube_view(ax, np.vstack([*arms, pg]), pad=0.1)
    ax.plot(pg[:, 0], pg[:, 1], pg[:, 2], "C1", lw=0.8, alpha=0.6)
    (trail,) = ax.plot([], [], [], "C3", lw=0.8)
    (arm_line,) = ax.plot([], [], [], "-o", color="C0", lw=2.5, ms=4)
    (grasp_pt,) = ax.plot([], [], [], "C1*", ms=10)
    label = ax.set_title("", fontsize=9)

    def draw(i):
        k = ks[i]
        arm_line.set_data_3d(arms[i][:, 0], arms[i][:, 1], arms[i][:, 2])
        g = tgt.grasp(res.t[k])[0].reshape(3)
        grasp_pt.set_data_3d([g[0]], [g[1]], [g[2]])
        n_tr = int(np.searchsorted(trail_idx, k, side="right"))
        trail.set_data_3d(ee[:n_tr, 0], ee[:n_tr, 1], ee[:n_tr, 2])
        label.set_text(f"t = {res.t[k]:5.1f} s  |r_E − p_g| = {np.linalg.norm(arms[i][-1] - g) * 1e3:.2f} mm")
        return arm_line, grasp_pt, trail, label

    anim = FuncAnimation(fig, draw, frames=len(ks), blit=False)
    path = Path(path).with_suffix(".gif")
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return path
