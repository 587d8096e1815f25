"""The package, its docs and its examples cite only what a user of this repository has.

A comment, docstring, message or document may point at docs/theory.md (its
sections and equation numbers), the other files under docs/, the README or
another file of the repository; it may not point at notes that stay behind
with the developers: spec files outside the repository (``paper.md``,
``beyond.md``, anything under a ``shared/`` directory), scratch scripts under
``/tmp``, issue numbers, commit hashes or dates.  Each is a regular expression
below, tuned so that what legitimately occurs does not match (see
:func:`test_the_patterns_match_what_they_are_meant_to`, which also shows that
the test can fail).

The README and CONTRIBUTING.md are covered too.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCOPES = ("spacerobot", "derive", "docs", "examples", "benchmarks", "tools", "README.md", "CONTRIBUTING.md")
"""Directories (walked) and files scanned, relative to the repository root."""

TEXT_SUFFIXES = frozenset({
    ".md", ".rst", ".txt", ".toml", ".py", ".pyx", ".pxd", ".pyi", ".in", ".c", ".h", ".cpp",
    ".urdf", ".xml", ".json", ".cfg", ".ini", ".yaml", ".yml",
})
"""Text files; images (docs/figures) and compiled objects are skipped by suffix."""

SKIP_DIRS = frozenset({"__pycache__", "_build", "_generated", ".ruff_cache", ".pytest_cache"})
"""Never scanned: caches, built documentation (docs/_build) and the pages the docs build generates
(docs/_generated: made from the scanned sources; the performance page's provenance line holds dates and commits)."""

PATTERNS = {
    # The spec files the project was developed against; they are not in the repository.
    "spec file": re.compile(r"\b(?:beyond|paper)\.md\b"),
    # A shared directory outside the repository (/work/shared/spec/..., shared/notes, ...).
    "shared/ path": re.compile(r"\bshared/"),
    # Scratch scripts and their output.
    "/tmp path": re.compile(r"/tmp/"),
    # "issue 14", "issue #20", "issues #11", "Issue 7 §6", ".../issues/12".
    "issue number": re.compile(r"\b[Ii]ssues?[ /]?#?\d+"),
    # "(#9)", "PR #12": a # right before 1-3 digits that end there.  Not after a word character or
    # "&" (URL fragments, HTML entities such as &#39;), not before a letter or digit (CSS colours such
    # as #3a3 or #333333 and hex literals end otherwise), and never "# 1" (a space: comments, list markers).
    # A three-digit all-decimal colour (#333) would be flagged: write it as #333333.
    "issue reference": re.compile(r"(?<![\w&])#\d{1,3}(?![0-9A-Za-z])"),
    # A commit hash: 7-40 lowercase hex characters between word boundaries, at least one digit and one
    # letter a-f.  A 64-character SHA-256 digest is longer than 40 and so never matches; the generated
    # kernels' headers, which hold such digests, are not in the scanned directories anyway.
    "commit hash": re.compile(r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b"),
    # A calendar date, as a log entry or a measurement's time stamp writes it.
    "date": re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b"),
}

MD_FILES_OF_THE_TOOL = frozenset({"comparison.md", "report.md"})
"""Markdown files the tool writes into a run's or a sweep's output directory (not repository files)."""

MD_REFERENCE = re.compile(r"(?<![\w./-])[\w./-]*\w\.md\b")
"""A file name ending in ``.md``: it must name a file of the repository (or one of MD_FILES_OF_THE_TOOL)."""

EXCEPTIONS: tuple[tuple[str, str, str], ...] = ()
"""``(path relative to the root, pattern name, reason)``: a match that must stay.  Empty."""

PROVENANCE = re.compile(r'^\s*"(?:time|commit)": ')
"""A benchmark result's provenance lines (``benchmarks/results_*.json``, ``"time"`` and ``"commit"`` of its
``provenance`` record): the one place a date and a commit belong, shown as the performance page's provenance line."""


def files_of(scope: str) -> list[Path]:
    """The text files of one scope, sorted."""
    top = ROOT / scope
    if top.is_file():
        return [top]
    if not top.is_dir():
        return []
    return sorted(p for p in top.rglob("*")
                  if p.is_file() and p.suffix in TEXT_SUFFIXES and not SKIP_DIRS.intersection(p.relative_to(ROOT).parts))


def repository_md_names() -> frozenset[str]:
    """Base names of the Markdown files in the repository (README.md, docs/*.md, ...)."""
    names = {p.name for scope in SCOPES for p in files_of(scope) if p.suffix == ".md"}
    return frozenset(names | {p.name for p in ROOT.glob("*.md")})


def findings(path: Path, md_names: frozenset[str], exceptions=None) -> list[str]:
    """``path:line: pattern: text`` for every match in one file, the ``exceptions`` (default EXCEPTIONS) left out."""
    rel = path.relative_to(ROOT).as_posix()
    allowed = {name for f, name, _ in (EXCEPTIONS if exceptions is None else exceptions) if f == rel}
    out = []
    results = path.parent.name == "benchmarks" and path.name.startswith("results_") and path.suffix == ".json"
    for lineno, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        for name, pattern in PATTERNS.items():
            if results and name in ("date", "commit hash") and PROVENANCE.match(line):
                continue
            if name not in allowed:
                out += [f"{rel}:{lineno}: {name}: {m.group(0)!r} in {line.strip()[:160]!r}" for m in pattern.finditer(line)]
        if "missing .md file" not in allowed:
            for m in MD_REFERENCE.finditer(line):
                base = m.group(0).rsplit("/", 1)[-1]
                if base not in md_names and base not in MD_FILES_OF_THE_TOOL:
                    out.append(f"{rel}:{lineno}: missing .md file: {m.group(0)!r} in {line.strip()[:160]!r}")
    return out


@pytest.mark.parametrize("scope", [
    *SCOPES[:-1],
    "README.md",
])
def test_no_citation_of_what_the_user_does_not_have(scope):
    files = files_of(scope)
    assert files, f"nothing to scan under {scope}"
    md_names = repository_md_names()
    found = [f for p in files for f in findings(p, md_names)]
    assert not found, (f"{len(found)} reference(s) to what a user of the repository does not have; cite "
                       "docs/theory.md (section, equation) instead, or say it in words:\n" + "\n".join(found))


def test_the_exceptions_are_explained_and_still_needed():
    md_names = repository_md_names()
    for rel, name, reason in EXCEPTIONS:
        assert name in PATTERNS or name == "missing .md file", (rel, name)
        assert len(reason.split()) >= 3, f"{rel}: give a reason for the {name} exception"
        hits = [f for f in findings(ROOT / rel, md_names, exceptions=()) if f": {name}: " in f]
        assert hits, f"{rel}: the {name} exception matches nothing any more; remove it"


MUST_MATCH = {
    "spec file": ["see beyond.md §B6", "(paper.md §8.4)", "/work/shared/spec/paper.md"],
    "shared/ path": ["/work/shared/spec/beyond.md", "shared/notes.txt"],
    "/tmp path": ["script /tmp/e20e4/compare.py", "`/tmp/ovh31.py`"],
    "issue number": ["issue 14 §1", "(issue #20)", "Issues #11", "issue19", "github.com/o/r/issues/12"],
    "issue reference": ["(#9)", "PR #12 fixed it", "see #3.", "#20:"],
    "commit hash": ["merged in 0a61a9d", "commit 1e0c6ae4b2", "a230eb7d9c0f1e2a3b4c5d6e7f8091a2b3c4d5e6"],
    "date": ["(2026-12-16, load 1.6)", "on 2025-01-09"],
}
MUST_NOT_MATCH = {
    "spec file": ["docs/theory.md §10", "docs/config.md", "comparison.md"],
    "shared/ path": ["the shared memory", "shared_objects/"],
    "/tmp path": ["tmp_path / 'out'", "a temporary file"],
    "issue number": ["this issues a warning", "Issue a ``UserWarning``", "tissue 3"],
    "issue reference": ["# 1. first item", "color '#3a3'", "color='#333333'", "&#39;", "page#12", "#0x1f"],
    "commit hash": ["0x7ff0000000000000", "deadbeef", "1234567", "e" * 9, "ab" * 32,
                    "sha256 1e8b28fd8b5111b1246781ae7629fd9b34e1c18fa20d04798b81d5a26b2f94f8"],
    "date": ["2026", "eq. (20)-(26)", "1e-12", "2026-13-45"],
}


def test_the_patterns_match_what_they_are_meant_to():
    for name, samples in MUST_MATCH.items():
        for s in samples:
            assert PATTERNS[name].search(s), f"{name} misses {s!r}"
    for name, samples in MUST_NOT_MATCH.items():
        for s in samples:
            assert not PATTERNS[name].search(s), f"{name} flags {s!r}"
    md = frozenset({"README.md", "theory.md", "config.md"})
    assert MD_REFERENCE.findall("see STYLE.md and docs/theory.md") == ["STYLE.md", "docs/theory.md"]
    assert [m for m in MD_REFERENCE.findall("STYLE.md, README.md, comparison.md")
            if m.rsplit("/", 1)[-1] not in md | MD_FILES_OF_THE_TOOL] == ["STYLE.md"]


def test_a_file_with_a_citation_fails(tmp_path, monkeypatch):
    """The scan itself finds a planted citation (so a clean tree passes because it is clean)."""
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text('"""Lie-group RK4 (beyond.md §B6, issue #20)."""\nx = 1  # ok\n')
    (tmp_path / "pkg" / "b.md").write_text("See STYLE.md, measured 2026-12-16 at 0a61a9d.\n")
    (tmp_path / "pkg" / "c.png").write_bytes(b"beyond.md")
    found = [f for p in files_of("pkg") for f in findings(p, repository_md_names())]
    kinds = sorted(f.split(": ")[1] for f in found)
    assert kinds == ["commit hash", "date", "issue number", "issue reference", "missing .md file",
                     "missing .md file", "spec file"], found  # beyond.md is both
