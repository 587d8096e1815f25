"""Pages the docs build writes from the code and from recorded results (``docs/_generated/``, not committed).

- ``api/``: one page per public module of ``spacerobot`` (autodoc of its
  public classes and functions) and an index of every name ``spacerobot``
  exports, linked to where it is documented;
- ``performance.md``: one table per ``benchmarks/results_*.json``, with the
  command and the machine that produced it;
- ``examples.md``: every file of ``examples/`` with its command, figures and
  headline numbers, from ``docs/examples_run.json`` (written by
  ``python tools/run_examples.py`` from a real run).
"""
from __future__ import annotations

import importlib
import inspect
import json
import pkgutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def public_modules() -> list[str]:
    """Every importable module of the package whose dotted path has no private part, sorted."""
    import spacerobot

    names = ["spacerobot"]
    for info in pkgutil.walk_packages(spacerobot.__path__, "spacerobot."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def _title(text: str, mark: str = "=") -> str:
    return f"{text}\n{mark * len(text)}\n"


def _summary_line(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.split("\n\n")[0].replace("\n", " ").strip()


def api_pages(out: Path) -> None:
    """``out/api/index.rst``, the exports table, and one automodule page per public module."""
    import spacerobot

    api = out / "api"
    api.mkdir(parents=True, exist_ok=True)
    modules = public_modules()
    rows = []
    for name in sorted(set(spacerobot.__all__) - {"__version__"}):
        obj = getattr(spacerobot, name)
        role = "class" if inspect.isclass(obj) else "func"
        target = f"{obj.__module__}.{obj.__qualname__}"
        rows.append(f"   * - ``spacerobot.{name}``\n     - :py:{role}:`{target}`\n     - {_summary_line(obj) or '-'}")
    index = [
        _title("API reference"),
        "Everything ``import spacerobot as sr`` exports, and where each is documented; then every public module.",
        "The shapes, units and conventions of every argument are in each object's own documentation.\n",
        ".. list-table:: ``spacerobot`` exports\n   :header-rows: 1\n   :widths: 25 35 40\n",
        "   * - name\n     - documented as\n     - summary",
        *rows,
        "",
        _title("Modules", "-"),
        ".. toctree::\n   :maxdepth: 1\n",
        *[f"   {name}" for name in modules],
        "",
    ]
    (api / "index.rst").write_text("\n".join(index))
    for name in modules:
        module = importlib.import_module(name)
        if name == "spacerobot":
            page = [_title(f"``{name}``"), _summary_line(module) + "\n", "The exports are listed in the :doc:`index`.", ""]
        elif hasattr(module, "__path__"):  # a package: its docstring; its names are documented where they are defined
            page = [_title(f"``{name}``"), f".. automodule:: {name}", "   :no-members:", ""]
        else:
            page = [_title(f"``{name}``"), f".. automodule:: {name}", "   :members:", ""]
        (api / f"{name}.rst").write_text("\n".join(page))


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return ", ".join(_fmt(float(v)) for v in value[:8]) + (" …" if len(value) > 8 else "")
    return str(value).replace("|", "\\|")


def _flatten(record: dict, prefix: str = "") -> list[tuple[str, str]]:
    rows = []
    for key, value in record.items():
        if key in ("provenance", "rows"):
            continue
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            rows += _flatten(value, path + ".")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for i, item in enumerate(value):
                rows += _flatten(item, f"{path}[{i}].")
        else:
            rows.append((path, _fmt(value)))
    return rows


def _rows_table(rows: dict) -> list[str]:
    """A per-size table (``rows``: size -> metrics) as Markdown."""
    columns = sorted({k for r in rows.values() for k, v in r.items() if not isinstance(v, (dict, list))})
    out = ["| n | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    for n, r in rows.items():
        out.append(f"| {n} | " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |")
    return out


def performance_page(out: Path) -> None:
    """``out/performance.md``: one section per ``benchmarks/results_*.json``."""
    lines = []
    for path in sorted((ROOT / "benchmarks").glob("results_*.json")):
        section = path.stem.removeprefix("results_")
        data = json.loads(path.read_text())
        body = data.get(section, data) if isinstance(data.get(section), dict) else data
        prov = data.get("provenance") or {}
        logged = _git("log", "-1", "--format=%h %cs", "--", str(path.relative_to(ROOT))).split()
        lines += [f"## `{section}`", ""]
        command = prov.get("command", f"python -m benchmarks --only {section}")
        machine = prov.get("machine") or "not recorded in the result file"
        when = prov.get("time") or (f"committed {logged[1]}" if logged else "unknown")
        commit = prov.get("commit") or (logged[0] if logged else None)
        build = f", engine build `{prov['engine_build']}`" if prov.get("engine_build") else ""
        lines += [f"*Command:* `{command}`. *Machine:* {machine}{build}. "
                  f"*Run:* {when}{f', commit {commit}' if commit else ''}.", ""]
        scalar = _flatten(body)
        if scalar:
            lines += ["| quantity | value |", "|---|---|", *[f"| `{k}` | {v} |" for k, v in scalar], ""]
        for key, value in body.items():
            if isinstance(value, dict) and isinstance(value.get("rows"), dict):
                lines += [f"Per size, `{key}.rows`:", "", *_rows_table(value["rows"]), ""]
        if isinstance(body.get("rows"), dict):
            lines += ["Per size:", "", *_rows_table(body["rows"]), ""]
    (out / "performance.md").write_text("\n".join(lines) + "\n")


def examples_page(out: Path) -> None:
    """``out/examples.md`` from ``docs/examples_run.json``."""
    record = json.loads((ROOT / "docs" / "examples_run.json").read_text())
    lines = []
    for ex in record["examples"]:
        lines += [f"## `{ex['name']}` ({ex['kind']})", "", ex["summary"], "", "```sh", ex["command"], "```", ""]
        lines += [f"Files: {', '.join(f'`examples/{f}`' for f in ex['files'])}. Exit status {ex['exit']}"
                  f" ({ex['wall_s']:.1f} s).", ""]
        if ex.get("headline"):
            cases = list(ex["headline"])
            metrics = list(ex["headline"][cases[0]])
            lines += ["| metric | " + " | ".join(cases) + " |", "|---" * (len(cases) + 1) + "|"]
            for m in metrics:
                lines.append(f"| {m} | " + " | ".join(_fmt(ex["headline"][c].get(m)) for c in cases) + " |")
            lines.append("")
        for fig in ex.get("figures", []):
            lines += [f"![{ex['name']}: {fig}](figures/examples/{fig})", ""]
    (out / "examples.md").write_text("\n".join(lines) + "\n")


def write_all(docs: Path) -> None:
    """Write every generated page under ``docs/_generated``."""
    out = docs / "_generated"
    out.mkdir(exist_ok=True)
    api_pages(out)
    performance_page(out)
    examples_page(out)
