"""The results file (``docs/results.json``): every figure the documentation quotes, one entry per group.

``scripts/render_results.py`` turns it into ``docs/results.md`` and the README's headline block; the
evaluation and benchmark scripts that make a figure write their entry with ``--results FILE``
(:func:`write_entry`), which keeps every other entry as it was.

The file is ``{"format": FORMAT, "headline": {...}, "results": {KEY: ENTRY, ...}}``.  An entry is a dict:

- ``title`` (str) and ``command`` (str, never empty: what produced the figures, or a note saying that
  the documentation gives no command);
- optionally ``measured`` (when and where), ``setup`` (the conditions, one paragraph) and ``notes``
  (paragraphs after the figures);
- the figures: a table (``columns``, ``rows`` of cells, optional ``align`` of ``l``/``r``/``c`` per
  column) and/or ``values`` (a mapping of a name to its figure).  Cells and values are strings, the
  figure as printed (``"1.000"``, ``"[0.996, 1.000]"``, ``"n/a"``), so that a number keeps its digits.

Standard library only.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

FORMAT = "formpursuit.results/1"
ALIGN = ("l", "r", "c")
_REQUIRED = ("title", "command")
_OPTIONAL = ("measured", "setup", "notes", "columns", "align", "rows", "values")


class ResultsFileError(ValueError):
    """The results file or one of its entries is malformed; the message names the entry and the field."""


def _is_str_list(value: Any) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def validate_entry(key: str, entry: Any) -> None:
    """Raise :class:`ResultsFileError` unless ``entry`` is a well-formed entry of the results file."""
    where = f"results entry {key!r}"
    if not isinstance(key, str) or not key:
        raise ResultsFileError(f"{where}: the key must be a non-empty string")
    if not isinstance(entry, dict):
        raise ResultsFileError(f"{where}: must be an object, got {type(entry).__name__}")
    unknown = sorted(set(entry) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        raise ResultsFileError(f"{where}: unknown field(s) {unknown}")
    for name in _REQUIRED:
        if not isinstance(entry.get(name), str) or not entry[name].strip():
            raise ResultsFileError(f"{where}: needs a non-empty string {name!r}")
    for name in ("measured", "setup"):
        if name in entry and not isinstance(entry[name], str):
            raise ResultsFileError(f"{where}: {name!r} must be a string")
    if "notes" in entry and not _is_str_list(entry["notes"]):
        raise ResultsFileError(f"{where}: 'notes' must be a list of strings")
    has_table = "columns" in entry or "rows" in entry
    if has_table:
        columns, rows = entry.get("columns"), entry.get("rows")
        if not _is_str_list(columns) or not columns:
            raise ResultsFileError(f"{where}: 'columns' must be a non-empty list of strings")
        if not isinstance(rows, list) or not rows:
            raise ResultsFileError(f"{where}: 'rows' must be a non-empty list")
        for i, row in enumerate(rows):
            if not _is_str_list(row) or len(row) != len(columns):
                raise ResultsFileError(f"{where}: row {i} must be {len(columns)} strings, one per column")
        align = entry.get("align")
        if align is not None and (not _is_str_list(align) or len(align) != len(columns)
                                  or any(a not in ALIGN for a in align)):
            raise ResultsFileError(f"{where}: 'align' must give one of {ALIGN} per column")
    elif "align" in entry:
        raise ResultsFileError(f"{where}: 'align' without 'columns'")
    values = entry.get("values")
    if values is not None and (not isinstance(values, dict) or not values or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in values.items())):
        raise ResultsFileError(f"{where}: 'values' must map names to figures, both strings")
    if not has_table and values is None:
        raise ResultsFileError(f"{where}: has no figures (give 'columns' and 'rows', or 'values')")


def validate(doc: Any) -> None:
    """Raise :class:`ResultsFileError` unless ``doc`` is a well-formed results file."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ResultsFileError(f"not a results file: needs \"format\": \"{FORMAT}\"")
    unknown = sorted(set(doc) - {"format", "headline", "results"})
    if unknown:
        raise ResultsFileError(f"results file: unknown field(s) {unknown}")
    results = doc.get("results")
    if not isinstance(results, dict):
        raise ResultsFileError("results file: 'results' must be an object of entries")
    for key, entry in results.items():
        validate_entry(key, entry)


def new_document() -> dict[str, Any]:
    return {"format": FORMAT, "results": {}}


def load(path: str | Path) -> dict[str, Any]:
    """The results file at ``path``, validated."""
    try:
        doc = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ResultsFileError(f"{path}: not JSON ({exc})") from None
    try:
        validate(doc)
    except ResultsFileError as exc:
        raise ResultsFileError(f"{path}: {exc}") from None
    return doc


def merge(doc: Mapping[str, Any], key: str, entry: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``doc`` with ``entry`` under ``key`` (replacing the old one in its place, or appended);
    every other entry and the headline are kept as they were."""
    entry = dict(entry)
    validate_entry(key, entry)
    out = json.loads(json.dumps(doc))
    out.setdefault("format", FORMAT)
    results = out.setdefault("results", {})
    results[key] = entry
    validate(out)
    return out


def _dump(value: Any, indent: int = 0) -> str:
    """JSON with a list of scalars (a row, the columns) on one line, so that a diff shows a changed row."""
    pad = "  " * (indent + 1)
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{pad}{json.dumps(k, ensure_ascii=False)}: {_dump(v, indent + 1)}"
                 for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}"
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return json.dumps(value, ensure_ascii=False)
        return "[\n" + ",\n".join(pad + _dump(v, indent + 1) for v in value) + "\n" + "  " * indent + "]"
    return json.dumps(value, ensure_ascii=False)


def dumps(doc: Mapping[str, Any]) -> str:
    """The file's text: stable, so that writing what was read changes nothing."""
    return _dump(dict(doc)) + "\n"


def write_entry(path: str | Path, key: str, entry: Mapping[str, Any]) -> None:
    """Write ``entry`` under ``key`` into the results file at ``path`` (made if missing), keeping the
    other entries.  A malformed entry or file raises :class:`ResultsFileError` and writes nothing."""
    path = Path(path)
    doc = load(path) if path.exists() else new_document()
    text = dumps(merge(doc, key, entry))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def table_entry(title: str, command: str, columns: Sequence[str], rows: Sequence[Sequence[str]],
                align: Sequence[str] | None = None, **fields: Any) -> dict[str, Any]:
    """An entry of one table (and any optional field: ``measured``, ``setup``, ``notes``, ``values``)."""
    entry: dict[str, Any] = {"title": title, "command": command, **fields, "columns": list(columns)}
    if align is not None:
        entry["align"] = list(align)
    entry["rows"] = [list(r) for r in rows]
    return entry


def measured_here() -> str:
    """When and where a script measured: the date, the CPU count and the load average."""
    load_avg = f", load average {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else ""
    return f"{time.strftime('%Y-%m-%d')}, {os.cpu_count()} CPUs{load_avg}"


def command_line(program: str, argv: Sequence[str],
                 drop: Sequence[str] = ("--results", "--results-key")) -> str:
    """``program`` and its arguments as one shell line (quoted where needed), without the options in
    ``drop`` (and their values): where a run wrote its figures is not part of what produced them."""
    import shlex

    kept: list[str] = []
    skip = False
    for arg in argv:
        if skip:
            skip = False
        elif arg in drop:
            skip = True
        elif not any(arg.startswith(d + "=") for d in drop):
            kept.append(arg)
    return " ".join([program, *(shlex.quote(a) for a in kept)])
