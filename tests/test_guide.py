"""Every ```python block of each user-guide page (``docs/guide/*.md``) runs, in order, in one
namespace per page (as a reader of that page would), in a fresh working directory."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from snippets import python_blocks, run_blocks

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide"
PAGES = sorted(GUIDE.glob("*.md"))

#: the pages that show Python; a page that gains or loses its snippets must be named here
WITH_PYTHON = ["campaigns.md", "certificates.md", "deployment.md", "tuning.md", "using.md"]


def blocks(page: Path) -> list[str]:
    return python_blocks(page.read_text(encoding="utf-8"))


def test_the_guide_pages_with_python_are_the_ones_named():
    assert len(PAGES) >= 10, [p.name for p in PAGES]
    with_python = {p.name: blocks(p) for p in PAGES if blocks(p)}
    assert sorted(with_python) == WITH_PYTHON
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        # every fence that opens a python block is one the runner sees (none indented or unclosed)
        opened = len(re.findall(r"^\s*```python\s*$", text, re.M))
        assert opened == len(blocks(page)), f"{page.name}: {opened} python fences, "\
                                            f"{len(blocks(page))} blocks found"
    for name, found in with_python.items():
        assert len(found) >= 1 and all(b.strip() for b in found), name


@pytest.mark.slow
@pytest.mark.parametrize("name", WITH_PYTHON)
def test_every_snippet_of_the_page_runs(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a snippet that writes files writes them here
    page = GUIDE / name
    namespace: dict = {"__name__": f"guide_{page.stem.replace('-', '_')}"}
    found = blocks(page)
    assert found, f"{name} has no python block"
    run_blocks(found, f"docs/guide/{name}", namespace)
