"""What lies between the law and the plant: saturation, joint disturbance and sensor noise (docs/theory.md §6).

Per step ``k`` (both loops, theory.md §1 zero-order hold)::

    measured q_m, qd_m = q_m + n_q,k, qd_m + n_qd,k          (sensor noise; the base is measured exactly)
    u_k   = clamp(law(measured state), -u_max, u_max)      (saturation, before the dead zone)
    tau_k = DZ(u_k) + A sin(2 pi f t_k + phase)            (dead zone eq. (2), joint disturbance)

all held over ``[t_k, t_k + h)``.  ``u`` and ``tau`` in the results are
these saturated and disturbed values.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import check_scalar, check_vector, show


def _per_joint(value, name: str, strict: bool, allow_inf: bool = False) -> tuple:
    """A per-joint vector, every entry > 0 (``strict``) or >= 0; ``+inf`` allowed with ``allow_inf``."""
    seq = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
    is_pos_inf = [isinstance(v, (float, np.floating)) and v == math.inf for v in seq]
    arr = check_vector([0.0 if inf else v for v, inf in zip(seq, is_pos_inf)], None, name)
    arr = np.where(is_pos_inf, math.inf, arr) if allow_inf else arr
    if not allow_inf and any(is_pos_inf):
        check_vector(seq, None, name)  # raises: must be finite
    bad = np.flatnonzero(arr <= 0 if strict else arr < 0)
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}]: must be {'>' if strict else '>='} 0, got {show(arr[bad[0]])}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class ActuatorConfig:
    """Actuator saturation.

    Attributes
    ----------
    u_max : tuple of n float, > 0 or inf
        ``|u_i|`` is clamped to this before the dead zone [N m]; inf: no limit.
    """

    u_max: tuple = (math.inf, math.inf, math.inf)

    def __post_init__(self):
        object.__setattr__(self, "u_max", _per_joint(self.u_max, "u_max", strict=True, allow_inf=True))

    @property
    def limited(self) -> bool:
        """Some joint saturates."""
        return any(math.isfinite(v) for v in self.u_max)


@dataclass(frozen=True)
class DisturbanceConfig:
    """Joint disturbance torque ``A sin(2 pi f t + phase)``, added after the dead zone.

    Attributes
    ----------
    amplitude : tuple of n float, >= 0
        ``A`` [N m]; all zero: no disturbance.
    frequency : tuple of n float, >= 0
        ``f`` [Hz].
    phase : tuple of n float
        [rad].
    """

    amplitude: tuple = (0.0, 0.0, 0.0)
    frequency: tuple = (0.0, 0.0, 0.0)
    phase: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        amp = _per_joint(self.amplitude, "amplitude", strict=False)
        freq = _per_joint(self.frequency, "frequency", strict=False)
        phase = tuple(float(x) for x in check_vector(self.phase, len(amp), "phase"))
        if len(freq) != len(amp):
            raise ValueError(f"frequency: must have {len(amp)} values like amplitude, got {len(freq)}")
        for name, v in (("amplitude", amp), ("frequency", freq), ("phase", phase)):
            object.__setattr__(self, name, v)

    @property
    def active(self) -> bool:
        """Some amplitude is non-zero."""
        return any(a != 0.0 for a in self.amplitude)

    def __call__(self, t: float) -> np.ndarray:
        """The disturbance torque at ``t`` [s], shape (n,), [N m]."""
        return np.asarray(self.amplitude) * np.sin(2.0 * np.pi * np.asarray(self.frequency) * t + np.asarray(self.phase))


@dataclass(frozen=True)
class SensorConfig:
    """Gaussian joint measurement noise, drawn once per run from ``seed``.

    Attributes
    ----------
    q_noise_std : tuple of n float, >= 0
        Standard deviation of the joint-angle noise [rad].
    qd_noise_std : tuple of n float, >= 0
        Standard deviation of the joint-rate noise [rad/s].
    seed : int, >= 0
        The same seed gives the same noise, bit for bit.
    """

    q_noise_std: tuple = (0.0, 0.0, 0.0)
    qd_noise_std: tuple = (0.0, 0.0, 0.0)
    seed: int = 0

    def __post_init__(self):
        q = _per_joint(self.q_noise_std, "q_noise_std", strict=False)
        qd = _per_joint(self.qd_noise_std, "qd_noise_std", strict=False)
        if len(qd) != len(q):
            raise ValueError(f"qd_noise_std: must have {len(q)} values like q_noise_std, got {len(qd)}")
        seed = check_scalar(self.seed, "seed", 0.0, low_open=False)
        if seed != int(seed) or seed >= 2**63:
            raise ValueError(f"seed: must be a whole number below 2^63, got {show(self.seed)}")
        object.__setattr__(self, "q_noise_std", q)
        object.__setattr__(self, "qd_noise_std", qd)
        object.__setattr__(self, "seed", int(seed))

    @property
    def active(self) -> bool:
        """Some standard deviation is non-zero."""
        return any(v != 0.0 for v in self.q_noise_std + self.qd_noise_std)

    def draw(self, rows: int) -> tuple[np.ndarray, np.ndarray]:
        """The noise of every step: ``(n_q, n_qd)``, each shape (rows, n), from ``seed``."""
        rng = np.random.default_rng(self.seed)
        n = len(self.q_noise_std)
        n_q = rng.standard_normal((rows, n)) * np.asarray(self.q_noise_std)
        n_qd = rng.standard_normal((rows, n)) * np.asarray(self.qd_noise_std)
        return n_q, n_qd


def saturate(u: np.ndarray, u_max) -> np.ndarray:
    """``clamp(u, -u_max, u_max)`` elementwise; NaN stays NaN."""
    u_max = np.asarray(u_max, dtype=float)
    return np.where(u > u_max, u_max, np.where(u < -u_max, -u_max, u))
