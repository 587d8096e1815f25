"""The per-case Python of a sweep: each shortcut gives the old path's values.

The shortcuts are exact: :func:`spacerobot.study.metrics._floats` by ``tolist``,
:func:`~spacerobot.study.metrics.strict_json`'s inline common cases,
:func:`~spacerobot.model.params.relative_difference` on Python floats, the
caches of :func:`~spacerobot.model.family.family`,
:meth:`~spacerobot.model.params.RobotParams.names` and
:func:`~spacerobot.sim.reference.sample_times` (each keyed on every input its
answer depends on: two calls that differ in one of them get different
answers), and :func:`~spacerobot.sweep.results.streamed_cells` (the streamed
``results.csv`` row in one pass).
"""
from __future__ import annotations

import csv
import io
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from test_sweep_fast import SHAPES


def _old_floats(a) -> list:
    return [float(v) for v in np.atleast_1d(a)]


def _bits(values) -> list:
    return [np.float64(v).tobytes() for v in values]


def test_floats_are_the_elementwise_floats_bit_for_bit():
    from spacerobot.study.metrics import _floats

    rng = np.random.default_rng(4)
    arrays = [rng.standard_normal(5), np.array([-0.0, 0.0, 5e-324, -np.inf, np.nan, 1e308]), np.float64(2.5),
              np.array(3.25), np.arange(4), np.arange(3) / 7.0, np.array([1.5], dtype=np.float32), [1.0, 2],
              np.empty(0), rng.standard_normal(4)[::2]]
    for a in arrays:
        new, old = _floats(a), _old_floats(a)
        assert [type(v) for v in new] == [float] * len(old)
        assert _bits(new) == _bits(old), a


def _old_strict_json(record: dict, notes: dict) -> dict:
    """strict_json as it was before the inline common cases (the oracle)."""
    def clean(v, key):
        if isinstance(v, float):
            if math.isfinite(v):
                return v
            notes.setdefault(key, f"not finite ({v!r}); the run produced non-finite numbers")
            return None
        if isinstance(v, dict):
            return {k: clean(x, k if key is None else key) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            if all(type(x) is float and math.isfinite(x) for x in v):
                return list(v)
            return [clean(x, key) for x in v]
        return v

    return {k: clean(v, k) for k, v in record.items()}


STRICT_RECORDS = [
    {"a": 1.0, "b": [1.0, 2.0], "c": "ok", "d": 3, "e": None, "f": True},
    {"a": math.nan, "b": [1.0, math.inf], "c": (1.0, -math.inf), "d": {"x": math.nan, "y": [2.0, math.nan]}},
    {"a": np.float64(math.nan), "b": [np.float64(1.5), 2.0], "c": [np.float64(math.inf)], "d": [True, 1.0]},
    {"a": [], "b": [1, 2.0], "c": [None, 1.0], "d": {"k": {"m": math.inf}}, "e": -0.0, "f": [-0.0, 5e-324]},
]


@pytest.mark.parametrize("record", STRICT_RECORDS)
def test_strict_json_is_the_old_rule(record):
    from spacerobot.study.metrics import strict_json

    notes_new, notes_old = {}, {}
    new, old = strict_json(record, notes_new), _old_strict_json(record, notes_old)
    assert json.dumps(new) == json.dumps(old) and notes_new == notes_old
    assert [type(v) for v in new.values()] == [type(v) for v in old.values()]
    for k, v in record.items():  # a list is the record's own elements in a new list, never the record's list
        if type(v) is list:
            assert new[k] is not v


def test_relative_difference_is_the_float64_formula():
    from dataclasses import replace

    from spacerobot.model.params import RobotParams, relative_difference

    plant = RobotParams()
    rng = np.random.default_rng(7)
    models = [plant, replace(plant, masses=tuple(m * (1 + 0.1 * rng.uniform(-1, 1)) for m in plant.masses),
                             inertias=tuple(j * (1 + 0.1 * rng.uniform(-1, 1)) for j in plant.inertias),
                             com_offsets=(0.0,) + plant.com_offsets[1:]),
              replace(plant, tip_mass=3.0, tip_inertia=0.25)]
    for model in models:
        for a, b in ((model, plant), (plant, model)):
            got = relative_difference(a, b)
            want = {name: float((m - p) / p) if p != 0.0 else (0.0 if m == p else None)
                    for name, m, p in zip(RobotParams.names(3), a.as_array(), b.as_array())}
            assert list(got) == list(want)
            assert all((g is None and w is None) or (type(g) is float and np.float64(g).tobytes() == np.float64(w).tobytes())
                       for g, w in zip(got.values(), want.values()))


def test_names_follow_the_length():
    from spacerobot.model.params import RobotParams

    for n in (1, 2, 3, 4, 6):
        r = range(n + 1)
        want = tuple([f"l{i}" for i in r] + [f"b{i}" for i in r if i] + [f"m{i}" for i in r] + [f"J{i}" for i in r])
        assert RobotParams.names(n) == want and len(want) == 4 * n + 3
    assert RobotParams.names() == RobotParams.names(3)


def test_family_is_per_type_and_length():
    """The cached Family is the one a fresh computation gives, for the robot's type and its own n; an object
    that is not a robot is refused whatever was asked before."""
    from spacerobot.model import family as fam_mod
    from spacerobot.model.params import RobotParams
    from spacerobot.model.robot import Robot

    three, four = Robot(), Robot(RobotParams(lengths=(0.5, 0.4, 0.4, 0.4, 0.3), com_offsets=(0.2, 0.2, 0.2, 0.15),
                                             masses=(1400.0, 30.0, 20.0, 20.0, 10.0),
                                             inertias=(7000.0, 0.5, 0.8, 0.5, 0.2)))
    for robot in (three, four, three):
        got = fam_mod.family(robot)
        fam_mod._FAMILIES.clear()
        assert got == fam_mod.family(robot) and got.n_joints == robot.n_joints and not got.spatial
    assert fam_mod.family(three).n_q == 6 and fam_mod.family(four).n_q == 7
    with pytest.raises(ValueError, match="SimpleNamespace"):
        fam_mod.family(SimpleNamespace(n_joints=3))


def test_sample_times_are_arange_per_rows_and_step(monkeypatch):
    from spacerobot.sim import reference
    from spacerobot.sim.reference import result_from_records, sample_times

    monkeypatch.setattr(reference, "_TIMES", {})  # this test's entries only (the suite's cases fill the cache)
    a, b, c = sample_times(6601, 0.01), sample_times(6601, 0.02), sample_times(101, 0.01)
    for t, rows, h in ((a, 6601, 0.01), (b, 6601, 0.02), (c, 101, 0.01)):
        assert t.shape == (rows,) and t.tobytes() == (np.arange(rows) * h).tobytes() and not t.flags.writeable
    assert sample_times(5, 1).dtype == np.arange(5).dtype and sample_times(5, 1.0).dtype == np.float64
    assert sample_times(6601, 0.01) is a
    with pytest.raises(ValueError):
        a[0] = 1.0
    rows = 7
    chans = {k: np.zeros((10, 3)) for k in ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum")}
    chans.update(energy=np.zeros(10), joint_work=np.zeros(10))
    for copy in (False, True):
        res = result_from_records(0.05, rows, None, 1e3, 0.0, copy=copy, **chans)
        assert res.t.tobytes() == (np.arange(rows) * 0.05).tobytes() and res.t.flags.writeable == copy


def _composed(sw, sc, s, texts, widths):
    from spacerobot.sweep.results import _with_texts, csv_cells, table_row

    return csv_cells(table_row(sw, sc, s if texts is None else _with_texts(s, texts, widths), widths, names=False)[1])


def _csv_line(cells) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


STREAM_EXTRA = [  # a dict of several keys (sorted JSON), a vector column given a scalar or nothing, a tuple
    {"status": "ok", "a": [1.0, 2.0, 3.0], "b": 0.5, "c": {"z": 1.0, "a": [2.0]}, "d": (1.0, True)},
    {"status": "diverged", "a": 0.25, "b": None, "c": None, "d": None},
    {"status": "ok", "a": [0.1], "b": 1.5, "c": {"m": "x,y", "b": None}, "d": [None, 2.5]},
    {"status": "ok", "a": "text", "b": [1.0, 2.0], "c": 2.0, "d": [0.5, 0.25]},
    {"status": "ok", "a": [math.nan, 1.0, -0.0], "b": True, "c": {"b": 1.5, "a": None, "m": -0.0}, "d": ()},
]
TABLES = [{}, {"z": 1.0, "a": 2.0, "m": None}, {"b": 1.5, "a": math.nan}, {"b": -math.inf}, {"a": 1}, {"a": True},
          {1: 2.0}, {"a": np.float64(0.5)}, {"é\"": 5e-324, "b": -0.0}, {"a": [1.0]}, {"a": "x"}]


@pytest.mark.parametrize("shape", sorted(SHAPES) + ["extra"])
def test_streamed_cells_are_the_composed_row(tmp_path, monkeypatch, shape):
    """streamed_cells is csv_cells(table_row(_with_texts(...), names=False)): the same cells and the same
    CSV text, with the texts record_line hands over and without them."""
    from spacerobot.sweep import spec
    from spacerobot.sweep.chunks import SortedJSON, record_line
    from spacerobot.sweep.results import streamed_cells, table_widths

    monkeypatch.chdir(tmp_path)
    (tmp_path / "g.toml").write_text('[sweep.grid]\n"controller.epsilon" = [0.1, 0.2, 0.3, 0.4, 0.5]\n')
    sw = spec.load_sweep(tmp_path / "g.toml")
    shapes = SHAPES[shape] if shape != "extra" else STREAM_EXTRA
    summaries = {sc.id: dict(s) for sc, s in zip(sw.cases, shapes)}
    widths = table_widths(sw, summaries)
    for sc in sw.cases:
        s = summaries[sc.id]
        texts = {}
        record_line({"id": sc.id, "summary": s}, texts)
        for t in (texts, None, {}):
            got, want = streamed_cells(sw, sc, s, t, widths), _composed(sw, sc, s, t, widths)
            assert _csv_line(got) == _csv_line(want)
            assert [str if type(v) is SortedJSON else type(v) for v in got] == [type(v) for v in want]
            for k, text in (t or {}).items():  # a table record_line wrote is its cell, not converted again
                if type(text) is SortedJSON and widths[k] == "json":
                    assert any(cell is text for cell in got), k


@pytest.mark.parametrize("table", TABLES, ids=range(len(TABLES)))
def test_record_line_tables_are_json_dumps(table):
    """A table in a summary is written as json.dumps writes it; one of str keys to finite floats and None
    hands the table its sorted JSON (the results.csv cell), from the same reprs."""
    from spacerobot.sweep.chunks import SortedJSON, record_line

    rec = {"id": "0" * 16, "summary": {"status": "ok", "t": table, "x": 1.0}}
    texts = {}
    assert record_line(rec, texts) == json.dumps(rec)
    plain = all(type(k) is str for k in table) and all(
        v is None or (type(v) is float and math.isfinite(v)) for v in table.values())
    assert ("t" in texts) == plain and texts["x"] == "1.0"
    if plain:
        assert type(texts["t"]) is SortedJSON and texts["t"] == json.dumps(table, sort_keys=True)
