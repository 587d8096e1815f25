"""``python -m derive [OUTDIR] [--n-links N]``: regenerate the kernels.

Writes the C header/source and the Cython ``.pxd``/``.pyx`` wrappers into
OUTDIR (default ``generated/``).  The output is deterministic: running it
twice gives byte-identical files.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .chain import PlanarChain
from .codegen import render
from .lagrange import derive


def generate(outdir: Path, n_links: int = 3) -> dict[str, str]:
    """Derive the chain and write every generated file into ``outdir``.

    Returns
    -------
    dict
        File name -> text, as written.
    """
    files = render(derive(PlanarChain(n_links)))
    outdir.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (outdir / name).write_text(text)
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m derive", description=__doc__.splitlines()[0])
    parser.add_argument("outdir", nargs="?", default="generated", type=Path)
    parser.add_argument("--n-links", type=int, default=3)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    files = generate(args.outdir, args.n_links)
    print(f"derive: wrote {len(files)} files to {args.outdir} in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
