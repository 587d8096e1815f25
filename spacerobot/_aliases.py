"""Old flat module paths (``spacerobot.dynamics``, ``spacerobot.sim``, ...) for this release.

The package moved into layers (README "Layout"); an import of an old path gets
the module at its new home, with a ``DeprecationWarning`` naming it.  Remove in
the next release.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

OLD_PATHS = {
    "spacerobot.params": "spacerobot.model.params",
    "spacerobot.dynamics": "spacerobot.model.robot",
    "spacerobot.urdf": "spacerobot.model.urdf",
    "spacerobot.controller": "spacerobot.control.laws",
    "spacerobot.deadzone": "spacerobot.control.deadzone",
    "spacerobot.actuation": "spacerobot.control.actuation",
    "spacerobot.user_controller": "spacerobot.control.user",
    "spacerobot.protocols": "spacerobot.control.protocols",
    "spacerobot.planner": "spacerobot.plan.rns",
    "spacerobot.capture": "spacerobot.plan.capture",
    "spacerobot.integrate": "spacerobot.sim.rk4",
    "spacerobot.engine": "spacerobot.sim.engine",
    "spacerobot.experiment": "spacerobot.study.case",
    "spacerobot.config": "spacerobot.study.config",
    "spacerobot.metrics": "spacerobot.study.metrics",
    "spacerobot.compare": "spacerobot.study.compare",
    "spacerobot.plots": "spacerobot.study.plots",
    "spacerobot.output": "spacerobot.study.output",
    "spacerobot.batch": "spacerobot.study.batch",
    "spacerobot.reference_models": "spacerobot.testing.peers",
    "spacerobot.sweep_plots": "spacerobot.sweep.plots",
    "spacerobot._engine": "spacerobot.sim._engine",
    "spacerobot._kernels": "spacerobot.model._kernels",
}
"""Old module path -> its new home.  (``spacerobot.sim`` and ``spacerobot.sweep`` are now
packages that re-export the old modules' public names; ``spacerobot.run`` stays the CLI.)"""


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        # the module at its new home, not a copy: monkeypatching either path patches both
        module = importlib.import_module(self.target)
        self._own = module.__spec__, module.__loader__
        return module

    def exec_module(self, module):
        # the import system stamped the alias spec on the module: give it its own back
        module.__spec__, module.__loader__ = self._own


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        new = OLD_PATHS.get(fullname)
        if new is None:
            return None
        warnings.warn(f"{fullname} moved to {new}; the old path goes in the next release",
                      DeprecationWarning, stacklevel=2)
        return importlib.util.spec_from_loader(fullname, _AliasLoader(new))


def install() -> None:
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
