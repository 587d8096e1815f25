"""The package's layers (README "Layout"): no module imports from a layer above its own.

Data flows up: the robot model, then control laws and planners, then the
simulation loops, then studies, and sweeps over studies.  ``testing`` (the
Pinocchio and MuJoCo peers) sits beside them on the model alone, and nothing in
the runtime imports it.  The check reads every import statement, including the
ones inside functions, so a lazy import cannot hide an upward edge.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "spacerobot"

LAYERS = {"_validate": 0, "model": 1, "control": 2, "plan": 3, "sim": 4, "study": 5, "sweep": 6}
"""Layer of each top-level room; a module may import from its own layer and the ones below."""
TESTING_MAY_USE = {"_validate", "model"}
ENTRY_POINTS = {"__init__", "__main__", "cli", "run"}
"""Top-level modules that only re-export or dispatch (the package's face and its CLI shims)."""


def room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imports_of(path: Path) -> list[tuple[int, str]]:
    rel = path.relative_to(ROOT).with_suffix("")
    pkg = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "spacerobot":  # from spacerobot import a, b: a, b are the modules
                out += [(node.lineno, f"spacerobot.{a.name}") for a in node.names]
            elif target.startswith("spacerobot."):
                out.append((node.lineno, target))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("spacerobot.")]
    return out


def modules():
    return sorted(p for p in PKG.rglob("*.py"))


def test_every_module_is_in_a_room():
    stray = [p.relative_to(ROOT) for p in PKG.glob("*.py") if p.stem not in ENTRY_POINTS | set(LAYERS)]
    rooms = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert not stray, f"flat modules outside the rooms: {stray}"
    assert rooms == (set(LAYERS) - {"_validate"}) | {"testing"}, rooms


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_no_import_runs_upward(path):
    src = ".".join(path.relative_to(ROOT).with_suffix("").parts)
    here = room(src)
    if here in ENTRY_POINTS or here == "__init__":
        return
    bad = []
    for line, target in imports_of(path):
        there = room(target)
        if there not in LAYERS and there not in ENTRY_POINTS and there != "testing":
            continue  # a name of the package itself (from .. import __version__)
        if here == "testing":
            ok = there in TESTING_MAY_USE or there == "testing"
        elif there == "testing":
            ok = False
        elif there in ENTRY_POINTS:
            ok = False
        else:
            ok = LAYERS[there] <= LAYERS[here]
        if not ok:
            bad.append(f"line {line}: {target}")
    assert not bad, f"{src} ({here}) imports from above or from testing: {bad}"


def test_the_checker_sees_an_upward_import(tmp_path):
    """The check itself: a model module importing the study layer is caught."""
    f = PKG / "model" / "_layer_probe_tmp.py"
    f.write_text("def f():\n    from ..study.case import run_case\n")
    try:
        targets = [t for _, t in imports_of(f)]
    finally:
        f.unlink()
    assert targets == ["spacerobot.study.case"]
    assert LAYERS[room(targets[0])] > LAYERS["model"]


def test_the_old_flat_module_paths_are_gone():
    """No release shipped the flat paths (``spacerobot.dynamics``, ...): they are not importable."""
    import importlib

    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("spacerobot.dynamics")
