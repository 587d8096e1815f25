"""Run configuration: TOML -> validated, frozen dataclasses (theory.md §9 defaults).

A config file has the sections of :data:`SCHEMA` (every key optional, the
default being the paper case) and an optional ``[cases.NAME]`` table per case,
whose sub-tables override the top-level sections for that case only::

    [controller]
    adc = true

    [cases.adc_off.controller]
    adc = false

Without ``[cases]`` the file describes one case named ``default``.  A
``[provenance]`` table (written into ``config.resolved.toml``) is ignored.

``python -m spacerobot.config`` prints the key reference (docs/config.md).
"""
from __future__ import annotations

import difflib
import hashlib
import math
import re
import sys
import tomllib
from contextlib import contextmanager
import warnings
from dataclasses import dataclass, fields, replace
from pathlib import Path

from ._validate import check_scalar, check_vector, read_limited, show, toml_value
from .actuation import ActuatorConfig, DisturbanceConfig, SensorConfig
from .controller import DZ_INVERSES, ComputedTorqueGains, NFTSMGains, SMCGains
from .deadzone import DeadZone
from .params import RobotParams
from .capture import ATTITUDE_ROWS, MIN_CAPTURE_LINKS, Target, check_reachable
from .planner import DEFAULT_ACCEL_LIMIT_DEG_S2, PLANNER_MODES, default_mode
from .user_controller import PythonControllerSpec
from .sim import DEFAULT_RATE_LIMIT

ENGINES = ("python", "compiled")
FIGURE_FORMATS = ("png", "pdf", "svg")
CASE_NAME_MAX = 64
"""Longest case name [characters] (it becomes part of file names)."""
BYTES_PER_ROW = 8 * (47 + 48 + 52 + 6)
"""Peak memory per recorded step of a 3-link case [bytes]: the engine's recording
buffers (47 doubles, with the law's parts), the :class:`~spacerobot.sim.SimResult`
copy (48), the CSV table (52) and the sensor noise (6).  The CLI holds one case
at a time."""


class ConfigError(ValueError):
    """A configuration problem; the message names the offending key or value."""


CAPTURE_MODE = "capture"
CONFIG_PLANNER_MODES = PLANNER_MODES + (CAPTURE_MODE,)
"""``[planner] mode``: the RNS modes of theory.md §3 and the capture planner (theory.md §5)."""


@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings: RNS (theory.md §3) or capture (theory.md §5, ``mode = "capture"``)."""

    mode: str = "paper"
    xi: tuple = (0.03, 0.02, 0.02)
    accel_limit_deg_s2: float = DEFAULT_ACCEL_LIMIT_DEG_S2
    attitude_row: str = "exact"
    capture_gain: float = 1.0
    damping_threshold: float = 0.04
    damping_max: float = 0.05
    null_gain: float = 0.0

    def __post_init__(self):
        if self.mode not in CONFIG_PLANNER_MODES:
            raise ValueError(f"mode: must be one of {', '.join(CONFIG_PLANNER_MODES)}, got {show(self.mode)}")
        if self.attitude_row not in ATTITUDE_ROWS:
            raise ValueError(f"attitude_row: must be one of {', '.join(ATTITUDE_ROWS)}, got {show(self.attitude_row)}")
        object.__setattr__(self, "xi", tuple(float(v) for v in check_vector(self.xi, None, "xi")))
        object.__setattr__(self, "accel_limit_deg_s2", check_scalar(self.accel_limit_deg_s2, "accel_limit_deg_s2", 0.0))
        object.__setattr__(self, "capture_gain", check_scalar(self.capture_gain, "capture_gain", 0.0, low_open=False))
        object.__setattr__(self, "damping_threshold",
                           check_scalar(self.damping_threshold, "damping_threshold", 0.0, 1.0, low_open=False))
        object.__setattr__(self, "damping_max", check_scalar(self.damping_max, "damping_max", 0.0))
        object.__setattr__(self, "null_gain", check_scalar(self.null_gain, "null_gain", 0.0, low_open=False))


@dataclass(frozen=True)
class TargetConfig:
    """The capture target (theory.md eq. (51)): p_g(t) = center + velocity t + R(spin t) grasp_offset."""

    center: tuple = (1.34, 0.49)
    velocity: tuple = (-0.02, 0.01)
    spin: float = 0.05235987755982989
    grasp_offset: tuple = (-0.15, 0.0)
    capture_time: float = 30.0
    position_tolerance: float = 1e-3
    speed_tolerance: float = 0.02

    def __post_init__(self):
        for name in ("center", "velocity", "grasp_offset"):
            object.__setattr__(self, name, tuple(float(v) for v in check_vector(getattr(self, name), 2, name)))
        object.__setattr__(self, "spin", check_scalar(self.spin, "spin"))
        object.__setattr__(self, "capture_time", check_scalar(self.capture_time, "capture_time", 0.0))
        for name in ("position_tolerance", "speed_tolerance"):
            object.__setattr__(self, name, check_scalar(getattr(self, name), name, 0.0))

    def target(self) -> Target:
        """The :class:`~spacerobot.capture.Target` of these settings (the tolerances are the run's, not the target's)."""
        return Target(self.center, self.velocity, self.spin, self.grasp_offset, self.capture_time)


@dataclass(frozen=True)
class InitialConfig:
    """Initial plant state (theory.md §9)."""

    q: tuple = (0.0, 0.0, -math.pi / 6, 0.8, 1.7, -2.65)
    qd: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        q = check_vector(self.q, None, "q")
        qd = check_vector(self.qd, q.size, "qd")
        object.__setattr__(self, "q", tuple(float(v) for v in q))
        object.__setattr__(self, "qd", tuple(float(v) for v in qd))


@dataclass(frozen=True)
class SimConfig:
    """Timing and integration (theory.md §1)."""

    h: float = 0.01
    T: float = 66.0
    rate_limit: float = DEFAULT_RATE_LIMIT
    engine: str = "compiled"
    max_memory_gib: float = 2.0

    def __post_init__(self):
        for name in ("h", "T", "rate_limit", "max_memory_gib"):
            object.__setattr__(self, name, check_scalar(getattr(self, name), name, 0.0))
        if self.engine not in ENGINES:
            raise ValueError(f"engine: must be one of {', '.join(ENGINES)}, got {show(self.engine)}{_suggest(self.engine, ENGINES)}")
        steps = self.T / self.h
        if not steps < 2**62 or abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or round(steps) < 1:
            raise ValueError(f"T: T/h = {show(self.T)}/{show(self.h)} = {steps:.6g} is not a whole number of steps")
        need = (self.n_steps + 1) * BYTES_PER_ROW
        if need > self.max_memory_gib * 2**30:
            raise ValueError(
                f"T: {show(self.T)} s at h = {show(self.h)} s is {self.n_steps} steps, about {_size(need)} of time "
                f"series in memory, above sim.max_memory_gib = {show(self.max_memory_gib)}; "
                "shorten T, raise h, or raise sim.max_memory_gib"
            )

    @property
    def n_steps(self) -> int:
        """``T / h``, validated to be a whole number."""
        return round(self.T / self.h)


@dataclass(frozen=True)
class OutputConfig:
    """What ``python -m spacerobot.run`` writes besides ``summary.json``."""

    timeseries: bool = True
    figures: bool = True
    format: str = "png"
    dpi: float = 110.0
    title: str = ""
    animation: bool = False
    formats: tuple = ("csv",)

    def __post_init__(self):
        from .tables import check_formats

        object.__setattr__(self, "formats", check_formats(self.formats))
        for name in ("timeseries", "figures", "animation"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: must be true or false, got {show(getattr(self, name))}")
        if self.format not in FIGURE_FORMATS:
            raise ValueError(f"format: must be one of {', '.join(FIGURE_FORMATS)}, got {show(self.format)}")
        object.__setattr__(self, "dpi", check_scalar(self.dpi, "dpi", 10.0, 2000.0, high_open=False, low_open=False))
        if not isinstance(self.title, str) or len(self.title) > 200 or show(self.title) != toml_value(self.title):
            raise ValueError(f"title: must be one line of at most 200 characters, got {show(self.title)}")


@dataclass(frozen=True)
class MetricsConfig:
    """Settling window of the summary metrics (issue #9 §3, theory.md §8)."""

    settle_after: float = 20.0

    def __post_init__(self):
        object.__setattr__(self, "settle_after", check_scalar(self.settle_after, "settle_after", 0.0, low_open=False))


@dataclass(frozen=True)
class Key:
    """Schema entry of one config key.

    Attributes
    ----------
    kind : {"float", "bool", "str", "vector", "table", "list"}
        ``"list"`` is a list of strings, each one of ``choices``.
    size : {"n", "n+1", "n+3", "2"}, optional
        Vector length in terms of the robot's n links (from ``robot.lengths``);
        ``"2"`` is a planar vector of fixed length.
        A per-joint key (``"n"``) also accepts one number, used for every joint.
    unit : str
    doc : str
    """

    kind: str
    doc: str
    unit: str = "-"
    size: str | None = None
    choices: tuple = ()

    def length(self, n_links: int) -> int:
        """Vector length for a robot of ``n_links`` links."""
        if self.size == "2":
            return 2
        return n_links + {"n": 0, "n+1": 1, "n+3": 3}[self.size]


ROBOT_KEYS: dict[str, Key] = {
            "lengths": Key("vector", "l0 (base CoM to joint 1), then link lengths l1..ln; n links is inferred from it", "m", "n+1"),
            "com_offsets": Key("vector", "b1..bn, joint i to CoM of link i, in [0, l_i]; default l_i/2", "m", "n"),
            "masses": Key("vector", "m0..mn (paper: m3 = 21.9, theory.md §9)", "kg", "n+1"),
            "inertias": Key("vector", "J0..Jn about each CoM", "kg m^2", "n+1"),
            "tip_mass": Key("float", "m_t >= 0 of a payload or gripper at the tip of link n, lumped into link n (theory.md §1)", "kg"),
            "tip_inertia": Key("float", "J_t >= 0 of the tip body about its own CoM (at the tip)", "kg m^2"),
            "joint_lower": Key("vector", "lower joint-angle limits (URDF <limit lower>); -inf: none. A plan below them is refused (exit 2), a run below them ends with status 'limit' (exit 5); docs/theory.md eq. (56)", "rad", "n"),
            "joint_upper": Key("vector", "upper joint-angle limits (URDF <limit upper>); inf: none; the same rule", "rad", "n"),
            "joint_velocity": Key("vector", "joint-rate limits |thd_i| <= joint_velocity_i (URDF <limit velocity>); inf: none; the same rule on the rates, eq. (57)", "rad/s", "n"),
            "joint_effort": Key("vector", "actuator bound (URDF <limit effort>); inf: none. It is actuator.u_max when that is not set", "N m", "n"),
            "urdf": Key("str", "read lengths, com_offsets, masses and inertias from this URDF (spacerobot.urdf.load_urdf; "
                        "path relative to the config file); they may not also be set. config.resolved.toml holds the "
                        "numbers read, not the path, so it runs without the URDF"),
        }
URDF_KEYS = ("lengths", "com_offsets", "masses", "inertias")
"""The ``[robot]`` keys that ``urdf`` provides (and that may then not be set)."""
LIMIT_KEYS = ("joint_lower", "joint_upper", "joint_velocity", "joint_effort")
"""The ``[robot]`` keys a URDF's ``<limit>`` gives; set beside ``urdf``, they replace the URDF's values."""
SOURCE_KEYS = ("urdf",)
"""Keys read to fill in others; not fields of the domain object, not written to ``config.resolved.toml``."""

NFTSM_KEYS: dict[str, Key] = {
            "adc": Key("bool", "adaptive dead-zone compensator on"),
            "alpha": Key("vector", "surface weights alpha_i, eq. (23)", "-", "n"),
            "beta": Key("vector", "surface weights beta_i, eq. (23)", "-", "n"),
            "gamma1": Key("float", "exponent p/q on e; gamma1 > gamma2"),
            "gamma2": Key("float", "exponent m/n on edot; 1 < gamma2 < 2"),
            "mu1": Key("vector", "reaching-law coefficient of |s|^r1, eq. (30)", "rad/s^2", "n"),
            "mu2": Key("vector", "reaching-law coefficient of |s|^r2, eq. (30)", "rad/s^2", "n"),
            "r1": Key("float", "reaching-law power r1 > 1"),
            "r2": Key("float", "reaching-law power 0 < r2 < 1"),
            "epsilon": Key("float", "ADC adaptation rate, eq. (33)"),
            "delta_hat0": Key("vector", "initial dead-zone bound estimate", "N m", "n"),
            "boundary_layer": Key("float", "phi >= 0: sgn(sigma) -> sat(sigma/phi) when > 0; 0 is the paper's sgn. In the unit of sigma = D*^-1 Gamma s; abs(sigma) is about 1e-4 in the paper case, so layers of 1e-5..1e-3 trade accuracy for less chattering", "as sigma"),
        }
_BASELINE_KEYS: dict[str, Key] = {
    "lam": Key("vector", "Lambda of the sliding variable s = ed + Lambda e", "1/s", "n"),
    "dz_inverse": Key("str", "dead-zone inverse u_dz: 'none', 'switching' (-delta_hat sgn(s)) or 'smooth' (-delta_hat tanh(s/w))", choices=DZ_INVERSES),
    "width": Key("float", "w of the smooth inverse", "rad/s"),
    "delta_hat0": Key("vector", "dead-zone bound of the inverse (initial value when adapted)", "N m", "n"),
    "adapt": Key("bool", "adapt delta_hat by eq. (33) with |s|"),
    "epsilon": Key("float", "adaptation rate"),
}
CONTROLLER_TYPES: dict[str, tuple[type, dict[str, Key]]] = {
    "nftsm": (NFTSMGains, NFTSM_KEYS),
    "computed_torque": (ComputedTorqueGains, {
        "kp": Key("vector", "K_p of computed torque, theory.md §4", "1/s^2", "n"),
        "kd": Key("vector", "K_d", "1/s", "n"),
        **_BASELINE_KEYS,
    }),
    "smc": (SMCGains, {
        "reach_gain": Key("vector", "K of the reaching term -K sat(s/phi), theory.md §4", "rad/s^2", "n"),
        "phi": Key("float", "boundary layer of the reaching term", "rad/s"),
        **_BASELINE_KEYS,
    }),
    "python": (PythonControllerSpec, {
        "class": Key("str", "'file.py:Class' (path relative to the config file) or 'package.module:Class'"),
        "options": Key("table", "keyword arguments of the class's constructor (a `robot` parameter receives the model, [model])"),
    }),
}
"""``[controller] type`` -> the class holding its keys, and the keys."""
CONTROLLER_KEYS: dict[str, Key] = {
    "type": Key("str", "the law: 'nftsm' (theory.md §4), 'computed_torque', 'smc' (theory.md §4) or 'python' (your class)",
                choices=tuple(CONTROLLER_TYPES)),
    **{k: key for _, keys in CONTROLLER_TYPES.values() for k, key in keys.items()},
}
"""Every key any controller type has (a type's own subset is checked in _build)."""

SCHEMA: dict[str, tuple[type, dict[str, Key]]] = {
    "robot": (RobotParams, ROBOT_KEYS),
    "model": (RobotParams, ROBOT_KEYS),
    "deadzone": (
        DeadZone,
        {
            "k": Key("vector", "dead-zone slopes k_i > 0, eq. (2)", "-", "n"),
            "d_plus": Key("vector", "right breakpoints d_i+ > 0", "N m", "n"),
            "d_minus": Key("vector", "left breakpoints d_i- < 0", "N m", "n"),
        },
    ),
    "planner": (
        PlannerConfig,
        {
            "mode": Key("str", "'paper' (row 3 of D_bm, eq. 9) or 'exact' (row 3 of D_b^-1 D_bm) RNS planner, or 'capture': the reactionless resolved-rate capture planner of [target] (theory.md §5). Default 'paper' on the paper's robot (Table 1) only; on any other [robot] the default is 'exact' (the paper's row lets the base attitude drift on a light base)", choices=CONFIG_PLANNER_MODES),
            "xi": Key("vector", "constant null-space parameter xi0, eq. (14) (RNS modes; not used, and not required, in capture mode)", "rad/s", "n"),
            "accel_limit_deg_s2": Key("float", "(qdd_m)_in per joint for the vector-norm check, eq. (15)", "deg/s^2"),
            "attitude_row": Key("str", "capture: attitude constraint row g, 'exact' (row 3 of D_b^-1 D_bm) or 'paper' (row 3 of D_bm)", choices=ATTITUDE_ROWS),
            "capture_gain": Key("float", "capture: K in [g; J*] qd_m = [0; pd_d + K (p_d - p)]", "1/s"),
            "damping_threshold": Key("float", "capture: s0; damped least squares when the row-normalised sigma_min of [g; J*] < s0 (0: never)", "-"),
            "damping_max": Key("float", "capture: lambda_max; lambda^2 = lambda_max^2 (1 - sigma_min/s0)^2 below s0", "m"),
            "null_gain": Key("float", "capture: k_null of the secondary objective w = -k_null (q_m - q_m(0)) in the null space of [g; J*] (n > 3; 0: minimum joint rate)", "1/s"),
        },
    ),
    "target": (
        TargetConfig,
        {
            "center": Key("vector", "target centre at t = 0 (planner.mode = 'capture')", "m", "2"),
            "velocity": Key("vector", "drift of the target centre", "m/s", "2"),
            "spin": Key("float", "target spin rate about its centre", "rad/s"),
            "grasp_offset": Key("vector", "grasp point from the centre, target frame at t = 0", "m", "2"),
            "capture_time": Key("float", "T_c: end effector on the grasp point with zero relative velocity and acceleration; 0 < T_c <= sim.T", "s"),
            "position_tolerance": Key("float", "capture succeeds when the plant's end effector is within this of the grasp point at T_c; otherwise the case ends status = 'missed' (exit 4)", "m"),
            "speed_tolerance": Key("float", "... and its velocity within this of the grasp point's (the paper's requirement: 0.02 m/s)", "m/s"),
        },
    ),
    "controller": (NFTSMGains, CONTROLLER_KEYS),  # the class of each type: CONTROLLER_TYPES
    "actuator": (ActuatorConfig, {
        "u_max": Key("vector", "saturation |u_i| <= u_max before the dead zone; inf: none", "N m", "n"),
    }),
    "sensor": (SensorConfig, {
        "q_noise_std": Key("vector", "std of the Gaussian noise on the measured joint angles", "rad", "n"),
        "qd_noise_std": Key("vector", "std of the Gaussian noise on the measured joint rates", "rad/s", "n"),
        "seed": Key("float", "noise seed (a whole number); the same seed gives the same run, bit for bit"),
    }),
    "disturbance": (DisturbanceConfig, {
        "amplitude": Key("vector", "joint disturbance torque A sin(2 pi f t + phase), added after the dead zone", "N m", "n"),
        "frequency": Key("vector", "f", "Hz", "n"),
        "phase": Key("vector", "phase", "rad", "n"),
    }),
    "metrics": (MetricsConfig, {
        "settle_after": Key("float", "start t_s of the settling window of the summary metrics (paper: 20 s)", "s"),
    }),
    "initial": (
        InitialConfig,
        {
            "q": Key("vector", "q(0) = [x0, y0, th0, th1..thn]", "m, rad", "n+3"),
            "qd": Key("vector", "qd(0); zero gives zero momentum", "m/s, rad/s", "n+3"),
        },
    ),
    "sim": (
        SimConfig,
        {
            "h": Key("float", "fixed RK4 step, also the controller period", "s"),
            "T": Key("float", "simulated time; T/h must be a whole number", "s"),
            "rate_limit": Key("float", "|qd| above this counts as divergence", "m/s, rad/s"),
            "engine": Key("str", "'python' reference loop or 'compiled' engine", choices=ENGINES),
            "max_memory_gib": Key("float", "refuse a case whose time series would need more memory than this (the CLI holds one case at a time)", "GiB"),
        },
    ),
    "output": (
        OutputConfig,
        {
            "timeseries": Key("bool", "write timeseries_<case>.csv"),
            "figures": Key("bool", "write the figures"),
            "format": Key("str", "figure format", choices=FIGURE_FORMATS),
            "dpi": Key("float", "raster resolution of PNG figures, 10..2000", "1/inch"),
            "title": Key("str", "what the case is, for figure titles; empty: described from the controller and planner"),
            "animation": Key("bool", "capture: write capture_<case>.gif (matplotlib + pillow)"),
            "formats": Key("list", "time-series (and sweep results) files: any of 'csv' (timeseries_<case>.csv), 'parquet' "
                           "(timeseries_<case>.parquet; needs pyarrow: pip install 'spacerobot[parquet]'), 'mat' "
                           "(timeseries.mat, one MATLAB struct per case with the CSV's column names)", choices=("csv", "parquet", "mat")),
        },
    ),
}
IGNORED_SECTIONS = ("provenance",)
ALIASES = {("controller", "model"): "model"}
"""Deprecated sub-tables: ``[controller.model]`` is read as ``[model]`` (with a warning)."""
SECTION_DOCS = {
    "model": "The robot as the onboard software knows it (theory.md §1): the RNS and capture planners compute "
    "their coupling rows from it and the built-in controllers their D*, h*, in both engines, while `[robot]` "
    "is the true plant. Every key defaults to the plant's `[robot]` value, so an empty or absent table means "
    "the model matches the plant (no model error). `[controller.model]` is a deprecated alias of this table "
    "(read the same, with a one-line warning). summary.json gives `model_relative_difference`, "
    "(model - plant) / plant per parameter.",
}


class ConfigDeprecation(FutureWarning):
    """A deprecated config spelling that still works (shown to the user as one ``warning:`` line)."""


@contextmanager
def deprecations_to_stderr(where: str):
    """Within the block, print each :class:`ConfigDeprecation` as one ``warning: WHERE: ...`` line on stderr.

    Other warnings pass through unchanged.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConfigDeprecation)
        try:
            yield
        finally:
            for w in caught:
                if issubclass(w.category, ConfigDeprecation):
                    print(" ".join(f"warning: {where}: {w.message}".split()), file=sys.stderr)
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


@dataclass(frozen=True)
class CaseConfig:
    """Everything one simulated case needs."""

    name: str
    robot: RobotParams
    deadzone: DeadZone
    planner: PlannerConfig
    controller: NFTSMGains | ComputedTorqueGains | SMCGains | PythonControllerSpec
    model: RobotParams
    actuator: ActuatorConfig
    sensor: SensorConfig
    disturbance: DisturbanceConfig
    metrics: MetricsConfig
    initial: InitialConfig
    sim: SimConfig
    output: OutputConfig
    target: TargetConfig = TargetConfig()

    @property
    def controller_type(self) -> str:
        """``[controller] type`` of the case."""
        return next(t for t, (cls, _) in CONTROLLER_TYPES.items() if isinstance(self.controller, cls))

    @property
    def model_matches_plant(self) -> bool:
        """The model (``[model]``, of the planner and the controller) is the plant (no model error)."""
        return self.model.as_array().tolist() == self.robot.as_array().tolist()

    @property
    def controller_model(self) -> RobotParams:
        """Deprecated name of :attr:`model` (the controller and the planner share one model)."""
        return self.model


@dataclass(frozen=True)
class RunConfig:
    """A validated config file: its cases, in file order."""

    source: str
    cases: tuple
    sha256: str | None = None
    """SHA-256 of the file's bytes (set by :func:`load`)."""
    inputs: tuple = ()
    """Other files the config read (``robot.urdf``), as given paths resolved against the config's folder."""


def _suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _size(n_bytes: float) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes / 2**10:.3g} KiB"


def _coerce(path: str, key: Key, value):
    """Type- and shape-check one TOML value; returns the Python value.

    Ranges are checked by the domain classes (``NFTSMGains``, ``DeadZone``,
    ...), so the Python API and the config give the same messages.
    """
    def is_num(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if key.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {show(value)}")
        return value
    if key.kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {show(value)}")
        if key.choices and value not in key.choices:
            raise ConfigError(
                f"{path}: must be one of {', '.join(key.choices)}, got {show(value)}{_suggest(value, key.choices)}"
            )
        return value
    if key.kind == "list":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{path}: expected a list of strings, got {show(value)}")
        for v in value:
            if key.choices and v not in key.choices:
                raise ConfigError(f"{path}: each must be one of {', '.join(key.choices)}, got {show(v)}{_suggest(v, key.choices)}")
        return tuple(value)
    if key.kind == "table":
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a table, got {show(value)}")
        return dict(value)
    if key.kind == "float":
        if not is_num(value):
            raise ConfigError(f"{path}: expected a number, got {show(value)}")
        return float(value)
    if key.size == "n" and is_num(value):
        return float(value)  # one value for every joint; sized in _build
    if not isinstance(value, list) or not all(is_num(v) for v in value) or not value:
        also = " (or one number for every joint)" if key.size == "n" else ""
        raise ConfigError(f"{path}: expected a list of {key.size} numbers{also}, got {show(value)}")
    return tuple(float(v) for v in value)


def _attr(sec: str) -> str:
    """CaseConfig attribute of a SCHEMA section."""
    return sec.replace(".", "_")


def _sections(prefix: str, tables: dict, labels: dict | None = None) -> dict[str, dict]:
    """Validate the section tables of the top level or of one case.

    A deprecated sub-table (:data:`ALIASES`, ``[controller.model]``) is read as
    its section, with a :class:`ConfigDeprecation` warning; ``labels`` then
    maps the section to the name the file used, for error messages.
    """
    out = {}
    for name, table in tables.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{prefix}{name}: expected a table, got {show(table)}")
        table = dict(table)
        for (parent, sub), target in ALIASES.items():
            if parent != name or sub not in table:
                continue
            old = f"{parent}.{sub}"
            if target in tables:
                raise ConfigError(f"{prefix}{old}: a deprecated alias of [{target}], which is also set; keep [{target}] only")
            warnings.warn(ConfigDeprecation(
                f"{prefix}{old}: deprecated; write it as [{target}] (one model of the robot for the planner and "
                "the controller, docs/config.md)"), stacklevel=2)
            out[target] = _section(prefix, target, table.pop(sub), old)
            if labels is not None:
                labels[target] = old
        out[name] = _section(prefix, name, table)
    return out


def _section(prefix: str, name: str, table, label: str | None = None) -> dict:
    label = label or name
    if not isinstance(table, dict):
        raise ConfigError(f"{prefix}{label}: expected a table, got {show(table)}")
    keys = SCHEMA[name][1]
    out = {}
    for k, v in table.items():
        if k not in keys:
            raise ConfigError(f"{prefix}{label}.{k}: unknown key{_suggest(k, keys)}")
        out[k] = _coerce(f"{prefix}{label}.{k}", keys[k], v)
    return out


_FIELD = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)")


PAPER_LINKS = 3
"""Chain length of the paper case, whose defaults (theory.md §9) fill unset keys."""


def _sized(name: str, sections: dict[str, dict], overridden: dict[str, set], labels: dict | None = None) -> dict[str, dict]:
    """Every vector key sized for the case's n links, defaults filled in.

    n comes from ``robot.lengths`` (3, the paper robot, when unset).  A number
    given for a per-joint key is used for every joint.  Unset keys take the
    paper defaults when n = 3; for another n, only defaults that are the same
    for every joint carry over (``d_minus`` defaults to ``-d_plus``), and the
    rest must be set -- the error lists them.
    """
    lengths = sections.get("robot", {}).get("lengths")
    n = len(lengths) - 1 if isinstance(lengths, tuple) else PAPER_LINKS
    source = "from robot.lengths" if isinstance(lengths, tuple) else "the paper robot; robot.lengths is unset"
    if n < 1:
        raise ConfigError(f"{_where(name, 'robot', 'lengths', overridden)}robot.lengths: expected l0 and at least one link length, got {len(lengths)} value(s)")
    out = {sec: dict(v) for sec, v in sections.items()}
    missing = []
    for sec in SCHEMA:
        values = out.setdefault(sec, {})
        cls, keys = section_schema(sec, values)
        defaults = {f.name: f.default for f in fields(cls)}
        for k, key in keys.items():
            if key.kind != "vector":
                continue
            size = key.length(n)
            label = (labels or {}).get(sec, sec)
            where = f"{_where(name, sec, k, overridden)}{label}.{k}"
            if k in values:
                v = values[k]
                if isinstance(v, float):
                    values[k] = (v,) * size
                elif len(v) != size:
                    raise ConfigError(f"{where}: the robot has {_count(n, 'link')} ({source}), so {label}.{k} needs {_count(size, 'value')}, got {len(v)}")
                continue
            if sec == "model" or n == PAPER_LINKS or defaults[k] is None or key.size == "2":
                continue
            if sec == "planner" and k == "xi" and values.get("mode") == CAPTURE_MODE:
                values[k] = (0.0,) * size  # not used by the capture planner, so not required
                continue
            if sec == "deadzone" and k == "d_minus":
                if "d_plus" in values:  # listed as missing otherwise
                    values[k] = tuple(-x for x in values["d_plus"])
            elif sec == "initial" and k == "qd":
                values[k] = (0.0,) * size
            elif sec == "planner" and k == "xi" and values.get("mode") == CAPTURE_MODE:
                values[k] = (0.0,) * size  # the capture planner does not use xi
            elif len(set(defaults[k])) == 1:
                values[k] = (defaults[k][0],) * size
            elif not (sec == "robot" and k == "lengths"):
                missing.append(f"{sec}.{k} ({_count(size, 'value')})")
    if missing:
        raise ConfigError(
            f"{_where(name, 'robot', 'lengths', overridden)}robot.lengths: the robot has {_count(n, 'link')}, and the paper's "
            f"3-link defaults do not apply to: {', '.join(missing)}; set them"
        )
    return out


def section_schema(sec: str, values: dict) -> tuple[type, dict[str, Key]]:
    """The class and keys of section ``sec``; for ``controller``, those of its ``type``."""
    if sec != "controller":
        return SCHEMA[sec]
    return CONTROLLER_TYPES[values.get("type", "nftsm")]


def _count(n: int, noun: str) -> str:
    """``1 link``, ``2 links``."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _where(name: str, sec: str, key: str, overridden: dict[str, set]) -> str:
    """``cases.NAME.`` when the case itself sets ``sec.key``, else nothing (a top-level value)."""
    return f"cases.{name}." if key in overridden.get(sec, ()) else ""


def _build(name: str, sections: dict[str, dict], overridden: dict[str, set], base_dir: str = ".",
           labels: dict | None = None) -> CaseConfig:
    """Construct the domain objects of one case (they check every range).

    ``overridden[sec]`` holds the keys the case itself sets; an error about
    any other key comes from the top-level sections and is not prefixed with
    the case name.
    """
    ctrl = sections.get("controller", {})
    kind = ctrl.get("type", "nftsm")
    own = CONTROLLER_TYPES[kind][1]
    for k in ctrl:
        if k != "type" and k not in own:
            raise ConfigError(
                f"{_where(name, 'controller', k, overridden)}controller.{k}: not a key of controller type "
                f"{show(kind)} (its keys: {', '.join(own)})"
            )
    effort_is_u_max = "u_max" not in sections.get("actuator", {})
    sections = _sized(name, sections, overridden, labels)
    labels = labels or {}
    built = {}
    for sec in SCHEMA:
        values = dict(sections.get(sec, {}))
        cls, _ = section_schema(sec, values)
        values.pop("type", None) if sec == "controller" else None
        if sec == "model":  # the plant's value for every key the model leaves out
            values = {**sections.get("robot", {}), **values}
        if sec == "planner" and "mode" not in values:  # the paper's row on the paper's robot only (issue 14 §3)
            values["mode"] = default_mode(built["robot"])
        if cls is PythonControllerSpec:
            values = {"spec": values.get("class", ""), "options": values.get("options", {}), "base_dir": base_dir}
        try:
            built[_attr(sec)] = cls(**values)
        except ValueError as exc:
            msg = str(exc)
            field = _FIELD.match(msg)
            raise ConfigError(f"{_where(name, sec, field.group(1) if field else '', overridden)}{labels.get(sec, sec)}.{msg}") from None
    if effort_is_u_max and any(math.isfinite(v) for v in built["robot"].joint_effort):
        built["actuator"] = ActuatorConfig(u_max=built["robot"].joint_effort)  # effort bounds u, eq. (55)
    case = CaseConfig(name=name, **built)
    from .dynamics import kernels_for

    for sec in ("robot", "controller.model"):
        try:  # a chain longer than the shipped kernels: Robot's own message, naming the key that set it
            kernels_for(getattr(case, _attr(sec)).n_links)
        except ValueError as exc:
            raise ConfigError(f"{_where(name, sec, 'lengths', overridden)}{sec}.lengths: {exc}") from None
    _check_initial_rates(case, name, overridden)
    if case.planner.mode == CAPTURE_MODE:
        _check_capture(case, name, overridden)
    return case


def _check_initial_rates(case: CaseConfig, name: str, overridden: dict[str, set]) -> None:
    """``initial.q`` and ``initial.qd`` inside the joint limits (docs/theory.md eqs. (56)-(57))."""
    from .limits import first_violation

    r = case.robot
    v = first_violation([case.initial.q[3:]], [case.initial.qd[3:]], r)
    if v is not None:
        key = "qd" if v.kind == "velocity" else "q"
        limit = {"lower": "joint_lower", "upper": "joint_upper", "velocity": "joint_velocity"}[v.kind]
        raise ConfigError(f"{_where(name, 'initial', key, overridden)}initial.{key}: {v.describe(0.0)} (robot.{limit})")


def _check_capture(case: CaseConfig, name: str, overridden: dict[str, set]) -> None:
    """Cross-section checks of a capture case; an unreachable target is refused (theory.md §5)."""
    from .dynamics import Robot

    if case.robot.n_links < MIN_CAPTURE_LINKS:
        raise ConfigError(
            f"{_where(name, 'planner', 'mode', overridden)}planner.mode: 'capture' needs an arm of at least "
            f"{MIN_CAPTURE_LINKS} links (the attitude row and the two end-effector rows of [g; J*] qd_m = [0; v] "
            f"take 3 joint rates), got {case.robot.n_links}"
        )
    if case.target.capture_time > case.sim.T:
        raise ConfigError(
            f"{_where(name, 'target', 'capture_time', overridden)}target.capture_time: must be within (0, sim.T = "
            f"{show(case.sim.T)}], got {show(case.target.capture_time)}"
        )
    if any(v != 0.0 for v in case.initial.qd):
        raise ConfigError(
            f"{_where(name, 'initial', 'qd', overridden)}initial.qd: the capture planner assumes zero momentum "
            f"(theory.md §5), so initial.qd must be zero, got {show(list(case.initial.qd))}"
        )
    # the plan is made on the model (theory.md §1); a plan the plant cannot follow ends status "missed"
    why = check_reachable(Robot(case.model), case.target.target(), case.initial.q, case.sim.T, case.sim.h)
    if why is not None:
        keys = overridden.get("target", set())
        raise ConfigError(f"{'cases.' + name + '.' if keys else ''}target: {why}")


def _expand_urdf(name: str, sections: dict[str, dict], overridden: dict[str, set], base_dir: Path, inputs: list,
                 labels: dict | None = None) -> dict:
    """``robot.urdf`` (and ``model.urdf``) replaced by the chain the URDF describes.

    The path is relative to ``base_dir`` (the config's folder).  Setting any of
    :data:`URDF_KEYS` besides ``urdf`` is an error naming them; a URDF that does
    not fit the chain model is an error naming its element.
    """
    from .dynamics import kernels_for
    from .urdf import load_urdf

    out = dict(sections)
    for sec in ("robot", "model"):
        values = out.get(sec, {})
        if "urdf" not in values:
            continue
        label = (labels or {}).get(sec, sec)
        values = dict(values)
        given = values.pop("urdf")
        clash = [k for k in URDF_KEYS if k in values]
        own = {"urdf", *clash} & overridden.get(sec, set())
        where = f"cases.{name}." if own else ""
        if clash:
            raise ConfigError(
                f"{where}{label}.urdf: the URDF gives the chain, so {', '.join(f'{label}.{k}' for k in clash)} "
                "cannot also be set; remove them or the urdf key"
            )
        path = Path(given) if Path(given).is_absolute() else Path(base_dir) / given
        try:
            params = load_urdf(path, spatial=False)  # the closed loop is planar
            kernels_for(params.n_links)  # a chain longer than the shipped kernels: Robot's own message
        except ValueError as exc:  # naming the file once, then the element
            msg = str(exc) if str(exc).startswith(str(path)) else f"{path}: {exc}"
            raise ConfigError(f"{where}{label}.urdf: {msg}") from None
        if path not in inputs:
            inputs.append(path)
        values.update({k: getattr(params, k) for k in URDF_KEYS})
        for k in LIMIT_KEYS:  # the URDF's <limit>, unless the config sets the key
            values.setdefault(k, getattr(params, k))
        out[sec] = values
    return out


def _check_case_name(name: str) -> None:
    if len(name) > CASE_NAME_MAX:
        raise ConfigError(f"cases.{show(name)}: case names have at most {CASE_NAME_MAX} characters, got {len(name)}")
    if not name or not name.replace("_", "").replace("-", "").isalnum() or not name.isascii():
        raise ConfigError(f"cases.{show(name)}: case names may hold only ASCII letters, digits, '_' and '-'")


def parse(data: dict, source: str = "<config>", base_dir: str = ".") -> RunConfig:
    """Validate a parsed TOML document.

    Parameters
    ----------
    data : dict
        ``tomllib`` output.
    source : str
        Name used in error messages.
    base_dir : str or Path
        Folder that relative paths in the config (``robot.urdf``, a controller's
        file) are taken from; default the working directory.

    Raises
    ------
    ConfigError
        One line naming the key: ``section.key: ...`` for a top-level value,
        ``cases.NAME.section.key: ...`` for a case's own override.  Every
        case name is checked before any case is built.
    """
    top = [s for s in SCHEMA if "." not in s]
    valid = top + ["cases", *IGNORED_SECTIONS]
    for name in data:
        if name not in valid:
            raise ConfigError(f"{show(name)[1:-1]}: unknown section{_suggest(name, valid)}")
    base_labels: dict[str, str] = {}
    base = _sections("", {name: table for name, table in data.items() if name in SCHEMA}, base_labels)
    cases_table = data.get("cases", {"default": {}})
    if not isinstance(cases_table, dict) or not cases_table:
        raise ConfigError("cases: expected one or more [cases.NAME] tables")
    for case_name, overrides in cases_table.items():
        _check_case_name(case_name)
        if not isinstance(overrides, dict):
            raise ConfigError(f"cases.{case_name}: expected a table, got {show(overrides)}")
    cases, inputs = [], []
    for case_name, overrides in cases_table.items():
        merged = {sec: dict(v) for sec, v in base.items()}
        for sec in overrides:
            if sec not in top:
                raise ConfigError(f"cases.{case_name}.{show(sec)[1:-1]}: unknown section{_suggest(sec, top)}")
        overridden, labels = {}, dict(base_labels)
        for sec, values in _sections(f"cases.{case_name}.", overrides, labels).items():
            if sec == "controller" and "type" in values:
                merged[sec] = {}  # a case that names its law starts from that law's defaults
            merged.setdefault(sec, {}).update(values)
            overridden[sec] = set(values)
        merged = _expand_urdf(case_name, merged, overridden, Path(base_dir), inputs, labels)
        cases.append(_build(case_name, merged, overridden, base_dir, labels))
    return RunConfig(source=source, cases=tuple(cases), inputs=tuple(inputs))


MAX_TOML_BYTES = 16 << 20
"""Largest config or sweep file read [bytes] (16 MiB): a bigger or endless one (``/dev/zero``) is refused unread."""


def read_toml(path: Path) -> tuple[bytes, dict]:
    """The bytes of a TOML file and its parsed document.

    Raises
    ------
    ConfigError
        ``PATH: no such file``, ``PATH: cannot read: ...``, ``PATH: larger
        than 16 MiB ...`` (:data:`MAX_TOML_BYTES`) or ``PATH: invalid TOML:
        ...`` (with its line).
    """
    try:
        raw = read_limited(path, MAX_TOML_BYTES, "a config or sweep file")
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from None
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    try:
        return raw, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def load(path) -> RunConfig:
    """Read and validate a TOML config file.

    Raises
    ------
    ConfigError
        Missing or unreadable file, broken TOML (with its line), or any
        invalid key or value.
    """
    path = Path(path)
    raw, data = read_toml(path)
    try:
        return replace(parse(data, str(path), str(path.parent)), sha256=hashlib.sha256(raw).hexdigest())
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


# ----------------------------------------------------------------- writing
def case_tables(case: CaseConfig) -> dict[str, dict]:
    """Every key of a case, defaults filled in, as plain TOML-ready values."""
    out = {}
    for sec, (_, keys) in SCHEMA.items():
        obj = getattr(case, _attr(sec))
        if sec == "controller":
            kind = case.controller_type
            if kind == "python":
                out[sec] = {"type": kind, "class": obj.resolved(), "options": dict(obj.options)}
            else:
                out[sec] = {"type": kind, **{k: getattr(obj, k) for k in CONTROLLER_TYPES[kind][1]}}
            continue
        out[sec] = {k: getattr(obj, k) for k in keys if k not in SOURCE_KEYS}
    return out


def dump_resolved(cfg: RunConfig, provenance: dict) -> str:
    """``config.resolved.toml``: each case fully resolved; re-running it gives the same run."""
    lines = ["# Resolved configuration written by python -m spacerobot.run; every default filled in.", ""]
    if cfg.inputs:
        lines += [f"# The robot chain was read from {', '.join(str(p) for p in cfg.inputs)} and is written here as",
                  "# numbers (lengths, com_offsets, masses, inertias), so this file runs without it.", ""]
    lines.append("[provenance]")
    lines += [f"{k} = {toml_value(v)}" for k, v in provenance.items() if v is not None]
    for case in cfg.cases:
        for sec, table in case_tables(case).items():
            lines += ["", f"[cases.{case.name}.{sec}]"]
            lines += [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def reference_markdown() -> str:
    """The key reference, as committed in docs/config.md."""
    lines = [
        "# Configuration reference",
        "",
        "Generated by `python -m spacerobot.config > docs/config.md`; a test keeps it in step with the code.",
        "Every key is optional; the default is the paper case (theory.md §9).",
        "Per-case overrides go in `[cases.NAME.SECTION]` tables; without `[cases]` the file is one case named `default`.",
        "",
        "n is the number of links, inferred from `robot.lengths` (l0, then l1..ln; 3 when unset). A per-joint key",
        "(`n numbers or one`) takes one number for every joint. For n != 3 the paper's defaults carry over only where",
        "they are the same for every joint (`k`, `alpha`, `mu1`, `mu2`, zero `initial.qd`), and `deadzone.d_minus`",
        "defaults to `-d_plus`; the rest (masses, inertias, `d_plus`, `beta`, `delta_hat0`, `xi`, `initial.q`) must",
        "be set, and the error lists them.",
        "",
    ]
    def table(cls, keys, rename=None):
        defaults = {f.name: f.default for f in fields(cls)}
        out = ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
        for k, key in keys.items():
            kind = f"{key.size} numbers" + (" or one" if key.size == "n" else "") if key.kind == "vector" else (
                "list of str" if key.kind == "list" else key.kind)
            default = defaults.get((rename or {}).get(k, k))
            if not isinstance(default, (bool, int, float, str, tuple)):
                default = None  # options (a table) and factories have no TOML default
            shown = "l_i/2" if default is None and k == "com_offsets" else ("-" if default in (None, "") else toml_value(default))
            if sec in SECTION_DOCS:
                shown = f"robot.{k}"
            out.append(f"| `{k}` | {kind} | {key.unit} | `{shown}` | {key.doc.replace('|', chr(92) + '|')} |")
        return out + [""]

    for sec, (cls, keys) in SCHEMA.items():
        lines += [f"## [{sec}]", ""]
        if sec in SECTION_DOCS:
            lines += [SECTION_DOCS[sec], ""]
        if sec != "controller":
            lines += table(cls, keys)
            continue
        lines += [f"`type` ({', '.join(f'`{t}`' for t in CONTROLLER_TYPES)}; default `nftsm`) selects the law; "
                  "each type has its own keys, and a key of another type is an error. A case that sets "
                  "`type` starts from that type's defaults (the top-level `[controller]` keys are not inherited).", ""]
        for kind, (tcls, tkeys) in CONTROLLER_TYPES.items():
            lines += [f"### type = \"{kind}\"", ""]
            lines += table(tcls, tkeys, {"class": "spec"})
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(reference_markdown())
