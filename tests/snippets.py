"""The ```python blocks of a Markdown page, and running them as a reader would: in order, in
one namespace (shared by ``test_readme.py`` and ``test_guide.py``)."""

from __future__ import annotations

import re

import matplotlib.pyplot as plt

BLOCK = re.compile(r"^```python\n(.*?)^```", re.M | re.S)


def python_blocks(text: str) -> list[str]:
    """The bodies of the page's ```python blocks, in order."""
    return BLOCK.findall(text)


def run_blocks(found: list[str], label: str, namespace: dict) -> None:
    """Run every block in ``namespace``; one that raises fails with its text and number."""
    for i, block in enumerate(found):
        try:
            exec(compile(block, f"{label} python block {i + 1}", "exec"), namespace)
        except Exception as exc:  # re-raised with the block that failed
            raise AssertionError(f"{label} python block {i + 1} raised {exc!r}:\n{block}") from exc
    plt.close("all")
