"""Shared reference systems for the tests."""

from __future__ import annotations

import matplotlib
import pytest

matplotlib.use("Agg")


@pytest.fixture(scope="session")
def fig1():
    """The paper's Fig. 1 scenario (proposed loop, r = 5, three noise tones, f = sin t)."""
    from quietloop import paper

    return paper.fig1_scenario()


@pytest.fixture(scope="session")
def table1():
    """All Table 1 scenarios, keyed by row id."""
    from quietloop import paper

    return paper.table1_scenarios()
