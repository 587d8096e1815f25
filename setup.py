"""Extension build only; all metadata lives in pyproject.toml."""
import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

COMPILE_ARGS = ["-O3", "-fno-math-errno"]

extensions = [
    Extension(
        "spacerobot._kernels",
        sources=["generated/_kernels.pyx", "generated/spacerobot_kernels.c"],
        include_dirs=["generated", numpy.get_include()],
        define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
        extra_compile_args=COMPILE_ARGS,
    ),
    Extension(
        "spacerobot._engine",
        sources=["spacerobot/_engine.pyx", "spacerobot/engine.c", "generated/spacerobot_kernels.c"],
        include_dirs=["generated", "spacerobot"],
        extra_compile_args=COMPILE_ARGS,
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
