"""The config schema: every section's keys, defaults, units and the frozen case dataclasses."""
from __future__ import annotations

import difflib
import functools
import math
from dataclasses import dataclass

from .._validate import check_scalar, check_vector, show, toml_value
from ..control.actuation import ActuatorConfig, DisturbanceConfig, SensorConfig
from ..control.laws import DZ_INVERSES, ComputedTorqueGains, NFTSMGains, SMCGains
from ..control.deadzone import DeadZone
from ..model.params import RobotParams
from ..plan.capture import ATTITUDE_ROWS, Target
from ..plan.rns import DEFAULT_ACCEL_LIMIT_DEG_S2, PLANNER_MODES
from ..control.user import PythonControllerSpec
from ..sim.reference import DEFAULT_RATE_LIMIT


ENGINES = ("python", "compiled")
FIGURE_FORMATS = ("png", "pdf", "svg")
CASE_NAME_MAX = 64


BYTES_PER_ROW = 8 * (47 + 48 + 52 + 6)


class ConfigError(ValueError):
    """A configuration problem; the message names the offending key or value."""


CAPTURE_MODE = "capture"
CONFIG_PLANNER_MODES = PLANNER_MODES + (CAPTURE_MODE,)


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
        if self.accel_limit_deg_s2 != math.inf:  # inf: no check (the default on a robot other than the paper's)
            object.__setattr__(self, "accel_limit_deg_s2",
                               check_scalar(self.accel_limit_deg_s2, "accel_limit_deg_s2", 0.0))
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
    spin_axis: tuple = (0.0, 0.0, 1.0)
    """A spatial target's spin axis (inertial frame); a planar target spins about z."""

    def __post_init__(self):
        for name in ("center", "velocity", "grasp_offset"):  # 2 (planar) or 3 (spatial): the config checks which
            v = check_vector(getattr(self, name), None, name)
            if v.size not in (2, 3):
                raise ValueError(f"{name}: must have 2 values (planar) or 3 (spatial), got {v.size}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        object.__setattr__(self, "spin_axis", tuple(float(v) for v in check_vector(self.spin_axis, 3, "spin_axis")))
        object.__setattr__(self, "spin", check_scalar(self.spin, "spin"))
        object.__setattr__(self, "capture_time", check_scalar(self.capture_time, "capture_time", 0.0))
        for name in ("position_tolerance", "speed_tolerance"):
            object.__setattr__(self, name, check_scalar(getattr(self, name), name, 0.0))

    def target(self) -> Target:
        """The :class:`~spacerobot.plan.capture.Target` of these settings (the tolerances are the run's, not the target's)."""
        return Target(self.center, self.velocity, self.spin, self.grasp_offset, self.capture_time)

    def spatial_target(self):
        """The :class:`~spacerobot.plan.capture.SpatialTarget` of these settings (3-D centre, velocity, offset; spin about ``spin_axis``)."""
        from ..plan.capture import SpatialTarget

        return SpatialTarget(center=self.center, velocity=self.velocity, spin_axis=self.spin_axis, spin_rate=self.spin,
                             grasp_offset=self.grasp_offset, capture_time=self.capture_time,
                             position_tolerance=self.position_tolerance, speed_tolerance=self.speed_tolerance)


@dataclass(frozen=True)
class InitialConfig:
    """Initial plant state (theory.md §9)."""

    q: tuple = (0.0, 0.0, -math.pi / 6, 0.8, 1.7, -2.65)
    qd: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    on_plan: bool = False
    """Start on the RNS plan: qd(0) from :func:`spacerobot.study.case.initial_velocity` (qd must be zero)."""

    def __post_init__(self):
        if not isinstance(self.on_plan, bool):
            raise ValueError(f"on_plan: must be true or false, got {show(self.on_plan)}")
        if self.on_plan and any(v != 0.0 for v in self.qd):
            raise ValueError("on_plan: qd(0) is then the plan's, so initial.qd must be zero (or unset); "
                             f"got {show(list(self.qd))}")
        q = check_vector(self.q, None, "q")
        # planar: qd matches q; spatial: q holds a quaternion (4) for the 3 angular rates, so qd has one fewer
        qd = check_vector(self.qd, None, "qd")
        if qd.size not in (q.size, q.size - 1):
            raise ValueError(f"qd: must have {q.size} values (planar) or {q.size - 1} (spatial), as q has {q.size}; got {qd.size}")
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
    """Settling window of the summary metrics (theory.md §8)."""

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
    spatial_size: str | None = None
    """The length for a spatial robot when it differs (``"6n+6"`` for ``robot.inertias``)."""

    def length(self, n_links: int, spatial: bool = False) -> int:
        """Vector length for a robot of ``n_links`` links (joints), planar or ``spatial``."""
        size = self.spatial_size if spatial and self.spatial_size else self.size
        return SIZES[size](n_links)


SIZES = {"n": lambda n: n, "n+1": lambda n: n + 1, "n+3": lambda n: n + 3, "n+6": lambda n: n + 6,
         "n+7": lambda n: n + 7, "2": lambda n: 2, "3": lambda n: 3, "3n": lambda n: 3 * n,
         "3n+3": lambda n: 3 * n + 3, "6n+6": lambda n: 6 * n + 6}
"""Vector lengths of ``Key.size`` for n links."""


ROBOT_KEYS: dict[str, Key] = {
            "lengths": Key("vector", "l0 (base CoM to joint 1), then link lengths l1..ln; n links is inferred from it", "m", "n+1"),
            "com_offsets": Key("vector", "b1..bn, joint i to CoM of link i, in [0, l_i]; default l_i/2", "m", "n"),
            "masses": Key("vector", "m0..mn (paper: m3 = 21.9, theory.md §9). Spatial: m0 (base), m1..mn; n joints from its length", "kg", "n+1"),
            "inertias": Key("vector", "J0..Jn about each CoM. Spatial: 6 values per body, base first, each (ixx, ixy, ixz, iyy, iyz, izz) about its CoM in its own frame (6n+6 numbers), positive definite, principal moments with I1 + I2 >= I3", "kg m^2", "n+1", spatial_size="6n+6"),
            "tip_mass": Key("float", "m_t >= 0 of a payload or gripper at the tip of link n, lumped into link n (theory.md §1)", "kg"),
            "tip_inertia": Key("float", "J_t >= 0 of the tip body about its own CoM (at the tip)", "kg m^2"),
            "joint_lower": Key("vector", "lower joint-angle limits (URDF <limit lower>; planar and spatial robots alike); -inf: none. A plan below them is refused (exit 2), a run below them ends with status 'limit' (exit 5); docs/theory.md eq. (56)", "rad", "n"),
            "joint_upper": Key("vector", "upper joint-angle limits (URDF <limit upper>); inf: none; the same rule", "rad", "n"),
            "joint_velocity": Key("vector", "joint-rate limits |thd_i| <= joint_velocity_i (URDF <limit velocity>); inf: none; the same rule on the rates, eq. (57)", "rad/s", "n"),
            "joint_effort": Key("vector", "actuator bound (URDF <limit effort>; planar and spatial); inf: none. It is actuator.u_max when that is not set", "N m", "n"),
            "urdf": Key("str", "read the chain from this URDF (spacerobot.model.urdf.load_urdf; path relative to the config "
                        "file): planar (lengths, com_offsets, masses, inertias and the joint limits) when every moving "
                        "joint's axis is (0 0 1) and every joint origin and CoM lies on its link's x axis with no rpy "
                        "(load_urdf's planar rules), spatial (the spatial keys below and the joint limits) otherwise or with spatial = true. "
                        "The keys it gives may not also be set. config.resolved.toml holds the numbers read, not the "
                        "path, so it runs without the URDF"),
            "spatial": Key("bool", "true: a spatial robot (a free-flying 6-DoF base and n revolute joints, docs/theory.md §10), "
                           "written with the spatial keys (masses, coms, inertias, joint_xyz, joint_rpy, joint_axes, "
                           "tip_xyz, tip_rpy) or read from robot.urdf; false: planar (a URDF that is not planar is refused). "
                           "Unset: a URDF's own kind, else planar"),
            "coms": Key("vector", "spatial: each body's CoM in its own frame, 3 values per body, base first (default 0)", "m", "3n+3"),
            "joint_xyz": Key("vector", "spatial: joint i's origin in link i-1's frame (the base frame for joint 1; URDF <origin xyz>), 3 values per joint", "m", "3n"),
            "joint_rpy": Key("vector", "spatial: joint i's origin orientation (URDF <origin rpy>, R = Rz(yaw) Ry(pitch) Rx(roll)), 3 values per joint (default 0)", "rad", "3n"),
            "joint_axes": Key("vector", "spatial: joint i's axis in link i's frame (URDF <axis>), 3 values per joint, each non-zero (normalised)", "-", "3n"),
            "tip_xyz": Key("vector", "spatial: the end-effector frame's origin in link n's frame (default 0)", "m", "3"),
            "tip_rpy": Key("vector", "spatial: the end-effector frame's orientation in link n's frame (default 0)", "rad", "3"),
        }
URDF_KEYS = ("lengths", "com_offsets", "masses", "inertias")
PLANAR_ONLY_KEYS = ("lengths", "com_offsets", "tip_mass", "tip_inertia")
"""``[robot]`` keys of a planar chain only."""
SPATIAL_ONLY_KEYS = ("coms", "joint_xyz", "joint_rpy", "joint_axes", "tip_xyz", "tip_rpy")
"""``[robot]`` keys of a spatial chain only (``masses`` and ``inertias`` are both kinds')."""


SOURCE_KEYS = ("urdf",)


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
            "epsilon": Key("vector", "ADC adaptation rate per joint, eq. (33). Unset: the paper's 0.5, lowered on a joint lighter than the paper's lightest to 0.5 (D*_ii / 2.839258 kg m^2)^2 with D* the model's reduced inertia at initial.q, eq. (33a); config.resolved.toml and summary.json give the values used", "-", "n"),
            "delta_hat0": Key("vector", "initial dead-zone bound estimate", "N m", "n"),
            "boundary_layer": Key("float", "phi >= 0: sgn(sigma) -> sat(sigma/phi) when > 0; 0 is the paper's sgn. In the unit of sigma = D*^-1 Gamma s; abs(sigma) is about 1e-4 in the paper case, so layers of 1e-5..1e-3 trade accuracy for less chattering", "as sigma"),
        }
_BASELINE_KEYS: dict[str, Key] = {
    "lam": Key("vector", "Lambda of the sliding variable s = ed + Lambda e", "1/s", "n"),
    "dz_inverse": Key("str", "dead-zone inverse u_dz: 'none', 'switching' (-delta_hat sgn(s)) or 'smooth' (-delta_hat tanh(s/w))", choices=DZ_INVERSES),
    "width": Key("float", "w of the smooth inverse", "rad/s"),
    "delta_hat0": Key("vector", "dead-zone bound of the inverse (initial value when adapted)", "N m", "n"),
    "adapt": Key("bool", "adapt delta_hat by eq. (33) with |s|"),
    "epsilon": Key("vector", "adaptation rate per joint (with adapt = true)", "-", "n"),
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


CONTROLLER_KEYS: dict[str, Key] = {
    "type": Key("str", "the law: 'nftsm' (theory.md §4), 'computed_torque', 'smc' (theory.md §4) or 'python' (your class)",
                choices=tuple(CONTROLLER_TYPES)),
    **{k: key for _, keys in CONTROLLER_TYPES.values() for k, key in keys.items()},
}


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
            "accel_limit_deg_s2": Key("float", "(qdd_m)_in per joint for the vector-norm check, eq. (15). Default: the paper's 0.05 on the paper's robot (Table 1), inf (no check) on any other, whose requirement the paper's number is not", "deg/s^2"),
            "attitude_row": Key("str", "capture: attitude constraint row g, 'exact' (row 3 of D_b^-1 D_bm) or 'paper' (row 3 of D_bm)", choices=ATTITUDE_ROWS),
            "capture_gain": Key("float", "capture: K in [g; J*] qd_m = [0; pd_d + K (p_d - p)]", "1/s"),
            "damping_threshold": Key("float", "capture: s0; damped least squares when the row-normalised sigma_min of [g; J*] < s0 (0: never). A spatial robot's default is 0.004 (spacerobot.plan.capture.SPATIAL_DAMPING_THRESHOLD): its 6-row [G_w; J*_v] has a sigma_min about a tenth of the planar one's, and 0.004 damps the share of random poses (about 30 %) that 0.04 damps on the paper arm", "-"),
            "damping_max": Key("float", "capture: lambda_max; lambda^2 = lambda_max^2 (1 - sigma_min/s0)^2 below s0", "m"),
            "null_gain": Key("float", "capture: k_null of the secondary objective w = -k_null (q_m - q_m(0)) in the null space of [g; J*] (n > 3; 0: minimum joint rate)", "1/s"),
        },
    ),
    "target": (
        TargetConfig,
        {
            "center": Key("vector", "target centre at t = 0 (planner.mode = 'capture'); spatial robots: 3 values, inertial frame", "m", "2", spatial_size="3"),
            "velocity": Key("vector", "drift of the target centre (spatial: 3 values)", "m/s", "2", spatial_size="3"),
            "spin": Key("float", "target spin rate about its centre (spatial: about spin_axis)", "rad/s"),
            "spin_axis": Key("vector", "spatial: the target's spin axis in the inertial frame (normalised; R(t) = exp(t spin [axis]x), theory.md eq. (71)); a planar target spins about z, so it may not be set", "-", "3"),
            "grasp_offset": Key("vector", "grasp point from the centre, target frame at t = 0 (spatial: 3 values)", "m", "2", spatial_size="3"),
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
            "q": Key("vector", "q(0) = [x0, y0, th0, th1..thn]. Spatial: [r0 (3), quat (x, y, z, w; unit norm within 1e-6), "
                     "th1..thn] (n+7 numbers): the base frame origin in the inertial frame and its orientation, scalar last", "m, rad", "n+3", spatial_size="n+7"),
            "on_plan": Key("bool", "start the arm moving on the RNS plan instead of at rest: the joint rates are the "
                           "plan's qd_md(0) = P xi at q(0) (from the model) and the base velocity the plant's zero-momentum "
                           "reaction -D_b^-1 D_bm qd_md(0) (docs/theory.md eq. (65)), so the run starts with zero tracking error and "
                           "zero momentum; initial.qd must be zero. RNS planner modes only"),
            "qd": Key("vector", "qd(0); zero gives zero momentum. Spatial: [v_b (3), w_b (3), dth1..dthn] (n+6 numbers): the "
                      "base frame origin's velocity and the base angular velocity, both in the base frame", "m/s, rad/s", "n+3", spatial_size="n+6"),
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


SECTION_DOCS = {
    "model": "The robot as the onboard software knows it (theory.md §1): the RNS and capture planners compute "
    "their coupling rows from it and the built-in controllers their D*, h*, in both engines, while `[robot]` "
    "is the true plant. Every key defaults to the plant's `[robot]` value, so an empty or absent table means "
    "the model matches the plant (no model error). summary.json gives `model_relative_difference`, "
    "(model - plant) / plant per parameter.",
}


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

    @functools.cached_property
    def model_matches_plant(self) -> bool:
        """The model (``[model]``, of the planner and the controller) is the plant (no model error; compared
        once per case: the config is frozen)."""
        return self.model.as_array().tolist() == self.robot.as_array().tolist()


@dataclass(frozen=True)
class RunConfig:
    """A validated config file: its cases, in file order."""

    source: str
    cases: tuple
    sha256: str | None = None
    """SHA-256 of the file's bytes (set by :func:`~spacerobot.study.config.load`)."""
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


def section_schema(sec: str, values: dict) -> tuple[type, dict[str, Key]]:
    """The class and keys of section ``sec``; for ``controller``, those of its ``type``."""
    if sec != "controller":
        return SCHEMA[sec]
    return CONTROLLER_TYPES[values.get("type", "nftsm")]
