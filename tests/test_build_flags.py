"""setup.py's compile flags: the portable baseline unless AVX2 is asked for, and every x86 flag behind the
architecture test, so a wheel runs on every CPU of its platform tag and an aarch64 build takes the portable path."""
from __future__ import annotations

import importlib.util
import platform
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import spacerobot
from spacerobot.sim import _engine

ROOT = Path(__file__).resolve().parents[1]
AVX2_CPU = {"sse2", "avx", "avx2", "fma"}


@pytest.fixture(scope="module")
def setup_py():
    """setup.py as a module (its ``setup()`` call runs only as ``__main__``, as setuptools runs it)."""
    spec = importlib.util.spec_from_file_location("spacerobot_setup", ROOT / "setup.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("machine", ["x86_64", "AMD64", "aarch64", "arm64", "ppc64le"])
def test_the_default_build_is_the_baseline_on_every_architecture(setup_py, machine):
    args = setup_py.compile_args(machine, AVX2_CPU, {})
    assert args == ["-O3", "-fno-math-errno", "-ffp-contract=off", "-Wno-psabi"]
    assert not any(a.startswith("-m") for a in args)  # no target flag at all: the compiler's baseline
    assert setup_py.libmvec_probe(args, {}) is None  # and libmvec is not even tried


def test_avx2_is_an_x86_64_opt_in(setup_py):
    args = setup_py.compile_args("x86_64", AVX2_CPU, {"SPACEROBOT_AVX2": "1"})
    assert args[-2:] == ["-mavx2", "-mno-fma"] and "-ffp-contract=off" in args
    assert setup_py.compile_args("x86_64", AVX2_CPU, {"SPACEROBOT_AVX2": "0"}) == setup_py.BASELINE_ARGS
    assert setup_py.libmvec_probe(args, {"SPACEROBOT_NO_LIBMVEC": "1"}) is None


@pytest.mark.parametrize("machine", ["aarch64", "arm64"])
def test_avx2_asked_for_on_arm_is_one_clear_line(setup_py, machine):
    with pytest.raises(SystemExit, match=rf"^error: SPACEROBOT_AVX2=1 asks for x86-64 AVX2 code, but the build "
                                         rf"machine is {machine}; unset it for the portable build$"):
        setup_py.compile_args(machine, set(), {"SPACEROBOT_AVX2": "1"})


def test_avx2_asked_for_on_a_cpu_without_it_is_refused(setup_py):
    with pytest.raises(SystemExit, match=r"^error: SPACEROBOT_AVX2=1, but this CPU has no AVX2"):
        setup_py.compile_args("x86_64", {"sse2", "sse4_2"}, {"SPACEROBOT_AVX2": "1"})


def test_the_engine_reports_its_build():
    assert _engine.BUILD in ("portable", "avx2", "avx2+libmvec")
    assert _engine.BUILD.startswith("avx2") == _engine.AVX2_BUILD
    assert ("+libmvec" in _engine.BUILD) == _engine.LIBMVEC
    if not _engine.AVX2_BUILD:
        assert _engine.LIBMVEC_PROBE == "not tried"


YMM = re.compile(r"%ymm\d")
"""A 256-bit AVX register operand in objdump's AT&T syntax."""


@pytest.mark.skipif(shutil.which("objdump") is None or platform.machine().lower() not in ("x86_64", "amd64"),
                    reason="needs binutils' objdump on x86-64")
def test_a_portable_build_holds_no_avx_instruction():
    """The portable build's machine code uses no ymm register, so it runs on an x86-64 CPU without AVX."""
    if _engine.AVX2_BUILD:
        pytest.skip("this build is the SPACEROBOT_AVX2=1 opt-in")
    modules = sorted(Path(spacerobot.__file__).parent.rglob("*.so"))
    assert {m.name.split(".")[0] for m in modules} >= {"_engine", "_kernels", "_spatial_kernels", "_summary"}
    for module in modules:
        text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(module)], capture_output=True, text=True,
                              check=True).stdout
        avx = [ln.strip() for ln in text.splitlines() if YMM.search(ln)]
        assert not avx, f"{module.name}: AVX code in the portable build: {avx[:3]}"


def test_the_avx_detector_finds_avx_code(tmp_path):
    """The check above can fail: a vector add built with -mavx2 uses ymm registers."""
    if shutil.which("gcc") is None or shutil.which("objdump") is None:
        pytest.skip("needs gcc and objdump")
    if platform.machine().lower() not in ("x86_64", "amd64"):
        pytest.skip("x86-64 only")
    src = tmp_path / "v.c"
    src.write_text("void add(double *restrict a, const double *restrict b) { for (int i = 0; i < 64; ++i) "
                   "a[i] += b[i]; }\n")
    obj = tmp_path / "v.o"
    subprocess.run(["gcc", "-O3", "-mavx2", "-c", str(src), "-o", str(obj)], check=True)
    text = subprocess.run(["objdump", "-d", str(obj)], capture_output=True, text=True, check=True).stdout
    assert YMM.search(text)
