"""README's "Where to extend": every place it names exists, and every registry it names is defined
in the file it points to (issue 18.5: a stranger finds each place from that table)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _section() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("### Where to extend")
    return text[start:text.index("\n### ", start + 1)]


def _rows() -> list[str]:
    return [line for line in _section().splitlines() if line.startswith("| a")]


def test_the_table_names_every_kind_of_addition():
    kinds = {re.search(r"\*\*(.+?)\*\*", row)[1] for row in _rows()}
    assert {"model", "kinematic law", "monitor", "scenario", "output format", "command"} <= kinds


def test_every_path_it_names_exists():
    paths = [p for row in _rows() for p in re.findall(r"`([\w./-]+/[\w./-]*)`", row)]
    assert paths
    missing = [p for p in paths if "NAME" not in p and not (ROOT / p).exists()]
    assert not missing, missing


def test_every_registry_it_names_is_defined_where_it_says():
    pairs = []
    for row in _rows():
        pairs += re.findall(r"`([A-Z][A-Z_]+)` (?:of|in) `([\w./-]+\.py)`", row)
    assert {name for name, _ in pairs} >= {"LAW_MODULES", "MONITORS", "REFERENCES", "FORMATS", "COMMANDS"}
    for name, path in pairs:
        text = (ROOT / path).read_text(encoding="utf-8")
        assert re.search(rf"^{name}\b.*=", text, re.M), f"{name} is not defined in {path}"
