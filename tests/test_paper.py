"""The packaged TOML scenarios say exactly what quietloop.paper says."""

from __future__ import annotations

import pytest

from quietloop import paper
from quietloop.config import packaged_scenario, scenario_to_dict


def data(scenario):
    """Every field but the free-text description."""
    out = scenario_to_dict(scenario)
    out.pop("description", None)
    return out


@pytest.mark.parametrize("row", list(paper.TABLE1_ROWS))
def test_table1_files_match_paper_module(row):
    assert data(packaged_scenario(f"table1_{row}")) == data(paper.table1_scenario(row))


def test_fig1_file_matches_paper_module():
    assert data(packaged_scenario("fig1")) == data(paper.fig1_scenario())


def test_printed_values():
    assert paper.BOX_INTERVALS == {"q3": (-1.0, 0.1), "q2": (-2.0, 2.0), "q1": (-3.0, 3.0),
                                   "q0": (-1.0, 1.0)}
    assert paper.ALPHA == 7.0 and paper.D == (0.9, 1.5, 2.0, 0.5) and paper.H == 0.05
    fig1 = paper.fig1_scenario()
    assert fig1.plant.coefficients == {"q0": 1.0, "q1": 3.0, "q2": 2.0, "q3": 0.1, "k": 1.0}
    # the Fig. 1 plant is a vertex of the box
    point = {n: fig1.plant.coefficients[n] for n in fig1.box.names}
    assert fig1.box.contains(point)
    assert any(all(v == point[n] for n, v in zip(fig1.box.names, vert, strict=True))
               for vert in fig1.box.vertices())
