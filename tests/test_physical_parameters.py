"""Physical parameters that multiply and divide: certified, decided, never misreported.

Each numbered item of the issue that asked for this has a regression test here, on plants
written as an engineer writes them (tests/zoo_physical and tests/data/physical).  The
independent check is the oracle of tests/oracle.py (an argument-principle count and the
rightmost roots of a discretised generator; no quietloop.analysis code).
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from oracle import verdict_at
from quietloop._errors import ParameterError
from quietloop._expressions._expressions import Expression
from quietloop._model._plant_model import PlantModel
from quietloop._model._uncertainty import ParameterBox
from quietloop._scenario._scenario_file import load_scenario
from quietloop.analysis import robust_stability_margin
from quietloop.analysis._certificate._certificate import DecayRateResult
from quietloop.analysis._certificate._decide import consistent_decay
from quietloop.analysis._certificate._member_search import search_members
from quietloop.analysis._certificate._subdivision import subdivide
from quietloop.analysis._characteristic._family import characteristic_family
from quietloop.cli import main

DATA = Path(__file__).parent / "data" / "physical"
ZOO = Path(__file__).parent / "zoo_physical"


@pytest.fixture(scope="module")
def quotients():
    """m1, m2 in [0.8, 1.2], ks in [0.5, 2], k = ks/(m1 m2): the paper's law, unstable corner."""
    return load_scenario(ZOO / "two_mass_spring_3p.toml")


@pytest.fixture(scope="module")
def quotients_cert(quotients):
    return robust_stability_margin(quotients.box, quotients.law, decay_rate=False)


def _at(poly: dict, point) -> float:
    """A polynomial ``{exponents: coefficient}`` at a point, in floats."""
    return sum(float(c) * math.prod(v**k for v, k in zip(point, mono, strict=True))
               for mono, c in poly.items())


# ------------------------------------------------------------------ exact rational forms
@pytest.mark.parametrize("text", ["ks/(m1*m2)", "ks*(1/m1 + 1/m2)", "ks/m1 + ks/m2 - 3",
                                  "(m1 + 2)^-2 * ks", "2*ks/(m1 - m2/4) + m1^2"])
def test_the_rational_form_equals_the_expression(text):
    """numerator / denominator against the expression's own float evaluation, at random points."""
    names = ("ks", "m1", "m2")
    e = Expression.parse(text, names=names)
    num, den = e.rational(names)
    rng = np.random.default_rng(1)
    for point in rng.uniform(0.6, 1.4, size=(20, 3)):
        values = dict(zip(names, point, strict=True))
        assert _at(num, point) / _at(den, point) == pytest.approx(e(values), rel=1e-12)


def test_cleared_coefficients_have_the_plants_zeros(quotients):
    """d Q / d and d k R / d are the plant's coefficients at every point; d > 0 on the box."""
    box = quotients.box
    cleared = box.cleared_coefficients()
    mono = tuple(int(n in ("m1", "m2")) for n in box.names)
    assert cleared.rational and cleared.denominator == {mono: Fraction(1)}  # d = m1 m2
    for point in box.sample(10, seed=3):
        plant = box.plant_at(point)
        d = _at(cleared.denominator, point)
        assert d > 0
        assert [_at(p, point) / d for p in cleared.Q] == pytest.approx(list(plant.Q[::-1]),
                                                                      rel=1e-12)
        assert [_at(p, point) / d for p in cleared.kR] == pytest.approx(
            list(plant.k * np.asarray(plant.R[::-1])), rel=1e-12)


def test_a_denominator_that_may_vanish_names_its_key_path(quotients):
    """Item 1: the error names plant.Q[2], the expression and the fix."""
    model = PlantModel(Q=[1, 0, "ks/(m1 - 0.9)", 0, 0], k="ks", parameters=["ks", "m1"])
    box = ParameterBox.from_model(model, {"ks": (1.0, 0.5, 2.0), "m1": (1.0, 0.8, 1.2)})
    with pytest.raises(ParameterError, match=r"plant\.Q\[2\].*may reach 0.*narrow"):
        robust_stability_margin(box, quotients.law, decay_rate=False)


# ------------------------------------------------------------------ verdicts
def test_division_is_certified_and_the_unstable_corner_is_the_witness(quotients, quotients_cert):
    """Items 1-2: quotients as written are certified; the family with the unstable corner
    ks = 2, m1 = m2 = 0.8 is "unstable", its witness's zero proved, confirmed by the oracle."""
    cert = quotients_cert
    assert cert.verdict == "unstable"
    wit = cert.witness
    assert wit.proved and wit.root.real - wit.root_radius > 0
    oracle = verdict_at(quotients, wit.params)
    assert not oracle.stable and oracle.abscissa == pytest.approx(wit.root.real, abs=1e-6)
    assert cert.margin[0] <= cert.margin[1] <= 1.0
    # the oracle along the ray to that corner: m* lies where it crosses, inside the bracket
    ref = np.array([quotients.box.nominal[n] for n in quotients.box.names])
    corner = np.array([wit.params[n] for n in quotients.box.names])
    stable_at = [verdict_at(quotients, ref + s * (corner - ref)).stable for s in (0.70, 0.77)]
    assert stable_at == [True, False] and cert.margin[0] <= 0.77


def test_reciprocal_masses_give_the_same_verdict():
    """Item 2, restated with i1 = 1/m1, i2 = 1/m2 as the old error suggested: no more
    'inconclusive' with a positive beta*: unstable, and beta* below the witness's -1.044."""
    scn = load_scenario(DATA / "two_mass_spring_3p_reciprocals.toml")
    cert = robust_stability_margin(scn.box, scn.law, max_boxes=0)
    assert cert.verdict == "unstable" and cert.witness.proved
    dec = cert.decay_rate
    assert dec.lower <= dec.upper <= -1.04


def test_a_stable_nonlinear_box_is_proved(tmp_path):
    """The same box with h = 0.03 is stable on the oracle's grid, and proved."""
    scn = load_scenario(DATA / "two_mass_spring_3p_h003.toml")
    cert = robust_stability_margin(scn.box, scn.law, decay_rate=False)
    assert cert.verdict == "robustly stable" and cert.margin[0] >= 1.0
    for point in scn.box.vertices():
        assert verdict_at(scn, point).stable


def test_the_float_path_sees_the_nonlinear_terms():
    """Item 3: a near-dummy factor g makes the family nonlinear; the float margin and decay rate
    stay those of the one-parameter family (1.355, beta* <= 0.2297), not the cap and the
    nominal plant's 0.3414."""
    scn = load_scenario(DATA / "acc_dummy_factor.toml")
    est = robust_stability_margin(scn.box, scn.law, rigorous=False)
    one = load_scenario(Path(__file__).parents[1] / "src/quietloop/scenarios/two_mass_spring.toml")
    ref = robust_stability_margin(one.box, one.law)
    assert est.margin[0] == pytest.approx(ref.margin[0], rel=5e-3)
    assert est.decay_rate.lower <= ref.decay_rate.upper + 1e-3
    assert est.decay_rate.lower < 0.3


def test_a_bracket_is_a_bracket():
    """Item 5: a float lower end above a witness's upper end is discarded, with the reason; a
    proved bracket is left alone."""
    crossed = DecayRateResult(0.12088, 0.11683, None, certified=False, reason="")
    fixed = consistent_decay(crossed)
    assert fixed.lower <= fixed.upper and "discarded" in fixed.reason
    ok = DecayRateResult(0.1, 0.2, None, certified=True)
    assert consistent_decay(ok) is ok


def test_beta_above_the_decay_rate_is_never_called_stable():
    """Item 5: --beta above the true decay rate (0.2297 on the one-parameter benchmark)."""
    one = load_scenario(Path(__file__).parents[1] / "src/quietloop/scenarios/two_mass_spring.toml")
    cert = robust_stability_margin(one.box, one.law, beta=0.25, decay_rate=False)
    assert cert.verdict in ("unstable", "inconclusive")


# ------------------------------------------------------------------ search and subdivision
def test_the_search_finds_the_paper_r5_corner():
    """On the paper's box the search's worst member is the corner the certificate's decay
    witness names (the r = 5 design's beta* upper end -0.0677), its zero proved."""
    scn = load_scenario(Path(__file__).parents[1] / "src/quietloop/scenarios/table1_proposed_r5.toml")
    fam = characteristic_family(scn.box, scn.law)
    found = search_members(scn.box, scn.law, fam)
    assert found.params == {"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0}
    assert found.proved and found.right_of(0.0)
    assert found.root[0] == pytest.approx(0.06765, abs=1e-4)


def test_subdivision_decides_and_reports_its_budget(quotients):
    """The branch and bound alone: a proved unstable piece centre on the unstable box, a proved
    stable box, and a budget that runs out with the share proved."""
    res = subdivide(quotients.box, quotients.law, max_boxes=400, time_limit=60)
    assert res.outcome == "witness" and res.witness.proved
    assert not verdict_at(quotients, res.witness.params).stable
    short = subdivide(quotients.box, quotients.law, max_boxes=3, time_limit=60)
    assert short.outcome == "budget" and 0 <= short.proved_fraction < 1 and "3 pieces" in short.reason
    stable = load_scenario(DATA / "two_mass_spring_3p_h003.toml")
    assert subdivide(stable.box, stable.law, max_boxes=50).outcome == "proved"


def test_an_exhausted_budget_is_inconclusive_with_the_share(quotients, monkeypatch):
    """'inconclusive' only when the budget runs out, saying how much of the box was proved."""
    import quietloop.analysis._certificate._decide as decide_mod
    from quietloop.analysis._certificate._member_search import MemberSearch

    def blind(box, law, fam, **kw):  # a search that finds nothing: the subdivision must decide
        return MemberSearch(dict(box.point_dict(box.nominal_point)), -1.0, None, None, 0.0, 1)

    import quietloop.analysis._certificate._certificate as cert_mod

    monkeypatch.setattr(decide_mod, "search_members", blind)
    monkeypatch.setattr(cert_mod, "search_members", blind)
    cert = robust_stability_margin(quotients.box, quotients.law, decay_rate=False, max_boxes=4)
    assert cert.verdict == "inconclusive" and "% of the box proved" in cert.reason
    assert cert.subdivision["boxes"] == 4
    json.dumps(cert.to_dict()["subdivision"], allow_nan=False)
    full = robust_stability_margin(quotients.box, quotients.law, decay_rate=False, max_boxes=400)
    assert full.verdict == "unstable" and full.subdivision["outcome"] == "witness"


def test_certify_cli_budget_and_exit_status(tmp_path):
    """quietloop certify --max-boxes on a physical plant: exit 0 on a proof, the JSON strict,
    a bad budget refused with exit 2."""
    out = tmp_path / "c.json"
    rc = main(["certify", str(ZOO / "cart_pendulum.toml"), "--max-boxes", "50", "--quiet",
               "--json", str(out), "--out", str(tmp_path)])
    assert rc == 0
    json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))
    assert main(["certify", str(ZOO / "cart_pendulum.toml"), "--max-boxes", "-1"]) == 2


ZOO_FILES = sorted(ZOO.glob("*.toml"))
#: the DC motor's certificate takes 90-200 s (cutoff 1.5e5 rad/s, a Bernstein enclosure of
#: degree 2): it runs, marked slow
SLOW = {"dc_motor"}


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.stem in SLOW
                                  else p for p in ZOO_FILES], ids=[p.stem for p in ZOO_FILES])
def test_the_certificate_agrees_with_the_dense_oracle(path):
    """On every physical zoo plant: "robustly stable" exactly where the oracle finds every grid
    member stable, "unstable" (a proved witness the oracle confirms) where it does not."""
    from test_zoo_physical import claimed_verdict  # the oracle's dense verdict, stored per file

    scn = load_scenario(path)
    claim, _ = claimed_verdict(path)
    cert = robust_stability_margin(scn.box, scn.law, decay_rate=False)
    if claim == "stable":
        assert cert.verdict == "robustly stable", cert.message
    else:
        assert cert.verdict == "unstable" and cert.witness.proved, cert.message
        assert not verdict_at(scn, cert.witness.params).stable
    assert cert.margin[0] <= cert.margin[1]


# ------------------------------------------------------------------ gains
def test_noise_gains_over_a_nonlinear_box_are_a_labelled_search():
    """The gains take quotients as written: a search over the box's members (vertices, Sobol
    points), each member's gain the one frequency_response computes from its closed loop (a
    second algorithm: the DelaySystem, exact delays); the result says it is a search, and a
    proved bound is refused with a clear message."""
    from quietloop._model._control import closed_loop
    from quietloop.analysis import frequency_response, worst_case_gain

    scn = load_scenario(DATA / "two_mass_spring_3p_h003.toml")
    res = worst_case_gain(scn.box, scn.law, "u", "w", (400.0, 2200.0))
    assert res.members > 0 and res.to_dict()["basis"].startswith("search over")
    loop = closed_loop(scn.box.plant_at(res.params), scn.law)
    direct = abs(frequency_response(loop, [res.omega], "w", "u").response[0, 0, 0])
    assert res.gain == pytest.approx(direct, rel=1e-9)
    # no member of the search is worse there, by the same independent computation
    for point in scn.box.vertices():
        member = closed_loop(scn.box.plant_at(point), scn.law)
        assert abs(frequency_response(member, [res.omega], "w", "u").response[0, 0, 0]) \
            <= res.gain * (1 + 1e-9)
    with pytest.raises(ParameterError, match="affine"):
        worst_case_gain(scn.box, scn.law, "u", "w", (400.0, 2200.0), rigorous=True)


def test_an_unstable_roots_verdict_is_proved_and_a_stable_one_called_numerical(quotients):
    """Where the argument principle does not decide (a nonlinear box), the rightmost roots do: an
    unstable member's root is then proved (Krawczyk on its exact chi), a stable verdict says it
    is numerical, and the JSON carries which."""
    from quietloop.analysis import points_stability

    names = quotients.box.names
    corner = [{"m1": 0.8, "m2": 0.8, "ks": 2.0}[n] for n in names]
    nominal = [quotients.box.nominal[n] for n in names]
    bad, good = points_stability(quotients.box, quotients.law, [corner, nominal])
    assert bad.unstable and bad.proved and "proved" in bad.message
    assert bad.to_dict()["proved"] is True
    assert good.stable and (good.proved == (good.method == "argument principle"))
    if good.method == "spectral":
        assert "numerical" in good.message


def test_the_worst_member_of_a_stable_box_has_its_zero_proved():
    """On a stable nonlinear box the search's worst member is the decay rate's witness: its zero
    is located and proved (the characteristic function's terms are ~1e14 there, so Newton's
    float residual is judged against them), at the oracle's rightmost root."""
    scn = load_scenario(DATA / "two_mass_spring_3p_h003.toml")
    fam = characteristic_family(scn.box, scn.law)
    found = search_members(scn.box, scn.law, fam, depth=7.5)
    assert found.proved and found.root[0] < 0
    assert verdict_at(scn, found.params).abscissa == pytest.approx(found.root[0], abs=1e-6)
