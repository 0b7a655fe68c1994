"""The packaged TOML scenarios say exactly what quietloop.app._paper says."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import paper
from quietloop._scenario._scenario_file import packaged_scenario, scenario_to_dict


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


def test_fig1_ideal_loop_by_hand():
    """F = Q + alpha k R D for the Fig. 1 plant, derived by hand: Q = l^4 + 0.1 l^3 + 2 l^2 + 3 l
    + 1 and alpha D = 7 (0.5 l^3 + 2 l^2 + 1.5 l + 0.9) give l^4 + 3.6 l^3 + 16 l^2 + 13.5 l + 7.3.
    Hurwitz by the quartic's Routh conditions (a3 a2 > a1 and a3 a2 a1 > a1^2 + a3^2 a0), and
    docs/guide/reproduction.md's |1/F(j)| = 0.0797: F(j) = 1 - 16 + 7.3 + j (13.5 - 3.6) = -7.7 + 9.9j."""
    from quietloop._model._control import ideal_polynomial

    fig1 = paper.fig1_scenario()
    F = ideal_polynomial(fig1.plant, fig1.law)
    np.testing.assert_allclose(F, [1.0, 3.6, 16.0, 13.5, 7.3], rtol=1e-15, atol=1e-15)
    a3, a2, a1, a0 = 3.6, 16.0, 13.5, 7.3
    assert a3 * a2 > a1 and a3 * a2 * a1 > a1**2 + a3**2 * a0
    assert round(1 / abs(-7.7 + 9.9j), 4) == 0.0797
    assert 1 / abs(np.polyval(F, 1j)) == pytest.approx(1 / abs(-7.7 + 9.9j), rel=1e-14)
