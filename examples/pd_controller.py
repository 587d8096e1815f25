"""A user controller for ``[controller] type = "python"`` (see examples/compare.toml).

The protocol (spacerobot.control.protocols.Controller):

- ``initial_state()`` returns the controller's state z0 (its first n entries are
  recorded as ``dhat1..dhatn`` in the time series);
- ``__call__(t, q, qd, ref, z, h)`` returns ``(u, z_next)``: the joint command
  held over [t, t + h) and the next state.  ``q``, ``qd`` are the measured state:
  on a planar robot 3 + n entries each (x0, y0, th0, th1..thn [m, rad] and their
  rates), on a spatial one ``q`` has 7 + n (r0 [m], the base quaternion x, y, z, w
  scalar last, th1..thn) and ``qd`` 6 + n (v_b [m/s] and w_b [rad/s], both in the
  base frame, then the joint rates); the joints are the last n entries of both.
  ``ref`` has ``q_md``, ``qd_md``, ``qdd_md`` (n entries each).  They are fresh
  copies each call (editing them changes nothing).  ``u`` is n joint torques [N m].

The compiled engine calls it once per step from its C loop; everything else (plant,
planner, dead zone, recording) stays compiled.  Constructor keywords come from
``[controller.options]``; a ``robot`` parameter receives the controller's model.
"""
import numpy as np


class PDWithDeadZoneInverse:
    """Joint PD on the reduced dynamics plus a fixed dead-zone inverse.

    u = D* (qdd_md - kd ed - kp e) + h* - d sgn(ed + lam e)

    Parameters
    ----------
    robot : spacerobot.Robot
        The controller's model (passed by spacerobot).
    kp, kd, lam : float
        Gains [1/s^2], [1/s], [1/s].
    d : list of float
        Dead-zone bound per joint [N m].
    """

    def __init__(self, robot, kp=4.0, kd=4.0, lam=2.0, d=(50.0, 50.0, 20.0)):
        """``d`` has one bound per joint: n values (the default is the paper robot's three)."""
        self.robot = robot
        self.kp, self.kd, self.lam = float(kp), float(kd), float(lam)
        self.d = np.asarray(d, dtype=float)

    def initial_state(self):
        return np.zeros(self.d.size)

    def __call__(self, t, q, qd, ref, z, h):
        D_star, h_star = self.robot.reduced_dynamics(q, qd)
        n = ref.q_md.size
        e, ed = q[-n:] - ref.q_md, qd[-n:] - ref.qd_md  # the joints: the last n entries, planar or spatial
        u = D_star @ (ref.qdd_md - self.kd * ed - self.kp * e) + h_star - self.d * np.sign(ed + self.lam * e)
        return u, z
