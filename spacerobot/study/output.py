"""Output directories that never lose a user's files.

The rule (docs/guide/outputs.md, ``--help``), checked before anything runs:

- DIR does not exist: it is created atomically.
- DIR is a previous spacerobot output -- it holds the marker file
  :data:`MARKER`, which only spacerobot writes, and nothing besides the files
  that marker lists (and the marker's own temporary ``.spacerobot-output.tmp-*``)
  -- it is replaced atomically.
- DIR is anything else (holds other files, is the config's own folder or a
  parent of it, is the working directory, the home directory or ``/``): the
  run is refused with :class:`OutputError` and nothing is touched.  An empty
  directory that is none of the protected ones is used as if new.

The rule covers the whole tree: every folder spacerobot writes inside DIR
(a sweep's ``chunks/`` and ``timeseries/``) holds its own :data:`MARKER`, a
journal listing the names written there (appended *before* each file is
written), and a folder holding a name its journal does not list is refused
like the top level.  spacerobot's temporary files are named
``.spacerobot-output.tmp-*`` wherever they are.

Results are assembled in a temporary sibling named
``.<DIR name>.spacerobot-partial-<pid>-<random>`` and renamed into place.  A
SIGKILL can leave such a sibling behind; the next run into the same DIR
removes the stale ones (those whose process is gone).

While a run or sweep uses DIR it holds :class:`OutputLock`, an advisory
``flock`` on the sibling file ``.<DIR name>.spacerobot-lock`` that records its
pid: a second run into the same DIR is refused naming that pid.  The kernel
drops the lock when its process dies, so a lock file left by a killed run is
simply taken over.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import secrets
import shutil
import signal
import tempfile
import time
from pathlib import Path

MARKER = ".spacerobot-output"
"""Name of the marker file in every directory spacerobot writes."""

PARTIAL_TAG = "spacerobot-partial"
OLD_TAG = "spacerobot-old"
LOCK_TAG = "spacerobot-lock"
JOURNAL_HEADER = "spacerobot-journal 1"
"""First line of the :data:`MARKER` journal of a folder inside an output."""


class OutputError(Exception):
    """The output directory cannot be used or written; nothing was touched."""


def _is_within(inner: Path, outer: Path) -> bool:
    """``inner`` equals ``outer`` or lies below it (both resolved)."""
    return inner == outer or outer in inner.parents


def _marker_files(out: Path) -> set[str] | None:
    """The file names a previous run's marker lists, or ``None`` without a valid marker."""
    marker = out / MARKER
    if not marker.is_file() or marker.is_symlink():
        return None
    try:
        data = json.loads(marker.read_text())
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) else None
    if data.get("tool") != "spacerobot" or not isinstance(files, list):
        return None
    return {str(f) for f in files}


def check_output_dir(out: Path, protect: tuple[Path, ...] = ()) -> None:
    """Refuse an output directory that spacerobot may not replace.

    Parameters
    ----------
    out : Path
        The requested output directory.
    protect : tuple of Path
        Files the run reads (its config, a base config, a URDF): ``out`` may
        not be their folder or any parent of it.

    Raises
    ------
    OutputError
        One line naming ``out`` and saying why.  Nothing has been touched.
    """
    if out.is_symlink():
        raise OutputError(f"output directory {out} is a symbolic link; name a real directory")
    if out.exists() and not out.is_dir():
        raise OutputError(f"output path {out} exists and is not a directory")
    target = out.resolve()
    protected = {Path("/").resolve(): "the root directory", Path.home().resolve(): "your home directory",
                 Path.cwd().resolve(): "the working directory"}
    for place, what in protected.items():
        if _is_within(place, target):
            raise OutputError(f"output directory {out} is {what} or a parent of it; name a new directory for the results")
    for f in protect:
        if _is_within(Path(f).resolve().parent, target):
            raise OutputError(
                f"output directory {out} holds the input file {f}; name a new directory for the results"
            )
    if not out.exists():
        return
    try:
        entries = sorted(p.name for p in out.iterdir())
    except OSError as exc:
        raise OutputError(f"cannot read output directory {out}: {exc.strerror or exc}") from None
    if not entries:
        return
    listed = _marker_files(out)
    if listed is None:
        raise OutputError(
            f"output directory {out} exists and was not written by spacerobot (no {MARKER} marker); "
            "name a new directory, or remove it yourself"
        )
    foreign = [e for e in entries if not e.startswith(MARKER) and e not in listed]
    if foreign:
        raise OutputError(
            f"output directory {out} holds {foreign[0]!r}, which spacerobot did not write; "
            "move it away or name a new directory"
        )
    _check_tree(out, out, entries)


def _journal_names(folder: Path) -> set[str] | None:
    """The names a folder's journal lists, or ``None`` without a valid journal."""
    journal = folder / MARKER
    if not journal.is_file() or journal.is_symlink():
        return None
    try:
        text = journal.read_text()
    except (OSError, UnicodeDecodeError):
        return None
    lines = text.split("\n")
    if lines[0] != JOURNAL_HEADER:
        return None
    return set(lines[1:-1])  # the last piece is "" or a torn append, whose file was never written


def _check_tree(out: Path, folder: Path, entries: list[str]) -> None:
    """The whole-tree part of the rule: no symbolic link, and every sub-folder journals what it holds."""
    for name in entries:
        path = folder / name
        rel = path.relative_to(out)
        if path.is_symlink():
            raise OutputError(
                f"output directory {out} holds the symbolic link {str(rel)!r}, which spacerobot did not write; "
                "move it away or name a new directory"
            )
        if name.startswith(MARKER) or not path.is_dir():
            continue
        try:
            inner = sorted(p.name for p in path.iterdir())
        except OSError as exc:
            raise OutputError(f"cannot read {path}: {exc.strerror or exc}") from None
        if not inner:
            continue
        listed = _journal_names(path)
        foreign = [e for e in inner if not e.startswith(MARKER) and (listed is None or e not in listed)]
        if foreign:
            raise OutputError(
                f"output directory {out} holds {str(rel / foreign[0])!r}, which spacerobot did not write; "
                "move it away or name a new directory"
            )
        _check_tree(out, path, inner)


def journal_add(folder: Path, names) -> None:
    """List ``names`` in the journal of ``folder`` (created if missing) before they are written.

    Appending is O(1) per name, so a sweep's thousands of chunks cost nothing
    here; :func:`check_output_dir` reads the journal back.
    """
    journal = Path(folder) / MARKER
    new = not journal.exists()
    with open(journal, "a") as f:
        f.write((JOURNAL_HEADER + "\n" if new else "") + "".join(f"{n}\n" for n in names))


def make_folder(out: Path, name: str) -> Path:
    """Create the folder ``out/name`` of a committed output, listed in its marker, with an empty journal."""
    extend_marker(out, [name])
    folder = Path(out) / name
    folder.mkdir(exist_ok=True)
    if not (folder / MARKER).exists():
        journal_add(folder, [])
    return folder


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``path`` through ``.spacerobot-output.tmp-*`` in its folder and ``os.replace``.

    The file is complete or absent: any failure (a full disk, an interruption)
    removes the temporary file and re-raises.
    """
    path = Path(path)
    tmp = temp_name(path)
    if isinstance(data, str):
        data = data.encode()
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def temp_name(path: Path) -> Path:
    """A temporary name next to ``path`` that the output rule counts as spacerobot's own (ends with its name)."""
    path = Path(path)
    return path.with_name(f"{MARKER}.tmp-{os.getpid()}-{secrets.token_hex(4)}-{path.name}")


class OutputLock:
    """An advisory lock on an output directory, held while a run or sweep uses it.

    ``flock`` on the sibling ``.<DIR name>.spacerobot-lock`` (created if
    missing), which holds the owner's pid.  The kernel releases it when the
    owner dies, so a lock file left by a killed run is taken over.

    Parameters
    ----------
    out : Path
        The output directory (it need not exist; its parent is created).

    Raises
    ------
    OutputError
        Another process holds the lock (the message names its pid), or the
        lock file cannot be created.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        self.path = self.out.parent / f".{self.out.name}.{LOCK_TAG}"
        self.fd = None
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            while self.fd is None:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError as exc:
                    if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                        os.close(fd)
                        raise
                    holder = os.read(fd, 64).decode(errors="replace").strip()
                    os.close(fd)
                    raise OutputError(
                        f"output directory {self.out} is in use by another spacerobot run (pid "
                        f"{holder if holder.isdigit() else 'unknown'}, lock {self.path}); wait for it to end "
                        "or name another directory"
                    ) from None
                try:  # the holder may have removed the file between our open and flock: lock the one in place
                    same = os.path.samestat(os.fstat(fd), os.stat(self.path, follow_symlinks=False))
                except FileNotFoundError:
                    same = False
                if not same:
                    os.close(fd)
                    continue
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self.fd = fd
        except OSError as exc:
            raise OutputError(f"cannot write output directory {self.out}: {exc.strerror or exc} "
                              f"(making its lock file {self.path.name})") from None

    def release(self) -> None:
        """Remove the lock file and drop the lock (safe to call twice)."""
        if self.fd is not None:
            try:
                self.path.unlink(missing_ok=True)
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_siblings(out: Path) -> list[Path]:
    """Remove temporary siblings of ``out`` left by killed runs; returns what was removed.

    Only directories named by this module (``.<name>.spacerobot-partial-<pid>-*``
    or ``.<name>.spacerobot-old-<pid>-*``) whose process no longer runs are removed.
    """
    removed = []
    if not out.parent.is_dir():
        return removed
    for tag in (PARTIAL_TAG, OLD_TAG):
        for p in out.parent.glob(f".{out.name}.{tag}-*"):
            rest = p.name[len(f".{out.name}.{tag}-"):]
            pid = rest.split("-", 1)[0]
            if not pid.isdigit() or not p.is_dir() or p.is_symlink():
                continue
            if int(pid) != os.getpid() and _pid_alive(int(pid)):
                continue
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def extend_marker(out: Path, names=(), provenance: dict | None = None) -> None:
    """List more files in the marker of a committed output directory, atomically.

    An output that grows after :meth:`OutputDir.commit` (a sweep appending
    chunks) calls this *before* writing each new top-level file, so the marker
    always lists every file in ``out`` and :func:`check_output_dir` accepts it.

    Parameters
    ----------
    out : Path
        A directory holding a valid marker.
    names : iterable of str
        Top-level file or folder names about to be written.
    provenance : dict, optional
        Replaces the marker's provenance.
    """
    marker = Path(out) / MARKER
    data = json.loads(marker.read_text())
    data["files"] = sorted(set(data["files"]) | {str(n) for n in names})
    if provenance is not None:
        data["provenance"] = provenance
    # the temporary name starts with MARKER, which check_output_dir counts as spacerobot's own
    tmp = marker.with_name(f"{MARKER}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, marker)


def read_marker(out: Path) -> dict | None:
    """The marker of ``out`` as a dict (``tool``, ``files``, ``provenance``), or ``None`` without a valid one."""
    if _marker_files(Path(out)) is None:
        return None
    return json.loads((Path(out) / MARKER).read_text())


class OutputDir:
    """A result directory assembled in a temporary sibling and committed atomically.

    Parameters
    ----------
    out : Path
        Final directory.  :func:`check_output_dir` must have accepted it.

    Attributes
    ----------
    tmp : Path
        Where to write files until :meth:`commit`.

    Examples
    --------
    >>> check_output_dir(out, protect=(config_path,))        # doctest: +SKIP
    >>> od = OutputDir(out)                                   # doctest: +SKIP
    >>> try:
    ...     (od.tmp / "summary.json").write_text("{}")
    ...     od.commit(provenance)
    ... finally:
    ...     od.discard()
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        self.committed = False
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_siblings(self.out)
            self.tmp = Path(
                tempfile.mkdtemp(prefix=f".{self.out.name}.{PARTIAL_TAG}-{os.getpid()}-", dir=self.out.parent)
            )
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self.tmp, 0o777 & ~umask)  # mkdtemp's 0700 would hide the results from the user's group
        except OSError as exc:
            raise OutputError(f"cannot write output directory {out}: {exc.strerror or exc}") from None

    def commit(self, provenance: dict) -> None:
        """Write the marker and atomically put the assembled directory in place of ``out``."""
        files = sorted(p.name for p in self.tmp.iterdir())
        for folder in sorted(p for p in self.tmp.rglob("*") if p.is_dir() and not p.is_symlink()):
            if not (folder / MARKER).exists():
                journal_add(folder, sorted(p.name for p in folder.iterdir()))
        marker = {"tool": "spacerobot", "written_at_unix_s": time.time(), "files": files, "provenance": provenance}
        (self.tmp / MARKER).write_text(json.dumps(marker, indent=2) + "\n")
        old = None
        # the swap runs with SIGINT/SIGTERM held back, so an interruption never leaves DIR missing
        held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            if self.out.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.{OLD_TAG}-{os.getpid()}-", dir=self.out.parent))
                os.rename(self.out, old / self.out.name)
            os.rename(self.tmp, self.out)
            self.committed = True
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def discard(self) -> None:
        """Remove the temporary sibling if it was not committed (safe to call twice)."""
        if not self.committed and self.tmp.exists():
            shutil.rmtree(self.tmp, ignore_errors=True)
