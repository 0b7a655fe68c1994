"""Every ```python block of the README runs, in order, in one namespace (as a reader would).

The README keeps one quick start; the user guide's snippets run in ``tests/test_guide.py``."""

from __future__ import annotations

from pathlib import Path

import pytest

from snippets import python_blocks, run_blocks

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = python_blocks(README.read_text(encoding="utf-8"))


def test_the_readme_has_python_snippets_and_starts_with_a_scenario():
    assert len(BLOCKS) >= 1
    first = BLOCKS[0]
    assert "ql.Scenario(" in first and ".simulate()" in first and ".plot(" in first
    assert "closed_loop_state" not in first


@pytest.mark.slow
def test_every_readme_snippet_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a snippet that writes files writes them here
    run_blocks(BLOCKS, "README.md", {"__name__": "readme"})
