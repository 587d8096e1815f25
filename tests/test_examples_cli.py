"""The shipped examples by name (``--example``, ``--list-examples``, ``--copy-example``) and the ``spacerobot``
console script's dispatch."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from spacerobot.study import examples
from spacerobot.study.config import load
from spacerobot.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
TOMLS = sorted(p.stem for p in (ROOT / "examples").glob("*.toml"))


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "spacerobot", *args], capture_output=True, text=True, cwd=cwd)


def test_the_examples_are_the_checkouts_in_an_editable_install():
    assert examples.examples_dir() == ROOT / "examples"
    assert [ex.name for ex in examples.examples()] == TOMLS


def test_list_examples_names_each_with_the_command_that_runs_it():
    proc = cli("run", "--list-examples")
    assert proc.returncode == 0 and proc.stderr == ""
    rows = proc.stdout.splitlines()
    assert [r.split()[0] for r in rows] == TOMLS
    kinds = {r.split()[0]: r.split()[1] for r in rows}
    assert kinds["paper"] == "run" and kinds["monte_carlo"] == kinds["sweep_deadzone"] == "sweep"
    assert cli("sweep", "--list-examples").stdout == proc.stdout


@pytest.mark.parametrize("args,message", [
    (("run", "--example", "nope"), "error: --example 'nope': no such example; the examples are capture, "),
    (("run", "--example", "monte_carlo"), "error: --example 'monte_carlo' is a sweep file; run it with "
                                          "spacerobot sweep --example monte_carlo"),
    (("sweep", "--example", "paper"), "error: --example 'paper' is a run file; run it with spacerobot run "
                                      "--example paper"),
    (("run",), "error: a CONFIG file (or --example NAME) is required (see spacerobot run --help)"),
    (("run", "x.toml", "--example", "paper"), "error: give one of CONFIG, --example, --list-examples or "
                                              "--copy-example, not CONFIG and --example"),
    (("sweep",), "error: give a SWEEP file or --example NAME (see spacerobot sweep --help)"),
    ((), "error: a COMMAND is required: run, sweep (see spacerobot --help)"),
    (("frobnicate",), "error: argument COMMAND: invalid choice: 'frobnicate'"),
])
def test_a_wrong_invocation_is_one_line_and_exit_2(tmp_path, args, message):
    proc = cli(*args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(message) and proc.stderr.count("\n") == 1, proc.stderr
    assert not any(tmp_path.iterdir())  # nothing written


def test_version_and_the_subcommands_help():
    import spacerobot

    assert cli("--version").stdout.strip() == f"spacerobot {spacerobot.__version__}"
    run_help = cli("run", "--help")
    assert run_help.returncode == 0 and run_help.stdout.startswith("usage: spacerobot run ")
    assert "--copy-example NAME DIR" in run_help.stdout
    assert cli("sweep", "--help").stdout.startswith("usage: spacerobot sweep ")


@pytest.mark.parametrize("name", TOMLS)
def test_a_copied_example_is_complete(tmp_path, name):
    """Every file the example reads comes with it: the copy loads from its new folder alone."""
    dest = tmp_path / "mine"
    proc = cli("run", "--copy-example", name, str(dest))
    assert proc.returncode == 0, proc.stderr
    copied = sorted(p.name for p in dest.iterdir())
    assert f"{name}.toml" in copied
    for f in copied:
        assert (dest / f).read_bytes() == (ROOT / "examples" / f).read_bytes()
    ex = examples.example(name)
    if ex.kind == "sweep":
        sweep = load_sweep(dest / f"{name}.toml")
        assert sweep.cases
    else:
        cfg = load(dest / f"{name}.toml")
        assert all(Path(p).parent == dest for p in cfg.inputs)  # the URDF read is the copy's


def test_copy_example_never_overwrites(tmp_path):
    dest = tmp_path / "thesis"
    dest.mkdir()
    mine = dest / "pd_controller.py"
    mine.write_text("# my controller\n")
    proc = cli("run", "--copy-example", "compare", str(dest))
    assert proc.returncode == 2
    assert proc.stderr == (f"error: --copy-example: {dest} already holds pd_controller.py; nothing copied "
                           "(existing files are never overwritten)\n")
    assert mine.read_text() == "# my controller\n" and sorted(p.name for p in dest.iterdir()) == ["pd_controller.py"]
    afile = tmp_path / "afile"
    afile.write_text("x")
    proc = cli("run", "--copy-example", "paper", str(afile))
    assert proc.returncode == 2 and proc.stderr == f"error: --copy-example: {afile} is not a directory\n"
    assert afile.read_text() == "x"


def test_the_files_an_example_reads_are_found():
    names = {ex.name: [p.name for p in examples.files_of(ex)] for ex in examples.examples()}
    assert names["compare"] == ["compare.toml", "pd_controller.py"]
    assert names["four_link"] == ["four_link.toml", "four_link.urdf"]
    assert names["spatial_monte_carlo"] == ["seven_dof_satellite.urdf", "spatial_monte_carlo.toml", "spatial_rns.toml"]
    assert names["paper"] == ["paper.toml"]
