"""``python -m derive [OUTDIR] [--n-max N] [--jobs J]``: regenerate the kernels.

Derives one kernel set per chain size n = 1..N (default 6), one process per
n on J cores, and writes ``sr<n>_kernels.{h,c}`` plus the shared files (C
kernel table, 3-link compatibility header, Cython ``.pxd``/``.pyx``) into
OUTDIR (default ``generated/``).  The output is deterministic: running it
twice gives byte-identical files.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .chain import PlanarChain
from .codegen import LEGACY_N_LINKS, SetMeta, render, render_shared, set_files
from .lagrange import derive

N_MAX = 6
"""Largest chain size shipped by default (``make derive N_MAX=...`` for more)."""


def derive_set(n_links: int) -> tuple[dict[str, str], SetMeta, float]:
    """Derive and render the kernel set of one chain size.

    Parameters
    ----------
    n_links : int

    Returns
    -------
    files : dict
        File name -> text of ``sr<n>_kernels.{h,c}``.
    meta : SetMeta
    seconds : float
        Wall time of this set.
    """
    t0 = time.perf_counter()
    files, meta = render(derive(PlanarChain(n_links)))
    return files, meta, time.perf_counter() - t0


def derive_sets(sizes, jobs: int = 1) -> dict[int, tuple[dict[str, str], SetMeta, float]]:
    """:func:`derive_set` for every size, on ``jobs`` processes (largest first).

    Returns
    -------
    dict
        n -> the result of :func:`derive_set`, in increasing n.
    """
    order = sorted(sizes, reverse=True)
    if jobs <= 1:
        done = dict(zip(order, map(derive_set, order)))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            done = dict(zip(order, pool.map(derive_set, order)))
    return {n: done[n] for n in sorted(done)}


def generate(outdir: Path, n_max: int = N_MAX, jobs: int = 1) -> dict[str, str]:
    """Derive every set n = 1..n_max and write all generated files into ``outdir``.

    Kernel-set files of sizes above ``n_max`` left from an earlier run are
    removed, so ``outdir`` holds exactly this output.

    Parameters
    ----------
    outdir : Path
    n_max : int
        Largest chain size, >= 3 (the compiled engine uses the 3-link set).
    jobs : int
        Worker processes.

    Returns
    -------
    dict
        File name -> text, as written.
    """
    if n_max < LEGACY_N_LINKS:
        raise ValueError(f"n_max must be >= {LEGACY_N_LINKS}, got {n_max}")
    sets = derive_sets(range(1, n_max + 1), jobs)
    files = {}
    for set_files_, _, _ in sets.values():
        files.update(set_files_)
    files.update(render_shared([meta for _, meta, _ in sets.values()]))
    outdir.mkdir(parents=True, exist_ok=True)
    for path in outdir.glob("sr*_kernels.[ch]"):
        found = re.fullmatch(r"sr(\d+)_kernels\.[ch]", path.name)
        if found and int(found.group(1)) > n_max:
            path.unlink()
    for name, text in files.items():
        (outdir / name).write_text(text)
    for n, (_, _, seconds) in sets.items():
        print(f"derive: n = {n}: {seconds:.2f} s ({', '.join(set_files(n))})", file=sys.stderr)
    return files


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m derive", description=__doc__.splitlines()[0])
    parser.add_argument("outdir", nargs="?", default="generated", type=Path)
    parser.add_argument("--n-max", type=int, default=N_MAX, help=f"derive n = 1..N_MAX (default {N_MAX})")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    files = generate(args.outdir, args.n_max, args.jobs)
    print(f"derive: wrote {len(files)} files to {args.outdir} in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
