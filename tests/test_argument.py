"""The argument-principle test of many box points against the loop's certified rightmost roots."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import paper
from quietloop._model._control import OutputFeedback, closed_loop
from quietloop._model._filters import LowPassCascade
from quietloop._model._plant import Plant
from quietloop._model._uncertainty import ParameterBox
from quietloop.analysis._certificate._argument import certified_points
from quietloop.analysis._certificate._certificate import point_stability
from quietloop.analysis._characteristic._roots import spectral_abscissa
from quietloop.estimators import DelayedDifferences, HighGainObserver


def roots_verdict(box, law, pts):
    return np.array([spectral_abscissa(closed_loop(box.plant_at(p), law)) < 0 for p in pts])


def test_fig1_samples_agree_with_the_roots_and_catch_the_slow_modes():
    scn = paper.fig1_scenario()
    pts = scn.box.sample(300, seed=0)
    v = certified_points(scn.box, scn.law, pts)
    assert v.certified.all()
    # the two slowly growing samples of docs/guide/campaigns.md (abscissa 0.0017 and 0.0094 1/s)
    assert np.flatnonzero(~v.stable).tolist() == [23, 49]
    assert v.zeros[23] == 2 and v.zeros[49] == 2  # one complex pair each
    check = [0, 1, 2, 23, 49, 100]
    assert (v.stable[check] == roots_verdict(scn.box, scn.law, pts[check])).all()


@pytest.mark.parametrize("seed", range(3))
def test_random_designs_agree_with_the_roots(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(0.5, 3.0, 3)
    plant = Plant(Q=(1.0, q[2], q[1], q[0]))
    law = OutputFeedback(alpha=float(rng.uniform(1, 8)), d=(1.0, 2.0, 1.0),
                         estimator=DelayedDifferences(h=float(rng.uniform(0.03, 0.2)), order=3),
                         filter=LowPassCascade(r=int(rng.integers(1, 4)), mu=0.02))
    box = ParameterBox(plant, {"q0": (q[0] - 3, q[0] + 3), "q1": (q[1] - 3, q[1] + 3)})
    pts = box.sample(12, seed)
    v = certified_points(box, law, pts)
    ref = roots_verdict(box, law, pts)
    assert v.certified.all()
    assert (v.stable == ref).all(), (v.stable, ref)
    assert 0 < ref.sum() < len(ref) or seed  # the first design mixes stable and unstable points


def test_observer_loop_and_the_boolean_contract():
    scn = paper.table1_scenario("hgo")
    pts = np.vstack([scn.box.vertices(), scn.box.sample(10, 3)])
    got = point_stability(scn.box, scn.law, pts)
    assert got.dtype == bool and got.shape == (len(pts),)
    assert (got == roots_verdict(scn.box, scn.law, pts)).all()


def test_a_root_on_the_axis_is_not_called_stable():
    # the r = 5 witness of the certificate has its root pushed just past the axis
    from quietloop.analysis._certificate._certificate import robust_stability_margin

    scn = paper.table1_scenario("proposed_r5")
    cert = robust_stability_margin(scn.box, scn.law, decay_rate=False, witness_roots=False)
    w = cert.witness.params
    v = certified_points(scn.box, scn.law, np.array([[w[n] for n in scn.box.names]]))
    assert not v.stable[0]


def test_other_estimator_kinds_are_covered():
    plant = Plant(Q=(1.0, 2.0, 2.0, 1.0))
    law = OutputFeedback(alpha=2.0, d=(1.0, 2.0, 1.0),
                         estimator=HighGainObserver(ell=20.0, order=3, coefficients=(3, 3, 1)))
    box = ParameterBox(plant, {"q2": (0.0, 4.0), "q0": (0.0, 3.0)})
    pts = box.sample(10, 1)
    v = certified_points(box, law, pts)
    assert v.certified.all() and (v.stable == roots_verdict(box, law, pts)).all()


def test_compiled_scan_equals_the_array_formulas():
    """The per-point compiled pass (used by certified_points) against _combine/_passes, the
    same bounds written as whole-array operations: every interval's state is alike and the
    windings agree to rounding (a few 1e-14 rad summed over ~3000 intervals)."""
    from quietloop.analysis._certificate import _argument_taylor as T
    from quietloop.analysis._characteristic._family import characteristic_family
    from quietloop.analysis._characteristic._zero_count import family_cutoff

    scn = paper.table1_scenario("proposed_r5")
    box = scn.box
    fam = characteristic_family(box, scn.law)
    lo = np.array([v[0] for v in box.intervals.values()])
    hi = np.array([v[1] for v in box.intervals.values()])
    pts = lo + (hi - lo) * np.random.default_rng(1).uniform(-0.3, 1.3, size=(60, lo.size))
    ref = np.array([fam.reference[n] for n in fam.names])
    delta = pts[:, [list(box.names).index(n) for n in fam.names]] - ref
    grid = fam.frequency_grid(family_cutoff(fam, 2.0, 0.0), 1500)
    val, dval, b2, err, derr = T._combine(fam, delta, np.abs(delta), grid)
    state = T._passes(val, dval, b2, err, derr, np.diff(grid))
    steps, _ = T._steps(val, err)
    winding = np.sum(np.where(state == 1, steps, 0.0), axis=1)
    state_c, winding_c, _, count = T._scan_points(fam, delta, np.abs(delta), grid,
                                                  T._row_tables(fam, grid))
    assert np.array_equal(state, state_c)
    assert np.array_equal(count, np.sum(state == 1, axis=1))
    np.testing.assert_allclose(winding_c, winding, rtol=0, atol=1e-11)
