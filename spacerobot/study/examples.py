"""The example studies shipped with the package, by name.

A wheel carries the repository's ``examples/`` folder as ``spacerobot/examples/``
(setup.py copies it); an editable install or a source checkout reads the
checkout's ``examples/`` in place.  An example is a TOML file there: a run
config (``spacerobot run --example NAME``) or a sweep file, one holding
``[sweep]`` (``spacerobot sweep --example NAME``).  The URDFs and the user
controller beside them are the files those TOMLs read.
"""
from __future__ import annotations

import shutil
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .output import OutputError
from .schema import ConfigError

PACKAGE = Path(__file__).resolve().parents[1]


def examples_dir() -> Path:
    """The folder holding the examples: ``spacerobot/examples`` when installed, else the checkout's ``examples``.

    Raises
    ------
    ConfigError
        Neither exists (a build that left the examples out).
    """
    for folder in (PACKAGE / "examples", PACKAGE.parent / "examples"):
        if (folder / "paper.toml").is_file():
            return folder
    raise ConfigError(f"the examples are not installed (no {PACKAGE / 'examples'}); reinstall spacerobot")


@dataclass(frozen=True)
class Example:
    """One example study.

    Attributes
    ----------
    name : str
        The TOML file's stem, the name ``--example`` takes.
    path : Path
        The TOML file.
    kind : str
        ``"run"`` (a run config) or ``"sweep"`` (a sweep file).
    summary : str
        The file's first comment line.
    """

    name: str
    path: Path
    kind: str
    summary: str

    @property
    def command(self) -> str:
        """The command that runs it."""
        return f"spacerobot {self.kind} --example {self.name}"


def _summary(text: str) -> str:
    """The first sentence of the file's opening comment."""
    words = []
    for line in text.splitlines():
        if not line.startswith("#") or not line.strip("# "):
            break
        words += line.lstrip("#").split()
    prose = " ".join(words)
    end = prose.find(". ")
    return prose[: end + 1] if end >= 0 else prose


def examples() -> list[Example]:
    """Every example, sorted by name."""
    found = []
    for path in sorted(examples_dir().glob("*.toml")):
        text = path.read_text(encoding="utf-8")
        kind = "sweep" if "sweep" in tomllib.loads(text) else "run"
        found.append(Example(path.stem, path, kind, _summary(text)))
    return found


def example(name: str, kind: str | None = None) -> Example:
    """The example called ``name``; with ``kind``, one that command runs.

    Raises
    ------
    ConfigError
        No example has that name, or it is of the other kind; the message names the right command.
    """
    known = {ex.name: ex for ex in examples()}
    found = known.get(name.removesuffix(".toml"))
    if found is None:
        raise ConfigError(f"--example {name!r}: no such example; the examples are {', '.join(sorted(known))} "
                          "(--list-examples)")
    if kind is not None and found.kind != kind:
        raise ConfigError(f"--example {name!r} is a {found.kind} file; run it with {found.command}")
    return found


def listing() -> str:
    """The examples as a table: name, kind and first comment line, one per line."""
    rows = examples()
    width = max(len(ex.name) for ex in rows)
    return "\n".join(f"{ex.name:<{width}}  {ex.kind:<5}  {ex.summary}" for ex in rows)


def _referenced(path: Path, folder: Path, found: dict[str, Path]) -> None:
    """Add to ``found`` the files in ``folder`` that the TOML ``path`` names in its values, recursively."""

    def strings(value):
        if isinstance(value, str):
            yield value
        elif isinstance(value, dict):
            for v in value.values():
                yield from strings(v)
        elif isinstance(value, list):
            for v in value:
                yield from strings(v)

    for value in strings(tomllib.loads(path.read_text(encoding="utf-8"))):
        name = value.split(":", 1)[0]  # "controller.py:Class" names the file controller.py
        candidate = folder / name
        if name and "/" not in name and name not in found and candidate.is_file():
            found[name] = candidate
            if candidate.suffix == ".toml":
                _referenced(candidate, folder, found)


def files_of(ex: Example) -> list[Path]:
    """The example's TOML and every file it reads (a sweep's base config, a URDF, a controller), sorted."""
    found = {ex.path.name: ex.path}
    _referenced(ex.path, ex.path.parent, found)
    return [found[name] for name in sorted(found)]


def copy_example(name: str, folder: Path) -> list[Path]:
    """Copy example ``name`` and the files it reads into ``folder`` (created if missing).

    Nothing is overwritten: when any of the files already exists in ``folder``, nothing is copied.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ConfigError
        An unknown name, a ``folder`` that is a file, or a file that exists already.
    OutputError
        ``folder`` cannot be written.
    """
    sources = files_of(example(name))
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"--copy-example: {folder} is not a directory")
    clashes = [src.name for src in sources if (folder / src.name).exists()]
    if clashes:
        raise ConfigError(f"--copy-example: {folder} already holds {', '.join(clashes)}; nothing copied "
                          "(existing files are never overwritten)")
    written = []
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for src in sources:
            with open(src, "rb") as fin, open(folder / src.name, "xb") as fout:  # "x": never over a file
                shutil.copyfileobj(fin, fout)
            written.append(folder / src.name)
    except OSError as exc:
        raise OutputError(f"--copy-example: cannot write {exc.filename or folder}: {exc.strerror or exc}") from None
    return written
