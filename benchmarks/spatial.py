"""``python -m benchmarks --only spatial``: generated spatial D+h against Pinocchio (Python and C++), n = 1..7.

For every n the robot is the same kind of random chain the tests use
(random axes, origins and full inertias, a fixed-joint box and a massive
fixed-joint tip body; spacerobot.testing.spatial_peers.random_spatial_urdf).

- generated D+h: ``SpatialKernelSet.bench_mass_bias``, the ``ss<n>_mass_bias``
  kernel through the C table in a C loop, and one call from Python through the
  kernel wrapper (caller-owned outputs);
- Pinocchio from Python: ``crba`` + ``nonLinearEffects`` per call;
- Pinocchio from C++: ``benchmarks/pinocchio_crba_nle.cpp``, compiled once
  with g++ against the pin wheel's headers and ``libpinocchio_default``
  (cmeel prefix inside the installed package) and Eigen's headers
  (the ``bench`` extra's ``cmeel-eigen`` puts them beside the pin wheel's, which ships none); the model is the
  Python one, saved with ``Model.saveToBinary`` (the wheel ships no urdfdom
  headers for the C++ URDF parser);
- op counts after CSE and the derive time of every set (one process, serial).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HARNESS = ROOT / "benchmarks" / "pinocchio_crba_nle.cpp"
SIZES = range(1, 8)


def _cmeel_prefix() -> Path | None:
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        cand = parent / "cmeel.prefix"
        if (cand / "include" / "pinocchio").is_dir():
            return cand
    return None


def build_harness(log) -> tuple[Path | None, str]:
    """Compile the C++ harness (cached under build/ by a hash of its source); ``(binary or None, why not)``."""
    prefix = _cmeel_prefix()
    if prefix is None:
        return None, "no cmeel.prefix with Pinocchio's headers inside the installed pin package"
    eigen = next((p for p in (Path("/usr/include/eigen3"), prefix / "include" / "eigen3") if (p / "Eigen").is_dir()), None)
    if eigen is None:
        return None, "Eigen's headers not found (the pin wheel ships none): pip install cmeel-eigen (in the bench extra)"
    if shutil.which("g++") is None:
        return None, "no g++"
    digest = hashlib.sha256(HARNESS.read_bytes() + str(prefix).encode()).hexdigest()[:16]
    binary = ROOT / "build" / f"pinocchio_crba_nle_{digest}"
    if binary.exists():
        return binary, ""
    binary.parent.mkdir(exist_ok=True)
    # Pinocchio's CMake exports these definitions to its users (lib/cmake/pinocchio)
    defs = ["-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"]
    cmd = ["g++", "-O3", "-DNDEBUG", "-std=c++17", *defs, f"-I{prefix / 'include'}", f"-I{eigen}", str(HARNESS),
           "-o", str(binary), f"-L{prefix / 'lib'}", "-lpinocchio_default", "-lboost_serialization", f"-Wl,-rpath,{prefix / 'lib'}"]
    log("compiling the Pinocchio C++ harness (a few minutes) ...")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        return None, "g++ failed: " + proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "g++ failed"
    log(f"  compiled in {time.perf_counter() - t0:.0f} s")
    return binary, ""


def bench_spatial(rep: int, quick: bool, log) -> dict:
    """The per-n table (module docstring)."""
    import pinocchio as pin

    from benchmarks.__main__ import median_time, per_call
    from derive.__main__ import derive_spatial_set
    from spacerobot import Robot
    from spacerobot.testing.spatial_peers import pinocchio_spatial_model, random_spatial_urdf
    from spacerobot.model.urdf import load_urdf

    out = {"load_average_at_start": os.getloadavg()[0], "rows": {}}
    binary, why = build_harness(log)
    out["cpp_harness"] = str(binary.relative_to(ROOT)) if binary else f"not built: {why}"
    n_c = 20_000 if quick else 200_000
    with tempfile.TemporaryDirectory() as tmp:
        for n in SIZES:
            log(f"spatial n = {n} ...")
            path = random_spatial_urdf(Path(tmp) / f"r{n}.urdf", n, seed=1000 + n)
            robot = Robot(load_urdf(path))
            model, data = pinocchio_spatial_model(path)
            q = robot.neutral()
            q[7:] = 0.3 * np.arange(1, n + 1)
            v = np.array([0.1 * (i + 1) * (-1 if i % 2 else 1) for i in range(robot.nv)])
            row = {"op_counts": {k: robot.kernels.op_counts[k] for k in ("mass_matrix", "bias", "mass_bias")}}
            t0 = time.perf_counter()
            derive_spatial_set(n)
            row["derive_s"] = time.perf_counter() - t0
            row["Dh_c_loop_ns"] = median_time(lambda: robot.kernels.bench_mass_bias(q, v, robot.p, n_c), rep) / n_c * 1e9
            D, h = np.empty(robot.nv * robot.nv), np.empty(robot.nv)
            row["Dh_python_call_us"] = per_call(lambda: robot.kernels.mass_bias(q, v, robot.p, D, h), 20_000, rep) * 1e6
            row["pinocchio_python_crba_nle_us"] = per_call(
                lambda: (pin.crba(model, data, q), pin.nonLinearEffects(model, data, q, v)), 5_000, rep) * 1e6
            if binary is not None:
                model_file = Path(tmp) / f"r{n}.bin"
                model.saveToBinary(str(model_file))
                res = subprocess.run([str(binary), str(model_file), str(n_c), str(rep)], capture_output=True, text=True, check=True)
                row["pinocchio_cpp_crba_nle_ns"] = float(res.stdout.split()[0])
                row["ratio_pinocchio_cpp_vs_generated"] = row["pinocchio_cpp_crba_nle_ns"] / row["Dh_c_loop_ns"]
            row["ratio_pinocchio_python_vs_generated_python"] = row["pinocchio_python_crba_nle_us"] / row["Dh_python_call_us"]
            out["rows"][n] = row
    out["load_average_at_end"] = os.getloadavg()[0]
    return out


def print_spatial(r: dict) -> None:
    """Print the table of :func:`bench_spatial`."""
    print(f"spatial D+h (C++ harness: {r['cpp_harness']}); load average {r['load_average_at_start']:.2f} -> {r['load_average_at_end']:.2f}")
    print("   n  ops D  ops h  ops D+h  derive s  D+h C ns  pin C++ ns  C++/gen  D+h py us  pin py us")
    for n, v in r["rows"].items():
        ops = v["op_counts"]
        print(f"  {n:2d}  {ops['mass_matrix']:5d}  {ops['bias']:5d}  {ops['mass_bias']:7d}  {v['derive_s']:8.2f}  {v['Dh_c_loop_ns']:8.0f}"
              f"  {v.get('pinocchio_cpp_crba_nle_ns', float('nan')):10.0f}  {v.get('ratio_pinocchio_cpp_vs_generated', float('nan')):6.2f}x"
              f"  {v['Dh_python_call_us']:9.2f}  {v['pinocchio_python_crba_nle_us']:9.2f}")
    missed = [n for n, v in r["rows"].items() if not v.get("ratio_pinocchio_cpp_vs_generated", 0) > 1]
    print("  target 'generated D+h faster than Pinocchio C++ crba + nle at every n <= 7': "
          + ("met" if not missed else f"MISSED at n = {missed}"))


if __name__ == "__main__":  # pragma: no cover
    sys.exit("run: python -m benchmarks --only spatial")
