"""The resolved form of a case: its tables, and the re-runnable ``config.resolved.toml``."""
from __future__ import annotations

import math

from .._validate import toml_value
from ..model.params import LIMIT_FIELDS
from .schema import CONTROLLER_TYPES, CaseConfig, RunConfig, SCHEMA, SOURCE_KEYS
from .config import _attr
from .schema import SPATIAL_ONLY_KEYS
from .spatial_chain import SPATIAL_KEYS, SpatialChain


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
        if sec in ("robot", "model"):
            out[sec] = robot_table(obj)
            continue
        out[sec] = {k: getattr(obj, k) for k in keys if k not in SOURCE_KEYS}
        if sec == "initial" and not obj.on_plan:
            del out[sec]["on_plan"]  # written only when set, so the ids of existing cases stay as they were
        if sec == "target" and len(obj.center) == 2:
            del out[sec]["spin_axis"]  # a planar target's (always z): not written, so planar ids stay as they were
    return out


def robot_table(obj) -> dict:
    """The ``[robot]`` (or ``[model]``) keys of a planar ``RobotParams`` or a :class:`~spacerobot.study.spatial_chain.SpatialChain`."""
    if isinstance(obj, SpatialChain):
        table = {"spatial": True, **{k: getattr(obj, k) for k in SPATIAL_KEYS}}
        for k in LIMIT_FIELDS:  # written only when some joint has the limit, so unlimited robots keep their case ids
            if any(math.isfinite(v) for v in getattr(obj, k)):
                table[k] = getattr(obj, k)
        return table
    return {k: getattr(obj, k) for k in SCHEMA["robot"][1]
            if k not in SOURCE_KEYS and k != "spatial" and k not in SPATIAL_ONLY_KEYS}


def dump_resolved(cfg: RunConfig, provenance: dict) -> str:
    """``config.resolved.toml``: each case fully resolved; re-running it gives the same run."""
    lines = ["# Resolved configuration written by python -m spacerobot.run; every default filled in.", ""]
    if cfg.inputs:
        lines += [f"# The robot chain was read from {', '.join(str(p) for p in cfg.inputs)} and is written here as",
                  "# numbers (planar: lengths, com_offsets, masses, inertias; spatial: masses, coms, inertias, joint_xyz,",
                  "# joint_rpy, joint_axes, tip_xyz, tip_rpy), so this file runs without it.", ""]
    lines.append("[provenance]")
    lines += [f"{k} = {toml_value(v)}" for k, v in provenance.items() if v is not None]
    for case in cfg.cases:
        for sec, table in case_tables(case).items():
            lines += ["", f"[cases.{case.name}.{sec}]"]
            lines += [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"
