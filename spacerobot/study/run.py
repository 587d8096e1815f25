"""``spacerobot run CONFIG [--out DIR] [--quiet]`` (or ``python -m spacerobot.run``): the main job.

``--example NAME`` runs a shipped example in place of CONFIG, ``--list-examples``
lists them and ``--copy-example NAME DIR`` copies one, with the files it reads,
into DIR to start from (:mod:`spacerobot.study.examples`).

Runs every case of CONFIG and writes into DIR (default ``results/<config
stem>``): ``summary.json``, ``timeseries_<case>.csv`` (and/or ``.parquet``,
``timeseries.mat``: ``[output] formats``), the figures,
``config.resolved.toml`` and the marker ``.spacerobot-output``.

Output rule (:mod:`spacerobot.study.output`), checked before anything is simulated:
a new DIR is created; a DIR that a previous run wrote (it holds the marker and
only the files the marker lists) is replaced; any other DIR -- one holding
other files, the config's own folder or a parent of it, ``.``, ``~``, ``/`` --
is refused and left untouched.  Results are assembled in a temporary sibling
``.<DIR>.spacerobot-partial-*`` and renamed into place, so DIR is never left
half written.

While it runs, DIR is locked (:class:`~spacerobot.study.output.OutputLock`): a
second run or sweep into the same DIR is refused naming this one's pid.

Exit status: 0 all cases ok; 2 bad input (config, file, output directory, a
plan that leaves the joint limits, a DIR in use: one line ``error: ...``,
nothing written); 3 a case diverged (its results are still written, ``status
= "diverged"``); 4 a capture missed its tolerances (``[target]
position_tolerance`` / ``speed_tolerance``; results written, ``status =
"missed"``); 5 a joint left its angle or rate limits (``status = "limit"``,
results written up to that sample); 6 a user controller failed (it raised,
called ``sys.exit``, or returned something other than ``(u, z_next)``;
results up to that step are written, ``status = "controller_error"``, one
line naming the class, method and time); the largest of these over the cases;
130 / 143 interrupted by SIGINT / SIGTERM (nothing written); 1 an unexpected
internal error.  Errors are one line on stderr, never a traceback.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import warnings
from pathlib import Path


from .._validate import CLIParser, Interrupt, one_line, path_text
from .output import OutputDir, OutputError, OutputLock, check_output_dir

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_DIVERGED, EXIT_MISSED = 0, 1, 2, 3, 4
EXIT_LIMIT, EXIT_CONTROLLER_ERROR = 5, 6
EXIT_SIGINT, EXIT_SIGTERM = 130, 143
STATUS_EXIT = {"ok": EXIT_OK, "diverged": EXIT_DIVERGED, "missed": EXIT_MISSED, "limit": EXIT_LIMIT,
               "controller_error": EXIT_CONTROLLER_ERROR}
"""Exit status of each case status (run and sweep); a job exits with the largest of its cases'."""


class Interrupted(Interrupt):
    """SIGINT or SIGTERM arrived; ``code`` is the exit status (130 or 143)."""

    def __init__(self, code: int, written: Path | None = None):
        super().__init__(code)
        self.code = code
        self.written = written


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def provenance(config_path: Path, config_sha256: str | None, inputs=()) -> dict:
    """Package version, engine build kind, git commit (if known), kernel hashes, the config's hash and those of the
    files it read.

    Parameters
    ----------
    config_path : Path
    config_sha256 : str or None
    inputs : sequence of Path
        Files the config read (``robot.urdf``); listed with their SHA-256
        as ``input_files`` / ``input_sha256`` when there are any.
    """
    import hashlib

    from .. import __version__
    from ..model import _kernels
    from ..sim import _engine

    prov = {
        "spacerobot_version": __version__,
        "engine_build": _engine.BUILD,  # results are bit for bit per build and CPU (docs/install.md)
        "git_commit": _git_commit(),
        "kernels_sha256": _kernels.KERNELS_SHA256,
        "derive_inputs_sha256": _kernels.INPUTS_SHA256,
        "config_file": path_text(config_path),  # a name that is not UTF-8 as \xNN, so every output can hold it
        "config_sha256": config_sha256,
    }
    if inputs:
        prov["input_files"] = [path_text(p) for p in inputs]
        prov["input_sha256"] = [hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in inputs]
    return prov


def _write_json(path: Path, data) -> None:
    """Strict JSON: a NaN or Inf left in ``data`` is a bug, and raises ``ValueError``."""
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")


def _fmt_max(values) -> str:
    vals = [v for v in (values or []) if v is not None]
    return f"{max(vals):.3g}" if vals else "n/a"


def _progress_bar(total: int, desc: str, quiet: bool):
    """A tqdm bar on a TTY stderr (not with --quiet); returns (callback, close)."""
    if quiet or not sys.stderr.isatty() or total < 500:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", file=sys.stderr, leave=False)
    state = {"done": 0}

    def update(done: int):
        bar.update(done - state["done"])
        state["done"] = done

    return update, bar.close


def execute(config_path: Path, out: Path, quiet: bool = False) -> int:
    """Run every case of ``config_path`` and write results into ``out``.

    Returns
    -------
    int
        Exit status (see module docstring).

    Raises
    ------
    ConfigError, OutputError
        Bad input; nothing has been written.
    Interrupted
        From a KeyboardInterrupt; the temporary directory has been removed.
    """
    from . import config as cfgmod
    from . import schema as _schema
    from .case import build, check_plan_limits

    cfg = cfgmod.load(config_path)
    try:
        controllers = [build(case)[3] for case in cfg.cases]  # every case constructible before any runs
        for case in cfg.cases:  # and its plan inside the joint limits
            try:
                check_plan_limits(case)
            except _schema.ConfigError as exc:
                raise _schema.ConfigError(f"{'cases.' + case.name + '.' if len(cfg.cases) > 1 else ''}{exc}") from None
    except _schema.ConfigError as exc:
        raise _schema.ConfigError(f"{config_path}: {exc}") from None
    user_files = tuple(c.controller.file for c in cfg.cases if c.controller_type == "python" and c.controller.file)
    protect = (config_path, *cfg.inputs, *user_files)
    check_output_dir(out, protect=protect)
    lock = OutputLock(out)
    try:
        check_output_dir(out, protect=protect)  # again, now that no other run can change it
        return _execute(cfg, config_path, out, quiet, controllers)
    finally:
        lock.release()


def _execute(cfg, config_path: Path, out: Path, quiet: bool, controllers) -> int:
    from . import compare, plots, tables
    from .resolved import dump_resolved
    from .case import describe, result_columns, run_case, timeseries_table

    prov = provenance(config_path, cfg.sha256, cfg.inputs)
    prov["sensor_seeds"] = {case.name: case.sensor.seed for case in cfg.cases if case.sensor.active}
    od = OutputDir(out)
    status = EXIT_OK
    try:
        tmp = od.tmp
        summary = {"provenance": prov, "cases": {}}
        traces, mat = [], {}
        for case, controller in zip(cfg.cases, controllers):
            update, close = _progress_bar(case.sim.n_steps, case.name, quiet)
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    run = run_case(case, progress=update, controller=controller)
            finally:
                close()
            for w in caught:
                print(one_line(f"warning: case {case.name}: {w.message}"), file=sys.stderr)
            summary["cases"][case.name] = run.summary
            what, figs = describe(case, run.summary), plots.Figures(case.output.format, case.output.dpi)
            if case.output.timeseries:
                columns = result_columns(run.result, run.planner)
                table = timeseries_table(run.result, run.robot, run.planner)
                tables.write_timeseries(tmp, f"timeseries_{case.name}", columns, table, case.output.formats)
                if "mat" in case.output.formats:
                    mat[case.name] = tables.struct_of(columns, table)
                del table
            if case.output.figures and run.result.t.size > 1:
                plots.case_figures(run.robot, run.result, case.name, tmp, what, figs)
                if case.planner.mode == "capture":
                    plots.capture_figures(run.robot, run.result, run.planner, case.name, tmp, what, figs)
            if case.output.animation and case.planner.mode == "capture" and run.result.t.size > 1:
                plots.capture_animation(run.robot, run.result, run.planner, tmp / f"capture_{case.name}.gif")
            case_status = run.summary["status"]
            status = max(status, STATUS_EXIT.get(case_status, EXIT_INTERNAL))
            if case_status == "diverged":
                print(
                    f"error: case {case.name} diverged at t = {run.result.diverged_at:.4g} s: "
                    f"{json.dumps(run.result.diverged_values)}",
                    file=sys.stderr,
                )
            elif case_status != "ok":
                print(one_line(f"error: case {case.name} {run.summary.get('status_message', case_status)}"),
                      file=sys.stderr)
            elif not quiet:
                s = run.summary
                extra = ""
                if "capture_position_error_m" in s:
                    extra = (f"; capture error = {_fmt_max([s['capture_position_error_m']])} m, relative speed = "
                             f"{_fmt_max([s['capture_relative_speed_m_s']])} m/s, sigma_min = "
                             f"{_fmt_max([s['plan_sigma_min']])}")
                print(
                    f"{case.name}: ok, {s['steps']} steps in {s['sim_wall_s']:.2f} s; max |e| after "
                    f"{s['settle_after_s']:g} s = {_fmt_max(s['max_abs_joint_error_after_settle'])} rad; "
                    f"base attitude dev = {s['base_attitude_max_deviation']:.3g} rad{extra}",
                    file=sys.stderr,
                )
            traces.append(compare.Trace.of(run, what))  # what the comparison keeps of a case
            del run
        if len(traces) > 1:
            first = cfg.cases[0].output
            compare.write(traces, tmp, plots.Figures(first.format, first.dpi),
                          figures=any(c.output.figures for c in cfg.cases))
        if mat:  # one struct per case, fields named as the CSV's columns
            (tmp / "timeseries.mat").write_bytes(tables.mat_bytes(mat))
        _write_json(tmp / "summary.json", summary)
        (tmp / "config.resolved.toml").write_text(dump_resolved(cfg, prov))
        od.commit(prov)
    except OSError as exc:
        raise OutputError(f"cannot write output directory {out}: {exc.strerror or exc}") from None
    except KeyboardInterrupt:
        raise Interrupted(EXIT_SIGINT, out if od.committed else None) from None
    except Interrupted as exc:
        raise Interrupted(exc.code, out if od.committed else None) from None
    finally:
        od.discard()
    if not quiet:
        print(one_line(f"results written to {out}"), file=sys.stderr)
    return status


def _raise_sigterm(signum, frame):
    raise Interrupted(EXIT_SIGTERM)


def main(argv: list[str] | None = None, prog: str = "python -m spacerobot.run") -> int:
    """CLI entry point; returns the exit status (see module docstring)."""
    parser = CLIParser(
        prog=prog,
        description="Run the cases of a spacerobot TOML config.",
        epilog=(
            "Output rule: DIR must be new, empty, or a previous spacerobot output (it holds the "
            ".spacerobot-output marker and nothing else); anything else -- a folder with other files, "
            "the config's own folder or a parent, '.', '~', '/' -- is refused with exit 2 and left "
            "untouched; a DIR another run is using is refused naming its pid. Exit status: 0 ok, 2 bad input "
            "(also a plan that leaves the joint limits), 3 a case diverged, 4 a capture missed its tolerances "
            "(status missed), 5 a joint left its limits (status limit), 6 a user controller failed (status "
            "controller_error), the largest over the cases; 130/143 interrupted, 1 internal error."
        ),
    )
    parser.add_argument("config", type=Path, nargs="?", help="TOML config (see docs/config.md)")
    parser.add_argument("--example", metavar="NAME", default=None,
                        help="run the shipped example NAME instead of a CONFIG (see --list-examples)")
    parser.add_argument("--list-examples", action="store_true", help="list the shipped examples and exit")
    parser.add_argument("--copy-example", nargs=2, metavar=("NAME", "DIR"), default=None,
                        help="copy example NAME and the files it reads into DIR (never overwriting) and exit")
    parser.add_argument("--out", type=Path, default=None, help="output directory (default results/<config stem>)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary lines")
    args = parser.parse_args(argv)
    from . import examples
    from .schema import ConfigError

    chosen = [flag for flag, value in (("CONFIG", args.config), ("--example", args.example),
                                       ("--list-examples", args.list_examples),
                                       ("--copy-example", args.copy_example)) if value]
    if len(chosen) != 1:
        parser.error(f"give one of CONFIG, --example, --list-examples or --copy-example, not {' and '.join(chosen)}"
                     if chosen else "a CONFIG file (or --example NAME) is required")
    try:
        if args.list_examples:
            print(examples.listing())
            return EXIT_OK
        if args.copy_example:
            written = examples.copy_example(*args.copy_example)
            if not args.quiet:
                print(f"copied {', '.join(p.name for p in written)} into {args.copy_example[1]}", file=sys.stderr)
            return EXIT_OK
        if args.example:
            args.config = examples.example(args.example, kind="run").path
    except (ConfigError, OutputError) as exc:
        print(one_line(f"error: {exc}"), file=sys.stderr)
        return EXIT_USAGE
    out = args.out if args.out is not None else Path("results") / args.config.stem
    previous = signal.signal(signal.SIGTERM, _raise_sigterm)
    try:
        return execute(args.config, out, args.quiet)
    except (ConfigError, OutputError) as exc:
        print(one_line(f"error: {exc}"), file=sys.stderr)
        return EXIT_USAGE
    except (KeyboardInterrupt, Interrupted) as exc:
        code = exc.code if isinstance(exc, Interrupted) else EXIT_SIGINT
        written = exc.written if isinstance(exc, Interrupted) else None
        tail = f"results were already written to {written}" if written else "nothing written"
        print(f"error: interrupted; {tail}", file=sys.stderr)
        return code
    except Exception as exc:  # noqa: BLE001 - the CLI never shows a traceback
        print(one_line(f"error: internal error: {type(exc).__name__}: {exc}"), file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
