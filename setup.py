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


def libmvec_probe(args: list[str]) -> bool | None:
    """Whether glibc's vector math library (libmvec) links with compile flags ``args``; None: not tried.

    Compiles and links a three-line program calling ``_ZGVdN4v_exp`` with ``-lmvec``, with the compiler the
    extensions are built with.  Not tried for a build without AVX2 or with ``SPACEROBOT_NO_LIBMVEC=1``
    (the engine's scalar-libm lane loops, spacerobot/sim/vmath.h, which the tests also build so).
    """
    if os.environ.get("SPACEROBOT_NO_LIBMVEC", "") not in ("", "0") or "-mavx2" not in args:
        return None
    import tempfile

    from setuptools._distutils.ccompiler import new_compiler
    from setuptools._distutils.sysconfig import customize_compiler

    cc = new_compiler()
    customize_compiler(cc)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text("#include <immintrin.h>\n__m256d _ZGVdN4v_exp(__m256d);\n"
                       "int main(void) { double o[4]; _mm256_storeu_pd(o, _ZGVdN4v_exp(_mm256_set1_pd(1.0)));"
                       " return o[0] > 2.0 ? 0 : 1; }\n")
        try:
            objs = cc.compile([str(src)], output_dir=tmp, extra_postargs=args)
            cc.link_executable(objs, str(Path(tmp) / "probe"), libraries=["mvec", "m"])
        except Exception:  # no libmvec (or no compiler for it): the scalar lane loops
            return False
    return True


COMPILE_ARGS = ["-O3", "-fno-math-errno", "-ffp-contract=off", *vector_args()]
LIBMVEC = libmvec_probe(COMPILE_ARGS)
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
        depends=["spacerobot/sim/engine.h", "spacerobot/sim/engine_chain.h", "spacerobot/sim/vmath.h",
                 *sorted(str(p) for p in Path("generated").glob("*.h"))],
        include_dirs=["generated", "spacerobot/sim"],
        # vmath.h's primitives; the probe's answer for _engine.LIBMVEC_PROBE
        define_macros=[("SR_LIBMVEC", "1" if LIBMVEC else "0"), ("SR_LIBMVEC_TRIED", "0" if LIBMVEC is None else "1")],
        extra_compile_args=COMPILE_ARGS,
        libraries=["mvec", "m"] if LIBMVEC else ["m"],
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
