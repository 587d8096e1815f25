"""Extension build only; all metadata lives in pyproject.toml."""
import os
import platform
from pathlib import Path

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup


def _cpu_flags() -> set[str]:
    """The flags of the build machine's CPU (Linux /proc/cpuinfo; empty elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            return next((set(ln.split(":", 1)[1].split()) for ln in f if ln.startswith("flags")), set())
    except OSError:
        return set()


def vector_args() -> list[str]:
    """AVX2 code for an x86-64 build machine that runs it: ``["-mavx2", "-mno-fma"]``, else ``[]``.

    The same IEEE operations in VEX three-operand and vector form (fewer
    register copies and spills: 9,408 -> 8,058 instructions per step of the
    paper case's closed loop), so the results are the SSE2 build's bit for
    bit.  ``-mno-fma`` is part of that: with FMA available GCC 12's SLP
    vectorizer fuses the complex-multiply pattern of the RK4 stages' cos/sin
    rotation into ``vfmaddsub`` even under ``-ffp-contract=off``, which
    changes results at rounding level.  The package is built in place on the
    machine that runs it; ``SPACEROBOT_PORTABLE=1`` builds the SSE2 baseline
    for a machine without AVX2.
    """
    if os.environ.get("SPACEROBOT_PORTABLE", "") not in ("", "0"):
        return []
    if platform.machine().lower() not in ("x86_64", "amd64") or not {"avx", "avx2"} <= _cpu_flags():
        return []
    return ["-mavx2", "-mno-fma"]


COMPILE_ARGS = ["-O3", "-fno-math-errno", "-ffp-contract=off", *vector_args()]
# One kernel set per chain size (sr<n>_kernels.c) and the table sr_kernel_set(n) over them.
KERNEL_SOURCES = sorted(str(p) for p in Path("generated").glob("sr[0-9]*_kernels.c")) + ["generated/sr_kernel_table.c"]

# The spatial sets (beyond.md §B6): ss<n>_kernels.c and the table ss_kernel_set(n).
SPATIAL_SOURCES = sorted(str(p) for p in Path("generated").glob("ss[0-9]*_kernels.c")) + ["generated/ss_kernel_table.c"]

extensions = [
    Extension(
        "spacerobot.model._kernels",
        sources=["generated/_kernels.pyx", *KERNEL_SOURCES],
        include_dirs=["generated", numpy.get_include()],
        define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
        extra_compile_args=COMPILE_ARGS,
    ),
    Extension(
        "spacerobot.model._spatial_kernels",
        sources=["generated/_spatial_kernels.pyx", *SPATIAL_SOURCES],
        include_dirs=["generated", numpy.get_include()],
        define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
        extra_compile_args=COMPILE_ARGS,
    ),
    Extension(
        "spacerobot.sim._engine",
        # the spatial kernels are not compiled again here: the engine calls spacerobot.model._spatial_kernels'
        # own through its table (a capsule, handed over when _engine is imported)
        sources=["spacerobot/sim/_engine.pyx", "spacerobot/sim/engine.c", *KERNEL_SOURCES],
        # header-only edits (engine_chain.h holds the loop) must rebuild the extension
        depends=["spacerobot/sim/engine.h", "spacerobot/sim/engine_chain.h",
                 *sorted(str(p) for p in Path("generated").glob("*.h"))],
        include_dirs=["generated", "spacerobot/sim"],
        extra_compile_args=COMPILE_ARGS,
        libraries=["m"],
    ),
    Extension(  # the summary's reductions over a run's records (spacerobot/study/metrics.py)
        "spacerobot.study._summary",
        sources=["spacerobot/study/_summary.pyx"],
        extra_compile_args=[*COMPILE_ARGS, "-ffp-contract=off"],  # NumPy's roundings, no fused multiply-add
    ),
]

setup(
    ext_modules=cythonize(
        extensions,
        include_path=["generated"],
        build_dir="build/cython",
        compiler_directives={"language_level": "3"},
    )
)
