"""quietloop reproduce: Table 1 and Fig. 1 numbers, checked against independent predictions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quietloop import paper
from quietloop.reproduce import reproduce


@pytest.fixture(scope="module")
def rep():
    return reproduce()


def rows(rep):
    return {r.row: r for r in rep.table1}


def test_json_has_the_promised_shape(rep, tmp_path):
    data = json.loads(rep.write_json(tmp_path / "r.json").read_text())
    ids = [r["row"] for r in data["table1"]]
    assert ids == ["hgo", "lphgo", "lphgo_injected", "proposed_r2", "proposed_r5"]
    for r in data["table1"]:
        assert set(r) >= {"row", "paper", "window", "steady", "stable"}
        for key in ("paper", "window", "steady"):
            assert r[key] is None or len(r[key]) == 4
    assert len(data["fig1"]["max_abs_signal_after_10s"]) == 4
    assert len(data["fig1"]["max_abs_error_after_10s"]) == 4


def test_steady_state_agrees_with_frequency_response(rep):
    """Late-window sup |e_i| from simulation vs |H_{w->e_i}(j500)| (exact delays): two methods.

    1 % covers the finite sampling of the sinusoid's peak on the grid and residual transients.
    """
    for r in rep.table1:
        if r.stable:
            np.testing.assert_allclose(r.steady, r.predicted_steady, rtol=1e-2)


def test_unstable_row_reports_growth_matching_the_eigenvalues(rep):
    r = rows(rep)["lphgo"]
    assert not r.stable and r.window is None and r.steady is None
    assert r.abscissa > 0
    # growth of max|x| fitted from the simulation vs the rightmost eigenvalue: two methods
    assert r.growth_rate == pytest.approx(r.abscissa, rel=0.05)
    assert any("unstable" in f for f in r.flags)
    assert "unstable" in rep.format()


def test_high_gain_row_reproduces_the_paper(rep):
    # the one row whose printed numbers we do reproduce: within 2 % (the paper prints 3 digits)
    r = rows(rep)["hgo"]
    np.testing.assert_allclose(r.steady, paper.TABLE1_PRINTED["hgo"], rtol=0.02)


def test_large_differences_are_flagged(rep):
    r = rows(rep)["proposed_r2"]
    assert any(f.startswith("e3 over [30, 40] s") for f in r.flags)
    for row in rep.table1:
        if row.stable and row.paper:
            off = np.abs(np.array(row.steady) / np.array(row.paper) - 1) > 0.10
            assert sum("[30, 40]" in f for f in row.flags) == int(off.sum())


def test_fig1_settles_where_the_frequency_response_says(rep):
    f = rep.fig1
    # the f = sin t response dominates after 10 s; the noise adds a little on top
    for got, amp in zip(f.max_abs_signal_after_10s, f.steady_amplitude_from_f, strict=True):
        assert amp * 0.98 <= got <= amp * 1.1
    assert f.signal_flags  # 0.076 > 0.014: the paper's claim does not hold here
    ideal = 1 / abs(np.polyval(np.polyadd([1, 0.1, 2, 3, 1], 7 * np.array(paper.D[::-1])), 1j))
    assert f.ideal_amplitude == pytest.approx(ideal, rel=1e-12)


def test_fig1_png(rep, tmp_path):
    png = rep.plot_fig1(tmp_path / "fig1.png")
    assert png.stat().st_size > 20_000
