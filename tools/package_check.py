"""`make package-check`: the package as a user gets it, not the checkout.

Builds the sdist and, from it, the wheel (``python -m build``, whose output
must hold no compiler warning), installs the wheel into a bare virtual environment, imports every module from outside the
checkout, and runs the paper case and a spatial example by name with the
``spacerobot`` console script, each to exit 0 with its summary and figures.
Prints one line per step; exits non-zero, naming the step, on the first failure.

    python tools/package_check.py [--keep DIR]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tarfile
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SDIST_MUST_HOLD = ["generated/_kernels.pyx", "generated/sr3_kernels.c", "generated/ss7_kernels.h",
                   "spacerobot/sim/engine.c", "spacerobot/sim/engine_chain.h", "spacerobot/sim/_engine.pyx",
                   "spacerobot/study/_summary.pyx", "derive/__main__.py", "derive/kernels.pyx.in",
                   "examples/paper.toml", "examples/seven_dof_satellite.urdf", "setup.py", "MANIFEST.in"]
"""Files (relative to the sdist's top folder) a build or ``make derive`` needs."""

WHEEL_MUST_HOLD = ["spacerobot/cli.py", "spacerobot/study/run.py", "spacerobot/sweep/cli.py",
                   "spacerobot/plan/capture.py", "spacerobot/control/laws.py", "spacerobot/testing/peers.py",
                   "spacerobot/examples/paper.toml", "spacerobot/examples/pd_controller.py",
                   "spacerobot/examples/seven_dof_satellite.urdf"]

IMPORT_ALL = """
import importlib, pkgutil, spacerobot
names = sorted(m.name for m in pkgutil.walk_packages(spacerobot.__path__, "spacerobot.")
               if not m.name.endswith("__main__"))
for name in names:
    importlib.import_module(name)
assert spacerobot.__file__.startswith(__import__("sys").prefix), spacerobot.__file__
print(len(names))
"""


def step(what: str, cmd: list[str], cwd: Path, **kw) -> subprocess.CompletedProcess:
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout[-4000:] + proc.stderr[-4000:])
        raise SystemExit(f"package-check: {what} failed (exit {proc.returncode}): {' '.join(map(str, cmd))}")
    print(f"package-check: {what}: ok ({time.perf_counter() - start:.0f} s)", flush=True)
    return proc


def check(what: str, ok: bool, detail: str = "") -> None:
    if not ok:
        raise SystemExit(f"package-check: {what} failed{': ' + detail if detail else ''}")
    print(f"package-check: {what}: ok", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keep", type=Path, default=None, help="work in DIR and keep it (default: a temp dir)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="spacerobot-package-") as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        dist = work / "dist"
        built = step("python -m build (sdist, then the wheel from it)",
                     [sys.executable, "-m", "build", "--outdir", str(dist)], ROOT)
        warnings = [ln.strip() for ln in (built.stdout + built.stderr).splitlines() if ": warning: " in ln]
        check("the build prints no compiler warning", not warnings, "; ".join(warnings[:5]))
        sdist, = dist.glob("spacerobot-*.tar.gz")
        wheel, = dist.glob("spacerobot-*.whl")
        with tarfile.open(sdist) as tf:
            top = tf.getnames()[0].split("/")[0]
            held = {n.removeprefix(top + "/") for n in tf.getnames()}
        check(f"sdist holds the build's sources ({len(held)} files)", all(f in held for f in SDIST_MUST_HOLD),
              f"missing {[f for f in SDIST_MUST_HOLD if f not in held]}")
        held = set(zipfile.ZipFile(wheel).namelist())
        check(f"wheel holds every subpackage and the examples ({len(held)} files)",
              all(f in held for f in WHEEL_MUST_HOLD), f"missing {[f for f in WHEEL_MUST_HOLD if f not in held]}")
        venv = work / "venv"
        step("bare venv", [sys.executable, "-m", "venv", str(venv)], work)
        py, script = venv / "bin" / "python", venv / "bin" / "spacerobot"
        step(f"pip install {wheel.name}", [str(py), "-m", "pip", "install", "-q", str(wheel)], work)
        outside = work / "elsewhere"
        outside.mkdir(exist_ok=True)
        n = step("import every module", [str(py), "-c", IMPORT_ALL], outside).stdout.strip()
        print(f"package-check: {n} modules imported", flush=True)
        step("spacerobot --version", [str(script), "--version"], outside)
        for name in ("paper", "spatial_rns"):
            out = outside / f"results-{name}"
            step(f"spacerobot run --example {name}", [str(script), "run", "--example", name, "--out", str(out),
                                                      "--quiet"], outside)
            summary = json.loads((out / "summary.json").read_text())
            statuses = {case: s["status"] for case, s in summary["cases"].items()}
            figures = sorted(p.name for p in out.glob("*.png"))
            check(f"{name}: every case ok, {len(figures)} figures", set(statuses.values()) == {"ok"} and figures,
                  f"statuses {statuses}, figures {figures}")
        copy = outside / "mine"
        step("spacerobot run --copy-example four_link", [str(script), "run", "--copy-example", "four_link",
                                                         str(copy)], outside)
        check("the copied example holds its URDF", (copy / "four_link.urdf").is_file())
    return 0


if __name__ == "__main__":
    sys.exit(main())
