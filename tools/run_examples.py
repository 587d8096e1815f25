"""Run every example and record what the docs' Examples page shows: ``docs/examples_run.json`` and the figures
in ``docs/figures/examples/``.

    python tools/run_examples.py [--only NAME ...]

Each example runs through the ``spacerobot`` CLI (``run`` or ``sweep``, by its
kind) into a temporary folder; the record keeps its command, exit status, wall
time, the files it reads with their SHA-256 (``tests/test_docs.py`` fails when
an example changed after its record), a few headline numbers per case from
``summary.json`` (or, for a sweep, from ``sweep.json``) and the figures the
page shows.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "examples_run.json"
FIGURES = ROOT / "docs" / "figures" / "examples"

SHOWN = {  # the figures the page shows per example (at most two: the page stays light)
    "paper": ["joints_adc_on.png", "base_attitude_adc_on.png"],
    "capture": ["capture_workspace_adc_on.png", "capture_distance_adc_on.png"],
    "compare": ["compare_tracking_error.png"],
    "two_link": ["joints_adc_on.png"],
    "four_link": ["joints_adc_on.png"],
    "five_link": ["tracking_error_adc_on.png"],
    "light_base": ["compare_base_attitude.png"],
    "spatial_rns": ["arm3d_adc_on.png", "base_attitude_adc_on.png"],
    "spatial_capture": ["capture_workspace_adc_on.png"],
    "spatial_monte_carlo": ["mc_histograms.png"],
    "monte_carlo": ["mc_histograms.png"],
    "sweep_deadzone": ["heatmap.png"],
}


def _rounded(value):
    """Floats to 4 significant digits (what the page shows): the record stays readable and diffs stay small."""
    if isinstance(value, float):
        return float(f"{value:.4g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value


def _largest(values):
    vals = [v for v in (values if isinstance(values, list) else [values]) if isinstance(v, (int, float))]
    return max((abs(v) for v in vals), default=None)


def headline_of_run(summary: dict) -> dict:
    """Per case: status and the numbers a reader compares first."""
    out = {}
    for name, s in summary["cases"].items():
        row = {"status": s["status"],
               "max |e| after settle (rad)": _largest(s.get("max_abs_joint_error_after_settle")),
               "base attitude deviation (rad)": s.get("base_attitude_max_deviation"),
               "peak |u| (N m)": _largest(s.get("peak_abs_u"))}
        if "capture_position_error_m" in s:
            row["capture position error (m)"] = s["capture_position_error_m"]
            row["relative speed at capture (m/s)"] = s["capture_relative_speed_m_s"]
        out[name] = row
    return out


def headline_of_sweep(info: dict) -> dict:
    """The sweep's counts (``sweep.json``) and its fractions within the report thresholds, with Wilson 95 %."""
    report = info["report"]
    row = {"cases": report["cases"], "statuses": ", ".join(f"{k} {v}" for k, v in sorted(info["statuses"].items()))}
    for key in ("tracking", "attitude", "both", "capture"):
        part = report.get(key)
        if isinstance(part, dict) and "fraction" in part:
            lo, hi = part["ci95_wilson"]
            row[f"{key}: within"] = f"{part['fraction']:.3f} (95 % CI {lo:.3f}-{hi:.3f})"
    return {"sweep": row}


def run_one(ex, tmp: Path) -> dict:
    from spacerobot.study.examples import files_of

    out = tmp / ex.name
    cmd = ["spacerobot", ex.kind, "--example", ex.name, "--out", str(out), "--quiet"]
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "spacerobot", *cmd[1:]], capture_output=True, text=True)
    wall = time.perf_counter() - start
    files = files_of(ex)
    record = {"name": ex.name, "kind": ex.kind, "summary": ex.summary,
              "command": f"spacerobot {ex.kind} --example {ex.name} --out results/{ex.name}",
              "exit": proc.returncode, "wall_s": wall, "files": [f.name for f in files],
              "sha256": {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in files}}
    if ex.kind == "run":
        record["headline"] = headline_of_run(json.loads((out / "summary.json").read_text()))
    else:
        record["headline"] = headline_of_sweep(json.loads((out / "sweep.json").read_text()))
    record["headline"] = _rounded(record["headline"])
    record["wall_s"] = round(wall, 1)
    record["figures"] = []
    for fig in SHOWN.get(ex.name, []):
        if (out / fig).is_file():
            FIGURES.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(out / fig, FIGURES / f"{ex.name}_{fig}")
            record["figures"].append(f"{ex.name}_{fig}")
    if proc.returncode not in (0, 4):  # 4: an example that shows a missed capture on purpose
        raise SystemExit(f"run_examples: {ex.name} exited {proc.returncode}: {proc.stderr.strip()[-500:]}")
    return record


def main() -> int:
    from spacerobot.study.examples import examples

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", default=None, metavar="NAME")
    args = parser.parse_args()
    old = {e["name"]: e for e in json.loads(RECORD.read_text())["examples"]} if RECORD.exists() else {}
    with tempfile.TemporaryDirectory(prefix="spacerobot-examples-") as tmp:
        for ex in examples():
            if args.only and ex.name not in args.only:
                continue
            print(f"{ex.name} ...", file=sys.stderr, flush=True)
            old[ex.name] = run_one(ex, Path(tmp))
    names = [ex.name for ex in examples()]
    RECORD.write_text(json.dumps({"examples": [old[n] for n in names if n in old]}, indent=1) + "\n")
    print(f"wrote {RECORD.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
