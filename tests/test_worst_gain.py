"""Exact worst-case gains over the box, checked against the closed loop's own frequency response."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import paper
from quietloop._errors import ParameterError
from quietloop._model._control import OutputFeedback, closed_loop
from quietloop._model._filters import LowPassCascade
from quietloop._model._plant import Plant
from quietloop._model._plant_model import PlantModel
from quietloop._model._uncertainty import ParameterBox
from quietloop.analysis._gains._worst_gain import worst_case_curve, worst_case_gain
from quietloop.estimators import DelayedDifferences

PAIRS = [("z0", "f"), ("e3", "w"), ("u", "w"), ("z1", "w"), ("e0", "f"), ("u", "f")]


def gain(box, law, params, out, inp, w):
    loop = closed_loop(box.plant_at(params), law)
    H = loop.transfer_matrix(np.atleast_1d(w))
    return np.abs(H[:, loop.outputs.index(out), loop.inputs.index(inp)])


@pytest.mark.parametrize("row", ["proposed_r2", "hgo", "lphgo_injected"])
def test_worst_case_bounds_every_sample_and_is_attained(row):
    scn = paper.table1_scenario(row)
    w = np.array([0.5, 3.0, 437.5])
    pts = np.vstack([scn.box.vertices(), scn.box.sample(20, 1)])
    for out, inp in PAIRS:
        worst = worst_case_curve(scn.box, scn.law, out, inp, w)
        samp = np.max([gain(scn.box, scn.law, p, out, inp, w) for p in pts], axis=0)
        # the maximum over the continuum is at least every sampled value (rounding ~1e-12)
        assert np.all(worst >= samp * (1 - 1e-9)), (out, inp)
    if row != "proposed_r2":
        return  # the others are unstable over the box: their gains there blow up near a pole
    # the point the band search reports gives the reported gain (an independent evaluation)
    wc = worst_case_gain(scn.box, scn.law, "z0", "f", (0.5, 5.0))
    params = np.array([wc.params[n] for n in scn.box.names])
    assert scn.box.contains(params, tol=1e-12)
    assert gain(scn.box, scn.law, params, "z0", "f", wc.omega)[0] == pytest.approx(wc.gain, rel=1e-9)
    assert wc.gain >= wc.nominal_gain


def test_single_frequency_and_nominal_value():
    scn = paper.table1_scenario("proposed_r2")
    wc = worst_case_gain(scn.box, scn.law, "z0", "f", (1.0, 1.0))
    nominal = gain(scn.box, scn.law, [scn.plant.coefficients[n] for n in scn.box.names], "z0", "f",
                   1.0)[0]
    assert wc.nominal_gain == pytest.approx(nominal, rel=1e-10)
    assert wc.gain > nominal and wc.omega == 1.0


def test_refusals():
    scn = paper.table1_scenario("proposed_r2")
    with pytest.raises(ParameterError, match="output"):
        worst_case_gain(scn.box, scn.law, "e7", "w")
    with pytest.raises(ParameterError, match="input"):
        worst_case_gain(scn.box, scn.law, "e0", "v")
    p2 = Plant(Q=scn.plant.Q, R=(1.0, 2.0))
    law2 = OutputFeedback(alpha=7, d=(0.9, 1.5, 2.0), estimator=DelayedDifferences(h=0.05, order=3),
                          filter=LowPassCascade(r=2, mu=0.01))
    krbox = ParameterBox(p2, {"k": (0.5, 2.0), "r0": (1.5, 2.5)})  # k R bilinear: not affine
    searched = worst_case_gain(krbox, law2, "e0", "w")  # a search over its members, so labelled
    assert searched.members > 0 and searched.to_dict()["basis"].startswith("search")
    with pytest.raises(ParameterError, match="not affine"):  # no proved bound without affinity
        worst_case_gain(krbox, law2, "e0", "w", rigorous=True)
    with pytest.raises(ParameterError, match="band"):
        worst_case_gain(scn.box, scn.law, "e0", "w", (600.0, 400.0))


# ---------------------------------------------------------------- uncertain k, physical parameters
def _grid_max(box, law, pairs, w, n):
    """Per (output, input), the max of |H| over an n-point-per-axis grid of the box (a lower
    bound of the true maximum), from the closed loop's own frequency response."""
    axes = [np.linspace(lo, hi, n) for lo, hi in box.intervals.values()]
    best = {pair: np.zeros(len(w)) for pair in pairs}
    for pt in np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, box.dimension):
        loop = closed_loop(box.plant_at(pt), law)
        H = np.abs(loop.transfer_matrix(w))
        for out, inp in pairs:
            best[(out, inp)] = np.maximum(best[(out, inp)], H[:, loop.outputs.index(out),
                                                              loop.inputs.index(inp)])
    return best


def test_uncertain_gain_against_a_dense_sweep():
    # k alone: H is a Moebius map of the real k, the maximum is on the segment in closed form
    scn = paper.table1_scenario("proposed_r2")
    box = ParameterBox(scn.plant, {"k": (0.6, 1.6)})
    w = np.array([0.5, 3.0, 437.5])
    dense = _grid_max(box, scn.law, PAIRS, w, 1001)
    for out, inp in PAIRS:
        worst = worst_case_curve(box, scn.law, out, inp, w)
        # never below a sampled value (rounding); a 1001-point sweep of a smooth function of k is
        # within (spacing / 2)^2 x curvature of the maximum: 1e-4 relative covers it with room
        assert np.all(worst >= dense[(out, inp)] * (1 - 1e-9)), (out, inp)
        assert np.all(worst <= dense[(out, inp)] * (1 + 1e-4)), (out, inp)


def test_q_and_k_together_interior_maxima_of_two_faces():
    # (q0, k) together: |H| is not a function of one complex variable; its maximum over the
    # face is still on an edge (the argument of _worst_affine), which an 81 x 81 sweep of the
    # whole face, interior included, checks
    scn = paper.table1_scenario("proposed_r2")
    box = ParameterBox(scn.plant, {"q0": (-1.0, 1.0), "k": (0.7, 1.4)})
    w = np.array([0.3, 1.0, 2.5])
    pairs = [("z0", "f"), ("e3", "w"), ("u", "w")]
    dense = _grid_max(box, scn.law, pairs, w, 81)
    for out, inp in pairs:
        worst = worst_case_curve(box, scn.law, out, inp, w)
        assert np.all(worst >= dense[(out, inp)] * (1 - 1e-9)), (out, inp)
        # a grid of spacing 1/80 of each width is within ~(1/160)^2 x curvature: 1e-3 relative
        assert np.all(worst <= dense[(out, inp)] * (1 + 1e-3)), (out, inp, worst / dense[(out, inp)])


def test_physical_parameter_two_mass_spring():
    # x2/u = ks / (s^4 + 2 ks s^2): ks enters q2 and the gain together (one parameter, affine)
    model = PlantModel(Q=[1, 0, "2*ks", 0, 0], k="ks", parameters=["ks"])
    box = ParameterBox.from_model(model, {"ks": (1.0, 0.5, 2.0)})
    law = paper.table1_scenario("proposed_r2").law
    w = np.array([0.7, 2.0, 500.0, 2000.0])
    pairs = [("z0", "f"), ("e3", "w"), ("u", "w")]
    dense = _grid_max(box, law, pairs, w, 1001)
    for out, inp in pairs:
        worst = worst_case_curve(box, law, out, inp, w)
        # as for the uncertain gain above: a 1001-point sweep of one smooth parameter
        assert np.all(worst >= dense[(out, inp)] * (1 - 1e-9))
        assert np.all(worst <= dense[(out, inp)] * (1 + 1e-4))
    wc = worst_case_gain(box, law, "u", "w", (400.0, 2500.0))
    assert box.contains(wc.params) and set(wc.params) == {"ks"}
    assert gain(box, law, wc.params, "u", "w", wc.omega)[0] == pytest.approx(wc.gain, rel=1e-9)


@pytest.mark.parametrize("row", ["proposed_r5", "proposed_r2", "hgo", "lphgo_injected"])
def test_the_compiled_rectangle_worst_case_equals_the_numpy_edges(row):
    # the same closed form per edge, compiled (one pass) and in numpy: the maxima agree to
    # rounding of the quadratic's root (measured <= 6e-9 relative where an edge's maximum is
    # flat, 1e-15 elsewhere)
    from quietloop.analysis._gains import _worst_gain as wg

    scn = paper.table1_scenario(row)
    for output, inp in (("e3", "w"), ("u", "w"), ("z0", "f")):
        loop = wg._prepare(scn.box, scn.law, output, inp)
        p = wg._pieces(loop, np.geomspace(1.0, 1e4, 2000))
        fast, _ = wg._worst(p)
        ref, _ = wg._worst_numpy(p)
        assert np.allclose(fast, ref, rtol=1e-7, atol=0)
