"""docs/results.json is the one source of the documentation's figures: docs/results.md and the README's
headline block are exactly what scripts/render_results.py renders from it, and the results file module
that the scripts' ``--results`` option uses merges entries without touching the others."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest

from formpursuit.evaluation import results_file as rf

ROOT = Path(__file__).resolve().parents[1]


def _renderer() -> ModuleType:
    spec = importlib.util.spec_from_file_location("render_results", ROOT / "scripts" / "render_results.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_rendered_files_are_up_to_date() -> None:
    md, readme = _renderer().rendered()
    assert (ROOT / "docs" / "results.md").read_text() == md, "run scripts/render_results.py"
    assert (ROOT / "README.md").read_text() == readme, "run scripts/render_results.py"


def test_check_option_passes() -> None:
    assert _renderer().main(["--check"]) == 0


def test_results_file_is_well_formed() -> None:
    doc = rf.load(ROOT / "docs" / "results.json")  # validates every entry
    assert len(doc["results"]) >= 20
    for key, entry in doc["results"].items():
        assert entry["command"].strip(), key
    text = (ROOT / "docs" / "results.json").read_text()
    assert rf.dumps(json.loads(text)) == text  # written the way the scripts write it


def _entry(**kw: object) -> dict[str, object]:
    return rf.table_entry("t", "python bench/x.py", ["a", "b"], [["1", "2"]], **kw)


def test_merge_keeps_the_other_entries_and_their_order() -> None:
    doc = rf.merge(rf.merge(rf.new_document(), "first", _entry()), "second", _entry())
    doc["headline"] = {"kept": True}
    out = rf.merge(doc, "first", rf.table_entry("new", "cmd", ["c"], [["3"]]))
    assert list(out["results"]) == ["first", "second"]
    assert out["results"]["first"]["rows"] == [["3"]]
    assert out["results"]["second"] == doc["results"]["second"]
    assert out["headline"] == {"kept": True}
    assert doc["results"]["first"]["rows"] == [["1", "2"]]  # the input is not changed


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"title": "t", "columns": ["a"], "rows": [["1"]]}, "'command'"),
        ({"title": "t", "command": " ", "values": {"a": "1"}}, "'command'"),
        ({"title": "t", "command": "c"}, "no figures"),
        ({"title": "t", "command": "c", "columns": ["a", "b"], "rows": [["1"]]}, "row 0"),
        ({"title": "t", "command": "c", "columns": ["a"], "rows": [[1.0]]}, "row 0"),
        ({"title": "t", "command": "c", "values": {"a": "1"}, "figure": "1"}, "unknown field"),
        ({"title": "t", "command": "c", "columns": ["a"], "align": ["x"], "rows": [["1"]]}, "'align'"),
    ],
)
def test_a_malformed_entry_is_refused_with_its_reason(entry: dict[str, object], message: str) -> None:
    with pytest.raises(rf.ResultsFileError, match=message) as info:
        rf.merge(rf.new_document(), "bad", entry)
    assert "'bad'" in str(info.value)


def test_write_entry_merges_into_the_file(tmp_path: Path) -> None:
    path = tmp_path / "results.json"
    rf.write_entry(path, "a", _entry())
    rf.write_entry(path, "b", _entry(measured="today"))
    before = path.read_text()
    with pytest.raises(rf.ResultsFileError):
        rf.write_entry(path, "a", {"title": "no command", "values": {"x": "1"}})
    assert path.read_text() == before  # nothing written
    doc = rf.load(path)
    assert list(doc["results"]) == ["a", "b"] and doc["results"]["b"]["measured"] == "today"
    path.write_text('{"format": "something else"}')
    with pytest.raises(rf.ResultsFileError, match="not a results file"):
        rf.write_entry(path, "a", _entry())


def test_command_line_leaves_out_where_the_figures_went() -> None:
    argv = ["table", "--results", "f.json", "--results-key", "k", "--seed", "0", "--results=g.json",
            "--set", "a.b=c d"]
    line = rf.command_line("formpursuit", argv)
    assert line == "formpursuit table --seed 0 --set 'a.b=c d'"


def test_the_cli_writes_an_entry(tmp_path: Path) -> None:
    from formpursuit.cli import main

    path = tmp_path / "results.json"
    rf.write_entry(path, "other", _entry())
    args = ["table", "--policies", "static_arc", "--scenarios", "paper", "--episodes", "4", "--no-progress",
            "--set", "world.timeout_s=2", "--results", str(path), "--results-key", "k"]
    assert main(args) == 0
    doc = rf.load(path)
    assert list(doc["results"]) == ["other", "k"]
    entry = doc["results"]["k"]
    assert entry["command"].startswith("formpursuit table --policies static_arc")
    assert str(path) not in entry["command"]
    assert entry["rows"][0][:3] == ["static_arc", "paper", "0.000"]
