"""docs/registers.md carries the tables generated from rig/registers.json, unchanged."""

from __future__ import annotations

from pathlib import Path

from rig.regmap import markdown_tables

DOC = Path(__file__).resolve().parents[2] / "docs" / "registers.md"


def test_register_doc_matches_the_map():
    text = DOC.read_text(encoding="utf-8")
    assert markdown_tables() in text
    assert "| 9 | `commit` | u16 |" in text  # spot check by hand
