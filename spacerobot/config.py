"""Run configuration: TOML -> validated, frozen dataclasses (paper.md §8.5 defaults).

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
import sys
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path

from .controller import NFTSMGains
from .deadzone import DeadZone
from .params import RobotParams
from .planner import DEFAULT_ACCEL_LIMIT_DEG_S2, PLANNER_MODES
from .sim import DEFAULT_RATE_LIMIT

ENGINES = ("python", "compiled")


class ConfigError(ValueError):
    """A configuration problem; the message names the offending key or value."""


@dataclass(frozen=True)
class PlannerConfig:
    """RNS planner settings (paper.md §8.3)."""

    mode: str = "paper"
    xi: tuple = (0.03, 0.02, 0.02)
    accel_limit_deg_s2: float = DEFAULT_ACCEL_LIMIT_DEG_S2


@dataclass(frozen=True)
class InitialConfig:
    """Initial plant state (paper.md §5.3, §8.5)."""

    q: tuple = (0.0, 0.0, -math.pi / 6, 0.8, 1.7, -2.65)
    qd: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SimConfig:
    """Timing and integration (paper.md §8.1-8.2)."""

    h: float = 0.01
    T: float = 66.0
    rate_limit: float = DEFAULT_RATE_LIMIT
    engine: str = "compiled"

    @property
    def n_steps(self) -> int:
        """``T / h``, validated to be a whole number."""
        return round(self.T / self.h)


@dataclass(frozen=True)
class OutputConfig:
    """What ``python -m spacerobot.run`` writes besides ``summary.json``."""

    timeseries: bool = True
    figures: bool = True


@dataclass(frozen=True)
class Key:
    """Schema entry of one config key.

    Attributes
    ----------
    kind : {"float", "bool", "str", "vector"}
    size : int, optional
        Vector length.
    check : {"positive", "nonnegative", None}
        Elementwise range check done here; the domain classes check the rest.
    unit : str
    doc : str
    """

    kind: str
    doc: str
    unit: str = "-"
    size: int | None = None
    check: str | None = None
    choices: tuple = ()


SCHEMA: dict[str, tuple[type, dict[str, Key]]] = {
    "robot": (
        RobotParams,
        {
            "lengths": Key("vector", "l0 (base CoM to joint 1), then link lengths l1..l3", "m", 4),
            "com_offsets": Key("vector", "b1..b3, joint i to CoM of link i, in [0, l_i]; default l_i/2", "m", 3),
            "masses": Key("vector", "m0..m3 (m3 = 21.9, paper.md §6 item 12)", "kg", 4),
            "inertias": Key("vector", "J0..J3 about each CoM", "kg m^2", 4),
        },
    ),
    "deadzone": (
        DeadZone,
        {
            "k": Key("vector", "dead-zone slopes k_i > 0, eq. (2)", "-", 3),
            "d_plus": Key("vector", "right breakpoints d_i+ > 0", "N m", 3),
            "d_minus": Key("vector", "left breakpoints d_i- < 0", "N m", 3),
        },
    ),
    "planner": (
        PlannerConfig,
        {
            "mode": Key("str", "'paper' (row 3 of D_bm, eq. 9) or 'exact' (row 3 of D_b^-1 D_bm)", choices=PLANNER_MODES),
            "xi": Key("vector", "constant null-space parameter xi0, eq. (14)", "rad/s", 3),
            "accel_limit_deg_s2": Key("float", "(qdd_m)_in per joint for the vector-norm check, eq. (15)", "deg/s^2", check="positive"),
        },
    ),
    "controller": (
        NFTSMGains,
        {
            "adc": Key("bool", "adaptive dead-zone compensator on"),
            "alpha": Key("vector", "surface weights alpha_i, eq. (23)", "-", 3, "positive"),
            "beta": Key("vector", "surface weights beta_i, eq. (23)", "-", 3, "positive"),
            "gamma1": Key("float", "exponent p/q on e; gamma1 > gamma2", check="positive"),
            "gamma2": Key("float", "exponent m/n on edot; 1 < gamma2 < 2", check="positive"),
            "mu1": Key("vector", "reaching-law coefficient of |s|^r1, eq. (30)", "rad/s^2", 3, "positive"),
            "mu2": Key("vector", "reaching-law coefficient of |s|^r2, eq. (30)", "rad/s^2", 3, "positive"),
            "r1": Key("float", "reaching-law power r1 > 1", check="positive"),
            "r2": Key("float", "reaching-law power 0 < r2 < 1", check="positive"),
            "epsilon": Key("float", "ADC adaptation rate, eq. (33)", check="positive"),
            "delta_hat0": Key("vector", "initial dead-zone bound estimate", "N m", 3, "nonnegative"),
            "boundary_layer": Key("float", "phi: sgn(sigma) -> sat(sigma/phi) when > 0; 0 is the paper's sgn", check="nonnegative"),
        },
    ),
    "initial": (
        InitialConfig,
        {
            "q": Key("vector", "q(0) = [x0, y0, th0, th1, th2, th3]", "m, rad", 6),
            "qd": Key("vector", "qd(0); zero gives zero momentum", "m/s, rad/s", 6),
        },
    ),
    "sim": (
        SimConfig,
        {
            "h": Key("float", "fixed RK4 step, also the controller period", "s", check="positive"),
            "T": Key("float", "simulated time; T/h must be a whole number", "s", check="positive"),
            "rate_limit": Key("float", "|qd| above this counts as divergence", "m/s, rad/s", check="positive"),
            "engine": Key("str", "'python' reference loop or 'compiled' engine", choices=ENGINES),
        },
    ),
    "output": (
        OutputConfig,
        {
            "timeseries": Key("bool", "write timeseries_<case>.csv"),
            "figures": Key("bool", "write the PNG figures"),
        },
    ),
}
IGNORED_SECTIONS = ("provenance",)


@dataclass(frozen=True)
class CaseConfig:
    """Everything one simulated case needs."""

    name: str
    robot: RobotParams
    deadzone: DeadZone
    planner: PlannerConfig
    controller: NFTSMGains
    initial: InitialConfig
    sim: SimConfig
    output: OutputConfig


@dataclass(frozen=True)
class RunConfig:
    """A validated config file: its cases, in file order."""

    source: str
    cases: tuple
    sha256: str | None = None
    """SHA-256 of the file's bytes (set by :func:`load`)."""


def _suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _coerce(path: str, key: Key, value):
    """Type- and range-check one TOML value; returns the Python value."""
    def is_num(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if key.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {value!r}")
        return value
    if key.kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        if key.choices and value not in key.choices:
            raise ConfigError(f"{path}: must be one of {', '.join(key.choices)}, got {value!r}{_suggest(value, key.choices)}")
        return value
    if key.kind == "float":
        if not is_num(value):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        values = [float(value)]
    else:
        if not isinstance(value, list) or not all(is_num(v) for v in value):
            raise ConfigError(f"{path}: expected a list of {key.size} numbers, got {value!r}")
        if len(value) != key.size:
            raise ConfigError(f"{path}: expected {key.size} values, got {len(value)}")
        values = [float(v) for v in value]
    for i, v in enumerate(values):
        where = path if key.kind == "float" else f"{path}[{i}]"
        if not math.isfinite(v):
            raise ConfigError(f"{where}: must be finite, got {v}")
        if key.check == "positive" and not v > 0:
            raise ConfigError(f"{where}: must be > 0, got {v}")
        if key.check == "nonnegative" and not v >= 0:
            raise ConfigError(f"{where}: must be >= 0, got {v}")
    return values[0] if key.kind == "float" else tuple(values)


def _section(prefix: str, name: str, table) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{prefix}{name}: expected a table, got {table!r}")
    keys = SCHEMA[name][1]
    out = {}
    for k, v in table.items():
        if k not in keys:
            raise ConfigError(f"{prefix}{name}.{k}: unknown key{_suggest(k, keys)}")
        out[k] = _coerce(f"{prefix}{name}.{k}", keys[k], v)
    return out


def _build(name: str, sections: dict[str, dict], where: str) -> CaseConfig:
    """Construct and cross-check the domain objects of one case."""
    built = {}
    for sec, (cls, _) in SCHEMA.items():
        try:
            built[sec] = cls(**sections.get(sec, {}))
        except ValueError as exc:
            raise ConfigError(f"{where}{sec}: {exc}") from None
    g, s = built["controller"], built["sim"]
    if not 1 < g.gamma2 < 2:
        raise ConfigError(f"{where}controller.gamma2: must satisfy 1 < gamma2 < 2, got {g.gamma2}")
    if not g.gamma1 > g.gamma2:
        raise ConfigError(f"{where}controller.gamma1: must exceed gamma2 = {g.gamma2}, got {g.gamma1}")
    if not g.r1 > 1:
        raise ConfigError(f"{where}controller.r1: must be > 1, got {g.r1}")
    if not 0 < g.r2 < 1:
        raise ConfigError(f"{where}controller.r2: must satisfy 0 < r2 < 1, got {g.r2}")
    steps = s.T / s.h
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or round(steps) < 1:
        raise ConfigError(f"{where}sim.T: T/h = {s.T}/{s.h} = {steps:.6g} is not a whole number of steps")
    return CaseConfig(name=name, **built)


def parse(data: dict, source: str = "<config>") -> RunConfig:
    """Validate a parsed TOML document.

    Parameters
    ----------
    data : dict
        ``tomllib`` output.
    source : str
        Name used in error messages.

    Raises
    ------
    ConfigError
    """
    valid = list(SCHEMA) + ["cases", *IGNORED_SECTIONS]
    base = {}
    for name, table in data.items():
        if name not in valid:
            raise ConfigError(f"{name}: unknown section{_suggest(name, valid)}")
        if name in SCHEMA:
            base[name] = _section("", name, table)
    cases_table = data.get("cases", {"default": {}})
    if not isinstance(cases_table, dict) or not cases_table:
        raise ConfigError("cases: expected one or more [cases.NAME] tables")
    cases = []
    for case_name, overrides in cases_table.items():
        if not isinstance(overrides, dict):
            raise ConfigError(f"cases.{case_name}: expected a table, got {overrides!r}")
        if not case_name.replace("_", "").replace("-", "").isalnum():
            raise ConfigError(f"cases.{case_name}: case names may hold only letters, digits, '_' and '-'")
        merged = {sec: dict(v) for sec, v in base.items()}
        for sec, table in overrides.items():
            if sec not in SCHEMA:
                raise ConfigError(f"cases.{case_name}.{sec}: unknown section{_suggest(sec, SCHEMA)}")
            merged.setdefault(sec, {}).update(_section(f"cases.{case_name}.", sec, table))
        where = f"cases.{case_name}: " if "cases" in data else ""
        cases.append(_build(case_name, merged, where))
    return RunConfig(source=source, cases=tuple(cases))


def load(path) -> RunConfig:
    """Read and validate a TOML config file.

    Raises
    ------
    ConfigError
        Missing or unreadable file, broken TOML (with its line), or any
        invalid key or value.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    try:
        return replace(parse(data, str(path)), sha256=hashlib.sha256(raw).hexdigest())
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


# ----------------------------------------------------------------- writing
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        return repr(v)  # round-trips; 'inf', '-inf', 'nan' are TOML too
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def case_tables(case: CaseConfig) -> dict[str, dict]:
    """Every key of a case, defaults filled in, as plain TOML-ready values."""
    out = {}
    for sec, (_, keys) in SCHEMA.items():
        obj = getattr(case, sec)
        out[sec] = {k: getattr(obj, k) for k in keys}
    return out


def dump_resolved(cfg: RunConfig, provenance: dict) -> str:
    """``config.resolved.toml``: each case fully resolved; re-running it gives the same run."""
    lines = ["# Resolved configuration written by python -m spacerobot.run; every default filled in.", ""]
    lines.append("[provenance]")
    lines += [f"{k} = {_toml_value(v)}" for k, v in provenance.items() if v is not None]
    for case in cfg.cases:
        for sec, table in case_tables(case).items():
            lines += ["", f"[cases.{case.name}.{sec}]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def reference_markdown() -> str:
    """The key reference, as committed in docs/config.md."""
    lines = [
        "# Configuration reference",
        "",
        "Generated by `python -m spacerobot.config > docs/config.md`; a test keeps it in step with the code.",
        "Every key is optional; the default is the paper case (paper.md §8.5).",
        "Per-case overrides go in `[cases.NAME.SECTION]` tables; without `[cases]` the file is one case named `default`.",
        "",
    ]
    for sec, (cls, keys) in SCHEMA.items():
        defaults = {f.name: f.default for f in fields(cls)}
        lines += [f"## [{sec}]", "", "| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
        for k, key in keys.items():
            kind = f"{key.size} numbers" if key.kind == "vector" else key.kind
            default = defaults[k]
            shown = "l_i/2" if default is None else _toml_value(default)
            lines.append(f"| `{k}` | {kind} | {key.unit} | `{shown}` | {key.doc} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(reference_markdown())
