"""``python -m spacerobot.sweep SWEEP.toml --out DIR [--scheduler ADDRESS|local] [--resume] [--quiet]``.

``python -m spacerobot.sweep DIR --case ID --config OUT.toml`` writes the
runnable config of one case of a sweep's output (:func:`export_case`).

Parameter sweeps and Monte Carlo studies of one base case (README "Sweeps";
the keys are in docs/sweep.md).  A sweep file holds a base (``sweep.base =
"paper.toml"``, relative to the sweep file, and/or inline config sections that
override it), a ``[sweep.grid]`` of dotted keys with lists of values (their
product), a ``[sweep.monte_carlo]`` table of per-key distributions, or both (a
Monte Carlo set at every grid point).  Every generated case is validated like
a config before anything runs.

Each case has an id, the first 16 hex digits of the SHA-256 of its canonical
resolved form (every key sorted, floats as ``repr``, the Monte Carlo seed and
sample number included; theory.md §8).  Cases run in chunks of about a second
of work: on threads over the compiled engine by default (it releases the
GIL), on a running Dask scheduler (``--scheduler tcp://HOST:PORT``) or on a
``distributed.LocalCluster`` of processes (``--scheduler local``).  Each
finished chunk is written atomically to ``DIR/chunks/``, so an interrupted
sweep keeps what it did and ``--resume`` runs only the missing ids.  A lost
Dask worker's chunks are run again by the scheduler; the final table is the
same, row for row, as a threads run.

The whole tree of DIR follows the output rule (:mod:`spacerobot.output`:
``chunks/`` and ``timeseries/`` journal what they hold), DIR is locked while
the sweep runs, and nothing is written before every check (every user
controller class included) has passed.  README "Reliability" has the limits
(``sweep.max_cases``, input sizes) and the interrupt latency.

Exit status: 0 every case ok; 2 bad input (one line naming the key or value,
nothing written; also a case whose plan leaves the joint limits, a DIR in
use, a refused scheduler, a full disk); 3 some cases diverged (they are rows
with ``status = "diverged"``; everything is written); 4 some captures missed
their tolerances (``status = "missed"``); 5 some case left a joint limit
(``status = "limit"``); 6 some user controller failed (rows with ``status =
"controller_error"``); the largest code among the cases; 1 an internal error;
130 / 143 on SIGINT / SIGTERM (finished chunks are kept; ``--resume``
continues).
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import secrets
import signal
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from . import config as cfgmod
from . import tables
from .config import SCHEMA, CaseConfig, ConfigError, case_tables
from ._validate import CLIParser, Interrupt, show, toml_value
from .output import (OutputDir, OutputError, OutputLock, check_output_dir, extend_marker, journal_add, make_folder,
                     read_marker, temp_name, write_atomic)
from .user_controller import PythonControllerSpec

from .run import EXIT_DIVERGED, EXIT_INTERNAL, EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM, EXIT_USAGE, STATUS_EXIT  # noqa: F401
METRIC_STATUSES = ("ok", "missed")
"""Statuses whose tracking and attitude metrics are counted (a missed capture still ran to the end)."""

SWEEP_KEYS = ("base", "case", "chunk_cases", "keep_timeseries", "max_cases", "grid", "monte_carlo", "report")
MAX_CASES = 100_000
"""Default of ``sweep.max_cases``: a sweep with more cases is refused before any is built.

Every case is generated and validated up front (about 1 ms and a few kB
each), so this bounds the start-up time and memory of a sweep; a larger study
raises the key (or is split into several sweeps)."""
MC_KEYS = ("samples", "seed", "vary")
DIST_KEYS = {"uniform": ("low", "high"), "normal": ("mean", "std")}
VARY_KEYS = ("dist", "low", "high", "mean", "std", "relative", "plant_only")
REPORT_DEFAULTS = {"tracking_rad": 1e-3, "attitude_rad": 1e-3}
STEP_COST_S = {"compiled": 1.1e-6, "python": 2.5e-4}
"""Rough wall time per integration step [s] of each engine, for sizing chunks."""
CASE_OVERHEAD_S = 1e-3
"""Rough wall time per case outside the loop (building, summarizing) [s]."""
CHUNK_TARGET_S = 1.0
"""Work per chunk [s]: Dask's per-task overhead is hundreds of microseconds."""
TABLE_SKIP = ("sim_wall_s",)
URDF_AXES = ("robot.urdf", "controller.model.urdf")
"""Grid keys naming a URDF: each value replaces the base's chain (lengths, ..., joint limits)."""
"""Summary keys left out of results.csv: wall times differ between runs."""
CHUNKS = "chunks"
TIMESERIES = "timeseries"


class Interrupted(Interrupt):
    """SIGTERM received (raised from the signal handler so ``finally`` blocks run)."""


# ---------------------------------------------------------------- the sweep
@dataclass(frozen=True)
class Vary:
    """One Monte Carlo distribution (``[sweep.monte_carlo.vary."SECTION.KEY"]``).

    Attributes
    ----------
    key : str
        Dotted config key.
    dist : {"uniform", "normal"}
    a, b : tuple of float
        ``low, high`` or ``mean, std``, one value per element of the key.
    relative : bool
        ``value = nominal * (1 + draw)`` when true, ``value = draw`` otherwise.
    plant_only : bool
        Perturb the plant only; the model (``[model]``, of the planner and the
        controller, theory.md §1) keeps the nominal value.
    """

    key: str
    dist: str
    a: tuple
    b: tuple
    relative: bool
    plant_only: bool


@dataclass(frozen=True)
class SweepCase:
    """One generated case: its id, place in the sweep, swept inputs and config."""

    id: str
    grid_point: int | None
    sample: int | None
    inputs: dict
    case: CaseConfig


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file with every case generated (see :func:`load_sweep`)."""

    source: str
    base_tables: dict
    base_id: str
    axes: tuple
    samples: int | None
    seed: int | None
    vary: tuple
    report: dict
    chunk_cases: int | None
    keep_timeseries: frozenset
    cases: tuple
    files: tuple
    """Input files the sweep reads (the sweep file and its base)."""
    max_cases: int = MAX_CASES


def _q(key: str) -> str:
    """A dotted key as TOML writes it (quoted)."""
    return toml_value(key)


def canonical_id(obj) -> str:
    """First 16 hex digits of the SHA-256 of ``obj`` in canonical JSON (theory.md §8).

    Parameters
    ----------
    obj : dict
        Plain values: keys are sorted, floats written as ``repr``, tuples as lists.

    Returns
    -------
    str
    """
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def case_id(case: CaseConfig, seed: int | None = None, sample: int | None = None) -> str:
    """The id of a resolved case: every key of :func:`~spacerobot.config.case_tables`, plus the seed.

    Parameters
    ----------
    case : CaseConfig
    seed, sample : int, optional
        The Monte Carlo seed and sample number, part of the id when given.

    Returns
    -------
    str
        16 lowercase hex digits.

    Notes
    -----
    A ``type = "python"`` controller enters by its class name, its options
    and the SHA-256 of its source file's content (not the file's path):
    editing the file gives new ids (``--resume`` reruns those cases), moving
    the folder keeps them.  Files the controller imports are not hashed.
    """
    tables = case_tables(case)
    tables["controller"] = _class_identity(tables["controller"])
    obj = {"case": tables}
    if seed is not None:
        obj["monte_carlo"] = {"seed": seed, "sample": sample}
    return canonical_id(obj)


def _class_identity(controller: dict) -> dict:
    """A ``[controller]`` table as ids see it: a ``type = "python"`` class by its name and the SHA-256
    of its source file's content (not by the file's path); other types unchanged.

    Raises
    ------
    ConfigError
        ``controller.class: ...`` when the source cannot be read.
    """
    if controller.get("type") != "python":
        return controller
    spec = PythonControllerSpec(spec=controller["class"])
    try:
        digest = spec.source_digest()
    except ValueError as exc:
        raise ConfigError(f"controller.{exc}") from None
    return {**controller, "class": spec.spec.split(":")[1], "source_sha256": digest}


def _split_key(where: str, key, base: dict | None = None) -> tuple[str, ...]:
    """Check a dotted key against the config schema; returns its parts.

    ``controller.model.KEY`` (the deprecated spelling of ``model.KEY``) is
    returned as ``("model", KEY)``.  ``controller.options.NAME`` (a keyword
    of a ``type = "python"`` controller's constructor) is a key when
    ``base``'s controller is one.
    """
    if not isinstance(key, str) or not key:
        raise ConfigError(f"{where}: expected a dotted key such as \"controller.epsilon\"")
    parts = tuple(key.split("."))
    sec = parts[0]
    if sec not in SCHEMA:
        raise ConfigError(f"{where}: unknown section '{sec}'{cfgmod._suggest(sec, SCHEMA)}")
    if len(parts) == 2:
        if parts[1] not in SCHEMA[sec][1]:
            raise ConfigError(f"{where}: unknown key '{key}'{cfgmod._suggest(parts[1], SCHEMA[sec][1])}")
        return parts
    if len(parts) == 3 and parts[:2] == ("controller", "model") and parts[2] in SCHEMA["model"][1]:
        return ("model", parts[2])
    if len(parts) == 3 and parts[:2] == ("controller", "options") and parts[2]:
        kind = (base or {}).get("controller", {}).get("type", "nftsm")
        if kind != "python":
            raise ConfigError(f"{where}: controller.options belong to a python controller; the base's controller.type "
                              f"is {show(kind)}")
        return parts
    raise ConfigError(f"{where}: unknown key '{key}'; keys are SECTION.KEY as in docs/config.md")


def _has_controller_model() -> bool:
    """Whether this version's config has a model of the robot apart from the plant (``[model]``, theory.md §1)."""
    return "model" in SCHEMA


def _get(tables: dict, parts: tuple):
    node = tables
    for p in parts:
        node = node[p]
    return node


def _nominal(base: dict, parts: tuple):
    """The base value of a key; a ``model`` key left to follow the plant has the plant's."""
    try:
        return _get(base, parts)
    except KeyError:
        return _get(base, ("robot", parts[-1]))


def _copy_tables(tables: dict) -> dict:
    """A copy of nested tables deep enough for :func:`_set`: dicts are copied, leaf values shared.

    Nothing downstream mutates a leaf (``_set`` replaces it, ``config.parse``
    copies what it keeps), so this replaces a ``copy.deepcopy`` that was a
    fifth of the cost of generating a case.
    """
    return {k: _copy_tables(v) if isinstance(v, dict) else v for k, v in tables.items()}


def _set(tables: dict, parts: tuple, value) -> None:
    node = tables
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def _numbers(where: str, value, size: int | None) -> tuple:
    """A number or a list of ``size`` numbers (a scalar is broadcast), as floats."""
    def is_num(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if is_num(value):
        return (float(value),) * (size or 1)
    if isinstance(value, list) and size is not None and len(value) == size and all(is_num(v) for v in value):
        return tuple(float(v) for v in value)
    want = "a finite number" + (f" or a list of {size} numbers" if size else "")
    raise ConfigError(f"{where}: expected {want}, got {show(value)}")


def _check_table(where: str, table, allowed) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table")
    for k in table:
        if k not in allowed:
            raise ConfigError(f"{where}.{k}: unknown key{cfgmod._suggest(k, allowed)}")
    return table


def _parse_vary(key: str, spec, base: dict) -> Vary:
    where = f"sweep.monte_carlo.vary.{_q(key)}"
    parts = _split_key(where, key, base)
    key = ".".join(parts)
    spec = _check_table(where, spec, VARY_KEYS)
    try:
        nominal = _nominal(base, parts)
    except KeyError:
        raise ConfigError(f"{where}: the base sets no {key} to draw around; set it in the base case") from None
    if isinstance(nominal, (bool, str)) or nominal is None:
        raise ConfigError(f"{where}: only numeric keys can be sampled")
    size = len(nominal) if isinstance(nominal, (list, tuple)) else None
    dist = spec.get("dist")
    if dist not in DIST_KEYS:
        raise ConfigError(f"{where}.dist: must be one of {', '.join(DIST_KEYS)}, got {show(dist)}")
    for k in spec:
        if k in ("low", "high", "mean", "std") and k not in DIST_KEYS[dist]:
            raise ConfigError(f"{where}.{k}: not a parameter of the {dist} distribution (use {' and '.join(DIST_KEYS[dist])})")
    for k in DIST_KEYS[dist]:
        if k not in spec:
            raise ConfigError(f"{where}.{k}: missing (the {dist} distribution needs {' and '.join(DIST_KEYS[dist])})")
    a = _numbers(f"{where}.{DIST_KEYS[dist][0]}", spec[DIST_KEYS[dist][0]], size)
    b = _numbers(f"{where}.{DIST_KEYS[dist][1]}", spec[DIST_KEYS[dist][1]], size)
    if dist == "uniform" and not all(lo <= hi for lo, hi in zip(a, b)):
        raise ConfigError(f"{where}: low must not exceed high")
    if dist == "normal" and not all(s >= 0 for s in b):
        raise ConfigError(f"{where}.std: must be >= 0")
    flags = {}
    for k in ("relative", "plant_only"):
        v = spec.get(k, False)
        if not isinstance(v, bool):
            raise ConfigError(f"{where}.{k}: expected true or false, got {show(v)}")
        flags[k] = v
    if flags["plant_only"]:
        if parts[0] != "robot":
            raise ConfigError(f"{where}.plant_only: applies to robot.* keys only (the plant's parameters)")
    return Vary(key, dist, a, b, flags["relative"], flags["plant_only"])


def _draw(v: Vary, nominal, rng: np.random.Generator):
    """One sample of ``v``: a float or a list, like ``nominal``."""
    n = len(v.a)
    d = rng.uniform(v.a, v.b) if v.dist == "uniform" else rng.normal(v.a, v.b)
    d = np.asarray(d, float).reshape(n)
    if v.relative:
        d = np.asarray(nominal, float).reshape(n) * (1.0 + d)
    vals = [float(x) for x in d]
    return vals if isinstance(nominal, (list, tuple)) else vals[0]


def _select_case(cfg, name, where: str) -> CaseConfig:
    names = [c.name for c in cfg.cases]
    if name is None:
        if len(names) > 1:
            raise ConfigError(f"sweep.case: the base has cases {', '.join(names)}; name one")
        return cfg.cases[0]
    if name not in names:
        raise ConfigError(f"sweep.case: {where} has no case {show(name)}{cfgmod._suggest(str(name), names)}")
    return cfg.cases[names.index(name)]


def _resolve_base(data: dict, sweep: dict, sweep_path: Path) -> tuple[dict, list[Path]]:
    """Resolved tables of the base case (defaults filled in, inline sections applied)."""
    inline = {k: v for k, v in data.items() if k not in ("sweep", "provenance")}
    files = []
    if "base" in sweep:
        if not isinstance(sweep["base"], str):
            raise ConfigError("sweep.base: expected a path (relative to the sweep file)")
        base_path = (sweep_path.parent / sweep["base"]) if not Path(sweep["base"]).is_absolute() else Path(sweep["base"])
        if "cases" in inline:
            raise ConfigError("cases: a sweep with sweep.base takes inline sections as overrides, not [cases]")
        try:
            cfg = cfgmod.load(base_path)
        except ConfigError as exc:
            raise ConfigError(f"sweep.base: {exc}") from None
        files += [base_path, *cfg.inputs]
        tables = resolved_tables(_select_case(cfg, sweep.get("case"), str(base_path)))
        for sec, table in inline.items():
            if not isinstance(table, dict):
                raise ConfigError(f"{sec}: expected a table")
            tables.setdefault(sec, {}).update(table)
        if isinstance(tables.get("controller", {}).get("model"), dict):  # the deprecated spelling of [model]
            tables.setdefault("model", {}).update(tables["controller"].pop("model"))
    else:
        parsed = cfgmod.parse(inline, base_dir=str(sweep_path.parent))
        files += parsed.inputs
        tables = resolved_tables(_select_case(parsed, sweep.get("case"), "the sweep file"))
    # validate the merged base and bring it to canonical resolved form
    return resolved_tables(cfgmod.parse(tables).cases[0]), files


def resolved_tables(case: CaseConfig) -> dict:
    """Every key of ``case`` as nested plain tables.

    The model (``[model]``) is left out when it equals the plant, so that in
    generated cases it follows the (perturbed) plant, as in a config without
    ``[model]``; ``plant_only`` keys pin it to the nominal value.
    """
    out = {}
    for sec, table in _plain(case_tables(case)).items():
        if sec == "model" and case.model_matches_plant:
            continue
        node = out
        *parents, leaf = sec.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node.setdefault(leaf, {}).update(table)
    return out


def _plain(tables: dict) -> dict:
    """Tables with tuples as lists (TOML/JSON-ready, and what generated cases are built from)."""
    if isinstance(tables, dict):
        return {k: _plain(v) for k, v in tables.items()}
    if isinstance(tables, tuple):
        return [_plain(v) for v in tables]
    return tables


def parse_sweep(data: dict, sweep_path: Path) -> Sweep:
    """Validate a parsed sweep file and generate (and validate) every case.

    Parameters
    ----------
    data : dict
        ``tomllib`` output of the sweep file.
    sweep_path : Path
        The sweep file (``sweep.base`` is relative to its folder).

    Returns
    -------
    Sweep

    Raises
    ------
    ConfigError
        Naming the key or value: unknown keys, a bad axis, a distribution or
        grid value that gives an invalid case (e.g. a negative mass).
    """
    sweep = _check_table("sweep", data.get("sweep", {}), SWEEP_KEYS)
    if "grid" not in sweep and "monte_carlo" not in sweep:
        raise ConfigError("sweep: needs a [sweep.grid] or a [sweep.monte_carlo] table (or both)")
    base, files = _resolve_base(data, sweep, sweep_path)
    base_id = canonical_id({"case": {**base, "controller": _class_identity(base["controller"])}})

    axes = []
    grid = _check_table("sweep.grid", sweep.get("grid", {}), list(sweep.get("grid", {}) or []))
    for key, values in grid.items():
        where = f"sweep.grid.{_q(key)}"
        key = ".".join(_split_key(where, key, base))
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: expected a non-empty list of values")
        if key in URDF_AXES:  # paths relative to the sweep file, as for sweep.base
            if not all(isinstance(v, str) for v in values):
                raise ConfigError(f"{where}: expected a list of URDF paths (relative to the sweep file)")
            values = [v if Path(v).is_absolute() else str(sweep_path.parent / v) for v in values]
            files += [Path(v) for v in values]
        axes.append((key, tuple(values)))

    samples = seed = None
    vary = ()
    if "monte_carlo" in sweep:
        mc = _check_table("sweep.monte_carlo", sweep["monte_carlo"], MC_KEYS)
        samples, seed = mc.get("samples"), mc.get("seed")
        if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
            raise ConfigError(f"sweep.monte_carlo.samples: expected a whole number >= 1, got {show(samples)}")
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise ConfigError(f"sweep.monte_carlo.seed: expected a whole number >= 0, got {show(seed)}")
        vtab = _check_table("sweep.monte_carlo.vary", mc.get("vary", {}), list(mc.get("vary", {}) or []))
        if not vtab:
            raise ConfigError("sweep.monte_carlo.vary: name at least one key to sample")
        vary = tuple(_parse_vary(k, s, base) for k, s in vtab.items())
        clash = {a for a, _ in axes} & {v.key for v in vary}
        if clash:
            raise ConfigError(f"sweep.monte_carlo.vary.{_q(sorted(clash)[0])}: also a grid axis; sweep a key one way only")

    report = dict(REPORT_DEFAULTS)
    for k, v in _check_table("sweep.report", sweep.get("report", {}), list(REPORT_DEFAULTS)).items():
        report[k] = _numbers(f"sweep.report.{k}", v, None)[0]
        if not report[k] > 0:
            raise ConfigError(f"sweep.report.{k}: must be > 0, got {v}")

    max_cases = sweep.get("max_cases", MAX_CASES)
    if not isinstance(max_cases, int) or isinstance(max_cases, bool) or max_cases < 1:
        raise ConfigError(f"sweep.max_cases: expected a whole number >= 1, got {show(max_cases)}")
    count = math.prod(len(v) for _, v in axes) * (samples or 1)
    if count > max_cases:
        sizes = " x ".join([str(len(v)) for _, v in axes] + ([f"{samples} samples"] if samples else []))
        raise ConfigError(
            f"sweep: {count} cases ({sizes}) exceed sweep.max_cases = {max_cases}; every case is generated and "
            "validated before any runs, so raise sweep.max_cases to run it, or split the study"
        )

    chunk_cases = sweep.get("chunk_cases")
    if chunk_cases is not None and (not isinstance(chunk_cases, int) or isinstance(chunk_cases, bool) or chunk_cases < 1):
        raise ConfigError(f"sweep.chunk_cases: expected a whole number >= 1, got {show(chunk_cases)}")

    cases = tuple(_generate(base, axes, samples, seed, vary))
    ids = {}
    for i, sc in enumerate(cases):
        if sc.case.robot.has_motion_limits:  # a plan outside the joint limits is bad input, as for a run
            from .experiment import check_plan_limits

            try:
                check_plan_limits(sc.case)
            except ConfigError as exc:
                raise ConfigError(f"case {i + 1} (id {sc.id}): {exc}") from None
        if sc.id in ids:
            raise ConfigError(
                f"sweep.grid: cases {ids[sc.id] + 1} and {i + 1} are identical (id {sc.id}); remove the repeated value"
            )
        ids[sc.id] = i

    keep = sweep.get("keep_timeseries", [])
    if keep is True:
        keep = list(ids)
    if keep is False:
        keep = []
    if not isinstance(keep, list) or not all(isinstance(k, str) for k in keep):
        raise ConfigError("sweep.keep_timeseries: expected true, false or a list of case ids")
    for k in keep:
        if k not in ids:
            raise ConfigError(f"sweep.keep_timeseries: no case has id {show(k)}")

    return Sweep(
        source=str(sweep_path), base_tables=base, base_id=base_id, axes=tuple(axes), samples=samples, seed=seed,
        vary=vary, report=report, chunk_cases=chunk_cases, keep_timeseries=frozenset(keep), cases=cases,
        files=(sweep_path, *files), max_cases=max_cases,
    )


def _generate(base: dict, axes, samples, seed, vary):
    """Every case: the grid's product (first axis slowest), each with ``samples`` Monte Carlo draws."""
    grid_points = [()]
    for key, values in axes:
        grid_points = [gp + ((key, v),) for gp in grid_points for v in values]
    for g, point in enumerate(grid_points):
        tables = _copy_tables(base)
        for key, value in point:
            _set(tables, tuple(key.split(".")), value)
            if key in URDF_AXES:  # the swept URDF gives the chain (and its limits) instead of the base's numbers
                node = _get(tables, tuple(key.split("."))[:-1])
                for k in (*cfgmod.URDF_KEYS, *cfgmod.LIMIT_KEYS):
                    node.pop(k, None)
            if key in ("robot.urdf", "robot.joint_effort") and _effort_is_u_max(base):
                tables.get("actuator", {}).pop("u_max", None)  # the bound follows the swept effort, as in the base
        for s in range(samples or 1):
            t = _copy_tables(tables) if samples else tables
            inputs = dict(point)
            where = ", ".join(f"sweep.grid.{_q(k)} = {show(v)}" for k, v in point)
            if samples:
                # one generator per sample: sample s is the same whatever `samples` is
                rng = np.random.default_rng([seed, s])
                for v in vary:
                    parts = tuple(v.key.split("."))
                    nominal = _nominal(base, parts)
                    inputs[v.key] = _draw(v, nominal, rng)
                    _set(t, parts, inputs[v.key])
                    if v.plant_only:  # the model keeps the base's value (its deliberate error, if any)
                        _set(t, ("model", parts[1]), _nominal(base, ("model", parts[1])))
                where = (where + "; " if where else "") + f"sweep.monte_carlo sample {s}"
            try:
                case = cfgmod.parse(t).cases[0]
            except ConfigError as exc:
                grid_where = ", ".join(f"sweep.grid.{_q(k)} = {show(v)}" for k, v in point)
                mc_key = next((v.key for v in vary if _blames(exc, v.key)), None) if samples else None
                if mc_key is not None:
                    prefix = f"sweep.monte_carlo.vary.{_q(mc_key)}: sample {s}" + (f" at {grid_where}" if point else "")
                else:
                    prefix = where or "sweep"
                raise ConfigError(f"{prefix} gives an invalid case: {exc}") from None
            resolved = resolved_tables(case)
            inputs = {k: v if k in URDF_AXES else _nominal(resolved, tuple(k.split("."))) for k, v in inputs.items()}
            cid = case_id(case, seed if samples else None, s if samples else None)
            yield SweepCase(cid, g if axes else None, s if samples else None, inputs, replace(case, name=cid))


def _effort_is_u_max(base: dict) -> bool:
    """The base's actuator bound is its robot's effort limit (``u_max`` was not set: theory.md eq. (55))."""
    effort = base.get("robot", {}).get("joint_effort")
    u_max = base.get("actuator", {}).get("u_max")
    return effort is not None and u_max is not None and list(u_max) == list(effort) and any(
        math.isfinite(v) for v in effort)


def _blames(exc: ConfigError, key: str) -> bool:
    """Whether a config error is about ``key`` (``sec.key...`` or ``sec: key ...`` from the domain classes)."""
    msg, parts = str(exc), key.split(".")
    return msg.startswith(key) or msg.startswith(f"{parts[0]}: {parts[-1]}")


def load_sweep(path) -> Sweep:
    """Read, validate and expand a sweep file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Sweep

    Raises
    ------
    ConfigError
        Missing or unreadable file, broken TOML, or any invalid key or value
        (see :func:`parse_sweep`).
    """
    path = Path(path)
    _, data = cfgmod.read_toml(path)
    try:
        return parse_sweep(data, path)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def dump_resolved(sw: Sweep, provenance: dict) -> str:
    """``sweep.resolved.toml``: the resolved base, the axes, the distributions, the seed and provenance.

    Running it as a sweep file gives the same cases (the same ids).
    """
    tv = toml_value
    lines = ["# Resolved sweep written by python -m spacerobot.sweep; the base has every default filled in.", ""]
    lines.append("[provenance]")
    lines += [f"{k} = {tv(v)}" for k, v in provenance.items() if v is not None and not isinstance(v, dict)]

    def table(name, d):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        lines.extend(["", f"[{name}]"] + [f"{_q(k) if '.' in k else k} = {tv(v)}" for k, v in scalars.items()])
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{name}.{_q(k) if '.' in k else k}", v)

    for sec, t in sw.base_tables.items():
        table(sec, t)
    sweep = {}
    if sw.chunk_cases is not None:
        sweep["chunk_cases"] = sw.chunk_cases
    if sw.keep_timeseries:
        sweep["keep_timeseries"] = sorted(sw.keep_timeseries)
    if sw.max_cases != MAX_CASES:
        sweep["max_cases"] = sw.max_cases
    table("sweep", sweep)
    if sw.axes:
        table("sweep.grid", {k: [_plain(v) for v in vals] for k, vals in sw.axes})
    if sw.samples:
        vary = {}
        for v in sw.vary:
            names = DIST_KEYS[v.dist]
            vector = isinstance(_nominal(sw.base_tables, tuple(v.key.split("."))), list)
            a, b = (list(v.a), list(v.b)) if vector else (v.a[0], v.b[0])
            vary[v.key] = {"dist": v.dist, names[0]: a, names[1]: b, "relative": v.relative,
                           "plant_only": v.plant_only}
        table("sweep.monte_carlo", {"samples": sw.samples, "seed": sw.seed, "vary": vary})
    table("sweep.report", sw.report)
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- running
def chunk_size(sw: Sweep, n_cases: int, workers: int) -> int:
    """Cases per chunk: about :data:`CHUNK_TARGET_S` of work, and at least 4 chunks per worker.

    Parameters
    ----------
    sw : Sweep
    n_cases : int
        Cases left to run.
    workers : int
        Threads or Dask worker threads.

    Returns
    -------
    int
    """
    if sw.chunk_cases is not None:
        return sw.chunk_cases
    c = sw.cases[0].case
    per_case = c.sim.n_steps * STEP_COST_S[c.sim.engine] + CASE_OVERHEAD_S
    by_time = max(1, int(CHUNK_TARGET_S / per_case))
    return max(1, min(by_time, math.ceil(n_cases / (4 * max(1, workers)))))


def run_chunk(cases, keep=frozenset(), stop=None) -> list[dict]:
    """Run one chunk of cases serially (the unit of work of threads and Dask workers).

    Parameters
    ----------
    cases : list of CaseConfig
        Each named by its case id.
    keep : frozenset of str
        Ids whose time series to return.
    stop : threading.Event, optional
        Checked before each case and by the loops (each step of the reference
        loop, each call of a Python controller in the compiled one): once set,
        :class:`~spacerobot.sim.Stopped` abandons the chunk.

    Returns
    -------
    list of dict
        ``{"id", "summary"}`` per case, plus ``"timeseries"`` (the table and
        its CSV header, :func:`~spacerobot.experiment.timeseries_columns`) for kept ids.
    """
    from .experiment import result_columns, run_case, timeseries_table
    from .sim import Stopped

    out = []
    for c in cases:
        if stop is not None and stop.is_set():
            raise Stopped()
        # the plan check is reported in summary["plan_accel_within_limit"] instead of a warning
        r = run_case(c, warn=False, stop=stop)
        rec = {"id": c.name, "summary": r.summary}
        if c.name in keep:
            rec["timeseries"] = (timeseries_table(r.result, r.robot, r.planner),
                                 ",".join(result_columns(r.result, r.planner)))
        out.append(rec)
        del r
    return out


def _workers_local() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


STOP_WAIT_S = 0.5
"""How long an interrupted sweep waits for its threads to notice the stop flag [s]."""


class ThreadRunner:
    """Chunks on daemon threads in this process (the default).

    Interruption (README "Reliability"): when :meth:`run` leaves early (SIGINT,
    SIGTERM, an error), it sets the stop flag, which the threads check before
    each chunk and each case and the loops check every step (the reference
    loop) or every call of a Python controller (the compiled loop).  It waits
    at most :data:`STOP_WAIT_S` for them; a thread still busy (a controller
    call that itself takes long, or a compiled case with a built-in law) is a
    daemon and never holds up the exit.  Its chunk is abandoned and is run
    again by ``--resume``.
    """

    name = "threads"

    def __init__(self, threads: int | None = None):
        self.workers = threads or _workers_local()

    def run(self, chunks, keep, on_chunk) -> None:
        """Run ``chunks``; ``on_chunk(records)`` is called in this thread as each finishes."""
        import queue
        import threading

        from .sim import Stopped

        stop = threading.Event()
        todo = iter(list(chunks))
        take = threading.Lock()
        results = queue.SimpleQueue()

        def work():
            try:
                while not stop.is_set():
                    with take:
                        chunk = next(todo, None)
                    if chunk is None:
                        break
                    results.put((True, run_chunk(chunk, keep, stop)))
            except Stopped:
                pass
            except BaseException as exc:  # noqa: BLE001 - handed to the main thread, which raises it
                results.put((False, exc))
            finally:
                results.put(None)

        threads = [threading.Thread(target=work, name=f"spacerobot-sweep-{i}", daemon=True)
                   for i in range(self.workers)]
        for t in threads:
            t.start()
        try:
            running = len(threads)
            while running:
                try:
                    item = results.get(timeout=0.1)  # a short wait, so a signal is handled at once
                except queue.Empty:
                    continue
                if item is None:
                    running -= 1
                elif item[0]:
                    on_chunk(item[1])
                else:
                    raise item[1]
        finally:
            stop.set()
            deadline = time.monotonic() + STOP_WAIT_S
            for t in threads:
                t.join(max(0.0, deadline - time.monotonic()))

    def close(self) -> None:
        """Nothing to release."""


def _probe(address: str, timeout: float = 5.0) -> None:
    """Fail at once, saying so, when nothing listens at a ``tcp://HOST:PORT`` scheduler address.

    Dask's own connect retries until its timeout and then says "Timed out";
    a refused TCP connection is known in a millisecond.  Other schemes are
    left to Dask.

    Raises
    ------
    ConfigError
        ``--scheduler ADDRESS: connection refused ...`` or the socket error.
    """
    import socket
    from urllib.parse import urlsplit

    if "://" in address and not address.startswith("tcp://"):
        return
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        raise ConfigError(f"--scheduler {address}: not a tcp://HOST:PORT address") from None
    if not host or port is None:
        raise ConfigError(f"--scheduler {address}: not a tcp://HOST:PORT address (the port is missing)")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except ConnectionRefusedError:
        raise ConfigError(f"--scheduler {address}: connection refused (nothing listens on {host} port {port}; "
                          "is the scheduler running?)") from None
    except OSError as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect: {exc.strerror or exc}") from None


class DaskRunner:
    """Chunks on a Dask distributed scheduler: ``"local"`` starts a LocalCluster of processes."""

    def __init__(self, address: str, workers: int | None = None):
        import logging

        try:
            import distributed
        except ImportError:
            raise ConfigError("--scheduler: Dask is not installed; pip install 'spacerobot[dask]'") from None
        # lost workers and retries are the scheduler's business; keep the CLI's stderr to its own lines
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        self.cluster = None
        self.name = f"dask {address}"
        try:
            if address == "local":
                self.cluster = distributed.LocalCluster(
                    n_workers=workers or _workers_local(), threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address=None,
                )
                self.client = distributed.Client(self.cluster)
            else:
                _probe(address)
                self.client = distributed.Client(address, timeout="10s")
        except ConfigError:
            self.close()
            raise
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            raise ConfigError(f"--scheduler {address}: cannot connect: {exc}") from None
        self.workers = max(1, sum(self.client.nthreads().values()))

    def run(self, chunks, keep, on_chunk) -> None:
        """Map the chunks, collect with ``as_completed``; lost workers' chunks are rerun by the scheduler."""
        from distributed import as_completed as dask_completed

        token = secrets.token_hex(4)
        futures = self.client.map(
            run_chunk, chunks, keep=keep, key=[f"spacerobot-sweep-{token}-{i}" for i in range(len(chunks))],
            pure=False, retries=2,
        )
        try:
            for f in dask_completed(futures):
                on_chunk(f.result())
                f.release()
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Disconnect, and stop the LocalCluster if this runner started one."""
        for obj in (getattr(self, "client", None), self.cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:  # noqa: BLE001 - shutting down; nothing to report
                    pass


# ---------------------------------------------------------------- results
ID_CHARS = frozenset("0123456789abcdef")
CHUNK_END = "chunk_end"
"""Key of a chunk file's last line, ``{"chunk_end": number of records}``."""


def _chunk_records(text: str, stem: str) -> tuple[dict, str | None]:
    """The ``{id: summary}`` of one chunk file's text, or ``({}, why)`` when it is damaged.

    A chunk is one line per case and a last line ``{"chunk_end": n}``.  It is
    damaged when a line is not JSON or not ``{"id": 16 hex digits, "summary":
    {"status": ..., ...}}``, when the last line is missing or counts another
    number of cases (it was cut), when its first id is not its name, or when
    it repeats an id.  Ids that are not in the sweep are kept, for the caller to
    refuse.
    """
    lines = text.split("\n")
    if lines[-1] != "":
        return {}, "it is truncated"
    out, end = {}, None
    for i, line in enumerate(lines[:-1], 1):
        if end is not None:
            return {}, f"line {i} follows the chunk's last line"
        try:
            rec = json.loads(line)
        except ValueError:
            return {}, f"line {i} is not JSON"
        if isinstance(rec, dict) and CHUNK_END in rec:
            end = rec[CHUNK_END]
            continue
        cid = rec.get("id") if isinstance(rec, dict) else None
        summary = rec.get("summary") if isinstance(rec, dict) else None
        if not (isinstance(cid, str) and len(cid) == 16 and set(cid) <= ID_CHARS and isinstance(summary, dict)
                and isinstance(summary.get("status"), str)):
            return {}, f"line {i} is not a case record"
        if not out and cid != stem:
            return {}, f"its first case id {cid} is not its name"
        if cid in out:
            return {}, f"case id {cid} appears twice"
        out[cid] = summary
    if end is None:
        return {}, "it is truncated"
    if not out or end != len(out) or isinstance(end, bool):
        return {}, f"it holds {len(out)} case(s) but its last line counts {end!r}"
    return out, None


def read_chunks(out: Path) -> dict[str, dict]:
    """Summaries of the intact chunks in ``out/chunks``: ``{case id: summary}`` (see :func:`scan_chunks`)."""
    return scan_chunks(out)[0]


def scan_chunks(out: Path) -> tuple[dict[str, dict], list[tuple[Path, str]]]:
    """Summaries already in ``out/chunks`` and the damaged chunk files.

    A chunk claiming a case that an earlier chunk (by name) holds is damaged.

    Returns
    -------
    done : dict
        ``{case id: summary}`` of every intact chunk.
    damaged : list of (Path, str)
        Each damaged chunk and why (see :func:`_chunk_records`); none of its
        records is used.
    """
    done, damaged = {}, []
    folder = Path(out) / CHUNKS
    if not folder.is_dir():
        return done, damaged
    for f in sorted(folder.glob("*.jsonl")):
        if f.name.startswith("."):
            continue
        try:
            with open(f, "rb") as fh:
                raw = fh.read(MAX_CHUNK_BYTES + 1)
            text = raw.decode("utf-8") if len(raw) <= MAX_CHUNK_BYTES else None
        except (OSError, UnicodeDecodeError) as exc:
            damaged.append((f, f"cannot be read: {getattr(exc, 'strerror', None) or exc}"))
            continue
        if text is None:
            damaged.append((f, f"larger than {MAX_CHUNK_BYTES} bytes"))
            continue
        recs, why = _chunk_records(text, f.stem)
        if why is None:
            clash = next((cid for cid in recs if cid in done), None)
            if clash is not None:
                why = f"case id {clash} is also in another chunk"
        if why is not None:
            damaged.append((f, why))
            continue
        done.update(recs)
    return done, damaged


MAX_CHUNK_BYTES = 1 << 30
"""A chunk file larger than this is damaged (a chunk is a few kB per case)."""


def _flat(prefix: str, value, width: int | None) -> list[tuple[str, object]]:
    if width is None:
        return [(prefix, value)]
    vals = list(value) if isinstance(value, (list, tuple)) else [None] * width
    return [(f"{prefix}_{i + 1}", v) for i, v in enumerate(vals)]


def results_table(sw: Sweep, summaries: dict[str, dict]) -> tuple[list[str], list[list]]:
    """Columns and rows of ``results.csv``, one row per case in sweep order.

    Columns: ``case_id``, ``grid_point`` and/or ``sample``, every swept input
    (vectors flattened to ``KEY_1..KEY_n``), ``status``, then every summary
    metric flattened the same way (e.g. ``max_abs_joint_error_after_20s_1``);
    dict-valued entries (``diverged_values``, ``notes``) are JSON text.
    ``sim_wall_s`` is left out so that repeated runs give identical tables.
    """
    widths: dict[str, int | None | str] = {}
    for sc in sw.cases:
        for k, v in summaries[sc.id].items():
            if k == "status" or k in TABLE_SKIP:
                continue
            if isinstance(v, dict):
                widths[k] = "json"
            elif isinstance(v, (list, tuple)):
                w = widths.get(k)
                widths[k] = max(len(v), w if isinstance(w, int) else 0)
            else:
                widths.setdefault(k, None)
    in_keys = [k for k, _ in sw.axes] + [v.key for v in sw.vary]
    rows, columns = [], None
    for sc in sw.cases:
        s = summaries[sc.id]
        cells = [("case_id", sc.id)]
        if sw.axes:
            cells.append(("grid_point", sc.grid_point))
        if sw.samples:
            cells.append(("sample", sc.sample))
        for k in in_keys:
            v = sc.inputs[k]
            cells += _flat(k, v, len(v) if isinstance(v, (list, tuple)) else None)
        cells.append(("status", s["status"]))
        for k, w in widths.items():
            v = s.get(k)
            if w == "json":
                cells.append((k, None if v is None else json.dumps(v, sort_keys=True)))
            else:
                cells += _flat(k, v, w)
        if columns is None:
            columns = [c for c, _ in cells]
        rows.append([v for _, v in cells])
    return columns, rows


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return json.dumps(v)
    return str(v)


def csv_text(columns: list[str], rows: list[list]) -> str:
    """``results.csv`` text: floats as ``repr`` (they read back bit for bit), empty cells for missing values."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(v) for v in r])
    return buf.getvalue()


def parquet_bytes(columns: list[str], rows: list[list]) -> bytes | None:
    """``results.parquet`` contents, or ``None`` when pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for j, c in enumerate(columns):
        col = [r[j] for r in rows]
        if any(isinstance(v, (list, tuple)) for v in col):
            col = [None if v is None else json.dumps(v) for v in col]
        data[c] = col
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(data), buf)
    return buf.getvalue().to_pybytes()


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % by default).

    Parameters
    ----------
    k, n : int
        Successes and trials, ``0 <= k <= n``.
    z : float
        Standard-normal quantile of the confidence level.

    Returns
    -------
    (float, float)
        Lower and upper bound; ``(0, 1)`` when ``n = 0``.
    """
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def main_metrics(summary: dict) -> dict[str, float]:
    """The metrics the figures and the report use: max over joints of the error after the case's
    ``metrics.settle_after`` (``max_abs_joint_error_after_settle``), base attitude deviation, peak |u|,
    and capture success.

    NaN where a metric is missing or the case did not run to the end (a
    missed capture did: its tracking and attitude count).  ``capture_success``
    is 1.0 for a capture case with ``status = "ok"`` (within the
    ``[target]`` tolerances), 0.0 for any other capture case (missed,
    diverged, ...), NaN for a case without the capture planner.
    """
    def mx(v):
        return float(np.max(v)) if v else math.nan

    ok = summary.get("status") in METRIC_STATUSES
    out = {
        "tracking_error_after_settle_rad": mx(summary.get("max_abs_joint_error_after_settle")),
        "base_attitude_max_deviation_rad": summary.get("base_attitude_max_deviation"),
        "peak_abs_u_Nm": mx(summary.get("peak_abs_u")),
    }
    out = {k: (float(v) if ok and v is not None else math.nan) for k, v in out.items()}
    capture = summary.get("planner_mode") == "capture" or "capture_time_s" in summary
    success = summary.get("status") == "ok" and summary.get("capture_within_tolerance") is True
    out["capture_success"] = (1.0 if success else 0.0) if capture else math.nan
    return out


def within_report(metrics: list[dict], report: dict) -> dict:
    """Fractions of cases within the tracking and attitude thresholds, with Wilson 95 % intervals.

    A diverged case, or one whose metric is missing, counts as outside.  When
    the cases use the capture planner, ``capture`` counts the captures within
    the ``[target]`` tolerances (a missed or diverged case counts as outside)
    and ``all`` the cases within all three.
    """
    n = len(metrics)
    tr = np.array([m["tracking_error_after_settle_rad"] for m in metrics], float)
    at = np.array([m["base_attitude_max_deviation_rad"] for m in metrics], float)
    cap = np.array([m.get("capture_success", math.nan) for m in metrics], float)
    tests = {
        "tracking": tr <= report["tracking_rad"],
        "attitude": at <= report["attitude_rad"],
    }
    tests["both"] = tests["tracking"] & tests["attitude"]
    if np.isfinite(cap).any():
        tests["capture"] = cap == 1.0
        tests["all"] = tests["both"] & tests["capture"]
    out = {"thresholds": dict(report), "cases": n}
    for name, ok in tests.items():
        k = int(ok.sum())
        lo, hi = wilson_interval(k, n)
        out[name] = {"within": k, "fraction": k / n if n else math.nan, "ci95_wilson": [lo, hi]}
    return out


# ---------------------------------------------------------------- the job
def _progress(total: int, quiet: bool):
    if quiet or not sys.stderr.isatty() or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="case", desc="sweep", file=sys.stderr, leave=False, smoothing=0.1)


def _sweep_provenance(sw: Sweep, sweep_path: Path) -> dict:
    from .run import provenance

    prov = provenance(sweep_path, hashlib.sha256(Path(sweep_path).read_bytes()).hexdigest())
    prov["sweep"] = {"base_id": sw.base_id, "cases": len(sw.cases)}
    return prov


def _prepare(sw: Sweep, out: Path, resume: bool, prov: dict, quiet: bool) -> dict[str, dict]:
    """Create (or, with ``resume``, reopen) DIR with its marker; returns the summaries already there."""
    if resume and out.is_dir() and any(out.iterdir()):
        marker = read_marker(out)
        old = (marker or {}).get("provenance", {}).get("sweep")
        if not isinstance(old, dict) or not (out / CHUNKS).is_dir():
            raise OutputError(f"--resume: {out} is not a sweep output; name a sweep's directory or drop --resume")
        if old.get("base_id") != sw.base_id:
            raise OutputError(
                f"--resume: the base case changed since {out} was written (base id {old.get('base_id')}, now "
                f"{sw.base_id}); its rows cannot be mixed with these; name a new directory or drop --resume"
            )
        ids = {sc.id for sc in sw.cases}
        done, damaged = scan_chunks(out)
        stray = sorted(set(done) - ids)
        if stray:
            raise OutputError(
                f"--resume: {out} holds {len(stray)} case(s) that are not in this sweep (e.g. id {stray[0]}); "
                "the axes or distributions changed; name a new directory or drop --resume"
            )
        for path, why in damaged:  # spacerobot's own files (the output rule checked the journal): run again
            print(_one_line(f"warning: --resume: {path} is damaged ({why}); its cases are run again"),
                  file=sys.stderr)
            path.unlink(missing_ok=True)
        extend_marker(out, [CHUNKS, "sweep.resolved.toml"], provenance=prov)
        write_atomic(out / "sweep.resolved.toml", dump_resolved(sw, prov))
        return done
    od = OutputDir(out)
    try:
        (od.tmp / CHUNKS).mkdir()
        (od.tmp / "sweep.resolved.toml").write_text(dump_resolved(sw, prov))
        od.commit(prov)
    finally:
        od.discard()
    return {}


def check_controllers(sw: Sweep) -> None:
    """Construct each distinct user controller of the sweep once, so a missing class is refused up front.

    Raises
    ------
    ConfigError
        ``controller.class: ...`` or ``controller.options: ...`` naming the
        first case (by id) whose controller cannot be built.
    """
    from .experiment import build

    seen = set()
    for sc in sw.cases:
        c = sc.case
        if c.controller_type != "python":
            continue
        key = (c.controller.resolved(), json.dumps(c.controller.options, sort_keys=True, default=repr))
        if key in seen:
            continue
        seen.add(key)
        try:
            build(c)
        except ConfigError as exc:
            raise ConfigError(f"case {sc.id}: {exc}") from None


def execute(sweep_path: Path, out: Path, scheduler: str | None = None, resume: bool = False,
            quiet: bool = False, threads: int | None = None) -> int:
    """Run a sweep into ``out``.

    Parameters
    ----------
    sweep_path : Path
    out : Path
    scheduler : str, optional
        ``None`` for threads, ``"local"`` for a LocalCluster, else a Dask scheduler address.
    resume : bool
        Keep the cases already in ``out`` and run only the missing ids.
    quiet : bool
    threads : int, optional
        Threads (default: the cores this process may use) or LocalCluster workers.

    Returns
    -------
    int
        Exit status (module docstring).

    Raises
    ------
    ConfigError, OutputError
        Bad input, a locked or unusable DIR, or (after the start) a failed
        write such as a full disk; nothing half written.
    """
    t_start = time.perf_counter()
    with cfgmod.deprecations_to_stderr(str(sweep_path)):
        sw = load_sweep(sweep_path)
    check_controllers(sw)
    user_files = tuple(sc.case.controller.file for sc in sw.cases
                       if sc.case.controller_type == "python" and sc.case.controller.file)
    protect = (*sw.files, *dict.fromkeys(user_files))
    check_output_dir(out, protect=protect)
    runner = ThreadRunner(threads) if scheduler is None else DaskRunner(scheduler, threads)
    lock = None
    try:
        lock = OutputLock(out)
        check_output_dir(out, protect=protect)  # again, now that no other run can change it
        prov = _sweep_provenance(sw, sweep_path)
        try:
            return _run(sw, out, resume, prov, runner, quiet, t_start)
        except OSError as exc:  # a full disk, a read-only folder: each file is complete or absent
            raise OutputError(f"cannot write output directory {out}: {exc.strerror or exc}; finished chunks are "
                              "kept, --resume continues once there is room") from None
    finally:
        runner.close()
        if lock is not None:
            lock.release()


def _run(sw, out, resume, prov, runner, quiet, t_start) -> int:
    done = _prepare(sw, out, resume, prov, quiet)
    pending = [sc.case for sc in sw.cases if sc.id not in done]
    size = chunk_size(sw, len(pending), runner.workers)
    chunks = [pending[i:i + size] for i in range(0, len(pending), size)]
    if sw.keep_timeseries:
        make_folder(out, TIMESERIES)
    bar = _progress(len(pending), quiet)
    formats = sw.cases[0].case.output.formats

    def on_chunk(records):
        lines = []
        for rec in records:
            ts = rec.pop("timeseries", None)
            if ts is not None:  # timeseries/<id>.csv, .parquet, .mat ([output] formats)
                cols = ts[1].split(",")
                files = {}
                if "csv" in formats:
                    files[f"{rec['id']}.csv"] = lambda: tables.csv_bytes(cols, ts[0])
                if "parquet" in formats:
                    files[f"{rec['id']}.parquet"] = lambda: tables.parquet_table_bytes(cols, ts[0])
                if "mat" in formats:
                    files[f"{rec['id']}.mat"] = lambda: tables.mat_bytes(
                        {f"case_{rec['id']}": tables.struct_of(cols, ts[0])})
                journal_add(out / TIMESERIES, list(files))
                for name, data in files.items():
                    write_atomic(out / TIMESERIES / name, data())
            lines.append(json.dumps(rec))  # key order kept: it is the column order
        lines.append(json.dumps({CHUNK_END: len(records)}))  # a chunk cut at a line boundary is still seen as cut
        name = f"{records[0]['id']}.jsonl"
        journal_add(out / CHUNKS, [name])
        write_atomic(out / CHUNKS / name, "\n".join(lines) + "\n")
        for rec in records:
            done[rec["id"]] = rec["summary"]
        if bar is not None:
            bar.update(len(records))

    t_run = time.perf_counter()
    try:
        runner.run(chunks, sw.keep_timeseries, on_chunk)
    except (KeyboardInterrupt, Interrupted) as exc:
        exc.kept = (len(done), len(sw.cases))
        raise
    finally:
        if bar is not None:
            bar.close()
    run_wall = time.perf_counter() - t_run
    return _finish(sw, out, done, prov, runner.name, run_wall, len(pending), t_start, quiet)


def _finish(sw, out, done, prov, runner_name, run_wall, n_ran, t_start, quiet) -> int:
    from . import sweep_plots

    columns, rows = results_table(sw, done)
    metrics = [main_metrics(done[sc.id]) for sc in sw.cases]
    rep = within_report(metrics, sw.report)
    settles = sorted({done[sc.id].get("settle_after_s") for sc in sw.cases} - {None})
    rep["settle_after_s"] = settles[0] if len(settles) == 1 else settles  # the window the tracking test used
    if sw.axes and sw.samples:
        rep["by_grid_point"] = []
        for g in sorted({sc.grid_point for sc in sw.cases}):
            sub = [m for sc, m in zip(sw.cases, metrics) if sc.grid_point == g]
            rep["by_grid_point"].append({"grid_point": g, **within_report(sub, sw.report)})
    statuses = [done[sc.id]["status"] for sc in sw.cases]
    counts = {st: statuses.count(st) for st in sorted(set(statuses))}
    diverged = counts.get("diverged", 0)
    not_ok = len(statuses) - counts.get("ok", 0)
    figures = sweep_plots.planned_figures(sw)
    formats = sw.cases[0].case.output.formats
    parquet = parquet_bytes(columns, rows) if "parquet" in formats else None
    mat = tables.mat_bytes({"results": tables.results_struct(columns, rows)}) if "mat" in formats else None
    names = ["results.csv", "sweep.json", *figures] + (["results.parquet"] if parquet is not None else []) + (
        ["results.mat"] if mat is not None else [])
    extend_marker(out, names)
    write_atomic(out / "results.csv", csv_text(columns, rows))  # always: --resume and the report read it
    if parquet is not None:
        write_atomic(out / "results.parquet", parquet)
    if mat is not None:
        write_atomic(out / "results.mat", mat)
    drawn = []
    for name, draw in figures.items():
        tmp = temp_name(out / name)
        try:
            draw(sw, metrics, rep, tmp)
        except OSError:
            tmp.unlink(missing_ok=True)
            raise
        except Exception as exc:  # noqa: BLE001 - a figure never costs the results
            print(_one_line(f"warning: figure {name} not drawn: {type(exc).__name__}: {exc}"), file=sys.stderr)
            tmp.unlink(missing_ok=True)
            continue
        os.replace(tmp, out / name)
        drawn.append(name)
    info = {
        "provenance": prov, "cases": len(sw.cases), "ran_now": n_ran, "ok": counts.get("ok", 0),
        "diverged": diverged, "missed": counts.get("missed", 0), "statuses": counts, "runner": runner_name,
        "run_wall_s": run_wall,
        "cases_per_s": n_ran / run_wall if run_wall > 0 and n_ran else None,
        "total_wall_s": time.perf_counter() - t_start, "report": rep, "figures": sorted(drawn),
        "parquet": parquet is not None,
    }
    write_atomic(out / "sweep.json", json.dumps(info, indent=2, allow_nan=False, default=_json_default) + "\n")
    if not quiet:
        b, t = rep["both"], sw.report
        c = rep.get("capture")
        captured = "" if c is None else (
            f"; captured within the target tolerances: {c['within']}/{rep['cases']} = {c['fraction']:.3f} "
            f"(95 % CI {c['ci95_wilson'][0]:.3f}-{c['ci95_wilson'][1]:.3f})")
        print(
            f"{len(sw.cases)} cases ({n_ran} run now on {runner_name} in {run_wall:.1f} s): "
            f"{_counts_text(counts)}; within {t['tracking_rad']:g} rad tracking "
            f"and {t['attitude_rad']:g} rad attitude: {b['within']}/{rep['cases']} = {b['fraction']:.3f} "
            f"(95 % CI {b['ci95_wilson'][0]:.3f}-{b['ci95_wilson'][1]:.3f}){captured}; results in {out}",
            file=sys.stderr,
        )
    if not_ok:
        bad = ", ".join(f"{n} {st}" for st, n in sorted(counts.items()) if st != "ok")
        print(f"warning: {not_ok} of {len(sw.cases)} cases are not ok: {bad} (their status in results.csv)",
              file=sys.stderr)
    return max((STATUS_EXIT.get(st, EXIT_INTERNAL) for st in counts), default=EXIT_OK)


def _counts_text(counts: dict) -> str:
    """``"18 ok, 2 diverged"``: the cases per status, ``ok`` first."""
    order = sorted(counts, key=lambda st: (st != "ok", st))
    return ", ".join(f"{counts[st]} {st}" for st in order) if counts else "0 ok"


def export_case(out: Path, case: str, config_out: Path) -> Path:
    """Write the runnable config of one case of a finished (or interrupted) sweep.

    ``python -m spacerobot.sweep DIR --case ID --config OUT.toml``: the case is
    regenerated from ``DIR/sweep.resolved.toml`` (the same ids) and written as
    a resolved config with ``[output] timeseries`` and ``figures`` on, so
    ``python -m spacerobot.run OUT.toml`` runs it with full time series and
    figures and gives the numbers of its row, bit for bit.

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    case : str
        The case id (``case_id`` of ``results.csv``).
    config_out : Path
        The new config file; an existing file is never overwritten.

    Returns
    -------
    Path
        ``config_out``.

    Raises
    ------
    ConfigError
        ``DIR`` is not a sweep output, or has no such id.
    OutputError
        ``config_out`` exists (or cannot be written); nothing is written.
    """
    from .run import provenance

    resolved = Path(out) / "sweep.resolved.toml"
    if not resolved.is_file():
        raise ConfigError(f"{out}: not a sweep output directory (it has no sweep.resolved.toml)")
    if config_out.exists() or config_out.is_symlink():
        raise OutputError(f"--config: {config_out} exists; spacerobot never overwrites a file, name a new one")
    sw = load_sweep(resolved)
    found = [sc for sc in sw.cases if sc.id == case]
    if not found:
        ids = [sc.id for sc in sw.cases]
        raise ConfigError(f"--case: {out} has no case {show(case)}{cfgmod._suggest(case, ids)} (the ids are the "
                          "case_id column of results.csv)")
    prov = provenance(resolved, hashlib.sha256(resolved.read_bytes()).hexdigest())
    prov.update(sweep_dir=str(out), case_id=case)
    one = found[0].case  # with its time series and figures on, whatever the sweep's base said (the numbers are the same)
    one = replace(one, output=replace(one.output, timeseries=True, figures=True))
    text = cfgmod.dump_resolved(cfgmod.RunConfig(source=str(resolved), cases=(one,)), prov)
    text = text.replace("# Resolved configuration written by python -m spacerobot.run;",
                        f"# Case {case} of the sweep in {out}, written by python -m spacerobot.sweep --case;", 1)
    try:
        with open(config_out, "x", encoding="utf-8") as f:  # "x": never replaces a file that appeared meanwhile
            f.write(text)
    except FileExistsError:
        raise OutputError(f"--config: {config_out} exists; spacerobot never overwrites a file, name a new one") from None
    except OSError as exc:
        raise OutputError(f"--config: cannot write {config_out}: {exc.strerror or exc}") from None
    return config_out


def _json_default(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(type(o).__name__)


def _one_line(text: str) -> str:
    """Escape newlines and control characters so an error is one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status (see module docstring)."""
    parser = CLIParser(
        prog="python -m spacerobot.sweep",
        description="Run a grid sweep and/or Monte Carlo study of a spacerobot case (keys: docs/sweep.md).",
        epilog="DIR follows the rule of python -m spacerobot.run, over its whole tree: a new directory, an empty one "
        "or a previous spacerobot output (replaced); anything else, or a DIR another run is using, is refused. "
        "Finished chunks are kept on interruption. Exit status (the largest over the cases): 0 all ok, 2 bad input, "
        "3 some cases diverged, 4 some captures missed their tolerances (missed), 5 some case left a joint limit "
        "(limit), 6 some user controller failed (controller_error), 130/143 interrupted, 1 internal error.",
    )
    parser.add_argument("sweep", type=Path, help="sweep TOML file (with --case: the sweep's output DIR)")
    parser.add_argument("--out", type=Path, default=None, help="output directory (default results/<sweep stem>)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="Dask scheduler address (tcp://HOST:PORT), or 'local' for a LocalCluster of processes; "
                        "default: threads in this process")
    parser.add_argument("--resume", action="store_true", help="keep the cases already in DIR, run the rest")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    parser.add_argument("--case", default=None, metavar="ID",
                        help="with --config: SWEEP is a sweep's output DIR; write the runnable config of case ID")
    parser.add_argument("--config", type=Path, default=None, metavar="OUT.toml",
                        help="with --case: the config file to write (never overwritten: an existing file is exit 2)")
    args = parser.parse_args(argv)
    if (args.case is None) != (args.config is None):
        parser.error("--case and --config go together: python -m spacerobot.sweep DIR --case ID --config OUT.toml")
    if args.case is not None:
        try:
            export_case(args.sweep, args.case, args.config)
        except (ConfigError, OutputError) as exc:
            print(_one_line(f"error: {exc}"), file=sys.stderr)
            return EXIT_USAGE
        if not args.quiet:
            print(f"case {args.case} written to {args.config}; run it with python -m spacerobot.run {args.config}",
                  file=sys.stderr)
        return EXIT_OK
    out = args.out if args.out is not None else Path("results") / args.sweep.stem
    kept = None

    def on_term(signum, frame):
        raise Interrupted()

    old = signal.signal(signal.SIGTERM, on_term) if _in_main_thread() else None
    try:
        return execute(args.sweep, out, args.scheduler, args.resume, args.quiet)
    except (ConfigError, OutputError) as exc:
        print(_one_line(f"error: {exc}"), file=sys.stderr)
        return EXIT_USAGE
    except (KeyboardInterrupt, Interrupted) as exc:
        kept = getattr(exc, "kept", None)
        where = (f"{kept[0]} of {kept[1]} cases are in {out}; --resume continues" if kept else "nothing written")
        print(f"error: interrupted; {where}", file=sys.stderr)
        return EXIT_SIGINT if isinstance(exc, KeyboardInterrupt) else EXIT_SIGTERM
    except Exception as exc:  # noqa: BLE001 - the CLI never shows a traceback
        print(_one_line(f"error: internal error: {type(exc).__name__}: {exc}"), file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def _in_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":
    sys.exit(main())
