"""``python -m derive [OUTDIR] [--n-max N] [--jobs J]``: regenerate the kernels.

Derives one planar kernel set per chain size n = 1..N (default 6) and one
spatial set per joint count n = 1..S (default 7, docs/theory.md §10), one process
per set on J cores, and writes ``sr<n>_kernels.{h,c}`` and ``ss<n>_kernels.{h,c}``
plus the shared files (C kernel tables, 3-link compatibility header, Cython
``.pxd``/``.pyx``) into OUTDIR (default ``generated/``).  The output is deterministic: running it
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
from . import spatial_codegen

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


def derive_spatial_set(n: int) -> tuple[dict[str, str], "spatial_codegen.SpatialMeta", float]:
    """Derive and render the spatial kernel set of ``n`` joints (like :func:`derive_set`)."""
    t0 = time.perf_counter()
    files, meta = spatial_codegen.render(n)
    return files, meta, time.perf_counter() - t0


def _run(task):
    kind, n = task
    return derive_set(n) if kind == "planar" else derive_spatial_set(n)


def derive_all(sizes, spatial_sizes=(), jobs: int = 1) -> tuple[dict, dict]:
    """:func:`derive_set` and :func:`derive_spatial_set` for every size, on ``jobs`` processes (largest first).

    Returns
    -------
    planar, spatial : dict
        n -> the result of :func:`derive_set` / :func:`derive_spatial_set`, in increasing n.
    """
    # largest first: planar cost grows about x2 per link, spatial about x1.6 per joint
    tasks = [("planar", n) for n in sizes] + [("spatial", n) for n in spatial_sizes]
    tasks.sort(key=lambda t: -(2.0 ** t[1] if t[0] == "planar" else 1.6 ** t[1] * 4))
    if jobs <= 1:
        results = list(map(_run, tasks))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_run, tasks))
    done = dict(zip(tasks, results))
    planar = {n: done[("planar", n)] for n in sorted(sizes)}
    spatial = {n: done[("spatial", n)] for n in sorted(spatial_sizes)}
    return planar, spatial


def derive_sets(sizes, jobs: int = 1) -> dict[int, tuple[dict[str, str], SetMeta, float]]:
    """:func:`derive_set` for every size, on ``jobs`` processes (largest first).

    Returns
    -------
    dict
        n -> the result of :func:`derive_set`, in increasing n.
    """
    return derive_all(sizes, (), jobs)[0]


def derive_spatial_sets(sizes, jobs: int = 1) -> dict:
    """:func:`derive_spatial_set` for every size, on ``jobs`` processes."""
    return derive_all((), sizes, jobs)[1]


def generate(outdir: Path, n_max: int = N_MAX, jobs: int = 1, spatial_n_max: int = spatial_codegen.N_MAX) -> dict[str, str]:
    """Derive every planar set n = 1..n_max and spatial set n = 1..spatial_n_max; write all files into ``outdir``.

    Kernel-set files of sizes above ``n_max`` left from an earlier run are
    removed, so ``outdir`` holds exactly this output.

    Parameters
    ----------
    outdir : Path
    n_max : int
        Largest chain size, >= 3 (the compiled engine uses the 3-link set).
    jobs : int
        Worker processes.
    spatial_n_max : int
        Largest spatial joint count, >= 1.

    Returns
    -------
    dict
        File name -> text, as written.
    """
    if n_max < LEGACY_N_LINKS:
        raise ValueError(f"n_max must be >= {LEGACY_N_LINKS}, got {n_max}")
    if spatial_n_max < 1:
        raise ValueError(f"spatial_n_max must be >= 1, got {spatial_n_max}")
    sets, spatial_sets = derive_all(range(1, n_max + 1), range(1, spatial_n_max + 1), jobs)
    files = {}
    for set_files_, _, _ in list(sets.values()) + list(spatial_sets.values()):
        files.update(set_files_)
    files.update(render_shared([meta for _, meta, _ in sets.values()]))
    files.update(spatial_codegen.render_shared([meta for _, meta, _ in spatial_sets.values()]))
    outdir.mkdir(parents=True, exist_ok=True)
    for path in outdir.glob("s[rs]*_kernels.[ch]"):
        found = re.fullmatch(r"s([rs])(\d+)_kernels\.[ch]", path.name)
        if found and int(found.group(2)) > (n_max if found.group(1) == "r" else spatial_n_max):
            path.unlink()
    for name, text in files.items():
        (outdir / name).write_text(text)
    for n, (_, _, seconds) in sets.items():
        print(f"derive: n = {n}: {seconds:.2f} s ({', '.join(set_files(n))})", file=sys.stderr)
    for n, (_, meta, seconds) in spatial_sets.items():
        ops = meta.ops
        print(
            f"derive: spatial n = {n}: {seconds:.2f} s, D {ops['mass_matrix']} + h {ops['bias']} ops "
            f"(D+h kernel {ops['mass_bias']}) ({', '.join(spatial_codegen.set_files(n))})",
            file=sys.stderr,
        )
    return files


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m derive", description=__doc__.splitlines()[0])
    parser.add_argument("outdir", nargs="?", default="generated", type=Path)
    parser.add_argument("--n-max", type=int, default=N_MAX, help=f"derive n = 1..N_MAX (default {N_MAX})")
    parser.add_argument(
        "--spatial-n-max", type=int, default=spatial_codegen.N_MAX,
        help=f"derive spatial n = 1..SPATIAL_N_MAX joints (default {spatial_codegen.N_MAX})",
    )
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    files = generate(args.outdir, args.n_max, args.jobs, args.spatial_n_max)
    print(f"derive: wrote {len(files)} files to {args.outdir} in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
