"""The chunk store: each finished chunk written atomically to ``DIR/chunks/``, read back and checked on ``--resume``."""
from __future__ import annotations

import json
import json.encoder
import string
from pathlib import Path



CHUNKS = "chunks"


# ---------------------------------------------------------------- results
_STR_TEXT = json.encoder.encode_basestring_ascii
"""``json.dumps`` of a str (its default ``ensure_ascii`` form)."""


_KEY_TEXT: dict[str, str] = {}
"""``json.dumps(key)`` of the summary keys seen (a few dozen, the same for every case)."""


class SortedJSON(str):
    """``json.dumps(table, sort_keys=True)`` of a summary table (a dict), the text ``results.csv`` writes
    in its ``"json"`` column: :func:`record_line` hands it over with the float texts."""

    __slots__ = ()


def _table_texts(table: dict) -> tuple[str | None, str | None]:
    """``(json.dumps(table), json.dumps(table, sort_keys=True))`` from one ``repr`` per float, for a table of
    str keys to finite floats and ``None`` (a model's relative differences); ``(None, None)`` for any other."""
    items = []
    for k, v in table.items():
        if type(v) is float:
            text = repr(v)
            if "n" in text:  # nan, inf: json.dumps writes NaN, Infinity
                return None, None
        elif v is None:
            text = "null"
        else:
            return None, None
        if type(k) is not str:
            return None, None
        items.append((k, f"{_STR_TEXT(k)}: {text}"))
    return ("{" + ", ".join([t for _, t in items]) + "}",
            "{" + ", ".join([t for _, t in sorted(items)]) + "}")  # the keys are distinct: sorted by key alone


def record_line(rec: dict, texts: dict | None = None) -> str:
    """One chunk line of a case record: the text of ``json.dumps(rec)``, each float of ``rec["summary"]``
    converted to its ``repr`` once.

    Parameters
    ----------
    rec : dict
        ``{"id": ..., "summary": {...}}`` (keys in their order; other values go through ``json.dumps``).
    texts : dict, optional
        Filled with ``{summary key: repr text}`` (a list of texts for a vector) of each finite float and
        vector of finite floats, the cells ``results.csv`` writes for them (``csv.writer`` writes a
        float as its ``repr``), so the row does not convert them again; and for a table of str keys to
        finite floats and ``None``, its :class:`SortedJSON` (the ``"json"`` cell), from the same reprs.

    Returns
    -------
    str
        Equal to ``json.dumps(rec)`` (tests/test_sweep_fast.py).
    """
    parts = []
    for k, v in rec.items():
        if k != "summary" or type(v) is not dict:
            parts.append(f"{json.dumps(k)}: {json.dumps(v)}")
            continue
        items = []
        for sk, sv in v.items():
            kt = _KEY_TEXT.get(sk)
            if kt is None:
                kt = _KEY_TEXT[sk] = json.dumps(sk)
            text = cell = None  # the value's JSON text and, for a float or a vector of them, its CSV text
            if type(sv) is list:
                try:
                    cell = list(map(float.__repr__, sv))  # a TypeError for an element that is not a float
                except TypeError:
                    cell = None
                text = None if cell is None else f"[{', '.join(cell)}]"
            elif type(sv) is float:
                cell = text = repr(sv)
            elif type(sv) is str:
                text = _STR_TEXT(sv)
            elif type(sv) is dict:
                text, table = _table_texts(sv)
                if table is not None and texts is not None:
                    texts[sk] = SortedJSON(table)
            # a finite float's repr never holds an "n"; nan and inf do (json.dumps writes NaN, Infinity)
            if text is None or (cell is not None and "n" in text):
                text, cell = json.dumps(sv), None
            items.append(f"{kt}: {text}")
            if cell is not None and texts is not None:
                texts[sk] = cell
        parts.append(f"{json.dumps(k)}: {{{', '.join(items)}}}")
    return "{" + ", ".join(parts) + "}"


ID_CHARS = frozenset(string.digits + "abcdef")
CHUNK_END = "chunk_end"


def _chunk_records(text: str, stem: str) -> tuple[dict, str | None]:
    """The ``{id: summary}`` of one chunk file's text, or ``({}, why)`` when it is damaged.

    A chunk is one line per case and a last line ``{"chunk_end": n}``.  It is
    damaged when a line is not JSON or not ``{"id": 16 hex digits, "summary":
    {"status": ..., ...}}``, when the last line is missing or counts another
    number of cases (it was cut), when its first id is not its name, or when
    it repeats an id.  Ids that are not in the sweep are kept, for the caller to
    refuse.
    """
    lines = text.split("\n")
    if lines[-1] != "":
        return {}, "it is truncated"
    out, end = {}, None
    for i, line in enumerate(lines[:-1], 1):
        if end is not None:
            return {}, f"line {i} follows the chunk's last line"
        try:
            rec = json.loads(line)
        except ValueError:
            return {}, f"line {i} is not JSON"
        if isinstance(rec, dict) and CHUNK_END in rec:
            end = rec[CHUNK_END]
            continue
        cid = rec.get("id") if isinstance(rec, dict) else None
        summary = rec.get("summary") if isinstance(rec, dict) else None
        if not (isinstance(cid, str) and len(cid) == 16 and set(cid) <= ID_CHARS and isinstance(summary, dict)
                and isinstance(summary.get("status"), str)):
            return {}, f"line {i} is not a case record"
        if not out and cid != stem:
            return {}, f"its first case id {cid} is not its name"
        if cid in out:
            return {}, f"case id {cid} appears twice"
        out[cid] = summary
    if end is None:
        return {}, "it is truncated"
    if not out or end != len(out) or isinstance(end, bool):
        return {}, f"it holds {len(out)} case(s) but its last line counts {end!r}"
    return out, None


def read_chunks(out: Path) -> dict[str, dict]:
    """Summaries of the intact chunks in ``out/chunks``: ``{case id: summary}`` (see :func:`scan_chunks`)."""
    return scan_chunks(out)[0]


def scan_chunks(out: Path) -> tuple[dict[str, dict], list[tuple[Path, str]]]:
    """Summaries already in ``out/chunks`` and the damaged chunk files.

    A chunk claiming a case that an earlier chunk (by name) holds is damaged.

    Returns
    -------
    done : dict
        ``{case id: summary}`` of every intact chunk.
    damaged : list of (Path, str)
        Each damaged chunk and why (see ``_chunk_records``); none of its
        records is used.
    """
    done, damaged = {}, []
    folder = Path(out) / CHUNKS
    if not folder.is_dir():
        return done, damaged
    for f in sorted(folder.glob("*.jsonl")):
        if f.name.startswith("."):
            continue
        try:
            with open(f, "rb") as fh:
                raw = fh.read(MAX_CHUNK_BYTES + 1)
            text = raw.decode("utf-8") if len(raw) <= MAX_CHUNK_BYTES else None
        except (OSError, UnicodeDecodeError) as exc:
            damaged.append((f, f"cannot be read: {getattr(exc, 'strerror', None) or exc}"))
            continue
        if text is None:
            damaged.append((f, f"larger than {MAX_CHUNK_BYTES} bytes"))
            continue
        recs, why = _chunk_records(text, f.stem)
        if why is None:
            clash = next((cid for cid in recs if cid in done), None)
            if clash is not None:
                why = f"case id {clash} is also in another chunk"
        if why is not None:
            damaged.append((f, why))
            continue
        done.update(recs)
    return done, damaged


MAX_CHUNK_BYTES = 1 << 30
