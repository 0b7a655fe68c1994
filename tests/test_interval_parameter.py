"""The interval proof in h and mu: every value of an interval, not one value, robustly stable.

Checked against what it does not share:
* the loop's chi as the library builds it (``characteristic_family`` of the float law at one
  value), which the hand-written ``A a_mu + alpha B D_h`` must equal up to the positive factor
  ``prod_j mu sigma_j``, and its derivatives against central differences;
* a dense grid of h (and mu) in the proved interval: the float estimate of m* is above 1 at every
  point, and the oracle of the tests (the argument principle on the quasi-polynomial built from
  the equations, no ``quietloop.analysis`` code) counts no zero right of the axis at the box's
  vertices;
* intervals that hold an unstable value (past the confirmed witness of the h margin) are not
  proved: the proof stops short of the witness.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from flint import acb, arb

from oracle import loop_quasipolynomial, rhp_zero_count
from quietloop import paper
from quietloop._errors import ParameterError
from quietloop._lib._strict_json import strict_json
from quietloop.analysis._certificate._certified_margins import certified_margin, law_with
from quietloop.analysis._certificate._interval_parameter import _Loop, prove_parameter_interval
from quietloop.analysis._characteristic._exclusion import margin_bounds
from quietloop.analysis._characteristic._family import characteristic_family


@pytest.fixture(scope="module")
def r2():
    return paper.table1_scenario("proposed_r2")


@pytest.fixture(scope="module")
def r5():
    return paper.table1_scenario("proposed_r5")


@pytest.mark.parametrize("parameter, value", [("h", 0.05), ("h", 0.0633), ("mu", 0.01),
                                              ("mu", 0.0173)])
def test_the_hand_written_chi_is_the_librarys_chi(r2, parameter, value):
    loop = _Loop(r2.box, r2.law, parameter, "nominal")
    law = law_with(r2.law, parameter, value)
    fam = characteristic_family(r2.box, law)
    factor = float(np.prod([law.filter.mu * s for s in law.filter.sigma]))
    for w in (0.0, 0.3, 3.7, 50.0, 900.0):
        ours = [complex(v.mid()) for v in loop.values(acb(0, w), arb(value))]
        theirs = fam.rows(np.array([1j * w]))[0] * factor
        size = max(abs(x) for x in theirs)
        assert np.allclose(ours, theirs, rtol=1e-10, atol=1e-12 * size), (w, ours, theirs)


@pytest.mark.parametrize("parameter, value", [("h", 0.0633), ("mu", 0.0173)])
def test_the_derivatives_are_the_central_differences(r2, parameter, value):
    loop = _Loop(r2.box, r2.law, parameter, "nominal")
    s = 0.2 + 3.7j
    ds, dp = loop.slopes(acb(s.real, s.imag), arb(value))

    def rows(z: complex, p: float) -> np.ndarray:
        return np.array([complex(v.mid()) for v in loop.values(acb(z.real, z.imag), arb(p))])

    e, ep = 1e-6, 1e-6 * value
    fd_s = (rows(s + e, value) - rows(s - e, value)) / (2 * e)
    fd_p = (rows(s, value + ep) - rows(s, value - ep)) / (2 * ep)
    scale_s = np.max(np.abs(fd_s))
    scale_p = np.max(np.abs(fd_p))
    assert np.allclose([complex(v.mid()) for v in ds], fd_s, atol=1e-6 * scale_s)
    assert np.allclose([complex(v.mid()) for v in dp], fd_p, atol=1e-6 * scale_p)


def _dense_check(scn, parameter, lo, hi, points, vertex_points):
    """Float m* > 1 at ``points`` values of [lo, hi], and no zero right of the axis at every
    vertex of the box at ``vertex_points`` of them (the oracle, method A)."""
    box = scn.box
    values = np.linspace(lo, hi, points)
    for v in values:
        fam = characteristic_family(box, law_with(scn.law, parameter, float(v)))
        est = margin_bounds(fam, 0.0, rigorous=False)["estimate"]
        assert est > 1.0, (parameter, v, est)
    names = list(box.names)
    corners = [dict(zip(names, c, strict=True))
               for c in itertools.product(*zip(box.lower, box.upper, strict=True))]
    for v in values[np.linspace(0, points - 1, vertex_points).astype(int)]:
        law = law_with(scn.law, parameter, float(v))
        for corner in corners:
            count, closest = rhp_zero_count(loop_quasipolynomial(box.plant_at(corner), law))
            assert count == 0 and closest > 1e-12, (parameter, v, corner, count)


@pytest.mark.parametrize("row, parameter", [("proposed_r2", "h"), ("proposed_r2", "mu"),
                                            ("proposed_r5", "h"), ("proposed_r5", "mu")])
def test_the_paper_designs_margins_are_proved_on_the_whole_interval(row, parameter):
    scn = paper.table1_scenario(row)
    m = certified_margin(scn.box, scn.law, parameter)
    assert m.certified and m.interval_complete and m.interval_proved == m.interval_requested
    lo, hi = m.interval_proved
    assert hi == m.lower  # the interval ends at the proved value ...
    if m.lower >= m.design_value:  # ... and starts at the design, where the design is stable
        assert lo == m.design_value
    else:  # r = 5: the design (unstable) is not in it; the search's stable scan value is
        assert lo < m.lower < m.design_value and lo == pytest.approx(m.design_value / 1.5)
    assert "every" in m.interval_text and "proved" in m.interval_text
    _dense_check(scn, parameter, lo, hi, points=13, vertex_points=3)


def test_the_proved_h_interval_of_r2(r2):
    """A pinned proof (not a search's digits): every h in [0.05, 0.0707] is robustly stable."""
    proof = prove_parameter_interval(r2.box, r2.law, "h", 0.05, 0.0707)
    assert proof.complete and proof.proved == (0.05, 0.0707) and proof.reason == ""
    assert proof.pieces >= 2 and proof.omega_cut > 0


def test_an_interval_holding_an_unstable_h_is_not_proved(r2):
    """Past the margin's confirmed witness (a member of the box unstable there) no proof."""
    m = certified_margin(r2.box, r2.law, "h", interval=False)
    assert m.upper_confirmed and m.interval_proved is None and m.interval_requested is None
    straddle = prove_parameter_interval(r2.box, r2.law, "h", 0.0705, 0.0712)
    assert not straddle.complete and straddle.proved is not None
    a, b = straddle.proved
    assert a == 0.0705 and m.lower < b < m.upper  # stops between the proved value and the witness
    assert straddle.reason
    beyond = prove_parameter_interval(r2.box, r2.law, "h", m.upper, 0.0712)
    assert beyond.proved is None and not beyond.complete


def test_an_interval_holding_an_unstable_mu_is_not_proved(r5):
    m = certified_margin(r5.box, r5.law, "mu", interval=False)
    assert m.upper_confirmed
    proof = prove_parameter_interval(r5.box, r5.law, "mu", 0.0085, 0.0095)
    assert not proof.complete and proof.proved is not None and proof.proved[1] < m.upper
    # the design mu = 0.01 itself is unstable over the box
    assert prove_parameter_interval(r5.box, r5.law, "mu", 0.0099, 0.01).proved is None


def test_a_spent_budget_keeps_the_part_proved_and_says_so(r2):
    proof = prove_parameter_interval(r2.box, r2.law, "h", 0.05, 0.0707, max_pieces=2)
    assert not proof.complete and proof.tried == 2
    assert proof.proved is not None and proof.proved[0] == 0.05 and proof.proved[1] < 0.0707
    assert "budget of 2 pieces" in proof.reason
    down = prove_parameter_interval(r2.box, r2.law, "h", 0.05, 0.0707, start="upper",
                                    max_pieces=1)
    assert down.proved is None or down.proved[1] == 0.0707
    m = certified_margin(r2.box, r2.law, "h", interval_pieces=1)
    assert not m.interval_complete and "budget of 1 pieces" in m.interval_text
    assert "[0.05, 0.07075]" in m.interval_text and "every h in [0.05, 0.07075] proved" not in (
        m.interval_text)


def test_one_value_is_a_piece_of_width_zero(r2):
    proof = prove_parameter_interval(r2.box, r2.law, "mu", 0.015, 0.015)
    assert proof.complete and proof.proved == (0.015, 0.015)


def test_the_margins_json_carries_the_interval(r2):
    m = certified_margin(r2.box, r2.law, "mu")
    data = json.loads(json.dumps(strict_json(m.to_dict()), allow_nan=False))
    assert data["interval_proved"] == list(m.interval_proved)
    assert data["interval_requested"] == list(m.interval_requested)
    assert data["interval_proof"]["complete"] is True


def test_bad_requests_are_refused_with_the_fix(r2):
    hgo = paper.table1_scenario("hgo")
    cases = [
        ((r2.box, r2.law, "alpha", 1.0, 2.0), "parameter='alpha'"),
        ((r2.box, r2.law, "h", 0.06, 0.05), "lower <= upper"),
        ((r2.box, r2.law, "h", 0.0, 0.05), "0 < lower"),
        ((r2.box, r2.law, "h", 0.05, float("inf")), "finite"),
        ((hgo.box, hgo.law, "h", 0.05, 0.06), "DelayedDifferences"),
        ((r2.box, "law", "h", 0.05, 0.06), "OutputFeedback"),
    ]
    for args, words in cases:
        with pytest.raises(ParameterError, match="Fix") as info:
            prove_parameter_interval(*args)
        assert words in str(info.value)
    with pytest.raises(ParameterError, match="start"):
        prove_parameter_interval(r2.box, r2.law, "h", 0.05, 0.06, start="middle")
    no_filter = law_with(r2.law, "h", 0.05).__class__(r2.law.alpha, r2.law.d, r2.law.estimator)
    with pytest.raises(ParameterError, match="needs a filter"):
        prove_parameter_interval(r2.box, no_filter, "mu", 0.01, 0.02)


def test_a_box_entering_non_affinely_is_refused_and_the_margin_says_so():
    from quietloop._model._control import OutputFeedback
    from quietloop._model._filters import LowPassCascade
    from quietloop._model._plant import Plant
    from quietloop._model._uncertainty import ParameterBox
    from quietloop.estimators import DelayedDifferences

    plant = Plant(Q=(1.0, 2.0, 1.0, 0.5), R=(1.0, 2.0), k=1.0)
    law = OutputFeedback(alpha=1.0, d=(1.0, 1.0), estimator=DelayedDifferences(h=0.05, order=2),
                         filter=LowPassCascade(r=2, mu=0.01))
    box = ParameterBox(plant, {"k": (0.8, 1.2), "r0": (1.5, 2.5), "q0": (0.3, 0.7)})
    with pytest.raises(ParameterError, match="non-affinely"):
        prove_parameter_interval(box, law, "h", 0.04, 0.05)
    m = certified_margin(box, law, "mu")
    assert m.certified and m.interval_requested is not None  # a value is proved, not the interval
    assert m.interval_proved is None and not m.interval_complete
    assert "non-affinely" in m.interval_text


def test_a_law_without_filter(r2):
    """Without the filter (a = 1) the proof still holds h as an interval; checked on a grid."""
    from quietloop._model._control import OutputFeedback
    from quietloop._model._plant import Plant
    from quietloop._model._uncertainty import ParameterBox
    from quietloop.estimators import DelayedDifferences

    plant = Plant(Q=(1.0, 2.0, 1.0))
    law = OutputFeedback(alpha=1.0, d=(1.0, 1.0), estimator=DelayedDifferences(h=0.1, order=2))
    box = ParameterBox(plant, {"q0": (0.5, 1.5), "q1": (1.5, 2.5)})
    proof = prove_parameter_interval(box, law, "h", 0.05, 0.2)
    assert proof.complete
    for h in np.linspace(0.05, 0.2, 7):
        for corner in itertools.product((0.5, 1.5), (1.5, 2.5)):
            member = box.plant_at(dict(zip(("q0", "q1"), corner, strict=True)))
            count, _ = rhp_zero_count(loop_quasipolynomial(member, law_with(law, "h", float(h))))
            assert count == 0
