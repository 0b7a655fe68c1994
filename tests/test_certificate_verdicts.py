"""How the certificate's verdict follows from what it proved, on plants other than the paper's.

References independent of the value-set code: the loop's rightmost roots along a one-parameter
sweep (spectral discretization, :mod:`quietloop.analysis._certificate._stability`), and Lambert-free closed
forms where the geometry alone decides.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from quietloop import paper
from quietloop._model._control import OutputFeedback, closed_loop
from quietloop._model._filters import LowPassCascade
from quietloop._model._plant import Plant
from quietloop._model._plant_model import PlantModel
from quietloop._model._uncertainty import ParameterBox
from quietloop.analysis._certificate import _certificate as certificate
from quietloop.analysis._certificate._certificate import robust_stability_margin
from quietloop.analysis._certificate._stability import loop_stability
from quietloop.analysis._characteristic._roots import rightmost_roots
from quietloop.estimators import DelayedDifferences

LAW = OutputFeedback(alpha=7, d=(0.9, 1.5, 2, 0.5), estimator=DelayedDifferences(h=0.05, order=4),
                     filter=LowPassCascade(r=5, mu=0.01))


def two_mass_box(lo: float = 0.5, hi: float = 2.0) -> ParameterBox:
    """Two unit masses and a spring ks: x2/u = ks / (s^4 + 2 ks s^2), ks in [lo, hi]."""
    model = PlantModel(Q=[1, 0, "2*ks", 0, 0], k="ks", parameters=["ks"])
    return ParameterBox.from_model(model, {"ks": (1.0, lo, hi)})


def abscissa(box: ParameterBox, law: OutputFeedback, ks: float) -> float:
    return loop_stability(closed_loop(box.plant_at([ks]), law)).abscissa


def test_two_mass_spring_certificate_agrees_with_a_root_sweep():
    box = two_mass_box()
    cert = robust_stability_margin(box, LAW)
    # before: the float margin took the first 64 sign changes of cross(g, c), all rounding
    # noise near omega = 0, missed the crossing at 2.26 rad/s and reported m* in [0, inf]
    # ("inconclusive") although beta* > 0 was proved
    assert cert.verdict == "robustly stable" and cert.method == "zero exclusion (exact)"
    lo, hi = cert.margin
    assert 1.0 < lo <= hi < 1.4
    # the root sweep over ks (an independent algorithm): stable on the whole box, stable down to
    # where the scaled box's lower bound reaches (ks = 1 - lo (1 - 0.5)), and unstable just past
    # the witness (ks = 1 - hi (1 - 0.5)), with its rightmost pair at the critical frequency
    assert max(abscissa(box, LAW, k) for k in (0.5, 1.25, 2.0)) < 0
    assert abscissa(box, LAW, 1.0 - lo * 0.5) < 0
    ks_w = cert.witness.params["ks"]
    assert ks_w == pytest.approx(1.0 - hi * 0.5, rel=1e-12)
    roots = rightmost_roots(closed_loop(box.plant_at([ks_w - 1e-4]), LAW), k=2).roots
    top = roots[np.argmax(roots.real)]
    assert top.real > 0 and abs(abs(top.imag) - cert.critical_omega) < 1e-2
    assert cert.decay_rate.certified and cert.decay_rate.lower > 0


def test_center_scaling_of_the_physical_box():
    box = two_mass_box()
    cert = robust_stability_margin(box, LAW, scaling="center")
    assert cert.verdict == "robustly stable"
    # about the centre 1.25 (half-width 0.75) the crossing ks = 0.3224... is at m = (1.25 - ks)/0.75
    ks = 1.0 - robust_stability_margin(box, LAW).margin[1] * 0.5
    assert cert.margin[0] <= (1.25 - ks) / 0.75 <= cert.margin[1] * (1 + 1e-6)


def test_geometry_caps_the_scaling_where_the_gain_reaches_zero():
    # a stable plant with an uncertain gain: at k -> 0 the loop opens and stays stable, so the
    # margin is set by the box's geometry (k = 1 - m (1 - 0.5) reaches 0 at m = 2)
    plant = Plant(Q=(1, 2, 1))
    box = ParameterBox(plant, {"k": (0.5, 2.0)})
    law = OutputFeedback(alpha=2, d=(1, 1), estimator=DelayedDifferences(h=0.05, order=2),
                         filter=LowPassCascade(r=2, mu=0.01))
    assert box.scale_limit() == pytest.approx(2.0) and box.scale_limit("center") == pytest.approx(
        1.25 / 0.75)
    cert = robust_stability_margin(box, law)
    assert cert.verdict == "robustly stable"
    assert cert.margin[1] == pytest.approx(2.0) and 1.9 < cert.margin[0] < 2.0
    assert cert.scale_limit == pytest.approx(2.0)
    assert any("caps the scaling" in note for note in cert.notes)
    assert "caps the scaling" in cert.message
    # every member of the box is stable: roots at a few gains
    for k in (0.5, 1.0, 2.0):
        assert loop_stability(closed_loop(plant.with_coefficients(k=k), law)).stable


@pytest.mark.parametrize(("h", "verdict"), [(0.0456, "robustly stable"), (0.04566, "unstable")])
def test_a_margin_near_one_is_decided_at_the_default_slack(h, verdict):
    # r = 5 with h = 0.0456 has m* = 1.00088; the lower bound first proved (the estimate less
    # 1e-3) is below 1, so the prover goes on to prove the box itself
    scn = paper.table1_scenario("proposed_r5")
    law = replace(scn.law, estimator=DelayedDifferences(h=h, order=4))
    cert = robust_stability_margin(scn.box, law)
    assert cert.verdict == verdict, cert.message
    if verdict == "robustly stable":
        assert 1.0 <= cert.margin[0] < 1.00088 < cert.margin[1] * (1 + 1e-6)


def test_a_proved_decay_rate_decides_when_the_margin_sweep_does_not(monkeypatch):
    # make the margin's own proof fail: the proved beta* > 0 is then the proof of m* >= 1
    box = two_mass_box()
    real = certificate.margin_bounds

    def failing(*args, **kwargs):
        out = real(*args, **kwargs)
        out.update(lower=0.0, upper=math.inf, witness=None, reason="forced failure")
        return out

    monkeypatch.setattr(certificate, "margin_bounds", failing)
    cert = robust_stability_margin(box, LAW)
    assert cert.decay_rate.certified and cert.decay_rate.lower > 0
    assert cert.verdict == "robustly stable" and cert.margin[0] == 1.0
    assert any("decay rate" in note for note in cert.notes)
    # with the decay rate left out, nothing is proved and the verdict says so
    cert = robust_stability_margin(box, LAW, decay_rate=False)
    assert cert.verdict == "inconclusive" and cert.reason == "forced failure"


def test_independent_coefficients_q2_and_k_do_not_crash_the_segment_search():
    # q2 and k as separate intervals (the correlation lost): before, brentq was handed a
    # bracket whose ends had the same sign in the single-point evaluation and raised
    plant = Plant(Q=(1, 0, 2, 0, 0))
    box = ParameterBox(plant, {"q2": (1.0, 4.0), "k": (0.5, 2.0)})
    cert = robust_stability_margin(box, LAW)
    assert cert.verdict in ("robustly stable", "unstable", "inconclusive")
    assert np.isfinite(cert.margin[0])



def test_polynomial_dependence_is_a_sufficient_test_that_tightens_with_splits():
    # a mass-spring-damper written in its natural frequency and damping: Q = s^2 + 2 zeta wn s +
    # wn^2, k = wn^2 -- products and a square, so the Bernstein enclosure (sufficient) is used
    model = PlantModel(Q=[1, "2*zeta*wn", "wn^2"], k="wn^2", parameters=["wn", "zeta"])
    box = ParameterBox.from_model(model, {"wn": (1.0, 0.6, 1.5), "zeta": (0.2, 0.05, 0.4)})
    law = OutputFeedback(alpha=2, d=(1, 1), estimator=DelayedDifferences(h=0.05, order=2),
                         filter=LowPassCascade(r=2, mu=0.01))
    one = robust_stability_margin(box, law, decay_rate=False)
    four = robust_stability_margin(box, law, decay_rate=False, splits=2)
    assert one.method == "Bernstein enclosure (sufficient)"
    assert four.method == "Bernstein enclosure (sufficient, 4 pieces)"
    assert one.family.nonlinear_names == ("wn", "zeta")
    # a tighter hull proves at least as much
    assert four.margin[0] >= one.margin[0] * (1 - 1e-9)
    # soundness, by an independent test: every member of the box scaled by the proved lower
    # bound is stable (rightmost roots on a grid of the scaled box)
    m = four.margin[0]
    ref = box.nominal_point
    for wn in np.linspace(-1, 1, 3):
        for zeta in np.linspace(-1, 1, 3):
            off = np.array([wn, zeta])
            width = np.where(off < 0, ref - box.lower, box.upper - ref)
            point = ref + m * off * width
            assert loop_stability(closed_loop(box.plant_at(point), law)).abscissa < 0


def test_an_unproved_decay_rate_is_flagged_wherever_it_goes(monkeypatch):
    # make every proof at scale 1 fail: the decay rate's lower end is then the float estimate,
    # and the result, its message, its dict and the tuner's table all say so
    from quietloop.analysis._characteristic import _exclusion as exclusion

    real = exclusion.prove

    def failing(fam, m, beta, max_intervals=20000):
        out = real(fam, m, beta, max_intervals)
        if m == 1.0:
            out.update(ok=False, reason="forced failure")
        return out

    monkeypatch.setattr(exclusion, "prove", failing)
    cert = robust_stability_margin(two_mass_box(), LAW)
    dec = cert.decay_rate
    assert not dec.certified and "float estimate" in dec.reason
    assert "not proved" in dec.message and "not proved" in cert.message
    assert cert.to_dict()["decay_rate"]["certified"] is False
    assert cert.margin[0] > 1.0  # the margin's own proof (m = 1.3539 > 1) is untouched


def test_the_verdict_is_a_string_enum_written_as_its_string():
    import json

    from quietloop.analysis import CertificateResult, Verdict

    res = CertificateResult("unstable", (0.5, 0.9), 1.0, None, None, 10.0, 3, 0.1, "m")
    assert res.verdict is Verdict.UNSTABLE and res.verdict == "unstable"
    assert json.loads(json.dumps(res.to_dict()))["verdict"] == "unstable"
    assert f"{res.verdict}" == "unstable" and not res.robust
    with pytest.raises(ValueError, match="not a valid Verdict"):
        CertificateResult("stable-ish", (0.5, 0.9), 1.0, None, None, 10.0, 3, 0.1, "m")
