"""Sweep files: parsing, the generated cases and their ids (docs/theory.md eq. (61a), docs/sweep.md)."""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
from array import array
from dataclasses import dataclass, replace
from pathlib import Path


from ..study import config as cfgmod

from ..study.schema import URDF_KEYS, _suggest
from ..study.schema import SCHEMA, SOURCE_KEYS, CaseConfig, ConfigError
from ..study.resolved import case_tables, robot_table
from .._validate import show, toml_value
from . import draws
from ..control.user import PythonControllerSpec
from ..model.params import RobotParams



SWEEP_KEYS = ("base", "case", "chunk_cases", "keep_timeseries", "max_cases", "grid", "monte_carlo", "report")
MAX_CASES = 100_000


MC_KEYS = ("samples", "seed", "vary")
DIST_KEYS = {"uniform": ("low", "high"), "normal": ("mean", "std")}
VARY_KEYS = ("dist", "low", "high", "mean", "std", "relative", "plant_only")
REPORT_DEFAULTS = {"tracking_rad": 1e-3, "attitude_rad": 1e-3}


URDF_AXES = ("robot.urdf", "model.urdf")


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


class SweepCase:
    """One generated case: its id, place in the sweep, swept inputs and config.

    A Monte Carlo sample validated the fast way (``_FastSamples``)
    keeps only its id, place and inputs (well under a kB); :attr:`case`
    builds its config again from the grid point's validated case and the
    drawn inputs whenever it is read, so a sweep holds the configs of the
    chunks it is running, not of every case: a sweep's memory does not grow
    with its number of cases.
    """

    __slots__ = ("id", "grid_point", "sample", "_inputs", "_case", "_maker")

    def __init__(self, id: str, grid_point: int | None, sample: int | None, inputs,
                 case: CaseConfig | None = None, maker=None):
        if (case is None) == (maker is None):
            raise ValueError("SweepCase: give the case or its maker")
        self.id, self.grid_point, self.sample, self._inputs = id, grid_point, sample, inputs
        self._case, self._maker = case, maker

    @property
    def inputs(self) -> dict:
        """The swept keys' values of this case (``{dotted key: value}``, vectors as lists)."""
        return self._inputs if self._case is not None else self._maker.unpack(self._inputs)

    @property
    def case(self) -> CaseConfig:
        """The case's config, named by its id (built on each read for a lazy sample)."""
        return self._case if self._case is not None else self._maker.build(self)

    @property
    def template(self) -> CaseConfig:
        """A config equal to :attr:`case` but for the drawn keys (:data:`FAST_KEYS`): what checks of the
        controller, the output formats or the engine read, without building the case."""
        return self._case if self._case is not None else self._maker.proto

    def __eq__(self, other) -> bool:
        if not isinstance(other, SweepCase):
            return NotImplemented
        return (self.id, self.grid_point, self.sample, self.inputs, self.case) == (
            other.id, other.grid_point, other.sample, other.inputs, other.case)

    __hash__ = None

    def __repr__(self) -> str:
        return f"SweepCase(id={self.id!r}, grid_point={self.grid_point!r}, sample={self.sample!r}, inputs={self.inputs!r})"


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
    """The id of a resolved case: every key of :func:`~spacerobot.study.resolved.case_tables`, plus the seed.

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

    ``controller.options.NAME`` (a keyword of a ``type = "python"``
    controller's constructor) is a key when ``base``'s controller is one.
    """
    if not isinstance(key, str) or not key:
        raise ConfigError(f"{where}: expected a dotted key such as \"controller.epsilon\"")
    parts = tuple(key.split("."))
    sec = parts[0]
    if sec not in SCHEMA:
        raise ConfigError(f"{where}: unknown section '{sec}'{_suggest(sec, SCHEMA)}")
    if len(parts) == 2:
        if parts[1] not in SCHEMA[sec][1]:
            raise ConfigError(f"{where}: unknown key '{key}'{_suggest(parts[1], SCHEMA[sec][1])}")
        return parts
    if len(parts) == 3 and parts[:2] == ("controller", "options") and parts[2]:
        kind = (base or {}).get("controller", {}).get("type", "nftsm")
        if kind != "python":
            raise ConfigError(f"{where}: controller.options belong to a python controller; the base's controller.type "
                              f"is {show(kind)}")
        return parts
    raise ConfigError(f"{where}: unknown key '{key}'; keys are SECTION.KEY as in docs/config.md")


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
    """A copy of nested tables deep enough for ``_set``: dicts are copied, leaf values shared.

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


_ELEMENT = re.compile(r"^(?P<key>[^\[\]]+)\[(?P<index>[^\[\]]*)\]$")
"""A grid axis over one element of a vector key: ``SECTION.KEY[i]`` (0-based, as the config's messages name elements)."""


def _element(key: str) -> tuple[str, int | None]:
    """``("robot.masses", 0)`` of ``"robot.masses[0]"``; ``(key, None)`` for a whole key (no brackets).

    The index text is returned unparsed as ``-1`` when it is not a whole number >= 0 (the caller names it).
    """
    m = _ELEMENT.match(key) if isinstance(key, str) else None
    if m is None:
        return key, None
    text = m.group("index")
    return m.group("key"), int(text) if text.isdigit() else -1


def _axis_value(tables: dict, key: str):
    """The value of a grid axis in resolved ``tables``: the key's, or its element's for ``KEY[i]``."""
    whole, index = _element(key)
    value = _nominal(tables, tuple(whole.split(".")))
    return value if index is None else value[index]


def _set_axis(tables: dict, key: str, value) -> None:
    """Set a grid axis in ``tables``: the whole key, or element ``i`` of ``KEY[i]`` (the rest as the tables hold it)."""
    whole, index = _element(key)
    parts = tuple(whole.split("."))
    if index is None:
        _set(tables, parts, value)
        return
    vector = list(_nominal(tables, parts))  # a model key that follows the plant starts from the plant's vector
    vector[index] = value
    _set(tables, parts, vector)


def _grid_element(where: str, key: str, index: int, values, base: dict) -> str:
    """Check a grid axis over element ``index`` of vector key ``key``; returns its canonical name ``key[index]``."""
    if index < 0:
        raise ConfigError(f"{where}: the element index must be a whole number >= 0 in brackets, as in "
                          f"\"{key}[0]\"")
    parts = tuple(key.split("."))
    kinds = SCHEMA[parts[0]][1] if parts[0] in SCHEMA else {}
    spec = kinds.get(parts[-1]) if len(parts) == 2 else None
    try:
        nominal = _nominal(base, parts)
    except KeyError:
        nominal = None
    if spec is None or spec.kind != "vector" or not isinstance(nominal, (list, tuple)):
        raise ConfigError(f"{where}: {key} is not a vector key, so it has no elements to sweep; sweep it whole")
    if index >= len(nominal):
        raise ConfigError(f"{where}: {key} has {len(nominal)} value{'s' if len(nominal) != 1 else ''} in the base "
                          f"(elements 0..{len(nominal) - 1}), so there is no element {index}")
    bad = [v for v in values if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v))]
    if bad:
        raise ConfigError(f"{where}: an element takes one finite number per case, got {show(bad[0])}")
    return f"{key}[{index}]"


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
            raise ConfigError(f"{where}.{k}: unknown key{_suggest(k, allowed)}")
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


def _draw(v: Vary, nominal, rng):
    """One sample of ``v`` from the sample's stream ``rng`` (:class:`~spacerobot.sweep.draws.Streams`): a float or
    a list, like ``nominal``."""
    vals = draws.uniform(rng, v.a, v.b) if v.dist == "uniform" else draws.normal(rng, v.a, v.b)
    if v.relative:  # nominal (1 + draw), per element in float64
        vals = [float(x) * (1.0 + d) for x, d in zip(nominal if isinstance(nominal, (list, tuple)) else (nominal,), vals)]
    return vals if isinstance(nominal, (list, tuple)) else vals[0]


def _select_case(cfg, name, where: str) -> CaseConfig:
    names = [c.name for c in cfg.cases]
    if name is None:
        if len(names) > 1:
            raise ConfigError(f"sweep.case: the base has cases {', '.join(names)}; name one")
        return cfg.cases[0]
    if name not in names:
        raise ConfigError(f"sweep.case: {where} has no case {show(name)}{_suggest(str(name), names)}")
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
    if "grid" in sweep and not grid:
        raise ConfigError('sweep.grid: names no axis ("SECTION.KEY" = [value, ...]); ' + (
            "add one or remove the empty table" if "monte_carlo" in sweep else
            "without an axis or a [sweep.monte_carlo] table the sweep has nothing to vary"))
    for key, values in grid.items():
        where = f"sweep.grid.{_q(key)}"
        key, index = _element(key)
        key = ".".join(_split_key(where, key, base))
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: expected a non-empty list of values")
        if index is not None:  # one element of a vector key: "robot.masses[0]" = [...]
            key = _grid_element(where, key, index, values, base)
            whole = [k for k, _ in axes if _element(k)[0] == _element(key)[0] and (k == key or _element(k)[1] is None)]
            if whole:
                raise ConfigError(f"{where}: {show(whole[0])} is also a grid axis; sweep a key (or an element) one "
                                  "way only")
        elif any(_element(k)[0] == key for k, _ in axes):
            raise ConfigError(f"{where}: an element of {key} is also a grid axis; sweep a key (or an element) one "
                              "way only")
        if key in URDF_AXES:  # paths relative to the sweep file, as for sweep.base
            if not all(isinstance(v, str) for v in values):
                raise ConfigError(f"{where}: expected a list of URDF paths (relative to the sweep file)")
            for v in values:  # every file there before any case is built, named as the axis spells it
                found = Path(v) if Path(v).is_absolute() else sweep_path.parent / v
                if not found.is_file():
                    why = "is not a file" if found.exists() else "no such file"
                    raise ConfigError(f"{where} = {show(v)}: {os.fsdecode(found)}: {why} (URDF paths are relative to "
                                      "the sweep file)")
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
        clash = {_element(a)[0] for a, _ in axes} & {v.key for v in vary}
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
        if sc.template.robot.has_motion_limits:  # the limits are never a lazily drawn key  # a plan outside the joint limits is bad input, as for a run
            from ..study.case import check_plan_limits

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
            _set_axis(tables, key, value)
            if key in URDF_AXES:  # the swept URDF gives the chain (and its limits) instead of the base's numbers
                node = _get(tables, tuple(key.split("."))[:-1])
                for k in (*URDF_KEYS, *cfgmod.LIMIT_KEYS, *cfgmod.SPATIAL_KEYS, "spatial"):  # planar or spatial chain
                    node.pop(k, None)
            if key in ("robot.urdf", "robot.joint_effort") and _effort_is_u_max(base):
                tables.get("actuator", {}).pop("u_max", None)  # the bound follows the swept effort, as in the base
        fast = None  # the validated case of this grid point, for samples that change only FAST_KEYS
        streams = draws.Streams(seed, [v.dist for v in vary], samples) if samples else None
        for s in range(samples or 1):
            if samples and fast is not False:
                if fast is None:
                    fast = _FastSamples.start(tables, vary, base, seed, g if axes else None, dict(point), streams)
                if fast:
                    sc = fast.case(s)
                    if sc is not None:
                        yield sc
                        continue
                    if fast.broken:
                        fast = False
            t = _copy_tables(tables) if samples else tables
            inputs = dict(point)
            where = ", ".join(f"sweep.grid.{_q(k)} = {show(v)}" for k, v in point)
            if samples:
                # one generator per sample: sample s is the same whatever `samples` is
                rng = streams(s)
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
            inputs = {k: v if k in URDF_AXES else _axis_value(resolved, k) for k, v in inputs.items()}
            cid = case_id(case, seed if samples else None, s if samples else None)
            yield SweepCase(cid, g if axes else None, s if samples else None, inputs, replace(case, name=cid))


FAST_KEYS = {
    "robot": ("com_offsets", "masses", "inertias", "tip_mass", "tip_inertia"),
    "model": ("com_offsets", "masses", "inertias", "tip_mass", "tip_inertia"),
    "deadzone": ("k", "d_plus", "d_minus"),
}
"""Monte Carlo keys whose draws ``_FastSamples`` validates alone: each is a field of its section's
domain object, whose constructor checks its range, and no other key of the case follows it but the
model's copy of a plant key (theory.md §1)."""


class _FastSamples:
    """The Monte Carlo samples of one grid point, validated once per grid point and once per drawn key.

    A sample that draws only :data:`FAST_KEYS` differs from the grid point's
    validated case (``config.parse``, once) in those fields: each draw is
    checked by its section's constructor (``dataclasses.replace``, the ranges
    of ``RobotParams``, ``DeadZone``), the model takes a drawn plant value it
    does not set itself (``plant_only`` pins it), and the id hashes the same
    canonical JSON (theory.md §8) with the unchanged sections' text kept.
    Sample 0 is also built the full way and must come out equal, or the grid
    point is left to the full way; a draw the constructor refuses is rebuilt
    the full way for its message.  The cases are equal to
    ``config.parse``'s (tests/test_sweep_fast.py).
    """

    def __init__(self, proto, tables, vary, base, seed, grid_point, point, streams):
        self.proto, self.tables, self.vary, self.base, self.seed = proto, tables, vary, base, seed
        self.streams = streams
        self.grid_point, self.point, self.broken = grid_point, point, False
        model_set = set(tables.get("model", {}))
        self.pinned = {v.key.split(".")[1] for v in vary if v.plant_only} | model_set
        self.sections = sorted({v.key.split(".")[0] for v in vary} | (
            {"model"} if any(v.key.startswith("robot.") for v in vary) else set()))
        ct = case_tables(proto)
        ct["controller"] = _class_identity(ct["controller"])
        self.text = {sec: _json(tab) for sec, tab in ct.items()}
        # each key's JSON text of the sections a draw changes (a flat table's canonical JSON is its sorted
        # fragments joined), so a sample re-writes only its drawn keys' text
        self.fragments = {sec: {k: f"{_json(k)}:{_json(ct[sec][k])}" for k in sorted(ct[sec])} for sec in self.sections
                          if sec in ct and isinstance(ct[sec], dict)}
        self.keys = {sec: _json(sec) for sec in ct}
        resolved = resolved_tables(proto)
        self.inputs0 = {k: v if k in URDF_AXES else _axis_value(resolved, k) for k, v in point.items()}
        self.sizes = {}
        for v in vary:  # a vector key draws one number per element of its nominal value
            nominal = _nominal(base, tuple(v.key.split(".")))
            self.sizes[v.key] = len(nominal) if isinstance(nominal, (list, tuple)) else None

    @classmethod
    def start(cls, tables, vary, base, seed, grid_point, point, streams):
        """The fast samples of a grid point, or ``False`` when its draws or its base need the full way."""
        if not all(len(v.key.split(".")) == 2 and v.key.split(".")[1] in FAST_KEYS.get(v.key.split(".")[0], ())
                   for v in vary):
            return False
        try:
            proto = cfgmod.parse(_copy_tables(tables)).cases[0]
        except ConfigError:
            return False  # the full way gives the message
        if proto.planner.mode == cfgmod.CAPTURE_MODE:
            return False  # the capture checks read the model
        if type(proto.robot) is not RobotParams or type(proto.model) is not RobotParams:
            return False  # FAST_KEYS are planar RobotParams fields (a spatial chain goes the full way)
        return cls(proto, tables, vary, base, seed, grid_point, point, streams)

    def case(self, s: int) -> SweepCase | None:
        """Sample ``s``, or ``None`` to build it the full way (a refused draw; sample 0 not as the full way)."""
        rng = self.streams(s)
        inputs = dict(self.inputs0)
        changes: dict[str, dict] = {}
        for v in self.vary:
            sec, key = v.key.split(".")
            value = _draw(v, _nominal(self.base, (sec, key)), rng)
            inputs[v.key] = value
            changes.setdefault(sec, {})[key] = tuple(value) if isinstance(value, list) else float(value)
            if sec == "robot" and key not in self.pinned:  # the model follows the plant where it sets nothing
                changes.setdefault("model", {})[key] = changes["robot"][key]
        try:
            parts = {sec: _validated_copy(getattr(self.proto, sec), f) if _positive_draws(getattr(self.proto, sec), f)
                     else replace(getattr(self.proto, sec), **f) for sec, f in changes.items()}
        except (ValueError, TypeError):
            return None
        text = dict(self.text)
        for sec, obj in parts.items():  # the sections of case_tables that changed (none is the controller's)
            frags = self.fragments.get(sec)
            if frags is not None and changes[sec].keys() <= frags.keys():  # the section's JSON with the drawn keys re-written
                frags = {**frags, **{k: f"{_json(k)}:{_json(getattr(obj, k))}" for k in changes[sec]}}
                text[sec] = "{" + ",".join(frags.values()) + "}"
                continue
            tab = robot_table(obj) if sec in ("robot", "model") else {  # case_tables' rule for each section
                k: getattr(obj, k) for k in SCHEMA[sec][1] if k not in SOURCE_KEYS}
            text[sec] = _json(tab)
        body = ",".join(f"{self.keys[sec]}:{text[sec]}" for sec in sorted(text))
        obj = f'{{"case":{{{body}}},"monte_carlo":{{"sample":{s},"seed":{self.seed}}}}}'
        cid = hashlib.sha256(obj.encode()).hexdigest()[:16]
        inputs = {k: (list(v) if isinstance(v, tuple) else v) for k, v in inputs.items()}
        if s == 0:  # built whole once, to compare with the full way (the other samples are built when read)
            sc = SweepCase(cid, self.grid_point, s, inputs, replace(self.proto, **parts, name=cid))
            return sc if self._agrees(sc) else None
        flat = array("d")  # the drawn numbers, 8 bytes each (a lazy sample's whole record is its id and these)
        for v in self.vary:
            value = inputs[v.key]
            if isinstance(value, list):
                flat.extend(value)
            else:
                flat.append(value)
        return SweepCase(cid, self.grid_point, s, flat, maker=self)

    def unpack(self, flat) -> dict:
        """The inputs of a lazy sample from its drawn numbers (the grid point's values first)."""
        out, i = dict(self.inputs0), 0
        for v in self.vary:
            size = self.sizes[v.key]
            if size is None:
                out[v.key] = flat[i]
                i += 1
            else:
                out[v.key] = list(flat[i:i + size])
                i += size
        return out

    def build(self, sc: SweepCase) -> CaseConfig:
        """The config of a lazy sample from its drawn inputs (validated when it was generated)."""
        changes: dict[str, dict] = {}
        for v in self.vary:
            sec, key = v.key.split(".")
            value = sc.inputs[v.key]
            changes.setdefault(sec, {})[key] = tuple(value) if isinstance(value, list) else float(value)
            if sec == "robot" and key not in self.pinned:
                changes.setdefault("model", {})[key] = changes["robot"][key]
        parts = {sec: _validated_copy(getattr(self.proto, sec), f) for sec, f in changes.items()}
        return replace(self.proto, **parts, name=sc.id)

    def _agrees(self, sc: SweepCase) -> bool:
        """Sample 0 built the full way gives this case, id and inputs; otherwise the grid point goes the full way."""
        t = _copy_tables(self.tables)
        rng = self.streams(0)
        for v in self.vary:
            parts = tuple(v.key.split("."))
            _set(t, parts, _draw(v, _nominal(self.base, parts), rng))
            if v.plant_only:
                _set(t, ("model", parts[1]), _nominal(self.base, ("model", parts[1])))
        try:
            full = replace(cfgmod.parse(t).cases[0], name=sc.id)
        except ConfigError:
            full = None
        ok = full == sc.case and case_id(full, self.seed, 0) == sc.id
        self.broken = not ok
        return ok


def _json(obj) -> str:
    """Canonical JSON text (:func:`canonical_id`'s form: keys sorted, no spaces, floats as ``repr``)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


POSITIVE_FIELDS = ("masses", "inertias")
"""``RobotParams`` fields whose whole check is "n + 1 finite numbers > 0" (``check_positive_vector``)."""


def _positive_draws(obj, values: dict) -> bool:
    """Whether ``values`` are drawn masses or inertias of the planar ``RobotParams`` ``obj`` that its
    constructor would keep as they are: tuples of finite floats > 0, as long as the field's own.  Such
    a draw needs no constructor run (``_validated_copy``); any other goes through ``replace``."""
    if type(obj) is not RobotParams:
        return False
    for k, v in values.items():
        if k not in POSITIVE_FIELDS or type(v) is not tuple or len(v) != len(getattr(obj, k)):
            return False
        if not all(type(x) is float and 0.0 < x < math.inf for x in v):
            return False
    return True


def _validated_copy(obj, values: dict):
    """A copy of the domain object ``obj`` with ``values`` (already checked by its constructor when the
    sample was generated, and in the form it keeps them: tuples of floats, floats) set without checking
    them again; the lazy samples' configs are built this way, equal to the checked ones (tests)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    for k, v in values.items():
        object.__setattr__(new, k, v)
    return new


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
