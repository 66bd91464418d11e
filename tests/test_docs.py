"""The repository documents itself: every docs/ file the code, the configuration or the README cite exists,
every numbered citation of docs/paper.md names an item there, and nothing cites the team's own notes."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ["src", "config", "sim_bridge", "bench", "tests", "ros2_ws", "docs", "README.md", "pyproject.toml",
           "Dockerfile", "run.sh", "scripts"]


def _texts() -> dict[Path, str]:
    out: dict[Path, str] = {}
    for name in SHIPPED:
        root = ROOT / name
        paths = [root] if root.is_file() else [p for p in root.rglob("*") if p.is_file()]
        for path in paths:
            wanted = path.suffix in (".py", ".yaml", ".md", ".toml", ".sh", ".txt", "")
            if wanted and "__pycache__" not in path.parts:
                try:
                    out[path] = path.read_text()
                except UnicodeDecodeError:
                    continue
    assert len(out) > 50, "the sources were not found"
    return out


def test_cited_docs_exist() -> None:
    missing = sorted({(str(p.relative_to(ROOT)), m) for p, text in _texts().items()
                      for m in re.findall(r"docs/([\w-]+\.md)", text) if not (ROOT / "docs" / m).is_file()})
    assert missing == []


def test_numbered_citations_name_an_item() -> None:
    paper = (ROOT / "docs" / "paper.md").read_text()
    items = {int(n) for n in re.findall(r"^### (\d+)\. ", paper, flags=re.M)}
    assert items == set(range(1, max(items) + 1))  # numbered without gaps
    cited = {(str(p.relative_to(ROOT)), int(n)) for p, text in _texts().items()
             for n in re.findall(r"docs/paper\.md #(\d+)", text)}
    assert len(cited) >= 20
    assert sorted((f, n) for f, n in cited if n not in items) == []


def test_nothing_cites_the_teams_own_notes() -> None:
    pattern = re.compile(r"\bNOTES\b|ARCHITECTURE\.md|ARCHITECTURE \"|\bshared/")
    here = Path(__file__).resolve()
    offenders = sorted(str(p.relative_to(ROOT)) for p, text in _texts().items()
                       if p != here and pattern.search(text))
    assert offenders == []
