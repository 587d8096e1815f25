"""Packaging contracts: a clear error without the extension, documented public API."""
import importlib
import inspect
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import spacerobot

ROOT = Path(__file__).resolve().parents[1]


def test_missing_extension_says_how_to_build(tmp_path):
    """A source tree without the compiled modules fails at import with build instructions."""
    # the whole source tree, without any compiled module
    shutil.copytree(ROOT / "spacerobot", tmp_path / "spacerobot",
                    ignore=shutil.ignore_patterns("*.so", "*.pyd", "__pycache__"))
    # -S: no site hooks, so the editable install's finder cannot map spacerobot to the built tree
    proc = subprocess.run([sys.executable, "-S", "-c", "import spacerobot"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode != 0
    assert "compiled kernels (spacerobot.model._kernels) are missing" in proc.stderr and "pip install ." in proc.stderr


def public_objects():
    for info in pkgutil.walk_packages(spacerobot.__path__, "spacerobot."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield f"{mod.__name__}.{name}", obj


@pytest.mark.parametrize("qualname,obj", list(public_objects()), ids=lambda v: v if isinstance(v, str) else "")
def test_public_api_has_docstrings(qualname, obj):
    assert inspect.getdoc(obj), f"{qualname} has no docstring"
    if inspect.isclass(obj):
        for name, member in vars(obj).items():
            if not name.startswith("_") and inspect.isfunction(member):
                assert inspect.getdoc(member), f"{qualname}.{name} has no docstring"


def test_the_tree_passes_its_ruff_configuration():
    """pyproject.toml's [tool.ruff] holds for the whole tree (ruff is in the test extra)."""
    ruff = shutil.which("ruff") or str(Path(sys.executable).parent / "ruff")
    if not Path(ruff).exists():
        pytest.fail("ruff is not installed: `pip install -e '.[test]'` installs it")
    proc = subprocess.run([ruff, "check", "--no-cache", "--output-format", "concise", str(ROOT)], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-1000:]


def test_the_version_is_one_string():
    """pyproject.toml reads the version from spacerobot.__version__; the console script prints it."""
    from importlib.metadata import version

    assert version("spacerobot") == spacerobot.__version__
    proc = subprocess.run([sys.executable, "-m", "spacerobot", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == f"spacerobot {spacerobot.__version__}"
