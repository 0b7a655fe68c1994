"""Self-tests of the independent stability oracle (tests/oracle.py) on cases with known answers.

Its two methods (the argument principle on the quasi-polynomial built from the equations, and the
Newton-refined pseudospectral roots of the library's own closed loop) must agree with each other
and with a third, exact answer: numpy.roots for a delay-free loop, Lambert's W for
``s + a e^{-s tau}``, and the Section 5 designs of the paper at the corners of its box.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import lambertw

from oracle import (
    DelayEquation,
    OracleDisagreement,
    QuasiPolynomial,
    check_member,
    delay_equation,
    loop_quasipolynomial,
    rhp_zero_count,
    rightmost_roots,
    verdict_at,
)
from quietloop._model._control import OutputFeedback, closed_loop
from quietloop._model._filters import LowPassCascade
from quietloop._model._plant import Plant
from quietloop._scenario._scenario_file import packaged_scenario
from quietloop.estimators import DelayedDifferences

# relative degree 1: no delay channel at all, the loop is the polynomial Q Phi + alpha k R d0
_LAG = Plant(Q=(1.0, 4.0, 1.0, -6.0), R=(1.0, 5.0, 4.0), k=1.0)  # Q = (s - 1)(s + 2)(s + 3)


@pytest.mark.parametrize(("alpha", "unstable"), [(0.5, 1), (2.0, 0), (20.0, 0), (200.0, 2)])
def test_a_delay_free_loop_has_the_roots_of_its_polynomial(alpha, unstable):
    mu = 0.05
    law = OutputFeedback(alpha, (1.0,), DelayedDifferences(h=0.05, order=1), LowPassCascade(r=2, mu=mu))
    poly = np.polyadd(np.polymul(_LAG.Q, np.polymul([mu, 1.0], [mu, 1.0])), alpha * np.asarray(_LAG.R))
    exact = np.roots(poly)
    # too little gain leaves the plant's pole at +1 unstable; too much, with the filter's lag,
    # makes a pair of roots cross
    assert int(np.sum(exact.real > 0)) == unstable
    member = check_member(_LAG, law)
    assert member.rhp_zeros == unstable
    assert member.abscissa == pytest.approx(exact.real.max(), abs=1e-9)
    upper = np.sort_complex(exact[exact.imag >= -1e-12])
    found = np.sort_complex(rightmost_roots(delay_equation(closed_loop(_LAG, law)), keep=99))
    np.testing.assert_allclose(found, upper, rtol=1e-9, atol=1e-9)


def _scalar(a: float, tau: float) -> tuple[QuasiPolynomial, DelayEquation]:
    """``s + a e^{-s tau}`` both ways: as a quasi-polynomial and as ``x' = -a x(t - tau)``."""
    return (QuasiPolynomial(((0.0, np.array([1.0, 0.0])), (tau, np.array([a])))),
            DelayEquation(np.zeros((1, 1)), ((tau, np.array([[-a]])),)))


@pytest.mark.parametrize(("a", "tau", "zeros"), [
    (1.0, 0.5, 0), (1.0, 1.5, 0), (1.0, math.pi / 2 - 0.01, 0), (1.0, math.pi / 2 + 0.01, 2),
    (2.0, 1.5, 2), (10.0, 0.2, 2), (1.0, 8.0, 4),  # a pair crosses at a tau = pi/2 + 2 pi k
])
def test_the_scalar_delay_equation(a, tau, zeros):
    p, eq = _scalar(a, tau)
    count, _ = rhp_zero_count(p)
    assert count == zeros
    roots = rightmost_roots(eq)
    # the rightmost root is W_0(-a tau) / tau (s tau e^{s tau} = -a tau), Lambert's principal branch
    exact = complex(lambertw(-a * tau, 0)) / tau
    assert abs(roots[0] - exact) <= 1e-10 * abs(exact)
    assert int(np.sum(np.where(roots.imag > 0, 2, 1) * (roots.real > 0))) == zeros
    assert (roots[0].real < 0) == (a * tau < math.pi / 2)


def test_on_the_axis_the_root_is_where_the_crossing_is():
    tau = 2.0
    _, eq = _scalar(math.pi / (2 * tau), tau)  # a tau = pi/2 exactly: s = j pi/(2 tau)
    root = rightmost_roots(eq)[0]
    assert abs(root - 1j * math.pi / (2 * tau)) < 1e-12


def test_a_neutral_or_wrong_quasipolynomial_is_refused():
    with pytest.raises(ValueError, match="retarded"):
        QuasiPolynomial(((0.0, np.array([1.0, 0.0])), (1.0, np.array([0.5, 0.0]))))


# The paper's Section 5: plant s^4 + q3 s^3 + q2 s^2 + q1 s + q0, law (41) alpha = 7,
# D = (0.5, 2, 1.5, 0.9), h = 0.05, mu = 0.01, on the box -1 <= q3 <= 0.1, |q2| <= 2, |q1| <= 3,
# |q0| <= 1.  The oracle finds the r = 5 design unstable at the four corners q3 = -1, q1 = 3 (a
# pair of roots near +-4 j crossed), worst at (q3, q2, q1, q0) = (-1, -2, 3, 1) with abscissa
# +0.06765 1/s (the library's certificate names the same corner, +0.0677), and the r = 2 design
# stable at all 16 corners (its rightmost corner root -0.2182 at (0.1, 2, -3, 1)).
def test_section5_r5_is_unstable_at_four_corners_and_worst_at_minus1_minus2_3_1():
    scn = packaged_scenario("table1_proposed_r5")
    corners = [scn.box.point_dict(v) for v in scn.box.vertices()]
    members = [verdict_at(scn, c) for c in corners]
    bad = [c for c, m in zip(corners, members, strict=True) if not m.stable]
    assert bad == [c for c in corners if c["q3"] == -1.0 and c["q1"] == 3.0]
    assert all(m.rhp_zeros == 2 for m in members if not m.stable)
    worst = max(range(len(corners)), key=lambda i: members[i].abscissa)
    assert corners[worst] == {"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0}
    assert members[worst].abscissa == pytest.approx(0.067654, abs=2e-6)
    assert abs(members[worst].rightmost.imag - 4.0544) < 1e-3


def test_section5_r2_is_stable_at_all_16_corners():
    scn = packaged_scenario("table1_proposed_r2")
    members = [verdict_at(scn, v) for v in scn.box.vertices()]
    assert all(m.stable for m in members)
    assert max(m.abscissa for m in members) == pytest.approx(-0.218202, abs=2e-6)


def _plants_and_laws():
    r5 = packaged_scenario("table1_proposed_r5")
    tms = packaged_scenario("two_mass_spring")
    yield r5.box.plant_at({"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0}), r5.law
    yield tms.plant, tms.law
    yield _LAG, OutputFeedback(3.0, (1.0,), DelayedDifferences(h=0.05, order=1), None)
    law = OutputFeedback(4.0, (0.9, 1.5, 2.0), DelayedDifferences(h=0.03, order=3),
                         LowPassCascade(r=3, mu=0.004, sigma=(1.0, 0.5, 2.0)))
    yield Plant(Q=(1.0, 2.0, 3.0, 1.0, 0.5), R=(1.0, 1.5), k=0.7), law


@pytest.mark.parametrize("case", range(4))
def test_the_library_loop_has_the_quasipolynomial_of_the_equations(case):
    plant, law = list(_plants_and_laws())[case]
    p = loop_quasipolynomial(plant, law)
    eq = delay_equation(closed_loop(plant, law))
    assert eq.A0.shape[0] == p.degree == plant.n + (law.filter.r if law.filter else 0)
    rng = np.random.default_rng(case)
    for s in rng.normal(0, 3, 6) + 1j * rng.normal(0, 10, 6):
        assert eq.characteristic(s) == pytest.approx(p(s) / p.lead, rel=1e-8)


def test_the_discretisation_is_converged_and_the_methods_agree_on_a_sample():
    scn = packaged_scenario("table1_proposed_r5")
    plant = scn.box.plant_at({"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0})
    eq = delay_equation(closed_loop(plant, scn.law))
    coarse, fine = rightmost_roots(eq, M=24), rightmost_roots(eq, M=48)
    assert abs(coarse[0] - fine[0]) < 1e-10
    for point in scn.box.sample(12, seed=3):  # check_member raises where the two disagree
        check_member(scn.box.plant_at(point), scn.law)


def test_a_disagreement_is_raised_not_swallowed(monkeypatch):
    import oracle

    plant, law = next(_plants_and_laws())  # unstable: two zeros right of the axis
    monkeypatch.setattr(oracle, "rhp_zero_count", lambda p: (0, 1.0))
    with pytest.raises(OracleDisagreement):
        oracle.check_member(plant, law)
