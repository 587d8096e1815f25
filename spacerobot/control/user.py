"""Your own controller, named in the config: ``[controller] type = "python"``, ``class = "file.py:Class"``.

The class follows :class:`spacerobot.control.protocols.Controller` (``initial_state()``
and ``__call__(t, q, qd, ref, z, h) -> (u, z_next)``); it is constructed with
the ``[controller.options]`` table as keyword arguments, plus ``robot`` (the
controller's model, a :class:`~spacerobot.model.robot.Robot`) when its
constructor takes a parameter of that name.  The compiled engine calls it once
per control period from the C loop (see :mod:`spacerobot.sim.engine`).
``examples/pd_controller.py`` is a complete example.

User code never decides how a run ends (docs/guide/reliability.md): whatever a
controller raises -- ``SystemExit`` from ``sys.exit`` included --, a return
that is not ``(u, z_next)`` with ``u`` of shape ``(n,)``, or a failing
``initial_state()`` is a :class:`ControllerError`, which both loops turn
into ``status = "controller_error"`` (exit 6) with one line naming the class,
the method and the time.  Only :class:`KeyboardInterrupt` and
``spacerobot._validate.Interrupt`` (SIGTERM, a sweep's stop) pass
through.  The same holds for importing and constructing the class, which is
a bad ``controller.class`` / ``controller.options`` (exit 2).
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validate import Interrupt, one_line, show

PASS_THROUGH = (KeyboardInterrupt, Interrupt)
"""Exceptions that are not an error of the user's code when they come out of it."""
MAX_SOURCE_BYTES = 16 << 20
"""A controller source file larger than this is refused (it is not read)."""


class ControllerError(Exception):
    """A user controller failed: it raised, or returned something other than the protocol asks.

    Attributes
    ----------
    cls : str
        The controller's class name.
    method : str
        ``"__call__"`` or ``"initial_state"``.
    t : float
        Time of the failing call [s].
    what : str
        What was wrong, one line.
    rows : int
        Rows of the run recorded before it (set by the loop that stopped).
    """

    def __init__(self, cls: str, method: str, t: float, what: str):
        self.cls, self.method, self.t, self.what, self.rows = cls, method, float(t), what, 0
        super().__init__(one_line(f"controller error: {cls}.{method} at t = {self.t:.6g} s {what}"))


def _raised(exc: BaseException) -> str:
    text = f"raised {type(exc).__name__}"
    if str(exc):
        text += f": {exc}"
    if isinstance(exc, SystemExit):
        text += " (a controller does not end the run; sys.exit is an error of the controller)"
    return text


def _state_ok(z) -> bool:
    if z is None:
        return True
    try:
        np.asarray(z, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def initial_state(controller):
    """``controller.initial_state()``, checked.

    Returns
    -------
    object
        The state as returned (``None`` or anything ``numpy`` reads as numbers).

    Raises
    ------
    ControllerError
        It raised or returned something that is not numbers.
    """
    name = type(controller).__name__
    try:
        z = controller.initial_state()
    except PASS_THROUGH:
        raise
    except BaseException as exc:  # noqa: BLE001 - user code: SystemExit included
        raise ControllerError(name, "initial_state", 0.0, _raised(exc)) from None
    if not _state_ok(z):
        raise ControllerError(name, "initial_state", 0.0, f"returned {show(z)[:80]}, which is not numbers")
    return z


def checked_call(controller, n_joints: int, t: float, q, qd, ref, z, h: float):
    """One call ``controller(t, q, qd, ref, z, h)`` with its return checked (both loops use this).

    Parameters
    ----------
    controller : object
        The Controller protocol.
    n_joints : int
        ``u`` must have shape ``(n_joints,)``.
    t, q, qd, ref, z, h
        The call's arguments.

    Returns
    -------
    u : ndarray, shape (n_joints,), [N m]
    z_next : object
        As returned.

    Raises
    ------
    ControllerError
        Naming the class, ``__call__``, ``t`` and what was wrong.
    """
    try:
        out = controller(t, q, qd, ref, z, h)
    except PASS_THROUGH:
        raise
    except BaseException as exc:  # noqa: BLE001 - user code: SystemExit included
        raise ControllerError(type(controller).__name__, "__call__", t, _raised(exc)) from None
    return check_return(controller, out, n_joints, t)


def checked_parts(controller, n_joints: int, t: float):
    """The controller's ``last_parts`` as an array of shape (4, n_joints), ``None`` without them (both loops).

    Raises
    ------
    ControllerError
        ``last_parts`` is not numbers that broadcast to ``(4, n_joints)``
        (``u_eq, u_sw, s, sigma`` per joint).
    """
    try:
        lp = getattr(controller, "last_parts", None)
    except PASS_THROUGH:
        raise
    except BaseException as exc:  # noqa: BLE001 - a user property
        raise ControllerError(type(controller).__name__, "last_parts", t, _raised(exc)) from None
    if lp is None:
        return None
    try:
        return np.array(np.broadcast_to(np.asarray(lp, dtype=float), (4, n_joints)), dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(type(controller).__name__, "last_parts", t,
                              f"is {show(lp)[:60]}, not numbers of shape (4, {n_joints}) (u_eq, u_sw, s, sigma)") from None


def check_return(controller, out, n_joints: int, t: float):
    """``(u, z_next)`` of a controller's return value, or :class:`ControllerError` saying what is wrong."""
    def bad(what):
        return ControllerError(type(controller).__name__, "__call__", t, what)

    if not isinstance(out, (tuple, list)) or len(out) != 2:
        got = "None" if out is None else (f"a {type(out).__name__} of length {len(out)}"
                                          if isinstance(out, (tuple, list)) else f"{type(out).__name__} {show(out)[:60]}")
        raise bad(f"returned {got}; expected a tuple (u, z_next)")
    try:
        u = np.asarray(out[0], dtype=float)
    except (TypeError, ValueError):
        raise bad(f"returned u = {show(out[0])[:60]}, which is not numbers") from None
    if u.shape != (n_joints,):
        raise bad(f"returned u of shape {u.shape}; expected ({n_joints},), one torque per joint")
    if not _state_ok(out[1]):
        raise bad(f"returned z_next = {show(out[1])[:60]}, which is not numbers")
    return u, out[1]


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
            size = self.file.stat().st_size
            if size > MAX_SOURCE_BYTES:
                raise ValueError(f"class: {self.file} is {size} bytes, over the {MAX_SOURCE_BYTES >> 20} MiB limit "
                                 "of a controller source file")
            mod_name = f"spacerobot_user_{abs(hash(str(self.file)))}"
            module = sys.modules.get(mod_name)
            if module is None:
                loader = importlib.util.spec_from_file_location(mod_name, self.file)
                module = importlib.util.module_from_spec(loader)
                try:
                    loader.loader.exec_module(module)
                except PASS_THROUGH:
                    raise
                except BaseException as exc:  # noqa: BLE001 - user code (SystemExit too): report, do not crash
                    raise ValueError(f"class: importing {self.file} failed: {type(exc).__name__}: {exc}") from None
                sys.modules[mod_name] = module
        else:
            try:
                module = importlib.import_module(where)
            except PASS_THROUGH:
                raise
            except BaseException as exc:  # noqa: BLE001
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
        except PASS_THROUGH:
            raise
        except BaseException as exc:  # noqa: BLE001
            raise ValueError(f"options: {cls.__name__}(**options) failed: {type(exc).__name__}: {exc}") from None
        if not (callable(obj) and callable(getattr(obj, "initial_state", None))):
            raise ValueError(f"class: {cls.__name__} needs initial_state() and __call__(t, q, qd, ref, z, h)")
        return obj
