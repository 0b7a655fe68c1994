"""Proved upper bounds of closed-loop gains over the box and the band.

References independent of the proof: the closed loop's own frequency response
(:meth:`DelaySystem.transfer_matrix`, delays as e^{-j omega tau}) sampled densely over the box's
vertices (or a parameter grid) and the band.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from quietloop import paper
from quietloop._errors import ParameterError
from quietloop._model._control import closed_loop
from quietloop._model._uncertainty import ParameterBox
from quietloop._scenario._scenario_file import PACKAGED_SCENARIOS, load_scenario
from quietloop.analysis._gains._certified_gain import gain_family, prove_gain_bound
from quietloop.analysis._gains._worst_gain import worst_case_gain
from quietloop.cli import main

PAIRS = [("z0", "w"), ("e3", "w"), ("u", "w"), ("z1", "f"), ("e0", "f"), ("u", "f")]


def response(box, law, point, out, inp, w):
    loop = closed_loop(box.plant_at(point), law)
    return np.abs(loop.transfer_matrix(w)[:, loop.outputs.index(out), loop.inputs.index(inp)])


@pytest.fixture(scope="module")
def two_mass():
    return load_scenario(PACKAGED_SCENARIOS["two_mass_spring"])


@pytest.mark.parametrize("row", ["proposed_r2", "two_mass"])
def test_the_exact_form_is_the_loops_frequency_response(row, two_mass):
    scn = two_mass if row == "two_mass" else paper.table1_scenario(row)
    w = np.array([0.7, 3.0, 437.0, 2000.0])
    point = scn.box.sample(1, 5)[0]
    offsets = point - scn.box.nominal_point
    for out, inp in PAIRS:
        fam = gain_family(scn.box, scn.law, out, inp)
        ref = response(scn.box, scn.law, point, out, inp, w)
        # two routes to the same rational function: rounding of the coefficient sums only
        np.testing.assert_allclose(fam.gain(w, offsets), ref, rtol=1e-8)


@pytest.fixture(scope="module")
def r5_dense():
    """r = 5 over the paper's box: the vertices x 8,001 frequencies of the band (the worst case
    of these gains lies at a vertex, so this sampling reaches it)."""
    scn = paper.table1_scenario("proposed_r5")
    w = np.linspace(400.0, 600.0, 8001)  # 0.025 rad/s apart: the comb's peaks are ~1 rad/s wide
    out = {"e3": 0.0, "u": 0.0}
    for v in scn.box.vertices():
        loop = closed_loop(scn.box.plant_at(v), scn.law)
        H = np.abs(loop.transfer_matrix(w)[:, :, loop.inputs.index("w")])
        for o in out:
            out[o] = max(out[o], float(np.max(H[:, loop.outputs.index(o)])))
    return scn, out


@pytest.mark.parametrize("output", ["e3", "u"])
def test_proved_bound_is_above_a_dense_sampling_and_within_one_percent(output, r5_dense):
    scn, dense = r5_dense
    wc = worst_case_gain(scn.box, scn.law, output, "w", (400.0, 600.0), rigorous=True)
    assert wc.certified and np.isfinite(wc.upper)
    assert wc.upper >= dense[output]  # a bound: never below any sample
    assert wc.upper <= 1.01 * dense[output]  # and tight: within 1 % of the dense sampling
    assert wc.lower == wc.gain <= wc.upper
    # the attained point is a box point whose gain is the lower end (an independent evaluation)
    point = [wc.params[n] for n in scn.box.names]
    assert scn.box.contains(point, tol=1e-9)
    assert response(scn.box, scn.law, point, output, "w", [wc.omega])[0] == pytest.approx(wc.gain,
                                                                                           rel=1e-9)


def test_physical_parameter_gain_bound_against_a_parameter_sweep(two_mass):
    scn = two_mass
    band = (400.0, 2200.0)
    wc = worst_case_gain(scn.box, scn.law, "u", "w", band, rigorous=True)
    w = np.linspace(*band, 20001)
    dense = max(float(np.max(response(scn.box, scn.law, [ks], "u", "w", w)))
                for ks in np.linspace(0.5, 2.0, 16))
    assert wc.certified and dense <= wc.upper <= 1.01 * dense


def test_a_bound_below_the_attained_gain_is_not_proved():
    scn = paper.table1_scenario("proposed_r2")
    wc = worst_case_gain(scn.box, scn.law, "e3", "w", (400.0, 600.0))
    fam = gain_family(scn.box, scn.law, "e3", "w")
    # the exclusion test must fail somewhere when gamma is below a gain that is attained
    assert not prove_gain_bound(fam, (400.0, 600.0), 0.999 * wc.gain, max_cells=4000).proved
    assert prove_gain_bound(fam, (400.0, 600.0), 1.01 * wc.gain).proved


def test_the_nominal_plant_alone_and_a_single_frequency():
    scn = paper.table1_scenario("proposed_r2")
    point_box = ParameterBox(scn.plant, {})
    wc = worst_case_gain(point_box, scn.law, "z0", "f", (1.0, 1.0), rigorous=True)
    exact = response(scn.box, scn.law, scn.box.nominal_point, "z0", "f", [1.0])[0]
    assert wc.certified and exact <= wc.upper <= 1.01 * exact


def test_refuses_a_box_the_gain_is_not_affine_on():
    from quietloop._model._plant import Plant

    scn = paper.table1_scenario("proposed_r2")
    box = ParameterBox(Plant(Q=scn.plant.Q, R=(1.0, 2.0)), {"k": (0.8, 1.2), "r0": (1.5, 2.5)})
    with pytest.raises(ParameterError, match="not affine"):
        gain_family(box, scn.law, "e0", "w")


def test_certify_band_writes_proved_gains(tmp_path, two_mass):
    path = PACKAGED_SCENARIOS["two_mass_spring"]
    js = tmp_path / "c.json"
    assert main(["certify", str(path), "--band", "400", "600", "--json", str(js),
                 "--out", str(tmp_path)]) == 0
    design = json.loads(js.read_text())["designs"]["two_mass_spring"]
    assert design["band"] == [400.0, 600.0]
    gains = design["gains"]
    assert set(gains) == {"z0", "z1", "z2", "z3", "e0", "e1", "e2", "e3", "u"}
    for g in gains.values():
        assert g["certified"] and g["lower"] <= g["upper"] <= 1.01 * g["lower"]
        assert set(g["params"]) == {"ks"} and 400.0 <= g["omega"] <= 600.0
