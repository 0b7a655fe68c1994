"""Every ```python block of the README runs, in order, in one namespace (as a reader would).

The README keeps one quick start; the user guide's snippets run in ``tests/test_guide.py``."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), re.M | re.S)


def test_the_readme_has_python_snippets_and_starts_with_a_scenario():
    assert len(BLOCKS) >= 1
    first = BLOCKS[0]
    assert "ql.Scenario(" in first and ".simulate()" in first and ".plot(" in first
    assert "closed_loop_state" not in first


@pytest.mark.slow
def test_every_readme_snippet_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a snippet that writes files writes them here
    namespace: dict = {"__name__": "readme"}
    for i, block in enumerate(BLOCKS):
        try:
            exec(compile(block, f"README.md python block {i + 1}", "exec"), namespace)
        except Exception as exc:  # re-raised with the block that failed
            raise AssertionError(f"README python block {i + 1} raised {exc!r}:\n{block}") from exc
    plt.close("all")
