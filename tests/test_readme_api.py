"""The README's "Python API" block runs as written and its objects hold the physics it claims."""
import os
import re
from pathlib import Path

import numpy as np
import pytest

import spacerobot as sr
from spacerobot.study.case import result_columns

ROOT = Path(__file__).resolve().parents[1]


def readme_block(title: str) -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_python_api_block_runs(capsys):
    pytest.importorskip("pandas")
    ns = {}
    cwd = os.getcwd()
    os.chdir(ROOT)  # the block names examples/paper.toml relative to the repository
    try:
        exec(compile(readme_block("Python API"), "README.md", "exec"), ns)
    finally:
        os.chdir(cwd)
    run, df, res = ns["run"], ns["df"], ns["res"]
    # the DataFrame is the time series of the run, column for column
    assert list(df.columns) == result_columns(run.result, run.planner)
    np.testing.assert_array_equal(df["th2"].to_numpy(), run.result.q[:, 4])
    np.testing.assert_array_equal(df["th2_d"].to_numpy(), run.result.q_md[:, 1])
    # the paper case tracks (theory.md §9: ~2e-5 rad after 20 s) and the exact row holds the base still
    assert run.summary["status"] == "ok" and max(run.summary["max_abs_joint_error_after_settle"]) < 1e-4
    assert res.status == "ok" and np.abs(res.q[:, 2] - res.q[0, 2]).max() < 1e-5
    assert "ok" in capsys.readouterr().out


def test_to_dataframe_without_pandas_says_how_to_get_it(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas":
            raise ImportError("No module named 'pandas'")
        return real(name, *args, **kwargs)

    run = sr.run_case(sr.parse_config({"sim": {"T": 0.1}}).cases[0])
    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match=r"to_dataframe needs pandas, which spacerobot does not install: pip install pandas"):
        sr.to_dataframe(run)


def test_the_exports_are_what_the_readme_lists():
    for name in ("load_config", "parse_config", "run_case", "to_dataframe", "RNSPlanner", "CapturePlanner", "Target",
                 "NFTSMController", "NFTSMGains", "BaselineController", "ComputedTorqueGains", "SMCGains",
                 "simulate", "simulate_compiled", "run_batch", "build", "DeadZone", "Robot", "RobotParams"):
        assert name in sr.__all__ and getattr(sr, name) is not None


def test_layout_table_lists_every_example_file():
    text = (ROOT / "CONTRIBUTING.md").read_text()
    table = text.split("## Layout\n", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"`(?:examples/)?([\w.-]+\.(?:toml|py|urdf))`", table))
    files = {p.name for p in (ROOT / "examples").iterdir() if p.is_file()}
    assert files <= listed, f"CONTRIBUTING.md layout table misses {sorted(files - listed)}"
