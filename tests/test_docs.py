"""The docs cannot drift from the code: the user guide's Python blocks run, the Examples page's record matches the
examples, and the README stays a landing page that links into the docs."""
from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted([DOCS / "getting-started.md", *(DOCS / "guide").glob("*.md")])


def python_blocks(path: Path) -> list[str]:
    """The ```python blocks of a Markdown page, in order."""
    return re.findall(r"^```python\n(.*?)^```", path.read_text(), re.S | re.M)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(DOCS)))
def test_the_python_blocks_of_a_page_run_in_order(page, tmp_path):
    """Each page's blocks run as one notebook would run them, from the repository's root (they name examples/)."""
    blocks = python_blocks(page)
    if not blocks:
        pytest.skip("no Python block on this page")
    ns: dict = {"__name__": "__docs__"}
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        for i, block in enumerate(blocks):
            exec(compile(block, f"{page.name}[block {i + 1}]", "exec"), ns)
    finally:
        os.chdir(cwd)


def test_the_examples_record_covers_every_example_as_it_is_now():
    record = {e["name"]: e for e in json.loads((DOCS / "examples_run.json").read_text())["examples"]}
    tomls = sorted(p.stem for p in (ROOT / "examples").glob("*.toml"))
    assert sorted(record) == tomls, "run `python tools/run_examples.py`: the record and examples/ differ"
    for name, entry in record.items():
        for f, digest in entry["sha256"].items():
            now = hashlib.sha256((ROOT / "examples" / f).read_bytes()).hexdigest()
            assert now == digest, f"examples/{f} changed after its record: run `python tools/run_examples.py --only {name}`"
        for fig in entry["figures"]:
            assert (DOCS / "figures" / "examples" / fig).is_file(), fig
        assert entry["exit"] in (0, 4)
    every_file = {p.name for p in (ROOT / "examples").iterdir() if p.is_file()}
    assert every_file == {f for e in record.values() for f in e["files"]}, "an example file no example reads"


def test_the_readme_is_a_landing_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    assert text.startswith("# spacerobot\n\n```sh\nmake paper")  # the two set-up commands come first
    for target in re.findall(r"\]\(((?:docs/|CONTRIBUTING)[^)#]*)", text):
        assert (ROOT / target).exists(), f"README links to a missing {target}"


def test_the_docs_point_only_at_what_exists():
    """Every relative link of a docs page names a file, and a ``README "SECTION"`` reference a README heading."""
    headings = set(re.findall(r"^#+ (.+)$", (ROOT / "README.md").read_text(), re.M))
    for page in sorted([*DOCS.glob("*.md"), *(DOCS / "guide").glob("*.md")]):
        text = page.read_text()
        for target in re.findall(r"\]\(([^)#:\s]+\.md)(?:#[^)]*)?\)", text):
            assert (page.parent / target).resolve().is_file(), f"{page.relative_to(ROOT)} links to a missing {target}"
        for section in re.findall(r'README\s+"([^"]+)"', text):
            assert section in headings, f'{page.relative_to(ROOT)} points at README "{section}", which has no such section'
