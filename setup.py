"""Extension build only; all metadata lives in pyproject.toml.

The default build is portable: the compiler's baseline for the target
architecture (SSE2 on x86-64, the base instruction set on aarch64), so a wheel
runs on every CPU its platform tag admits.  Build switches, read from the
environment at build time (docs/install.md):

``SPACEROBOT_AVX2=1``
    x86-64 only: compile with ``-mavx2 -mno-fma`` and link glibc's vector math
    library (libmvec) when it links.  For a local build on the machine that
    runs it; the extensions then stop with SIGILL on a CPU without AVX2.
``SPACEROBOT_NO_LIBMVEC=1``
    With ``SPACEROBOT_AVX2=1``: keep the AVX2 code but the scalar libm lane
    loops (``spacerobot/sim/vmath.h``) instead of libmvec.
"""
from __future__ import annotations

import os
import platform
from pathlib import Path

BASELINE_ARGS = ["-O3", "-fno-math-errno", "-ffp-contract=off", "-Wno-psabi"]
"""Every build: no errno from libm, and no fused multiply-add contraction (a fused ``a * b + c`` rounds once,
so contraction would move results at rounding level from one compiler or target to the next).  ``-Wno-psabi``:
the engine's four-lane helpers pass a 32-byte vector by value, which the compiler notes changes the ABI
without AVX; they are all static inline (``spacerobot/sim/vmath.h``, ``engine.c``), so no such call crosses
an ABI boundary."""

AVX2_ARGS = ["-mavx2", "-mno-fma"]
"""The opt-in x86-64 AVX2 code.  ``-mno-fma``: with FMA enabled GCC's SLP vectorizer fuses the RK4 stages'
cos/sin rotation into ``vfmaddsub`` even under ``-ffp-contract=off``."""


def _enabled(env, name: str) -> bool:
    return env.get(name, "") not in ("", "0")


def is_x86_64(machine: str) -> bool:
    """Whether ``machine`` (``platform.machine()``) names x86-64."""
    return machine.lower() in ("x86_64", "amd64")


def cpu_flags() -> set[str]:
    """The flags of the build machine's CPU (Linux ``/proc/cpuinfo``; empty elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            return next((set(ln.split(":", 1)[1].split()) for ln in f if ln.startswith("flags")), set())
    except OSError:
        return set()


def compile_args(machine: str, flags: set[str], env) -> list[str]:
    """The C compile flags for a build on ``machine`` with CPU ``flags`` under environment ``env``.

    The baseline unless ``SPACEROBOT_AVX2=1``; every x86 flag sits behind the architecture test, so an
    aarch64 (or any other) build takes the portable path.  Raises ``SystemExit`` with one line when AVX2 is
    asked for where it cannot run.
    """
    if not _enabled(env, "SPACEROBOT_AVX2"):
        return list(BASELINE_ARGS)
    if not is_x86_64(machine):
        raise SystemExit(f"error: SPACEROBOT_AVX2=1 asks for x86-64 AVX2 code, but the build machine is {machine}; "
                         "unset it for the portable build")
    if not {"avx", "avx2"} <= flags:
        raise SystemExit("error: SPACEROBOT_AVX2=1, but this CPU has no AVX2, so the extensions built could not be "
                         "imported here; unset it for the portable build")
    return [*BASELINE_ARGS, *AVX2_ARGS]


def libmvec_probe(args: list[str], env) -> bool | None:
    """Whether glibc's libmvec links with compile flags ``args``; None when not tried.

    Tried only for the AVX2 build (``args`` holds ``-mavx2``) without ``SPACEROBOT_NO_LIBMVEC=1``: compiles
    and links a three-line program calling ``_ZGVdN4v_exp`` with ``-lmvec``, with the compiler the
    extensions are built with.
    """
    if _enabled(env, "SPACEROBOT_NO_LIBMVEC") or "-mavx2" not in args:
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


def extensions(args: list[str], libmvec: bool | None):
    """The four extension modules, compiled with ``args``; the engine links libmvec when ``libmvec``."""
    import numpy
    from setuptools import Extension

    generated = Path("generated")
    # one kernel set per chain size (sr<n>_kernels.c) and the table sr_kernel_set(n) over them
    planar = [*sorted(str(p) for p in generated.glob("sr[0-9]*_kernels.c")), "generated/sr_kernel_table.c"]
    # the spatial sets ss<n>_kernels.c and the table ss_kernel_set(n)
    spatial = [*sorted(str(p) for p in generated.glob("ss[0-9]*_kernels.c")), "generated/ss_kernel_table.c"]
    numpy_api = [("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")]
    return [
        Extension("spacerobot.model._kernels", sources=["generated/_kernels.pyx", *planar],
                  include_dirs=["generated", numpy.get_include()], define_macros=numpy_api, extra_compile_args=args),
        Extension("spacerobot.model._spatial_kernels", sources=["generated/_spatial_kernels.pyx", *spatial],
                  include_dirs=["generated", numpy.get_include()], define_macros=numpy_api, extra_compile_args=args),
        Extension(
            "spacerobot.sim._engine",
            # the spatial kernels are not compiled again here: the engine calls spacerobot.model._spatial_kernels'
            # own through its table (a capsule, handed over when _engine is imported)
            sources=["spacerobot/sim/_engine.pyx", "spacerobot/sim/engine.c", *planar],
            # header-only edits (engine_chain.h holds the loop) must rebuild the extension
            depends=["spacerobot/sim/engine.h", "spacerobot/sim/engine_chain.h", "spacerobot/sim/vmath.h",
                     *sorted(str(p) for p in generated.glob("*.h"))],
            include_dirs=["generated", "spacerobot/sim"],
            # vmath.h's primitives; the probe's answer for _engine.LIBMVEC_PROBE
            define_macros=[("SR_LIBMVEC", "1" if libmvec else "0"),
                           ("SR_LIBMVEC_TRIED", "0" if libmvec is None else "1")],
            extra_compile_args=args,
            libraries=["mvec", "m"] if libmvec else ["m"],
        ),
        Extension("spacerobot.study._summary",  # the summary's reductions over a run's records
                  sources=["spacerobot/study/_summary.pyx"], extra_compile_args=args),
    ]


def main() -> None:
    from Cython.Build import cythonize
    from setuptools import setup
    from setuptools.command.build_py import build_py

    class BuildPyWithExamples(build_py):
        """``build_py`` that also copies the repository's ``examples/`` into the package as
        ``spacerobot/examples/`` (an editable install finds them in the checkout instead)."""

        def run(self):
            super().run()
            if getattr(self, "editable_mode", False):
                return
            target = Path(self.build_lib) / "spacerobot" / "examples"
            self.mkpath(str(target))
            for src in sorted(Path("examples").iterdir()):
                if src.is_file():
                    self.copy_file(str(src), str(target / src.name))

    args = compile_args(platform.machine(), cpu_flags(), os.environ)
    jobs = os.cpu_count() or 1
    setup(
        ext_modules=cythonize(extensions(args, libmvec_probe(args, os.environ)), include_path=["generated"],
                              build_dir="build/cython", compiler_directives={"language_level": "3"}, nthreads=jobs,
                              quiet=True),
        cmdclass={"build_py": BuildPyWithExamples},
        options={"build_ext": {"parallel": jobs}},
    )


if __name__ == "__main__":  # setuptools runs this file as __main__; tests import it for compile_args
    main()
