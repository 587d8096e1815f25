"""``python -m benchmarks --only builds``: the speed the opt-in AVX2 build buys over the portable one.

Builds the extensions twice from this checkout into temporary trees, the
portable baseline and ``SPACEROBOT_AVX2=1`` (AVX2, with glibc's libmvec when
it links), and in one run measures on each:

- the wall time of the paper case's closed loop (``examples/paper.toml`` case
  ``adc_on``, 6600 steps) and of the spatial RNS case's (``examples/spatial_rns.toml``
  case ``adc_on``), each the minimum over runs interleaved between the two builds,
  so a change of load on a shared machine hits both;
- with valgrind on PATH, the paper case loop's instructions per step
  (callgrind, ``--toggle-collect=sr_run_n3``), which do not depend on load.

Needs the build tools in the environment (``cython``, ``setuptools``; the
``bench`` extra) and an x86-64 CPU with AVX2 for the second build.
"""
from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TREE_PARTS = ("spacerobot", "generated", "examples", "setup.py", "pyproject.toml", "README.md", "MANIFEST.in")

TIME_RUN = """
import sys
from spacerobot.sim import _engine
from spacerobot.sim.engine import simulate_compiled
from spacerobot.study.case import build
from spacerobot.study.config import load
case = next(c for c in load(sys.argv[1]).cases if c.name == 'adc_on')
args = (*build(case), case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
print(_engine.BUILD, min(simulate_compiled(*args).wall_s for _ in range(int(sys.argv[2]))))
"""


def build_tree(dest: Path, avx2: bool) -> Path:
    """A copy of the checkout's sources in ``dest`` with the extensions built in place (AVX2 or portable)."""
    dest.mkdir(parents=True)
    for part in TREE_PARTS:
        src = ROOT / part
        if src.is_dir():
            shutil.copytree(src, dest / part, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
        else:
            shutil.copy2(src, dest / part)
    env = {k: v for k, v in os.environ.items() if k not in ("SPACEROBOT_AVX2", "SPACEROBOT_NO_LIBMVEC")}
    if avx2:
        env["SPACEROBOT_AVX2"] = "1"
    subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=dest, env=env, check=True,
                   capture_output=True, text=True)
    return dest


def _in_tree(tree: Path, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONHASHSEED": "0"}
    return subprocess.run([sys.executable, *args], cwd=tree, env=env, check=True, capture_output=True,
                          text=True).stdout


def instructions_per_step(tree: Path) -> float | None:
    """The paper case loop's instructions per step in ``tree``'s build (None without valgrind)."""
    if shutil.which("valgrind") is None:
        return None
    from benchmarks.instructions import ENGINE_RUN

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONHASHSEED": "0"}
        proc = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/cg.%p",
                               "--toggle-collect=sr_run_n3", sys.executable, "-c", ENGINE_RUN], cwd=tree, env=env,
                              capture_output=True, text=True)
    total = re.findall(r"Collected : (\d+)", proc.stderr)
    rows = re.search(r"ROWS (\d+)", proc.stdout)
    if proc.returncode or not total or rows is None:
        raise RuntimeError(f"callgrind run failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    return int(total[0]) / int(rows.group(1))


def bench_builds(rep: int, log) -> dict:
    """Wall time and instructions of the two builds in one run; ratios > 1: the AVX2 build is faster."""
    out: dict = {"load_average_at_start": os.getloadavg(), "machine": platform.processor() or platform.machine(),
                 "runs_per_figure": rep, "statistic": "min"}
    with tempfile.TemporaryDirectory(prefix="spacerobot-builds-") as tmp:
        log("building the portable and the AVX2 extensions ...")
        trees = {"portable": build_tree(Path(tmp) / "portable", False), "avx2": build_tree(Path(tmp) / "avx2", True)}
        out["builds"] = {name: _in_tree(tree, "-c", "from spacerobot.sim import _engine; print(_engine.BUILD)").strip()
                         for name, tree in trees.items()}
        for case, config in (("paper", "examples/paper.toml"), ("spatial_rns", "examples/spatial_rns.toml")):
            log(f"{case} adc_on closed loop, interleaved ...")
            best = {name: float("inf") for name in trees}
            for _ in range(rep):
                for name, tree in trees.items():
                    best[name] = min(best[name], float(_in_tree(tree, "-c", TIME_RUN, config, "2").split()[1]))
            out[case] = {"portable_s": best["portable"], "avx2_s": best["avx2"],
                         "speedup": best["portable"] / best["avx2"]}
        log("instructions per step (callgrind) ...")
        per_step = {name: instructions_per_step(tree) for name, tree in trees.items()}
        if None not in per_step.values():
            out["paper_instructions_per_step"] = {**per_step, "ratio": per_step["portable"] / per_step["avx2"]}
    out["load_average_at_end"] = os.getloadavg()
    return out


def print_builds(r: dict) -> None:
    """Print the table of :func:`bench_builds`."""
    print(f"builds: {r['builds']}; load average {r['load_average_at_start']} -> {r['load_average_at_end']}")
    for case in ("paper", "spatial_rns"):
        c = r[case]
        print(f"  {case:12s} portable {c['portable_s'] * 1e3:8.2f} ms   avx2 {c['avx2_s'] * 1e3:8.2f} ms   "
              f"AVX2 speed-up x{c['speedup']:.3f}")
    if "paper_instructions_per_step" in r:
        i = r["paper_instructions_per_step"]
        print(f"  paper instructions per step: portable {i['portable']:,.0f}, avx2 {i['avx2']:,.0f} "
              f"(x{i['ratio']:.3f})")
