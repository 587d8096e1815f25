"""``python -m spacerobot.run CONFIG [--out DIR] [--quiet]``: the main job.

Runs every case of CONFIG and writes into DIR (default ``results/<config
stem>``): ``summary.json``, ``timeseries_<case>.csv``, the figures and
``config.resolved.toml``.  Output is assembled in a temporary directory beside
DIR and renamed into place at the end, so DIR is never left half written.

Exit status: 0 all cases ok; 2 bad input (config, file, output directory);
3 a case diverged (its results are still written, ``status = "diverged"``);
1 an unexpected internal error.  Errors are one line on stderr.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_DIVERGED = 0, 1, 2, 3


class OutputError(Exception):
    """The output directory cannot be prepared or written."""


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def provenance(config_path: Path, config_sha256: str | None) -> dict:
    """Package version, git commit (if known), kernel hashes and the config's hash."""
    from . import __version__, _kernels

    return {
        "spacerobot_version": __version__,
        "git_commit": _git_commit(),
        "kernels_sha256": _kernels.KERNELS_SHA256,
        "derive_inputs_sha256": _kernels.INPUTS_SHA256,
        "config_file": str(config_path),
        "config_sha256": config_sha256,
    }


def _prepare_output(out: Path) -> Path:
    """Create a temporary sibling of ``out`` to assemble results in."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"output path {out} exists and is not a directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"cannot write output directory {out}: {exc.strerror or exc}") from None


def _commit_output(tmp: Path, out: Path) -> None:
    """Atomically replace ``out`` by ``tmp`` (old contents removed only after the swap)."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.rename(out, old / out.name)
    os.rename(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _write_json(path: Path, data) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")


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
    """
    from . import config as cfgmod
    from . import plots
    from .experiment import TIMESERIES_COLUMNS, run_case, timeseries_table

    cfg = cfgmod.load(config_path)
    prov = provenance(config_path, cfg.sha256)
    tmp = _prepare_output(out)
    status = EXIT_OK
    try:
        summary = {"provenance": prov, "cases": {}}
        for case in cfg.cases:
            update, close = _progress_bar(case.sim.n_steps, case.name, quiet)
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    run = run_case(case, progress=update)
            finally:
                close()
            for w in caught:
                print(f"warning: case {case.name}: {w.message}", file=sys.stderr)
            summary["cases"][case.name] = run.summary
            if case.output.timeseries:
                np.savetxt(
                    tmp / f"timeseries_{case.name}.csv",
                    timeseries_table(run.result),
                    delimiter=",",
                    header=",".join(TIMESERIES_COLUMNS),
                    comments="",
                    fmt="%.17g",
                )
            if case.output.figures:
                plots.case_figures(run.robot, run.result, case.name, tmp)
            if run.result.status != "ok":
                status = EXIT_DIVERGED
                print(
                    f"error: case {case.name} diverged at t = {run.result.diverged_at:.4g} s: "
                    f"{json.dumps({k: v for k, v in run.result.diverged_values.items() if k != 'state'})}",
                    file=sys.stderr,
                )
            elif not quiet:
                s = run.summary
                print(
                    f"{case.name}: ok, {s['steps']} steps in {s['sim_wall_s']:.2f} s; max |e| after 20 s = "
                    f"{np.array(s['max_abs_joint_error_after_20s'] or [np.nan]).max():.3g} rad; "
                    f"base attitude dev = {s['base_attitude_max_deviation']:.3g} rad",
                    file=sys.stderr,
                )
        _write_json(tmp / "summary.json", summary)
        (tmp / "config.resolved.toml").write_text(cfgmod.dump_resolved(cfg, prov))
        _commit_output(tmp, out)
    except OSError as exc:
        raise OutputError(f"cannot write output directory {out}: {exc.strerror or exc}") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    if not quiet:
        print(f"results written to {out}", file=sys.stderr)
    return status


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status (see module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m spacerobot.run", description="Run the cases of a spacerobot TOML config."
    )
    parser.add_argument("config", type=Path, help="TOML config (see docs/config.md)")
    parser.add_argument("--out", type=Path, default=None, help="output directory (default results/<config stem>)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary lines")
    args = parser.parse_args(argv)
    out = args.out if args.out is not None else Path("results") / args.config.stem
    try:
        from .config import ConfigError

        return execute(args.config, out, args.quiet)
    except (ConfigError, OutputError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("error: interrupted; nothing written", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI never shows a traceback
        print(f"error: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
