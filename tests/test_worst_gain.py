"""Exact worst-case gains over the box, checked against the closed loop's own frequency response."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import paper
from quietloop.analysis.worst_gain import worst_case_curve, worst_case_gain
from quietloop.control import closed_loop
from quietloop.errors import ParameterError
from quietloop.plant import ParameterBox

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
    kbox = ParameterBox(scn.plant, {"k": (0.5, 2.0)})
    with pytest.raises(ParameterError, match="exact only for uncertain Q"):
        worst_case_gain(kbox, scn.law, "e0", "w")
    with pytest.raises(ParameterError, match="band"):
        worst_case_gain(scn.box, scn.law, "e0", "w", (600.0, 400.0))
