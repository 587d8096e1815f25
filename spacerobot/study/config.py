"""Run configuration: TOML -> validated, frozen dataclasses (theory.md §9 defaults).

A config file has the sections of ``SCHEMA`` (every key optional, the
default being the paper case) and an optional ``[cases.NAME]`` table per case,
whose sub-tables override the top-level sections for that case only::

    [controller]
    adc = true

    [cases.adc_off.controller]
    adc = false

Without ``[cases]`` the file describes one case named ``default``.  A
``[provenance]`` table (written into ``config.resolved.toml``) is ignored.

``python -m spacerobot.study.config_docs`` prints the key reference (docs/config.md).
"""
from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from .._validate import read_limited, show
from ..control.actuation import ActuatorConfig
from ..control.laws import transferred_epsilon
from ..plan.capture import MIN_CAPTURE_LINKS, SPATIAL_DAMPING_THRESHOLD, check_outside_base, check_reachable
from ..plan.rns import default_mode
from ..control.user import PythonControllerSpec
from .schema import (
    CAPTURE_MODE,
    CASE_NAME_MAX,
    CONTROLLER_TYPES,
    CaseConfig,
    ConfigError,
    IGNORED_SECTIONS,
    Key,
    RunConfig,
    SCHEMA,
    PLANAR_ONLY_KEYS,
    SPATIAL_ONLY_KEYS,
    URDF_KEYS,
    _suggest,
    section_schema,
)
from ..model.spatial_params import SpatialParams
from .spatial_chain import SPATIAL_KEYS, SpatialChain


"""Longest case name [characters] (it becomes part of file names)."""


"""Peak memory per recorded step of a 3-link case [bytes]: the engine's recording
buffers (47 doubles, with the law's parts), the :class:`~spacerobot.sim.reference.SimResult`
copy (48), the CSV table (52) and the sensor noise (6).  The CLI holds one case
at a time."""


"""``[planner] mode``: the RNS modes of theory.md §3 and the capture planner (theory.md §5)."""


"""The ``[robot]`` keys that ``urdf`` provides (and that may then not be set)."""
LIMIT_KEYS = ("joint_lower", "joint_upper", "joint_velocity", "joint_effort")
"""The ``[robot]`` keys a URDF's ``<limit>`` gives; set beside ``urdf``, they replace the URDF's values."""


"""Keys read to fill in others; not fields of the domain object, not written to ``config.resolved.toml``."""


"""``[controller] type`` -> the class holding its keys, and the keys."""


"""Every key any controller type has (a type's own subset is checked in _build)."""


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


def _sections(prefix: str, tables: dict) -> dict[str, dict]:
    """Validate the section tables of the top level or of one case."""
    out = {}
    for name, table in tables.items():
        out[name] = _section(prefix, name, table)
    return out


def _section(prefix: str, name: str, table) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{prefix}{name}: expected a table, got {show(table)}")
    keys = SCHEMA[name][1]
    out = {}
    for k, v in table.items():
        if k not in keys:
            raise ConfigError(f"{prefix}{name}.{k}: unknown key{_suggest(k, keys)}")
        out[k] = _coerce(f"{prefix}{name}.{k}", keys[k], v)
    return out


_FIELD = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)")


PAPER_LINKS = 3
"""Chain length of the paper case, whose defaults (theory.md §9) fill unset keys."""


def _sized(name: str, sections: dict[str, dict], overridden: dict[str, set]) -> dict[str, dict]:
    """Every vector key sized for the case's n links, defaults filled in.

    n comes from ``robot.lengths`` (3, the paper robot, when unset).  A number
    given for a per-joint key is used for every joint.  Unset keys take the
    paper defaults when n = 3; for another n, only defaults that are the same
    for every joint carry over (``d_minus`` defaults to ``-d_plus``), and the
    rest must be set -- the error lists them.
    """
    spatial = is_spatial_table(sections.get("robot", {}))
    if spatial:
        _check_kind(name, sections, overridden)
        masses = sections["robot"].get("masses")
        if not isinstance(masses, tuple) or len(masses) < 2:
            got = "it is not set" if masses is None else f"got {1 if isinstance(masses, float) else len(masses)} value(s)"
            raise ConfigError(f"{_where(name, 'robot', 'masses', overridden)}robot.masses: a spatial robot needs "
                              f"[m0 (base), m1, ..., mn], n >= 1 joints from its length; {got}")
        n, source = len(masses) - 1, "from robot.masses"
        from ..model.spatial_robot import kernels_for as spatial_kernels_for

        try:  # before any size is judged: more joints than the shipped kernels is the first thing to say
            spatial_kernels_for(n)
        except ValueError as exc:
            raise ConfigError(f"{_where(name, 'robot', 'masses', overridden)}robot.masses: {exc}") from None
    else:
        _check_kind(name, sections, overridden)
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
            size = key.length(n, spatial)
            where = f"{_where(name, sec, k, overridden)}{sec}.{k}"
            if k in values:
                v = values[k]
                if sec == "target" and spatial and out.get("planner", {}).get("mode") != CAPTURE_MODE:
                    continue  # an RNS case's target is not used (config.resolved.toml writes the planar default)
                if isinstance(v, float):
                    values[k] = (v,) * size
                elif len(v) != size:
                    what = _count(n, "joint") if spatial else _count(n, "link")
                    raise ConfigError(f"{where}: the robot has {what} ({source}), so {sec}.{k} needs {_count(size, 'value')}, got {len(v)}")
                continue
            if sec in ("robot", "model") and spatial:
                continue  # SpatialChain fills its own defaults and names what is missing
            if sec == "model" or (n == PAPER_LINKS and not spatial) or defaults.get(k) is None or key.size in ("2", "3"):
                continue
            if sec == "controller" and k == "epsilon":
                continue  # the robot's own: NFTSM from its reduced inertia (eq. (33a), _build), baselines one number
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
        if spatial:
            raise ConfigError(
                f"{_where(name, 'robot', 'masses', overridden)}robot.masses: a spatial robot of {_count(n, 'joint')}; the "
                f"planar paper's defaults do not apply to: {', '.join(missing)}; set them"
            )
        raise ConfigError(
            f"{_where(name, 'robot', 'lengths', overridden)}robot.lengths: the robot has {_count(n, 'link')}, and the paper's "
            f"3-link defaults do not apply to: {', '.join(missing)}; set them"
        )
    return out


def is_spatial_table(robot: dict) -> bool:
    """A ``[robot]`` (or ``[model]``) table describes a spatial chain: ``spatial = true``."""
    return robot.get("spatial") is True


def _check_kind(name: str, sections: dict[str, dict], overridden: dict[str, set]) -> None:
    """The plant and the model are one kind (planar or spatial), and each sets only its kind's keys."""
    spatial = is_spatial_table(sections.get("robot", {}))
    for sec in ("robot", "model"):
        values = sections.get(sec, {})
        if sec == "model" and "spatial" in values and values["spatial"] is not spatial:
            raise ConfigError(
                f"{_where(name, sec, 'spatial', overridden)}{sec}.spatial: the model is the plant's robot as the "
                f"onboard software knows it, so it is {'spatial' if spatial else 'planar'} as [robot] is; remove it")
        wrong = PLANAR_ONLY_KEYS if spatial else SPATIAL_ONLY_KEYS
        for k in wrong:
            if k in values:
                if spatial:
                    why = ("a planar chain's key; a spatial robot (robot.spatial = true) is written with masses, coms, "
                           "inertias, joint_xyz, joint_rpy, joint_axes, tip_xyz and tip_rpy (docs/config.md)")
                else:
                    why = "a spatial robot's key; set robot.spatial = true (or remove it)"
                raise ConfigError(f"{_where(name, sec, k, overridden)}{sec}.{k}: {why}")


def _count(n: int, noun: str) -> str:
    """``1 link``, ``2 links``."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _where(name: str, sec: str, key: str, overridden: dict[str, set]) -> str:
    """``cases.NAME.`` when the case itself sets ``sec.key``, else nothing (a top-level value)."""
    return f"cases.{name}." if key in overridden.get(sec, ()) else ""


def _build(name: str, sections: dict[str, dict], overridden: dict[str, set], base_dir: str = ".") -> CaseConfig:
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
    sections = _sized(name, sections, overridden)
    built = {}
    for sec in SCHEMA:
        values = dict(sections.get(sec, {}))
        cls, _ = section_schema(sec, values)
        values.pop("type", None) if sec == "controller" else None
        if sec == "model":  # the plant's value for every key the model leaves out
            values = {**sections.get("robot", {}), **values}
        if sec in ("robot", "model"):
            if is_spatial_table(values):
                cls = SpatialChain
            else:
                values.pop("spatial", None)  # spatial = false: the planar chain
        if sec == "planner" and "mode" not in values:  # the paper's row on the paper's robot only (theory.md §3)
            values["mode"] = default_mode(built["robot"])
        if sec == "planner" and "accel_limit_deg_s2" not in values and values["mode"] != CAPTURE_MODE \
                and not _is_paper_robot(built["robot"]):
            values["accel_limit_deg_s2"] = math.inf  # the paper's (qdd_m)_in is its robot's requirement, eq. (15)
        if sec == "planner" and "damping_threshold" not in values and isinstance(built["robot"], SpatialChain):
            values["damping_threshold"] = SPATIAL_DAMPING_THRESHOLD  # the spatial family's s0 (eq. (54))
        if cls is PythonControllerSpec:
            values = {"spec": values.get("class", ""), "options": values.get("options", {}), "base_dir": base_dir}
        try:
            built[_attr(sec)] = cls(**values)
        except ValueError as exc:
            msg = str(exc)
            field = _FIELD.match(msg)
            raise ConfigError(f"{_where(name, sec, field.group(1) if field else '', overridden)}{sec}.{msg}") from None
    if effort_is_u_max and any(math.isfinite(v) for v in built["robot"].joint_effort):
        built["actuator"] = ActuatorConfig(u_max=built["robot"].joint_effort)  # effort bounds u, eq. (55)
    case = CaseConfig(name=name, **built)
    from ..model.robot import kernels_for

    for sec in ("robot", "model"):
        if isinstance(getattr(case, _attr(sec)), SpatialChain):
            continue  # SpatialChain checked its kernels (naming robot.masses)
        try:  # a chain longer than the shipped kernels: Robot's own message, naming the key that set it
            kernels_for(getattr(case, _attr(sec)).n_links)
        except ValueError as exc:
            raise ConfigError(f"{_where(name, sec, 'lengths', overridden)}{sec}.lengths: {exc}") from None
    if isinstance(case.robot, SpatialChain):
        _check_spatial(case, name, overridden)
    if kind == "nftsm" and "epsilon" not in ctrl:
        case = replace(case, controller=replace(case.controller, epsilon=transferred_epsilon(reduced_inertia_at_start(case))))
    _check_on_plan(case, name, overridden)
    _check_initial_rates(case, name, overridden)
    if case.planner.mode == CAPTURE_MODE and not isinstance(case.robot, SpatialChain):
        _check_capture(case, name, overridden)
    return case


def _is_paper_robot(robot) -> bool:
    """The robot is Table 1's (theory.md §9), whose requirements the paper's defaults express."""
    return not isinstance(robot, SpatialChain) and default_mode(robot) == "paper"


def reduced_inertia_at_start(case: CaseConfig) -> np.ndarray:
    """``diag D*`` of the case's model at ``initial.q``, shape (n,) [kg m^2] (theory.md eq. (40))."""
    from ..model.family import family
    from ..model.robot import Robot

    robot = Robot(case.model.params if isinstance(case.model, SpatialChain) else case.model)
    D_star, _ = robot.reduced_dynamics(np.asarray(case.initial.q, dtype=float), np.zeros(family(robot).n_v))
    return np.diag(D_star).copy()


def _check_spatial(case: CaseConfig, name: str, overridden: dict[str, set]) -> None:
    """Cross-section checks of a spatial case: the unit base quaternion, the planner's rows (theory.md §10.9, §10.10)."""
    from ..model.spatial_robot import QUAT_TOL

    quat = case.initial.q[3:7]
    norm = math.sqrt(math.fsum(v * v for v in quat))
    if not abs(norm - 1.0) <= QUAT_TOL:
        raise ConfigError(
            f"{_where(name, 'initial', 'q', overridden)}initial.q[3:7]: the base quaternion (x, y, z, w) "
            f"must have unit norm (within {QUAT_TOL:g}), got {show(list(quat))} of norm {norm:.9g}")
    # The identity written w first (MuJoCo's order) reads, scalar last, as a half turn about x.  Only that exact
    # pattern is refused: it costs no attitude, as the same half turn is also -q = [-1, 0, 0, 0] (q and -q are one
    # rotation), while any broader test (a large first component, a small last one) would refuse real attitudes.
    if tuple(quat) == (1.0, 0.0, 0.0, 0.0):
        raise ConfigError(
            f"{_where(name, 'initial', 'q', overridden)}initial.q[3:7]: the base quaternion is (x, y, z, w), scalar "
            f"last; {show(list(quat))} looks like the identity written w first: write [0.0, 0.0, 0.0, 1.0] "
            "(or [-1.0, 0.0, 0.0, 0.0] for a half turn about x)")
    if case.planner.mode == "paper":
        raise ConfigError(
            f"{_where(name, 'planner', 'mode', overridden)}planner.mode: 'paper' (row 3 of D_bm, the planar paper's row) "
            "has no spatial form; a spatial robot uses 'exact' (the attitude rows of D_b^-1 D_bm, docs/theory.md eq. (66))")
    if case.planner.mode != CAPTURE_MODE:
        from ..model.family import stays_planar
        from ..model.spatial_robot import SpatialRobot

        # the planner's rows: G_w (3), or its z row alone on a chain that stays planar (plan/rns.py)
        rows = 1 if stays_planar(SpatialRobot(case.model.params)) else 3
        if case.robot.n_links <= rows:
            raise ConfigError(
                f"{_where(name, 'robot', 'masses', overridden)}robot.masses: the RNS planner of this spatial robot "
                f"needs more joints than its {rows} attitude row{'s' if rows > 1 else ''} (G_w), got "
                f"{case.robot.n_links}: there is no null space")
    if case.planner.mode == CAPTURE_MODE:
        _check_spatial_capture(case, name, overridden)


def _check_spatial_capture(case: CaseConfig, name: str, overridden: dict[str, set]) -> None:
    """A spatial capture case (theory.md eqs. (71)-(78)): 3-D target, enough joints, the exact rows, in reach."""
    from ..model.spatial_robot import SpatialRobot
    from ..plan.capture import MIN_SPATIAL_CAPTURE_JOINTS, check_outside_base, check_reachable

    if case.robot.n_links < MIN_SPATIAL_CAPTURE_JOINTS:
        raise ConfigError(
            f"{_where(name, 'robot', 'masses', overridden)}robot.masses: 'capture' on a spatial robot needs at least "
            f"{MIN_SPATIAL_CAPTURE_JOINTS} joints (the 3 attitude rows and the 3 end-effector rows of [G_w; J*_v]), "
            f"got {case.robot.n_links}")
    if case.planner.attitude_row != "exact":
        raise ConfigError(
            f"{_where(name, 'planner', 'attitude_row', overridden)}planner.attitude_row: a spatial robot's capture "
            f"planner holds the exact attitude rows G_w; 'paper' has no spatial form")
    for key in ("center", "velocity", "grasp_offset"):
        if len(getattr(case.target, key)) != 3:
            raise ConfigError(
                f"{_where(name, 'target', key, overridden)}target.{key}: a spatial robot's target needs 3 values "
                f"(x, y, z), got {show(list(getattr(case.target, key)))}; set it")
    if case.target.capture_time > case.sim.T:
        raise ConfigError(
            f"{_where(name, 'target', 'capture_time', overridden)}target.capture_time: must be within (0, sim.T = "
            f"{show(case.sim.T)}], got {show(case.target.capture_time)}")
    if any(v != 0.0 for v in case.initial.qd):
        raise ConfigError(
            f"{_where(name, 'initial', 'qd', overridden)}initial.qd: the capture planner assumes zero momentum "
            f"(theory.md §10), so initial.qd must be zero, got {show(list(case.initial.qd))}")
    try:
        target = case.target.spatial_target()
    except ValueError as exc:
        raise ConfigError(f"{_where(name, 'target', 'spin_axis', overridden)}target.{exc}") from None
    robot = SpatialRobot(case.model.params)
    why = check_reachable(robot, target, case.initial.q, case.sim.T, case.sim.h)
    if why is None:
        why = check_outside_base(robot, target, case.initial.q, case.sim.T, case.sim.h)
    if why is not None:
        keys = overridden.get("target", set())
        raise ConfigError(f"{'cases.' + name + '.' if keys else ''}target: {why}")


def _check_on_plan(case: CaseConfig, name: str, overridden: dict[str, set]) -> None:
    if case.initial.on_plan and case.planner.mode == CAPTURE_MODE:
        raise ConfigError(f"{_where(name, 'initial', 'on_plan', overridden)}initial.on_plan: starts on an RNS plan; the "
                          "capture planner starts at rest (initial.qd zero), so set it false")


def _check_initial_rates(case: CaseConfig, name: str, overridden: dict[str, set]) -> None:
    """``initial.q`` and ``initial.qd`` inside the joint limits (docs/theory.md eqs. (56)-(57))."""
    from ..sim.limits import first_violation

    r = case.robot
    base_q, base_v = (7, 6) if isinstance(r, SpatialChain) else (3, 3)  # model.family's sizes
    v = first_violation([case.initial.q[base_q:]], [case.initial.qd[base_v:]], r)
    if v is not None:
        key = "qd" if v.kind == "velocity" else "q"
        limit = {"lower": "joint_lower", "upper": "joint_upper", "velocity": "joint_velocity"}[v.kind]
        raise ConfigError(f"{_where(name, 'initial', key, overridden)}initial.{key}: {v.describe(0.0)} (robot.{limit})")


def _check_capture(case: CaseConfig, name: str, overridden: dict[str, set]) -> None:
    """Cross-section checks of a capture case; an unreachable target is refused (theory.md §5)."""
    from ..model.robot import Robot

    if case.target.spin_axis != (0.0, 0.0, 1.0) or len(case.target.center) != 2:
        key = "spin_axis" if case.target.spin_axis != (0.0, 0.0, 1.0) else "center"
        raise ConfigError(
            f"{_where(name, 'target', key, overridden)}target.{key}: a planar robot's target moves in the plane "
            "(2 values for center, velocity and grasp_offset) and spins about z (spin_axis unset)")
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
    robot, target = Robot(case.model), case.target.target()
    why = check_reachable(robot, target, case.initial.q, case.sim.T, case.sim.h)
    if why is None:
        why = check_outside_base(robot, target, case.initial.q, case.sim.T, case.sim.h)
    if why is not None:
        keys = overridden.get("target", set())
        raise ConfigError(f"{'cases.' + name + '.' if keys else ''}target: {why}")


def _expand_urdf(name: str, sections: dict[str, dict], overridden: dict[str, set], base_dir: Path,
                 inputs: list) -> dict:
    """``robot.urdf`` (and ``model.urdf``) replaced by the chain the URDF describes.

    The path is relative to ``base_dir`` (the config's folder).  Setting any of
    :data:`URDF_KEYS` besides ``urdf`` is an error naming them; a URDF that does
    not fit the chain model is an error naming its element.
    """
    from ..model.robot import kernels_for
    from ..model.urdf import load_urdf

    out = dict(sections)
    for sec in ("robot", "model"):
        values = out.get(sec, {})
        if "urdf" not in values:
            continue
        values = dict(values)
        given = values.pop("urdf")
        clash = [k for k in URDF_KEYS if k in values]
        own = {"urdf", *clash} & overridden.get(sec, set())
        where = f"cases.{name}." if own else ""
        if clash:
            raise ConfigError(
                f"{where}{sec}.urdf: the URDF gives the chain, so {', '.join(f'{sec}.{k}' for k in clash)} "
                "cannot also be set; remove them or the urdf key"
            )
        path = Path(given) if Path(given).is_absolute() else Path(base_dir) / given
        spatial = values.get("spatial")
        if sec == "model" and spatial is None:
            spatial = out.get("robot", {}).get("spatial")  # the model is the plant's kind
        if spatial is True:
            clash = [k for k in SPATIAL_KEYS if k in values]
            if clash:
                raise ConfigError(
                    f"{where}{sec}.urdf: the URDF gives the chain, so {', '.join(f'{sec}.{k}' for k in clash)} "
                    "cannot also be set; remove them or the urdf key")
        why_spatial = None
        try:
            if spatial is None:  # load_urdf's rule, keeping why a chain is not planar
                try:
                    params = load_urdf(path, spatial=False)
                except ValueError as exc:
                    why_spatial = str(exc)
                    params = load_urdf(path, spatial=True)
            else:
                params = load_urdf(path, spatial=spatial)
            if not isinstance(params, SpatialParams):
                kernels_for(params.n_links)  # a chain longer than the shipped kernels: Robot's own message
        except ValueError as exc:  # naming the file once, then the element
            msg = str(exc) if str(exc).startswith(str(path)) else f"{path}: {exc}"
            if spatial is False:
                msg += f" ({sec}.spatial = false reads it as a planar chain)"
            raise ConfigError(f"{where}{sec}.urdf: {msg}") from None
        if path not in inputs:
            inputs.append(path)
        if isinstance(params, SpatialParams):
            planar_keys = [k for k in PLANAR_ONLY_KEYS if k in values]
            if planar_keys and why_spatial is not None:
                why = why_spatial if why_spatial.startswith(str(path)) else f"{path}: {why_spatial}"
                raise ConfigError(
                    f"{where}{sec}.urdf: {why}, so the chain is read as a spatial robot, which has no "
                    f"{', '.join(f'{sec}.{k}' for k in planar_keys)} (planar keys); set {sec}.spatial = false "
                    "to read it as a planar chain, or remove them")
            clash = [k for k in SPATIAL_KEYS if k in values]
            if clash:
                raise ConfigError(
                    f"{where}{sec}.urdf: the URDF gives the chain, so {', '.join(f'{sec}.{k}' for k in clash)} "
                    "cannot also be set; remove them or the urdf key")
            try:
                chain = SpatialChain.from_params(params)
            except ValueError as exc:
                raise ConfigError(f"{where}{sec}.urdf: {path}: {exc}") from None
            values.update({k: getattr(chain, k) for k in SPATIAL_KEYS})
            for k in LIMIT_KEYS:  # the URDF's <limit>, unless the config sets the key (as for a planar chain)
                values.setdefault(k, getattr(chain, k))
            values["spatial"] = True
            out[sec] = values
            continue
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
    base = _sections("", {name: table for name, table in data.items() if name in SCHEMA})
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
        overridden = {}
        for sec, values in _sections(f"cases.{case_name}.", overrides).items():
            if sec == "controller" and "type" in values:
                merged[sec] = {}  # a case that names its law starts from that law's defaults
            merged.setdefault(sec, {}).update(values)
            overridden[sec] = set(values)
        merged = _expand_urdf(case_name, merged, overridden, Path(base_dir), inputs)
        cases.append(_build(case_name, merged, overridden, base_dir))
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
