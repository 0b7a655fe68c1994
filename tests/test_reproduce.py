"""quietloop reproduce: Table 1 and Fig. 1 numbers, checked against independent predictions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quietloop import paper
from quietloop.app._reproduce import reproduce


@pytest.fixture(scope="module")
def rep():
    return reproduce()


def rows(rep):
    return {r.row: r for r in rep.table1}


def test_json_holds_the_values_checked_independently(rep, tmp_path):
    """The JSON carries numbers, not just the promised keys: its values are compared with
    references computed here by other means (eigenvalues, a hand-derived polynomial)."""
    data = json.loads(rep.write_json(tmp_path / "r.json").read_text())
    by_row = {r["row"]: r for r in data["table1"]}
    assert list(by_row) == ["hgo", "lphgo", "lphgo_injected", "proposed_r2", "proposed_r5"]
    for r in data["table1"]:
        assert set(r) >= {"row", "paper", "window", "steady", "stable"}
        assert r["paper"] == (list(paper.TABLE1_PRINTED[r["row"]])
                              if paper.TABLE1_PRINTED.get(r["row"]) else None)
    # the unstable row: its eigenvalue abscissa and its simulated growth rate, two methods,
    # agree (fit of max|x| over the last half of the run: measured 0.3 % apart); README: 0.889
    lp = by_row["lphgo"]
    assert lp["stable"] is False and lp["steady"] is None
    assert lp["growth_rate"] == pytest.approx(lp["abscissa"], rel=1e-2)
    assert lp["abscissa"] == pytest.approx(0.889, abs=5e-4)
    # the written steady values are the simulated ones, which the test below checks against
    # the frequency response
    assert by_row["hgo"]["steady"] == pytest.approx(rows(rep)["hgo"].steady, rel=1e-12)
    # Fig. 1: |1/F(j)| with F = Q + alpha D by hand: lambda^4 + 3.6 lambda^3 + 16 lambda^2
    # + 13.5 lambda + 7.3, so F(j) = (1 - 16 + 7.3) + j(13.5 - 3.6) = -7.7 + 9.9j
    assert data["fig1"]["ideal_amplitude"] == pytest.approx(1 / abs(-7.7 + 9.9j), rel=1e-12)
    assert len(data["fig1"]["max_abs_signal_after_10s"]) == 4
    np.testing.assert_allclose(data["fig1"]["max_abs_signal_after_10s"],
                               rep.fig1.max_abs_signal_after_10s, rtol=1e-12)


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


#: Flags expected from the README's table, read off by hand: (window, derivative) where ours is
#: more than 10 % away from the printed value.  hgo matches within 3 %; r = 2 has e1..e3 far
#: below the paper in both windows; r = 5 is off in every derivative over [8, 20] s (the
#: transient) but only in e0 over [30, 40] s.
EXPECTED_FLAGS = {
    "hgo": set(),
    "lphgo_injected": set(),  # the paper prints no row for it
    "proposed_r2": {(w, i) for w in ("8, 20", "30, 40") for i in (1, 2, 3)},
    "proposed_r5": {("8, 20", i) for i in range(4)} | {("30, 40", 0)},
}


def test_large_differences_are_flagged(rep):
    import re

    for row, expected in EXPECTED_FLAGS.items():
        got = set()
        for f in rows(rep)[row].flags:
            m = re.match(r"e(\d) over \[(\d+, \d+)\] s: ours (\S+) is (\S+)x the paper's (\S+)", f)
            assert m, f
            i, window, ours, ratio, printed = m.groups()
            got.add((window, int(i)))
            # the printed ratio is ours / paper; both are rounded to 3 significant digits
            # (up to 0.5 % each way)
            assert float(ratio) == pytest.approx(float(ours) / float(printed), rel=1e-2)
        assert got == expected, (row, sorted(got ^ expected))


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
