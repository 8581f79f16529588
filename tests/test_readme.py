"""The README's "Python API" section runs: its code blocks are executed in order, in a scratch
directory that sees the repository's configs, so the front door cannot drift from its
documentation."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def api_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_python_api_section_runs(tmp_path, monkeypatch, capsys):
    blocks = api_blocks()
    assert len(blocks) >= 2 and any("rig.load" in b for b in blocks)
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    for i, block in enumerate(blocks):
        try:
            exec(compile(block, f"README.md Python API block {i + 1}", "exec"), {})
        except Exception as exc:  # noqa: BLE001 (the block's own error, shown with its number)
            pytest.fail(f"README Python API block {i + 1}: {type(exc).__name__}: {exc}")
    out = capsys.readouterr().out
    assert "[105.]" in out  # the hand-derived value the twin block prints
    for f in ("plan.json", "preview.png", "stage.png"):
        assert (tmp_path / f).stat().st_size > 0
