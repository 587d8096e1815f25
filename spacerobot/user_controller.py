"""Your own controller, named in the config: ``[controller] type = "python"``, ``class = "file.py:Class"``.

The class follows :class:`spacerobot.protocols.Controller` (``initial_state()``
and ``__call__(t, q, qd, ref, z, h) -> (u, z_next)``); it is constructed with
the ``[controller.options]`` table as keyword arguments, plus ``robot`` (the
controller's model, a :class:`~spacerobot.dynamics.Robot`) when its
constructor takes a parameter of that name.  The compiled engine calls it once
per control period from the C loop (see :mod:`spacerobot.engine`).
``examples/pd_controller.py`` is a complete example.
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ._validate import show


@dataclass(frozen=True)
class PythonControllerSpec:
    """Where a user controller class lives and how to construct it.

    Attributes
    ----------
    spec : str
        ``"path/to/file.py:Class"`` (relative to ``base_dir``) or ``"package.module:Class"``.
    options : dict
        Keyword arguments of the constructor.
    base_dir : str
        Folder a relative file path is taken from (the config file's folder).
    """

    spec: str = ""
    options: dict = field(default_factory=dict)
    base_dir: str = "."

    def __post_init__(self):
        if not isinstance(self.spec, str) or self.spec.count(":") != 1 or not all(self.spec.split(":")):
            raise ValueError(f"class: must be 'file.py:Class' or 'package.module:Class', got {show(self.spec)}")
        if not isinstance(self.options, dict):
            raise ValueError(f"options: must be a table, got {show(self.options)}")

    @property
    def file(self) -> Path | None:
        """The resolved source file, or ``None`` for a module path."""
        where = self.spec.split(":")[0]
        if not where.endswith(".py"):
            return None
        path = Path(where)
        return (path if path.is_absolute() else Path(self.base_dir) / path).resolve()

    def source_digest(self) -> str:
        """SHA-256 (hex) of the class's source file: the ``.py`` file, or the module's file.

        Raises
        ------
        ValueError
            ``class: ...`` when the file cannot be found or read.
        """
        import hashlib

        path = self.file
        if path is None:
            where = self.spec.split(":")[0]
            try:
                found = importlib.util.find_spec(where)
            except (ImportError, ValueError) as exc:
                raise ValueError(f"class: cannot find module {where!r}: {exc}") from None
            if found is None or not found.origin or not Path(found.origin).is_file():
                raise ValueError(f"class: cannot find the source of module {where!r}")
            path = Path(found.origin)
        try:
            return hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as exc:
            raise ValueError(f"class: cannot read {path}: {exc.strerror or exc}") from None

    def resolved(self) -> str:
        """``spec`` with an absolute file path (what ``config.resolved.toml`` records)."""
        return f"{self.file}:{self.spec.split(':')[1]}" if self.file is not None else self.spec

    def load(self) -> type:
        """Import and return the class.

        Raises
        ------
        ValueError
            ``class: ...``: no such file, module or class, or the import failed.
        """
        where, name = self.spec.split(":")
        if self.file is not None:
            if not self.file.is_file():
                raise ValueError(f"class: no file {self.file}")
            mod_name = f"spacerobot_user_{abs(hash(str(self.file)))}"
            module = sys.modules.get(mod_name)
            if module is None:
                loader = importlib.util.spec_from_file_location(mod_name, self.file)
                module = importlib.util.module_from_spec(loader)
                try:
                    loader.loader.exec_module(module)
                except Exception as exc:  # noqa: BLE001 - user code: report, do not crash
                    raise ValueError(f"class: importing {self.file} failed: {type(exc).__name__}: {exc}") from None
                sys.modules[mod_name] = module
        else:
            try:
                module = importlib.import_module(where)
            except Exception as exc:  # noqa: BLE001
                raise ValueError(f"class: cannot import module {where!r}: {type(exc).__name__}: {exc}") from None
        cls = getattr(module, name, None)
        if not inspect.isclass(cls):
            raise ValueError(f"class: {where} has no class {name!r}")
        return cls

    def build(self, robot):
        """Construct the controller (``robot`` passed when the constructor takes it).

        Raises
        ------
        ValueError
            ``class: ...`` or ``options: ...`` when the class cannot be
            constructed, or the object lacks the Controller protocol.
        """
        cls = self.load()
        kwargs = dict(self.options)
        try:
            params = inspect.signature(cls).parameters
        except (TypeError, ValueError):
            params = {}
        if "robot" in params:
            kwargs["robot"] = robot
        try:
            obj = cls(**kwargs)
        except Exception as exc:  # noqa: BLE001
            raise ValueError(f"options: {cls.__name__}(**options) failed: {type(exc).__name__}: {exc}") from None
        if not (callable(obj) and callable(getattr(obj, "initial_state", None))):
            raise ValueError(f"class: {cls.__name__} needs initial_state() and __call__(t, q, qd, ref, z, h)")
        return obj
