"""A sweep's cases validated once per grid point and per drawn key, equal to config.parse's.

Monte Carlo draws of robot, model and deadzone keys are checked by their
section's constructor against the grid point's parsed case
(:class:`spacerobot.sweep.spec._FastSamples`); the cases, ids and inputs must
be exactly those of the full way (every sample through ``config.parse``), and
a refused draw must give the full way's message.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from spacerobot.study.schema import ConfigError
from spacerobot.sweep import spec
from spacerobot.sweep.results import wilson_interval

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


def sweep_file(tmp_path, body: str) -> Path:
    path = tmp_path / "sw.toml"
    path.write_text(f'[sweep]\nbase = "{PAPER.as_posix()}"\ncase = "adc_on"\n' + body)
    return path


def full_way(monkeypatch, path):
    with monkeypatch.context() as m:
        m.setattr(spec._FastSamples, "start", classmethod(lambda cls, *a: False))
        return spec.load_sweep(path)


MC = """
[sweep.monte_carlo]
samples = {n}
seed = 7
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -0.1
high = 0.1
relative = true
plant_only = {plant_only}
[sweep.monte_carlo.vary."robot.inertias"]
dist = "normal"
mean = 0.0
std = 0.05
relative = true
plant_only = {plant_only}
"""


@pytest.mark.parametrize("body", [
    MC.format(n=40, plant_only="true"),
    MC.format(n=40, plant_only="false"),
    MC.format(n=12, plant_only="true") + '[sweep.grid]\n"controller.epsilon" = [0.3, 0.5]\n',
    MC.format(n=12, plant_only="false") + '[model]\ninertias = [7000.0, 0.4, 0.9, 0.6]\n',
    """
[sweep.monte_carlo]
samples = 30
seed = 3
[sweep.monte_carlo.vary."deadzone.d_plus"]
dist = "uniform"
low = [30.0, 40.0, 10.0]
high = [40.0, 50.0, 20.0]
[sweep.monte_carlo.vary."robot.tip_mass"]
dist = "uniform"
low = 0.0
high = 2.0
""",
], ids=["plant_only", "model follows plant", "with a grid", "model set", "deadzone and a scalar"])
def test_fast_cases_are_the_full_ways(tmp_path, monkeypatch, body):
    path = sweep_file(tmp_path, body)
    taken = []
    real = spec._FastSamples.case

    def spy(self, s):
        out = real(self, s)
        taken.append(out is not None)
        return out

    monkeypatch.setattr(spec._FastSamples, "case", spy)
    fast = spec.load_sweep(path)
    monkeypatch.setattr(spec._FastSamples, "case", real)
    full = full_way(monkeypatch, path)
    assert taken and all(taken), "the fast way was not taken"
    assert len(fast.cases) == len(full.cases)
    for a, b in zip(fast.cases, full.cases):
        assert a == b  # id, grid point, sample, inputs, and the CaseConfig field by field
    assert len({sc.id for sc in fast.cases}) == len(fast.cases)


def test_refused_draw_gives_the_full_ways_message(tmp_path, monkeypatch):
    path = sweep_file(tmp_path, """
[sweep.monte_carlo]
samples = 20
seed = 1
[sweep.monte_carlo.vary."robot.masses"]
dist = "uniform"
low = -1.5
high = 0.1
relative = true
plant_only = true
""")
    with pytest.raises(ConfigError) as fast:
        spec.load_sweep(path)
    with pytest.raises(ConfigError) as full:
        full_way(monkeypatch, path)
    assert str(fast.value) == str(full.value)
    assert "sweep.monte_carlo.vary.\"robot.masses\": sample" in str(fast.value) and "masses" in str(fast.value)


def test_wilson_interval_is_scipys():
    from scipy.stats import binomtest

    for n in (1, 2, 9, 100, 2000, 10_000):
        for k in sorted({0, 1, n // 3, n - 1, n}):
            for level in (0.95, 0.9):
                ci = binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
                assert wilson_interval(k, n, level) == (float(ci.low), float(ci.high))


def test_lazy_samples_hold_ids_and_inputs_only(tmp_path, monkeypatch):
    """Samples after the first keep no config (memory proportional to a chunk); reading .case builds the full way's."""
    path = sweep_file(tmp_path, MC.format(n=25, plant_only="true"))
    sw = spec.load_sweep(path)
    assert sw.cases[0]._case is not None and all(sc._case is None for sc in sw.cases[1:])
    full = full_way(monkeypatch, path)
    for a, b in zip(sw.cases, full.cases):
        assert a.case == b.case and a.case is not a.case or a.sample == 0  # built again on each read
        assert a.template.controller == b.case.controller and a.template.robot.lengths == b.case.robot.lengths


def test_summaries_store_round_trips():
    import numpy as np

    from spacerobot.sweep.results import Summaries

    recs = {
        "a" * 16: {"status": "ok", "x": [1.0, -0.0, 1e-300], "n": 3, "flag": True, "none": None,
                   "notes": {"k": "text"}, "pair": (1.5, 2.5)},
        "b" * 16: {"status": "diverged", "x": [float("inf")], "diverged_values": {"q": [1.0]}},
        "c" * 16: {"status": "ok", "x": [np.float64(0.1)]},  # not marshal's: kept as JSON text
    }
    store = Summaries(recs)
    assert len(store) == 3 and "a" * 16 in store and "d" * 16 not in store
    for cid, rec in recs.items():
        back = store[cid]
        assert back == rec and [type(v) for v in back["x"]] == [float] * len(rec["x"])
    assert str(store["a" * 16]["x"][1]) == "-0.0"


def test_streamed_csv_is_csv_text(tmp_path):
    from spacerobot.sweep.results import Summaries, csv_text, results_table, write_csv

    sw = spec.load_sweep(sweep_file(tmp_path, MC.format(n=4, plant_only="true")))
    done = Summaries()
    for i, sc in enumerate(sw.cases):
        done[sc.id] = {"status": "ok" if i % 2 else "diverged", "peak_abs_u": [0.1 * i, 2.0, 3.0][: 3 - i % 2],
                       "diverged_values": {"u": [1.0]} if i % 2 == 0 else None, "sim_wall_s": 1.0}
    write_csv(tmp_path / "r.csv", sw, done)
    assert (tmp_path / "r.csv").read_text() == csv_text(*results_table(sw, done))


def test_limit_tuples_pass_as_lists_do():
    """RobotParams' limit check takes a validated tuple as is; the values are those a list gives, NaN still refused."""
    import math

    from spacerobot.model.params import RobotParams

    for lims in ([-1.0, -0.0, -math.inf], [math.inf, 2.0, 3.0]):
        a = RobotParams(joint_lower=[-9.0] * 3 if lims[0] == math.inf else lims,
                        joint_upper=lims if lims[0] == math.inf else [9.0] * 3)
        b = RobotParams(joint_lower=tuple(a.joint_lower), joint_upper=tuple(a.joint_upper))
        assert a == b and [str(v) for v in a.joint_lower] == [str(v) for v in b.joint_lower]
    with pytest.raises(ValueError, match="joint_velocity"):
        RobotParams(joint_velocity=(1.0, float("nan"), 1.0))


def test_positive_draws_skip_only_the_checks_the_constructor_would_pass():
    """A draw of masses or inertias (finite floats > 0, the field's length) is set without the constructor's
    run and gives the object ``replace`` gives; any other draw goes through ``replace`` (and its checks)."""
    from dataclasses import replace

    from spacerobot.model.params import RobotParams
    from spacerobot.sweep.spec import _positive_draws, _validated_copy

    r = RobotParams()
    good = {"masses": (1400.0, 36.0, 22.0, 21.0), "inertias": (7000.0, 0.5, 0.9, 0.6)}
    assert _positive_draws(r, good)
    assert _validated_copy(r, good) == replace(r, **good)
    for bad in ({"masses": (1400.0, 0.0, 22.0, 21.0)}, {"masses": (1400.0, -1.0, 22.0, 21.0)},
                {"inertias": (7000.0, float("nan"), 0.9, 0.6)}, {"inertias": (7000.0, float("inf"), 0.9, 0.6)},
                {"masses": (1400.0, 36.0, 22.0)}, {"masses": (1400, 36.0, 22.0, 21.0)},
                {"masses": [1400.0, 36.0, 22.0, 21.0]}, {"lengths": (0.5, 0.36, 0.86, 0.64)},
                {"tip_mass": 1.0}):
        assert not _positive_draws(r, bad), bad
    assert not _positive_draws(object(), good)


def _old_table_widths(cases, summaries):
    """results.csv's widths as the table rule was first written (before StreamedTable): the oracle."""
    widths = {}
    for sc in cases:
        for k, v in summaries[sc.id].items():
            if k == "status" or k == "sim_wall_s":
                continue
            if isinstance(v, dict):
                widths[k] = "json"
            elif isinstance(v, (list, tuple)):
                w = widths.get(k)
                widths[k] = max(len(v), w if isinstance(w, int) else 0)
            else:
                widths.setdefault(k, None)
    return widths


SHAPES = {  # summaries whose keys and widths differ from case to case (diverged, no rows, a dict, a longer list)
    "same": [{"status": "ok", "a": [1.0, 2.0], "b": 0.5, "sim_wall_s": 0.1, "flag": True}] * 5,
    "widened later": [{"status": "ok", "a": [1.0, 2.0], "b": 0.5}] * 3 + [
        {"status": "diverged", "a": [1.0, 2.0, 3.0], "b": None, "c": {"x": 1.5}, "d": 7}] + [
        {"status": "ok", "a": None, "b": 0.25}],
    "dict after list": [{"status": "ok", "a": [1.0]}, {"status": "ok", "a": {"k": 2}}, {"status": "ok", "a": [3.0, 4.0]},
                        {"status": "ok", "a": None}, {"status": "ok", "e": "text"}],
    "texts": [  # the values record_line writes itself (finite floats and their lists) and those it does not
        {"status": "ok", "a": [1.0, math.nan], "b": math.inf, "c": {"k": 1.0}, "d": [1, 2], "e": 'q"u,o', "f": -0.0},
        {"status": "ok", "a": [0.1, 2.5e-300], "b": -1e300, "c": 0.5, "d": [True, None], "e": "\u00e9", "f": 1e22},
        {"status": "ok", "a": [np.float64(0.1), -0.0], "b": -math.inf, "c": None, "d": [1.5, 2], "e": "", "f": 5e-324},
        {"status": "diverged", "a": [], "b": 3.0, "c": {"m": [1.0, math.nan]}, "d": [0.25, 0.5], "e": "x", "f": math.nan},
        {"status": "ok", "a": [1.0, 2.0], "b": 0.1 + 0.2, "c": 2.0, "d": (1.0, 2.0), "e": "y\nz", "f": 0.0},
    ],
}


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_record_line_is_json_dumps(shape):
    """A chunk line written from the floats' reprs (record_line) is json.dumps's text, and the texts it hands
    the table are the reprs of exactly the finite floats (lists of them) it wrote itself."""
    from spacerobot.sweep.chunks import record_line

    for i, s in enumerate(SHAPES[shape]):
        rec = {"id": f"{i:016x}", "summary": s}
        texts = {}
        assert record_line(rec, texts) == json.dumps(rec)
        assert json.loads(record_line(rec)) == json.loads(json.dumps(rec))
        for k, v in s.items():
            finite = isinstance(v, float) and math.isfinite(v)
            vector = type(v) is list and all(isinstance(x, float) and math.isfinite(x) for x in v)
            table = type(v) is dict and all(type(x) is str for x in v) and all(
                x is None or (type(x) is float and math.isfinite(x)) for x in v.values())
            assert (k in texts) == (finite or vector or table), k
            if table:  # the results.csv cell of a table: its sorted JSON
                assert type(texts[k]).__name__ == "SortedJSON" and texts[k] == json.dumps(v, sort_keys=True)
            elif k in texts:
                assert texts[k] == (repr(float(v)) if finite else [repr(float(x)) for x in v])


@pytest.mark.parametrize("via", ("store", "chunk"))
@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_streamed_table_is_write_csvs_or_gives_way_to_it(tmp_path, monkeypatch, shape, via):
    """results.csv written as the chunks come in has write_csv's bytes; a case that widens the
    table after rows were written drops the streamed file (nothing left behind) and write_csv writes it.
    ``chunk``: each summary handed over as the sweep's on_chunk does (Summaries.keep's dict and the float
    texts of record_line) instead of read from the store."""
    import random

    from spacerobot.sweep.chunks import record_line
    from spacerobot.sweep.results import StreamedTable, Summaries, table_widths, write_csv

    monkeypatch.chdir(tmp_path)
    (tmp_path / "g.toml").write_text('[sweep.grid]\n"controller.epsilon" = [0.1, 0.2, 0.3, 0.4, 0.5]\n')
    sw = spec.load_sweep(tmp_path / "g.toml")
    summaries = {sc.id: dict(s) for sc, s in zip(sw.cases, SHAPES[shape])}
    assert table_widths(sw, summaries) == _old_table_widths(sw.cases, summaries)
    write_csv(tmp_path / "full.csv", sw, summaries)
    out = tmp_path / "out"
    out.mkdir()
    done = Summaries()
    table = StreamedTable(out / "results.csv", sw, done)
    order = list(sw.cases)
    random.Random(3).shuffle(order)  # chunks finish in any order
    for sc in order:
        if via == "store":
            done[sc.id] = summaries[sc.id]
            table.advance()
        else:
            texts = {}
            record_line({"id": sc.id, "summary": summaries[sc.id]}, texts)
            table.advance({sc.id: done.keep(sc.id, summaries[sc.id])}, {sc.id: texts})
    assert table.next == len(sw.cases) and table.statuses == [summaries[sc.id]["status"] for sc in sw.cases]
    if shape in ("same", "texts"):
        assert table.complete()
        table.commit()
        assert (out / "results.csv").read_bytes() == (tmp_path / "full.csv").read_bytes()
    else:
        assert not table.complete()
    table.drop()
    assert [p.name for p in out.iterdir()] == (["results.csv"] if shape in ("same", "texts") else [])


def test_largest_is_numpys_max_bit_for_bit():
    """The report's and figures' max over joints (main_metrics) is float(np.max(v)), bit for bit: NaN
    anywhere, ties of 0.0 and -0.0 in either order, ints, one element; NaN for none or an empty vector."""
    import random
    import struct

    from spacerobot.sweep.results import largest

    bits = lambda x: struct.pack("<d", x)  # noqa: E731 - -0.0 and 0.0 differ here, NaN equals NaN
    rnd = random.Random(5)
    pool = [0.0, -0.0, 1.0, -1.0, 2.5e-300, 1e300, math.nan, math.inf, -math.inf, 3, 0]
    cases = [[rnd.choice(pool) for _ in range(rnd.randint(1, 5))] for _ in range(3000)]
    cases += [[-0.0, 0.0], [0.0, -0.0], [-0.0], [1.0, math.nan], [math.nan, 1.0], [2, 1.5]]
    for v in cases:
        assert bits(largest(v)) == bits(float(np.max(v))), v
    assert math.isnan(largest(None)) and math.isnan(largest([]))
