"""The designs ``analyze`` and ``certify`` work on: scenario files, or the paper's by default."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["load_designs"]


def load_designs(files: Sequence[str]) -> dict[str, Any]:
    """The scenarios of ``files`` by name, or the paper's designs when none is given.

    Parameters
    ----------
    files : sequence of str
        Scenario files (.toml) or packaged names.

    Returns
    -------
    dict of str to Scenario
        Keyed by scenario name (the paper's: by their reproduce row ids).
    """
    from ..app import paper_designs

    if not files:
        return paper_designs()
    from .._scenario import load_scenario

    out = {}
    for f in files:
        scn = load_scenario(f)
        out[scn.name] = scn
    return out
