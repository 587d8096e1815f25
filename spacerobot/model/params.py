"""Physical parameters of the free-floating robot (theory.md §1, §9)."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import _as_real_array, check_positive_vector, check_scalar, check_vector, show


def _sized(value, n_links: int, size: int, name: str, check=check_vector) -> np.ndarray:
    """``check(value)`` with the length error phrased in terms of the chain size."""
    arr = check(value, None, name)
    if arr.size != size:
        raise ValueError(
            f"{name}: the robot has {n_links} links (from lengths), so {name} needs {size} values, got {arr.size}"
        )
    return arr


def lump_tip(l_n: float, b_n: float, m_n: float, J_n: float, m_t: float, J_t: float) -> tuple[float, float, float]:
    """Link n with a rigid body ``(m_t, J_t)`` fixed at its tip, as one equivalent link.

    Parameters
    ----------
    l_n, b_n : float, [m]
        Length of link n and its CoM offset from joint n.
    m_n : float, [kg]
    J_n : float, [kg m^2]
        Moment of inertia of link n about its CoM.
    m_t : float, [kg]
    J_t : float, [kg m^2]
        Mass of the tip body and its moment of inertia about its own CoM,
        which lies at the tip (distance ``l_n`` from joint n).

    Returns
    -------
    m, b, J : float
        ``m_n' = m_n + m_t``, ``b_n' = (m_n b_n + m_t l_n) / m_n'`` and
        ``J_n' = J_n + m_n (b_n - b_n')^2 + J_t + m_t (l_n - b_n')^2``
        (parallel-axis rule about the combined CoM).

    References
    ----------
    theory.md eq. (42).
    """
    m = m_n + m_t
    b = (m_n * b_n + m_t * l_n) / m
    return m, b, J_n + m_n * (b_n - b) ** 2 + J_t + m_t * (l_n - b) ** 2


LIMIT_FIELDS = ("joint_lower", "joint_upper", "joint_velocity", "joint_effort")
"""The joint-limit fields both parameter families carry (URDF ``<limit lower upper velocity effort>``)."""


def _limits(value, n_links: int, name: str, default: float, size_of: str = "links (from lengths)") -> tuple:
    """A per-joint limit: ``None`` -> ``default`` for every joint, one number -> every joint; +-inf allowed, NaN not."""
    if value is None:
        return (default,) * n_links
    if type(value) is tuple and len(value) == n_links and all(type(v) is float and v == v for v in value):
        return value  # already such a tuple (a copy of validated params, e.g. a sweep's draw): as the path below gives
    arr = np.atleast_1d(_as_real_array(value, name)).astype(float)
    if arr.ndim != 1 or arr.size not in (1, n_links):
        raise ValueError(f"{name}: the robot has {n_links} {size_of}, so {name} needs {n_links} values, got {arr.size}")
    if np.isnan(arr).any():
        raise ValueError(f"{name}[{int(np.flatnonzero(np.isnan(arr))[0])}]: must be a number, got nan")
    return tuple(float(v) for v in np.broadcast_to(arr, (n_links,)))


def set_joint_limits(params, n: int, size_of: str = "links (from lengths)") -> None:
    """Check and set the :data:`LIMIT_FIELDS` of a frozen parameter set (planar or spatial), in place.

    ``joint_lower < joint_upper`` per joint (``-inf``/``inf``: none),
    ``joint_velocity`` and ``joint_effort`` > 0 (``inf``: none); each field
    becomes a tuple of ``n`` floats.  One rule and one set of messages for both
    families (docs/theory.md eqs. (56)-(57)).

    Raises
    ------
    ValueError
        ``joint_lower: joint 2 needs joint_lower < joint_upper, ...``, ``joint_velocity[1]: must be > 0 ...``.
    """
    lower = _limits(params.joint_lower, n, "joint_lower", -math.inf, size_of)
    upper = _limits(params.joint_upper, n, "joint_upper", math.inf, size_of)
    for i, (lo, hi) in enumerate(zip(lower, upper)):
        if not lo < hi or lo == math.inf or hi == -math.inf:
            raise ValueError(f"joint_lower: joint {i + 1} needs joint_lower < joint_upper, got {show(lo)} and {show(hi)}")
    object.__setattr__(params, "joint_lower", lower)
    object.__setattr__(params, "joint_upper", upper)
    for name in ("joint_velocity", "joint_effort"):
        values = _limits(getattr(params, name), n, name, math.inf, size_of)
        bad = [i for i, v in enumerate(values) if not v > 0]
        if bad:
            raise ValueError(f"{name}[{bad[0]}]: must be > 0 (inf: no limit), got {show(values[bad[0]])}")
        object.__setattr__(params, name, values)


def has_motion_limits(params) -> bool:
    """Some joint of ``params`` has a finite angle or rate limit (``joint_lower``, ``joint_upper``, ``joint_velocity``)."""
    return any(map(math.isfinite, params.joint_lower + params.joint_upper + params.joint_velocity))


@dataclass(frozen=True)
class RobotParams:
    """Lengths, CoM offsets, masses and inertias of base + n arm links, and an optional tip body.

    The chain size n is inferred from ``lengths`` (l0, then l1..ln); the
    other vectors must match it.  Field order equals derive's parameter
    symbol order ``l0..ln, b1..bn, m0..mn, J0..Jn`` (see ``PARAM_NAMES``),
    followed by the tip body.

    Parameters
    ----------
    lengths : sequence of float, length n+1, [m]
        ``l0`` (base CoM to joint O1), then the link lengths ``l1..ln``.
    com_offsets : sequence of float, length n, [m], optional
        ``b_i``, distance from joint O_i to the CoM of link i; must lie in
        ``[0, l_i]``.  Default ``l_i / 2`` (theory.md §9).
    masses : sequence of float, length n+1, [kg]
        ``m0..mn``; all > 0.  The paper's m3 = 2.19 is read as 21.9
        (theory.md §9).
    inertias : sequence of float, length n+1, [kg m^2]
        ``J0..Jn``, planar moments about each CoM; all > 0.
    tip_mass : float, [kg], optional
        ``m_t >= 0`` of a rigid payload or gripper whose CoM is at the tip of
        link n (default 0).
    tip_inertia : float, [kg m^2], optional
        ``J_t >= 0``, its moment of inertia about its own CoM (default 0).
    joint_lower, joint_upper : float or sequence of n float, [rad], optional
        Joint-angle limits ``lower_i < th_i < upper_i`` (URDF ``<limit lower
        upper>``); default ``-inf`` / ``+inf`` (none).  A plan that leaves them
        is refused and a run that leaves them ends with status ``"limit"``
        (docs/theory.md eqs. (56), (57)).
    joint_velocity : float or sequence of n float, [rad/s], optional
        ``|thd_i| <= joint_velocity_i`` (URDF ``<limit velocity>``), > 0;
        default ``inf`` (none).  The same rule as the angle limits.
    joint_effort : float or sequence of n float, [N m], optional
        The actuator bound (URDF ``<limit effort>``), > 0; default ``inf``.
        A config uses it as ``[actuator] u_max`` when that is not set.

    Notes
    -----
    The fields keep the values as given; :meth:`as_array` returns the
    kernels' parameters with the tip body lumped into link n
    (:func:`lump_tip`, exact).  The defaults are the paper's 3-link robot;
    a chain of another size must give ``masses`` and ``inertias``.

    Raises
    ------
    ValueError
        Naming the offending field, for wrong lengths, non-finite values,
        non-positive lengths/masses/inertias, negative tip values or offsets
        outside the link.
    """

    lengths: tuple = (0.50, 0.36, 0.86, 0.64)
    com_offsets: tuple | None = None
    masses: tuple = (1430.0, 35.0, 22.5, 21.9)
    inertias: tuple = (7090.0, 0.42, 0.94, 0.63)
    tip_mass: float = 0.0
    tip_inertia: float = 0.0
    joint_lower: tuple | float | None = None
    joint_upper: tuple | float | None = None
    joint_velocity: tuple | float | None = None
    joint_effort: tuple | float | None = None
    n_links: int = field(init=False)

    def __post_init__(self):
        lengths = check_positive_vector(self.lengths, None, "lengths")
        n = lengths.size - 1
        if n < 1:
            raise ValueError(f"lengths must hold l0 and at least one link length, got {lengths.size} value(s)")
        if self.com_offsets is None:
            com = lengths[1:] / 2
        else:
            com = _sized(self.com_offsets, n, n, "com_offsets")
            for i, (b, l) in enumerate(zip(com, lengths[1:]), start=1):
                if not 0.0 <= b <= l:
                    raise ValueError(f"com_offsets: b{i} = {b} lies outside the link [0, l{i} = {l}]")
        masses = _sized(self.masses, n, n + 1, "masses", check_positive_vector)
        inertias = _sized(self.inertias, n, n + 1, "inertias", check_positive_vector)
        for name, value in (("lengths", lengths), ("com_offsets", com), ("masses", masses), ("inertias", inertias)):
            object.__setattr__(self, name, tuple(float(v) for v in value))
        object.__setattr__(self, "tip_mass", check_scalar(self.tip_mass, "tip_mass", 0.0, low_open=False))
        object.__setattr__(self, "tip_inertia", check_scalar(self.tip_inertia, "tip_inertia", 0.0, low_open=False))
        object.__setattr__(self, "n_links", n)
        set_joint_limits(self, n)

    @property
    def has_motion_limits(self) -> bool:
        """Some joint has a finite angle or rate limit (``joint_lower``, ``joint_upper``, ``joint_velocity``)."""
        return has_motion_limits(self)

    @property
    def total_mass(self) -> float:
        """``M = sum m_i + m_t`` [kg] (theory.md §1, D11 = D22 = M)."""
        return math.fsum(self.masses + (self.tip_mass,))

    def lumped(self) -> tuple[tuple, tuple, tuple]:
        """``(com_offsets, masses, inertias)`` with the tip body lumped into link n.

        Returns
        -------
        tuple of three tuples
            ``b1..bn``, ``m0..mn``, ``J0..Jn``; only the link-n entries differ
            from the fields, and not at all without a tip body.
        """
        if self.tip_mass == 0.0 and self.tip_inertia == 0.0:
            return self.com_offsets, self.masses, self.inertias
        m, b, J = lump_tip(
            self.lengths[-1], self.com_offsets[-1], self.masses[-1], self.inertias[-1], self.tip_mass, self.tip_inertia
        )
        return self.com_offsets[:-1] + (b,), self.masses[:-1] + (m,), self.inertias[:-1] + (J,)

    def as_array(self) -> np.ndarray:
        """The kernels' ``p`` array, shape (4n + 3,): ``l0..ln, b1..bn, m0..mn, J0..Jn`` with the tip lumped."""
        com, masses, inertias = self.lumped()
        return np.array(self.lengths + com + masses + inertias, dtype=float)

    @classmethod
    def names(cls, n_links: int = 3) -> tuple[str, ...]:
        """Symbol names in :meth:`as_array` order."""
        return _names(n_links)


@functools.lru_cache(maxsize=64)
def _names(n_links: int) -> tuple[str, ...]:
    """:meth:`~spacerobot.model.params.RobotParams.names` of ``n_links`` links (a tuple, built once per length: every case asks)."""
    r = range(n_links + 1)
    return tuple([f"l{i}" for i in r] + [f"b{i}" for i in r if i] + [f"m{i}" for i in r] + [f"J{i}" for i in r])


def relative_difference(model: RobotParams, plant: RobotParams) -> dict[str, float | None]:
    """How a model of the robot differs from the plant, per kernel parameter (theory.md §1).

    Parameters
    ----------
    model, plant : RobotParams
        Chains of the same length.

    Returns
    -------
    dict
        ``(model - plant) / plant`` for each of :meth:`~spacerobot.model.params.RobotParams.names`
        (``l0..ln, b1..bn, m0..mn, J0..Jn``, the tip body lumped into link n),
        in that order; ``None`` where the plant's value is 0 and the model's is
        not (a CoM offset of 0).  All zeros when the model is the plant.

    Raises
    ------
    ValueError
        The chains have different lengths.
    """
    if model.n_links != plant.n_links:
        raise ValueError(f"model: {model.n_links} links, the plant has {plant.n_links}")
    out = {}
    # Python floats: the same IEEE double arithmetic as the arrays' float64 elements, without NumPy scalars
    for name, m, p in zip(RobotParams.names(plant.n_links), model.as_array().tolist(), plant.as_array().tolist()):
        out[name] = (m - p) / p if p != 0.0 else (0.0 if m == p else None)
    return out
