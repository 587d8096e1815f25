"""The plug-in protocol shared by the simulation loop, the planners and the controllers.

A planner and a controller are plain objects with the methods below; any
Python object that has them can be passed to :func:`spacerobot.sim.reference.simulate`
in place of the built-in :class:`~spacerobot.plan.rns.RNSPlanner` and
:class:`~spacerobot.control.laws.NFTSMController`.

Planner (its state ``z_p`` is integrated with RK4 in step with the plant)::

    initial_state(q_m0)      -> z_p0                (n_p,)
    derivative(t, z_p)       -> dz_p/dt             (n_p,)
    reference(t, z_p)        -> Reference           desired joint motion at t

Controller (runs once per step under a zero-order hold, theory.md §1)::

    initial_state()          -> z_c0                (n_c,)
    __call__(t, q, qd, ref, z_c, h) -> (u, z_c_next)
        u : (3,) commanded joint input [N m]; z_c_next : state at t + h

The first n entries of ``z_c`` are recorded as the ``dhat`` columns
(:func:`state_row`).

What a controller is given, the same in both loops (:mod:`spacerobot.sim.reference`
and the compiled :mod:`spacerobot.sim.engine`):

- ``t = k h``, the start of the step;
- ``q``, ``qd``: fresh copies of the *measured* state (joint noise added,
  when configured), so editing them changes nothing else and they may be
  kept;
- ``ref``: a fresh object of the planner's reference type (:class:`Reference`
  for the RNS planner, :class:`~spacerobot.plan.capture.CaptureReference` with
  ``sigma_min`` and ``damping`` for the capture planner) with fresh arrays;
- ``z_c``: the object the controller returned as its state at the previous
  step (``initial_state()``, called once, at the first).  Its first n entries
  are recorded *before* the call, so a controller that updates ``z_c`` in
  place (``z += ...; return u, z``) records the state it was given;
- after the call, a ``last_parts`` attribute (``(u_eq, u_sw, s, sigma)``, as
  the built-in laws and their subclasses set it) is recorded as the law's
  parts; NaN without one.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Reference:
    """Desired joint motion at one instant.

    Attributes
    ----------
    q_md : ndarray, shape (3,), [rad]
    qd_md : ndarray, shape (3,), [rad/s]
    qdd_md : ndarray, shape (3,), [rad/s^2]
    """

    q_md: np.ndarray
    qd_md: np.ndarray
    qdd_md: np.ndarray


@runtime_checkable
class Planner(Protocol):
    """Produces the desired joint trajectory; see the module docstring."""

    def initial_state(self, q_m0: np.ndarray) -> np.ndarray:
        """Planner state at t = 0 from the initial joint angles, shape (n_p,)."""

    def derivative(self, t: float, z: np.ndarray) -> np.ndarray:
        """``dz/dt`` of the planner state, integrated by RK4 with the plant."""

    def reference(self, t: float, z: np.ndarray) -> Reference:
        """Desired joint motion at time ``t`` for planner state ``z``."""


@runtime_checkable
class Controller(Protocol):
    """Maps the measured state and the reference to a joint input; see the module docstring."""

    def initial_state(self) -> np.ndarray:
        """Controller state at t = 0, shape (n_c,)."""

    def __call__(
        self, t: float, q: np.ndarray, qd: np.ndarray, ref: Reference, z: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint input ``u`` (3,) held over [t, t + h), and the state at ``t + h``."""


def state_row(z, n: int) -> np.ndarray:
    """The recorded row of a controller state: its first ``n`` entries as floats.

    Parameters
    ----------
    z : array_like or None
        The controller's state (flattened).  ``None`` is a stateless
        controller.
    n : int
        Joints.

    Returns
    -------
    ndarray, shape (n,)
        ``z[:n]``; entries the state does not have (a state shorter than
        ``n``, or ``None``) are 0.
    """
    row = np.zeros(n)
    if z is not None:
        v = np.asarray(z, dtype=float).ravel()
        m = min(n, v.size)
        row[:m] = v[:m]
    return row


def reference_copy(ref: Reference) -> Reference:
    """``ref`` (same type, other fields kept) with fresh float copies of ``q_md``, ``qd_md``, ``qdd_md``."""
    return replace(ref, q_md=np.array(ref.q_md, dtype=float), qd_md=np.array(ref.qd_md, dtype=float),
                   qdd_md=np.array(ref.qdd_md, dtype=float))
