"""The compiled extensions hold no fused multiply-add instruction (setup.py ``-ffp-contract=off``, ``-mno-fma``).

A fused ``a * b + c`` rounds once instead of twice, so a build that lets the
compiler fuse moves every result at rounding level: within the suite's 1e-12
agreement tolerances, so no physics test would notice, but the outputs would
no longer be the same bits as the reference loop's and as another build's.
setup.py's AVX2 build needs ``-mno-fma`` for that (GCC 12's SLP vectorizer
emits ``vfmaddsub`` for the RK4 stages' cos/sin rotation even under
``-ffp-contract=off``).  This reads the built modules' machine code with
``objdump`` (binutils; skipped where it is missing or the machine is not x86-64).
"""
from __future__ import annotations

import platform
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import spacerobot

FMA = re.compile(r"\bv?f(n?)m(add|sub|addsub|subadd)(132|213|231)[sp][sd]\b")
"""The x86 FMA3 mnemonics (``vfmadd231sd``, ``vfnmsub132pd``, ``vfmaddsub213pd``, ...)."""

pytestmark = pytest.mark.skipif(shutil.which("objdump") is None or platform.machine().lower() not in ("x86_64", "amd64"),
                                reason="needs binutils' objdump on x86-64")


def fused_instructions(path: Path) -> list[str]:
    """The FMA instructions in the machine code of ``path`` (``objdump -d``), one line each."""
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(path)], capture_output=True, text=True,
                          check=True).stdout
    return [line.strip() for line in text.splitlines() if FMA.search(line)]


def test_the_detector_finds_a_fused_multiply_add(tmp_path):
    """The check itself can fail: a ``fma(a, b, c)`` built with ``-mfma`` is a ``vfmadd`` it finds."""
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    src = tmp_path / "f.c"
    src.write_text("#include <math.h>\ndouble f(double a, double b, double c) { return fma(a, b, c); }\n")
    obj = tmp_path / "f.o"
    subprocess.run(["gcc", "-O2", "-mfma", "-c", str(src), "-o", str(obj)], check=True)
    assert fused_instructions(obj)
    subprocess.run(["gcc", "-O2", "-c", str(src), "-o", str(obj)], check=True)  # SSE2: a call to libm's fma
    assert not fused_instructions(obj)


def test_no_built_extension_fuses_multiply_and_add():
    modules = sorted(Path(spacerobot.__file__).parent.rglob("*.so"))
    assert {m.name.split(".")[0] for m in modules} >= {"_engine", "_kernels", "_spatial_kernels", "_summary"}
    found = {m.name: fused_instructions(m)[:3] for m in modules}
    assert not any(found.values()), f"fused multiply-add in the build (setup.py lost -mno-fma?): {found}"
