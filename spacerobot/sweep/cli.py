"""``python -m spacerobot.sweep SWEEP.toml --out DIR [--scheduler ADDRESS|local] [--resume] [--quiet]``.

``python -m spacerobot.sweep DIR --case ID --config OUT.toml`` writes the
runnable config of one case of a sweep's output (:func:`export_case`).

Parameter sweeps and Monte Carlo studies of one base case (docs/guide/sweeps.md;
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

The whole tree of DIR follows the output rule (:mod:`spacerobot.study.output`:
``chunks/`` and ``timeseries/`` journal what they hold), DIR is locked while
the sweep runs, and nothing is written before every check (every user
controller class included) has passed.  docs/guide/reliability.md has the limits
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

import hashlib
import json
import math
import os
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

from ..study.schema import RunConfig, _suggest

from ..study import resolved as _resolved
from ..study import tables
from ..study.schema import ConfigError
from .._validate import CLIParser, path_text, show
from ..study.output import (
    MARKER,
    OutputDir,
    OutputError,
    OutputLock,
    check_output_dir,
    extend_marker,
    journal_add,
    make_folder,
    read_marker,
    temp_name,
    write_atomic,
)

from ..study.run import EXIT_INTERNAL, EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM, EXIT_USAGE, STATUS_EXIT
from .spec import Sweep, dump_resolved, load_sweep
from .runners import DaskRunner, Interrupted, ThreadRunner, chunk_size
from .results import (MainMetrics, StreamedTable, Summaries, main_metrics, parquet_bytes, results_table, within_report,
                      write_csv)
from .chunks import CHUNKS, CHUNK_END, record_line, scan_chunks


"""Statuses whose tracking and attitude metrics are counted (a missed capture still ran to the end)."""


"""Default of ``sweep.max_cases``: a sweep with more cases is refused before any is built.

Every case is generated and validated up front, so this bounds the start-up time and memory of a sweep; a larger study
raises the key (or is split into several sweeps)."""


"""Rough wall time per integration step [s] of each engine, for sizing chunks."""


"""Rough wall time per case outside the loop (building, summarizing) [s]."""


"""Work per chunk [s]: Dask's per-task overhead is hundreds of microseconds."""


"""Grid keys naming a URDF: each value replaces the base's chain (lengths, ..., joint limits)."""
"""Summary keys left out of results.csv: wall times differ between runs."""


TIMESERIES = "timeseries"


"""How long an interrupted sweep waits for its threads to notice the stop flag [s]."""


"""Key of a chunk file's last line, ``{"chunk_end": number of records}``."""


"""A chunk file larger than this is damaged (a chunk is a few kB per case)."""


# ---------------------------------------------------------------- the job
def _progress(total: int, quiet: bool):
    if quiet or not sys.stderr.isatty() or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="case", desc="sweep", file=sys.stderr, leave=False, smoothing=0.1)


def _sweep_provenance(sw: Sweep, sweep_path: Path) -> dict:
    from ..study.run import provenance

    prov = provenance(sweep_path, hashlib.sha256(Path(sweep_path).read_bytes()).hexdigest())
    prov["sweep"] = {"base_id": sw.base_id, "cases": len(sw.cases)}
    return prov


def _drop_incomplete(sw: Sweep, done: dict, damaged: list, out: Path) -> None:
    """Move each chunk with a record that lacks a key its case's summary always holds from ``done`` to ``damaged``.

    Such a record would give empty cells where the uninterrupted run wrote
    numbers, so its chunk is run again like any other damaged one.
    """
    from ..study.metrics import summary_keys

    cases = {sc.id: sc for sc in sw.cases}
    lacking = {}
    for cid, summary in done.items():
        if cid not in cases:
            continue  # not in this sweep: the caller refuses it
        missing = summary_keys(cases[cid].template) - set(summary)
        if summary.get("status") == "diverged":
            missing |= {"diverged_at_s", "diverged_values"} - set(summary)
        if missing:
            lacking[cid] = sorted(missing)
    if not lacking:
        return
    for f in sorted((out / CHUNKS).glob("*.jsonl")):  # the intact chunks are named by their first case id
        if f.name.startswith(".") or f.stem not in done:
            continue
        ids = [rec["id"] for rec in map(json.loads, f.read_text().splitlines()) if "id" in rec]
        bad = next((cid for cid in ids if cid in lacking), None)
        if bad is not None:
            damaged.append((f, f"the summary of case {bad} lacks {', '.join(lacking[bad])}"))
            for cid in ids:
                done.pop(cid, None)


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
        _drop_incomplete(sw, done, damaged, out)
        stray = sorted(set(done) - ids)
        if stray:
            raise OutputError(
                f"--resume: {out} holds {len(stray)} case(s) that are not in this sweep (e.g. id {stray[0]}); "
                "the axes or distributions changed; name a new directory or drop --resume"
            )
        for stale in out.glob(f"{MARKER}.tmp-*"):  # a killed run's temporary files (the streamed table): DIR is ours
            if stale.is_file() and not stale.is_symlink():
                stale.unlink(missing_ok=True)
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
    from ..study.case import build

    seen = set()
    for sc in sw.cases:
        c = sc.template  # the controller is never a lazily drawn key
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
    sw = load_sweep(sweep_path)
    check_controllers(sw)
    user_files = tuple(sc.template.controller.file for sc in sw.cases
                       if sc.template.controller_type == "python" and sc.template.controller.file)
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
    done = Summaries(_prepare(sw, out, resume, prov, quiet))  # compact: a kB a case, not a dict of lists
    pending = [sc for sc in sw.cases if sc.id not in done]
    size = chunk_size(sw, len(pending), runner.workers)
    chunks = [pending[i:i + size] for i in range(0, len(pending), size)]
    if sw.keep_timeseries:
        make_folder(out, TIMESERIES)
    bar = _progress(len(pending), quiet)
    formats = sw.cases[0].template.output.formats
    table = StreamedTable(out / "results.csv", sw, done)  # rows written as their chunks come in
    figures = _import_figures(sw)  # matplotlib loads on a thread while the cases run

    def on_chunk(records):
        lines, texts = [], {}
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
            texts[rec["id"]] = {}
            lines.append(record_line(rec, texts[rec["id"]]))  # json.dumps(rec); key order kept: the column order
        lines.append(json.dumps({CHUNK_END: len(records)}))  # a chunk cut at a line boundary is still seen as cut
        name = f"{records[0]['id']}.jsonl"
        journal_add(out / CHUNKS, [name])
        write_atomic(out / CHUNKS / name, "\n".join(lines) + "\n")
        fresh = {rec["id"]: done.keep(rec["id"], rec["summary"]) for rec in records}
        table.advance(fresh, texts)
        if bar is not None:
            bar.update(len(records))

    t_run = time.perf_counter()
    try:
        table.advance()  # the cases already there (--resume)
        try:
            runner.run(chunks, sw.keep_timeseries, on_chunk)
        except (KeyboardInterrupt, Interrupted) as exc:
            exc.kept = (len(done), len(sw.cases))
            raise
        finally:
            if bar is not None:
                bar.close()
        run_wall = time.perf_counter() - t_run
        try:
            if figures is not None:
                figures.join()
            return _finish(sw, out, done, prov, runner.name, run_wall, len(pending), t_start, quiet, table)
        except (KeyboardInterrupt, Interrupted) as exc:  # every case's chunk is on disk: --resume writes the rest
            exc.kept = (len(done), len(sw.cases))
            raise
    finally:
        table.drop()  # unless committed: a temporary name, removed


def _import_figures(sw):
    """A thread importing :mod:`spacerobot.sweep.plots` (matplotlib, about a second) while the cases run, or
    ``None`` when the sweep draws no figure (:func:`~spacerobot.sweep.plots.planned_figures`' shapes)."""
    import threading

    if not (sw.samples or len(sw.axes) in (1, 2)):
        return None

    def load():
        try:
            from . import plots  # noqa: F401
        except Exception:  # noqa: BLE001 - _finish imports it again and reports the error there
            pass

    t = threading.Thread(target=load, name="spacerobot-sweep-import", daemon=True)
    t.start()
    return t


def _finish(sw, out, done, prov, runner_name, run_wall, n_ran, t_start, quiet, table=None) -> int:
    from . import plots as sweep_plots

    if table is not None and table.next == len(sw.cases):  # read as the chunks came in
        metrics, settle_set, statuses = table.metrics, table.settles, table.statuses
    else:
        metrics, settle_set, statuses = [], set(), []
        for sc in sw.cases:  # one summary at a time out of the compact store
            s = done[sc.id]
            metrics.append(MainMetrics(main_metrics(s)))
            settle_set.add(s.get("settle_after_s"))
            statuses.append(s["status"])
    rep = within_report(metrics, sw.report)
    settles = sorted(settle_set - {None})
    rep["settle_after_s"] = settles[0] if len(settles) == 1 else settles  # the window the tracking test used
    if sw.axes and sw.samples:
        rep["by_grid_point"] = []
        for g in sorted({sc.grid_point for sc in sw.cases}):
            sub = [m for sc, m in zip(sw.cases, metrics) if sc.grid_point == g]
            rep["by_grid_point"].append({"grid_point": g, **within_report(sub, sw.report)})
    counts = {st: statuses.count(st) for st in sorted(set(statuses))}
    diverged = counts.get("diverged", 0)
    not_ok = len(statuses) - counts.get("ok", 0)
    figures = sweep_plots.planned_figures(sw)
    formats = sw.cases[0].template.output.formats
    columns, rows = results_table(sw, done) if {"parquet", "mat"} & set(formats) else (None, None)
    parquet = parquet_bytes(columns, rows) if "parquet" in formats else None
    mat = tables.mat_bytes({"results": tables.results_struct(columns, rows)}) if "mat" in formats else None
    names = ["results.csv", "sweep.json", *figures] + (["results.parquet"] if parquet is not None else []) + (
        ["results.mat"] if mat is not None else [])
    extend_marker(out, names)
    if table is not None and table.complete():  # always: --resume and the report read it
        table.commit()
    else:  # a case widened the table after the rows above it were written (or none was streamed)
        write_csv(out / "results.csv", sw, done)
    if parquet is not None:
        write_atomic(out / "results.parquet", parquet)
    if mat is not None:
        write_atomic(out / "results.mat", mat)
    drawn = _draw_figures(figures, sw, metrics, rep, out)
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
            f"(95 % CI {b['ci95_wilson'][0]:.3f}-{b['ci95_wilson'][1]:.3f}){captured}; results in {path_text(out)}",
            file=sys.stderr,
        )
    if not_ok:
        bad = ", ".join(f"{n} {st}" for st, n in sorted(counts.items()) if st != "ok")
        print(f"warning: {not_ok} of {len(sw.cases)} cases are not ok: {bad} (their status in results.csv)",
              file=sys.stderr)
    return max((STATUS_EXIT.get(st, EXIT_INTERNAL) for st in counts), default=EXIT_OK)


def _draw_figures(figures: dict, sw, metrics, rep, out: Path) -> list[str]:
    """Draw ``figures`` (``{name: draw}``) into ``out``; returns the names drawn, in order.

    Each figure is drawn to a temporary name of the output rule and renamed
    when complete.  Where ``os.fork`` exists, every figure but the last is
    drawn by a forked child of this process (matplotlib is already loaded)
    while this process draws the last, so the figures of a Monte Carlo
    take the time of one on a machine with the cores for it; the files are
    the same.  A figure that fails is a ``warning:`` line (a figure never
    costs the results); a write that fails (``OSError``) is raised, as for
    any other file.  On an interruption the children are stopped and their
    files removed.
    """
    items = list(figures.items())
    forked = items[:-1] if hasattr(os, "fork") and len(items) > 1 else []
    outcome: dict[str, tuple] = {}  # name -> (tmp, None | ("error", text) | ("oserror", errno, text))
    children = {}
    try:
        for name, draw in forked:
            tmp = temp_name(out / name)
            r, w = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: draw, say how it went on the pipe, and leave without any of the parent's cleanup
                code = 0
                try:
                    os.close(r)
                    try:
                        draw(sw, metrics, rep, tmp)
                        msg = {}
                    except OSError as exc:
                        msg = {"oserror": [exc.errno, exc.strerror or str(exc), str(exc)]}
                    except BaseException as exc:  # noqa: BLE001 - reported by the parent
                        msg = {"error": f"{type(exc).__name__}: {exc}"}
                    os.write(w, json.dumps(msg).encode()[:60000])
                except BaseException:  # noqa: BLE001 - nothing may run past this point in the child
                    code = 1
                finally:
                    os._exit(code)
            os.close(w)
            children[pid] = (name, tmp, r)
        for name, draw in items[len(forked):]:
            tmp = temp_name(out / name)
            try:
                draw(sw, metrics, rep, tmp)
                outcome[name] = (tmp, None)
            except Exception as exc:  # noqa: BLE001 - a figure never costs the results
                if isinstance(exc, OSError):
                    tmp.unlink(missing_ok=True)
                    raise
                outcome[name] = (tmp, ("error", f"{type(exc).__name__}: {exc}"))
            except BaseException:  # interrupted while drawing
                tmp.unlink(missing_ok=True)
                raise
        while children:
            pid = next(iter(children))
            name, tmp, r = children[pid]
            with os.fdopen(r, "rb") as f:
                text = f.read()
            _, status = os.waitpid(pid, 0)
            del children[pid]
            try:
                msg = json.loads(text) if text else {"error": "the drawing process ended without a word"}
            except ValueError:
                msg = {"error": "the drawing process gave an unreadable report"}
            if os.waitstatus_to_exitcode(status) != 0 and not msg:
                msg = {"error": f"the drawing process exited with {os.waitstatus_to_exitcode(status)}"}
            if "oserror" in msg:
                tmp.unlink(missing_ok=True)
                errno, strerror, _ = msg["oserror"]
                raise OSError(errno, strerror)
            outcome[name] = (tmp, ("error", msg["error"]) if "error" in msg else None)
    except BaseException:
        for tmp, _ in outcome.values():  # drawn but not yet renamed
            tmp.unlink(missing_ok=True)
        raise
    finally:
        for pid, (_name, tmp, r) in children.items():  # interrupted: stop the children still drawing
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except OSError:
                pass
            try:
                os.close(r)
            except OSError:
                pass
            tmp.unlink(missing_ok=True)
    drawn = []
    for name, _ in items:
        tmp, err = outcome[name]
        if err is not None:
            print(_one_line(f"warning: figure {name} not drawn: {err[1]}"), file=sys.stderr)
            tmp.unlink(missing_ok=True)
            continue
        os.replace(tmp, out / name)
        drawn.append(name)
    return drawn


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
    from ..study.run import provenance

    resolved = Path(out) / "sweep.resolved.toml"
    if not resolved.is_file():
        raise ConfigError(f"{out}: not a sweep output directory (it has no sweep.resolved.toml)")
    if config_out.exists() or config_out.is_symlink():
        raise OutputError(f"--config: {config_out} exists; spacerobot never overwrites a file, name a new one")
    sw = load_sweep(resolved)
    found = [sc for sc in sw.cases if sc.id == case]
    if not found:
        ids = [sc.id for sc in sw.cases]
        raise ConfigError(f"--case: {out} has no case {show(case)}{_suggest(case, ids)} (the ids are the "
                          "case_id column of results.csv)")
    prov = provenance(resolved, hashlib.sha256(resolved.read_bytes()).hexdigest())
    prov.update(sweep_dir=str(out), case_id=case)
    one = found[0].case  # with its time series and figures on, whatever the sweep's base said (the numbers are the same)
    one = replace(one, output=replace(one.output, timeseries=True, figures=True))
    text = _resolved.dump_resolved(RunConfig(source=str(resolved), cases=(one,)), prov)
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
    """Escape newlines and control characters so an error is one line (a file name's byte that is not UTF-8 as
    ``\\xNN``, as :func:`~spacerobot._validate.one_line` writes it)."""
    def esc(c):
        return f"\\x{ord(c) - 0xdc00:02x}" if "\udc80" <= c <= "\udcff" else repr(c)[1:-1]

    return "".join(c if c.isprintable() else esc(c) for c in text)


def main(argv: list[str] | None = None, prog: str = "python -m spacerobot.sweep") -> int:
    """CLI entry point; returns the exit status (see module docstring)."""
    parser = CLIParser(
        prog=prog,
        description="Run a grid sweep and/or Monte Carlo study of a spacerobot case (keys: docs/sweep.md).",
        epilog="DIR follows the rule of python -m spacerobot.run, over its whole tree: a new directory, an empty one "
        "or a previous spacerobot output (replaced); anything else, or a DIR another run is using, is refused. "
        "Finished chunks are kept on interruption. Exit status (the largest over the cases): 0 all ok, 2 bad input, "
        "3 some cases diverged, 4 some captures missed their tolerances (missed), 5 some case left a joint limit "
        "(limit), 6 some user controller failed (controller_error), 130/143 interrupted, 1 internal error.",
    )
    parser.add_argument("sweep", type=Path, nargs="?", help="sweep TOML file (with --case: the sweep's output DIR)")
    parser.add_argument("--example", metavar="NAME", default=None,
                        help="run the shipped sweep example NAME instead of a SWEEP file (see --list-examples)")
    parser.add_argument("--list-examples", action="store_true", help="list the shipped examples and exit")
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
    if args.list_examples:
        from ..study.examples import listing

        print(listing())
        return EXIT_OK
    if (args.sweep is None) == (args.example is None):
        parser.error("give a SWEEP file or --example NAME" if args.sweep is None else
                     "give a SWEEP file or --example NAME, not both")
    if args.example is not None:
        from ..study.examples import example

        try:
            args.sweep = example(args.example, kind="sweep").path
        except ConfigError as exc:
            print(_one_line(f"error: {exc}"), file=sys.stderr)
            return EXIT_USAGE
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
        where = (f"{kept[0]} of {kept[1]} cases are in {path_text(out)}; --resume continues" if kept
                 else "nothing written")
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
