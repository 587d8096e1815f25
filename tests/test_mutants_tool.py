"""The mutation tool's verdicts (tools/mutants.py): only a test that ran and failed counts as a catch.

A copy of the tree whose suite cannot even start (an import error in
conftest, a usage error) says nothing about the tests; the tool used to
count such a run as "caught", which hid an unbuilt tree behind 17 false
catches.
"""
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def mutants():
    spec = importlib.util.spec_from_file_location("mutants_tool", ROOT / "tools" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mutants_tool"] = mod
    spec.loader.exec_module(mod)
    return mod


def tree_with(tmp_path, test_body, conftest=""):
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_one.py").write_text(test_body)
    (tmp_path / "tests" / "conftest.py").write_text(conftest)
    return tmp_path


def test_a_failing_test_is_a_catch(mutants, tmp_path):
    tree = tree_with(tmp_path, "def test_x():\n    assert 1 + 1 == 3\n")
    passed, by = mutants.run_suite(tree)
    assert not passed and by == "tests/test_one.py::test_x"


def test_a_passing_suite_is_a_survivor(mutants, tmp_path):
    tree = tree_with(tmp_path, "def test_x():\n    assert 1 + 1 == 2\n")
    assert mutants.run_suite(tree) == (True, "")


def test_a_suite_that_cannot_start_has_no_verdict(mutants, tmp_path):
    tree = tree_with(tmp_path, "def test_x():\n    assert 1 + 1 == 3\n",
                     conftest="import spacerobot_module_that_is_not_built\n")
    with pytest.raises(mutants.SuiteDidNotRun, match="pytest exit 4"):
        mutants.run_suite(tree)


def test_a_suite_that_times_out_has_no_verdict(mutants, tmp_path, monkeypatch):
    tree = tree_with(tmp_path, "import time\n\ndef test_x():\n    time.sleep(30)\n")
    monkeypatch.setattr(mutants, "RUN_TIMEOUT_S", 2)
    with pytest.raises(mutants.SuiteDidNotRun, match="timeout after 2 s"):
        mutants.run_suite(tree)


def test_every_mutation_applies_to_todays_tree(mutants):
    """Each mutation's search text occurs exactly once in its file, so ``make mutants`` gives every one a verdict.

    A refactor that moves or rewrites the anchored line turns its mutation into "NOT APPLIED" and the whole
    run into a failure hours later; three did (two when attitude_angle moved to model/family.py, one when
    main_metrics took largest()).  Names are unique, so ``--only NAME`` selects one mutation.
    """
    stale = [f"{m.name}: {m.path} holds its search text {(ROOT / m.path).read_text().count(m.old)} times"
             for m in mutants.MUTATIONS if (ROOT / m.path).read_text().count(m.old) != 1]
    assert not stale, stale
    names = [m.name for m in mutants.MUTATIONS]
    assert len(set(names)) == len(names)
