"""The certificate: closed forms, a second algorithm (Kharitonov), the paper's loops, random families.

References used here are independent of the value-set code:
* x'(t) = -a x(t - tau): stable iff 0 < a tau < pi/2; rightmost root W_0(-a tau)/tau (Lambert W);
* a delay-free interval polynomial: Kharitonov's four polynomials with an exact Routh array;
* rightmost roots by spectral discretization (analysis.roots) and simulated envelope growth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import lambertw

from quietloop import paper
from quietloop._errors import ParameterError
from quietloop._model._control import OutputFeedback, closed_loop
from quietloop._model._filters import LowPassCascade
from quietloop._model._plant import Plant
from quietloop._model._uncertainty import ParameterBox
from quietloop.analysis._certificate._certificate import (
    certify_family,
    robust_decay_rate,
    robust_stability_margin,
)
from quietloop.analysis._certificate._certified_margins import certified_margin, largest_certified
from quietloop.analysis._certificate._polynomial import kharitonov_polynomials, routh_hurwitz
from quietloop.analysis._characteristic._exclusion import prove
from quietloop.analysis._characteristic._family import characteristic_family, quasi_polynomial_family
from quietloop.analysis._characteristic._roots import spectral_abscissa
from quietloop.estimators import DelayedDifferences

# the bounds are certified to a relative gap `slack`; 1e-8 leaves room for the 1e-6 the closed
# forms are compared to
TIGHT = 1e-8


def scalar_dde(a0: float, a1: float, a2: float, tau: float = 1.0):
    return quasi_polynomial_family({0.0: [0, 1], tau: [a0]},
                                   {"a": {"value": a0, "interval": (a1, a2), "terms": {tau: [1]}}})


def scalar_margin(a0: float, a1: float, a2: float, tau: float) -> float:
    """Largest m with a0 + m (a2 - a0) < pi / (2 tau) and a0 - m (a0 - a1) > 0."""
    return min((math.pi / (2 * tau) - a0) / (a2 - a0), a0 / (a0 - a1))


def lambert_abscissa(a: float, tau: float) -> float:
    return float((lambertw(-a * tau, 0) / tau).real)


@pytest.mark.parametrize("a0, a1, a2, tau", [(1.0, 0.5, 1.2, 1.0), (0.3, 0.2, 0.4, 1.0),
                                             (1.0, 0.5, 2.0, 1.0), (2.0, 1.5, 2.5, 0.3)])
def test_scalar_delay_equation_margin_and_decay_match_closed_forms(a0, a1, a2, tau):
    cert = certify_family(scalar_dde(a0, a1, a2, tau), slack=TIGHT)
    exact = scalar_margin(a0, a1, a2, tau)
    lo, hi = cert.margin
    assert lo <= exact <= hi * (1 + 1e-12)
    assert lo == pytest.approx(exact, rel=1e-6) and hi == pytest.approx(exact, rel=1e-6)
    assert cert.verdict == ("robustly stable" if exact > 1 else "unstable")
    # beta* = -max over the interval of the rightmost root; the abscissa in a is unimodal
    beta_star = -max(lambert_abscissa(a1, tau), lambert_abscissa(a2, tau))
    d = cert.decay_rate
    assert d.certified
    assert d.lower <= beta_star <= d.upper + 1e-12
    assert d.upper - d.lower < 1e-5


def test_largest_certified_delay_matches_pi_over_2a():
    a2 = 1.3
    m = largest_certified(lambda t: scalar_dde(1.0, 0.7, a2, t), 0.5, parameter="tau",
                          rtol=1e-8, slack=TIGHT)
    assert m.certified
    assert m.lower == pytest.approx(math.pi / (2 * a2), rel=1e-6)
    assert m.lower <= math.pi / (2 * a2) <= m.upper


def kharitonov_margin(c0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Bisection on m of 'all four Kharitonov polynomials of the scaled box are Hurwitz'."""

    def stable(m: float) -> bool:
        low = c0 - m * (c0 - lo)
        up = c0 + m * (hi - c0)
        return all(routh_hurwitz(k) for k in kharitonov_polynomials(low, up))

    a, b = 0.0, 1.0
    while stable(b):
        a, b = b, 2 * b
    for _ in range(60):
        mid = 0.5 * (a + b)
        a, b = (mid, b) if stable(mid) else (a, mid)
    return a


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_delay_free_interval_polynomial_agrees_with_kharitonov(seed):
    rng = np.random.default_rng(seed)
    roots = -rng.uniform(0.5, 3.0, 4)
    desc = np.poly(roots)  # monic, Hurwitz
    asc = desc[::-1]
    params, lo_d, hi_d = {}, [], []
    for i in range(4):
        w_lo, w_hi = rng.uniform(0.05, 0.6, 2) * abs(asc[i])
        params[f"c{i}"] = {"value": asc[i], "interval": (asc[i] - w_lo, asc[i] + w_hi),
                           "terms": {0.0: [0] * i + [1]}}
    fam = quasi_polynomial_family({0.0: list(asc)}, params)
    cert = certify_family(fam, slack=1e-7, decay_rate=False)
    # Kharitonov works on descending coefficient bounds (leading 1 fixed)
    lo_d = np.array([1.0] + [params[f"c{i}"]["interval"][0] for i in range(3, -1, -1)])
    hi_d = np.array([1.0] + [params[f"c{i}"]["interval"][1] for i in range(3, -1, -1)])
    ref = kharitonov_margin(desc, lo_d, hi_d)
    assert cert.margin[0] <= ref * (1 + 1e-9)
    assert cert.margin[0] == pytest.approx(ref, rel=1e-5)
    assert cert.margin[1] == pytest.approx(ref, rel=1e-5)


@pytest.fixture(scope="module")
def r5_cert():
    scn = paper.table1_scenario("proposed_r5")
    return scn, robust_stability_margin(scn.box, scn.law, witness_roots=True)


def test_paper_r5_is_unstable_with_a_witness_whose_roots_and_growth_agree(r5_cert):
    scn, cert = r5_cert
    assert cert.verdict == "unstable" and cert.method == "zero exclusion (exact)"
    lo, hi = cert.margin
    assert 0.92 < lo <= hi < 0.93 and hi - lo < 2e-3 * hi
    w = cert.witness
    assert scn.box.contains(w.params)
    root = w.root
    assert root.real >= 0 and root.imag == pytest.approx(cert.critical_omega, rel=1e-6)
    # the witness is pushed just past the axis: its zero there is proved in ball arithmetic
    # (a square of half-side root_radius, right of the axis), and the rightmost root of the
    # loop's own state-space model (witness_roots=True, an independent check) agrees
    assert w.proved and 0 < w.root_radius < root.real
    assert 0 <= w.abscissa < 1e-4
    assert w.abscissa == pytest.approx(root.real, rel=1e-6, abs=1e-12)
    # the decay rate: the worst member has abscissa +0.0677 (the corner (-1, -2, 3, 1))
    d = cert.decay_rate
    corner = closed_loop(scn.box.plant_at({"q3": -1, "q2": -2, "q1": 3, "q0": 1}), scn.law)
    assert d.lower <= -spectral_abscissa(corner) + 1e-9
    assert d.upper - d.lower < 2e-3
    # an independent check of the decay witness: simulate it and fit the envelope's growth
    dw = d.witness
    loop = closed_loop(scn.box.plant_at(dw.params), scn.law)
    from quietloop._model._control import closed_loop_state
    from quietloop.simulation import simulate

    x0 = closed_loop_state(loop, scn.box.plant_at(dw.params), [1.0, 0.0, 0.0, -1.0])
    res = simulate(loop, 60.0, x0=x0)
    growth = res.growth_rate(20.0)
    assert growth == pytest.approx(-d.upper, abs=3e-3)


def test_paper_r2_is_certified_robustly_stable():
    scn = paper.table1_scenario("proposed_r2")
    cert = robust_stability_margin(scn.box, scn.law)
    assert cert.verdict == "robustly stable" and cert.robust
    assert cert.margin[0] > 1.3 and cert.margin[1] < 1.32
    # beta* ~ 0.218: the search of the analysis found a worst abscissa of -0.218
    assert 0.2175 < cert.decay_rate.lower < cert.decay_rate.upper < 0.2185
    assert cert.decay_rate.certified
    # the lower bound of the margin really is a proof: scaling the box past the upper bound fails
    fam = characteristic_family(scn.box, scn.law)
    assert not prove(fam, cert.margin[1] * 1.001, 0.0)["ok"]


def test_certified_h_margin_brackets_the_crossing():
    scn = paper.table1_scenario("proposed_r5")
    m = certified_margin(scn.box, scn.law, "h")
    assert m.certified and 0.0454 < m.lower < m.upper < 0.0458
    from quietloop.analysis._certificate._certified_margins import law_with

    at_lo = robust_stability_margin(scn.box, law_with(scn.law, "h", m.lower), decay_rate=False)
    assert at_lo.verdict == "robustly stable"
    # the upper end itself, not 1.01 times it: the witness is a member of the box whose
    # certified rightmost root is right of the axis at h = upper
    assert m.upper_confirmed and m.witness.scale <= 1.0 and m.witness.abscissa > 0
    assert scn.box.contains(m.witness.params, tol=1e-12)
    from quietloop.analysis._certificate._stability import loop_stability

    member = closed_loop(scn.box.plant_at(m.witness.params), law_with(scn.law, "h", m.upper))
    verdict = loop_stability(member)
    assert verdict.certified and verdict.abscissa > 0
    assert "its roots confirm it" in m.upper_text


def _random_design(rng: np.random.Generator):
    q = rng.uniform(0.5, 3.0, 2)
    plant = Plant(Q=(1.0, q[1], q[0]))
    r = int(rng.integers(1, 3))
    law = OutputFeedback(alpha=float(rng.uniform(0.5, 3.0)), d=(float(rng.uniform(0.5, 2)), 1.0),
                         estimator=DelayedDifferences(h=float(rng.uniform(0.02, 0.3)), order=2),
                         filter=LowPassCascade(r=r, mu=float(rng.uniform(0.005, 0.05)),
                                               sigma=1.0))
    widths = rng.uniform(0.1, 1.5, 4)
    box = ParameterBox(plant, {"q1": (q[1] - widths[0], q[1] + widths[1]),
                               "q0": (q[0] - widths[2], q[0] + widths[3])})
    return box, law


@pytest.mark.parametrize("seed", range(6))
def test_property_no_sample_beats_the_certified_decay_rate_and_witnesses_are_unstable(seed):
    rng = np.random.default_rng(100 + seed)
    box, law = _random_design(rng)
    cert = robust_stability_margin(box, law, witness_roots=True)
    d = cert.decay_rate
    assert d.certified, d.reason
    for x in box.sample(6, seed):
        absc = spectral_abscissa(closed_loop(box.plant_at(x), law))
        assert absc < -d.lower + 1e-9
    if cert.margin[1] < 1:
        assert cert.verdict == "unstable" and cert.witness.abscissa >= -1e-9
        assert cert.witness.proved  # its zero right of the axis, proved in balls
    else:
        assert cert.verdict == "robustly stable"


def test_decay_rate_function_matches_the_margin_call():
    scn = paper.table1_scenario("proposed_r2")
    d = robust_decay_rate(scn.box, scn.law)
    assert 0.2175 < d.lower < d.upper < 0.2185


def test_bilinear_family_is_sufficient_only():
    plant = Plant(Q=(1.0, 2.0, 1.0, 0.5), R=(1.0, 2.0), k=1.0)
    law = OutputFeedback(alpha=1.0, d=(1.0, 1.0), estimator=DelayedDifferences(h=0.05, order=2),
                         filter=LowPassCascade(r=2, mu=0.01))
    box = ParameterBox(plant, {"k": (0.8, 1.2), "r0": (1.5, 2.5), "q0": (0.3, 0.7)})
    cert = robust_stability_margin(box, law, decay_rate=False)
    assert cert.method == "mapping theorem (sufficient)"
    assert cert.witness is None and cert.margin[1] == math.inf
    # the sufficient verdict must still be right: sample the box
    if cert.verdict == "robustly stable":
        for x in box.sample(8, 0):
            assert spectral_abscissa(closed_loop(box.plant_at(x), law)) < 0


# ---------------------------------------------------------------- refusals and bad input
def test_refuses_an_uncertain_leading_coefficient():
    with pytest.raises(ParameterError, match="leading coefficient"):
        quasi_polynomial_family({0.0: [1, 1]}, {"a": {"value": 1, "interval": (0.5, 2),
                                                     "terms": {0.0: [0, 1]}}})


def test_refuses_a_neutral_family():
    with pytest.raises(ParameterError, match="neutral"):
        quasi_polynomial_family({0.0: [1, 1], 0.5: [0, 0.3]},
                                {"a": {"value": 1, "interval": (0.5, 2), "terms": {0.0: [1]}}})


def test_refuses_beta_beyond_the_filter_pole():
    scn = paper.table1_scenario("proposed_r2")  # filter poles at -1/mu = -100
    with pytest.raises(ParameterError, match=r"beta=150.*slowest pole"):
        robust_stability_margin(scn.box, scn.law, beta=150.0)


def test_negative_beta_is_allowed():
    scn = paper.table1_scenario("hgo")
    cert = robust_stability_margin(scn.box, scn.law, beta=-0.5, decay_rate=False)
    assert cert.verdict == "robustly stable"  # every root lies left of +0.5 (worst is +0.372)


@pytest.mark.parametrize("bad, match", [
    ({"beta": float("nan")}, "beta=nan"), ({"beta": True}, "beta=True"),
    ({"scaling": "middle"}, "scaling='middle'")])
def test_bad_arguments_name_the_value(bad, match):
    scn = paper.table1_scenario("proposed_r2")
    with pytest.raises(ParameterError, match=match):
        robust_stability_margin(scn.box, scn.law, **bad)


def test_empty_box_and_box_without_the_nominal_point():
    scn = paper.table1_scenario("proposed_r2")
    with pytest.raises(ParameterError, match="empty"):
        robust_stability_margin(ParameterBox(scn.plant, {}), scn.law)
    outside = ParameterBox(scn.plant, {"q3": (0.5, 1.0)})  # nominal q3 = 0
    with pytest.raises(ParameterError, match="does not contain the nominal"):
        robust_stability_margin(outside, scn.law)


def test_center_scaling_scales_about_the_middle():
    fam = scalar_dde(1.0, 0.5, 1.2)
    cert = certify_family(fam, slack=TIGHT, decay_rate=False)
    centre = quasi_polynomial_family({0.0: [0, 1], 1.0: [0.85]},
                                     {"a": {"value": 0.85, "interval": (0.5, 1.2),
                                            "terms": {1.0: [1]}}})
    cc = certify_family(centre, slack=TIGHT, decay_rate=False)
    assert cc.margin[0] == pytest.approx(min((math.pi / 2 - 0.85) / 0.35, 0.85 / 0.35), rel=1e-6)
    assert cert.margin[0] != pytest.approx(cc.margin[0], rel=1e-3)
    scn = paper.table1_scenario("proposed_r2")
    about_centre = robust_stability_margin(scn.box, scn.law, scaling="center", decay_rate=False)
    assert about_centre.scaling == "center" and about_centre.family.reference["q3"] == -0.45


def test_uncertain_gain_k_alone_is_exact_and_agrees_with_roots():
    """k enters chi = Q a + k R b affinely; compare m* with a root scan along the k segment."""
    plant = Plant(Q=(1.0, 1.0, 2.0, 1.0), R=(1.0, 1.5), k=1.0)
    law = OutputFeedback(alpha=6.0, d=(1.0, 1.0), estimator=DelayedDifferences(h=0.1, order=2),
                         filter=LowPassCascade(r=2, mu=0.02))
    box = ParameterBox(plant, {"k": (0.9, 1.5)})  # k = 0 only at scale 10 on the lower side
    cert = robust_stability_margin(box, law, decay_rate=False, slack=1e-6)
    assert cert.method == "zero exclusion (exact)"

    def absc(k: float) -> float:
        return spectral_abscissa(closed_loop(plant.with_coefficients(k=k), law))

    # the witness's k is where a root crosses: stable just before, unstable just after, and no
    # earlier crossing on the way from the nominal k = 1 (coarse scan of both sides)
    k_c = cert.witness.params["k"]
    m = cert.margin[0]
    assert k_c == pytest.approx(1.0 + 0.5 * m, rel=1e-5)
    assert absc(k_c * (1 - 1e-4)) < 0 < absc(k_c * (1 + 1e-4))
    for t in np.linspace(0.0, 1.0, 7)[1:-1]:
        assert absc(1.0 + t * 0.5 * m) < 0 and absc(1.0 - t * 0.1 * m) < 0
