"""Robust stability over the box, margins and the analyze report.

The witnesses found by the root-based search are checked by an independent
method: simulating the loop at the witness and fitting the growth of its
envelope.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from quietloop import ParameterError, paper
from quietloop._model._uncertainty import ParameterBox
from quietloop._scenario._scenario_file import dump_scenario_toml
from quietloop.analysis._certificate._certified_margins import certified_margin
from quietloop.analysis._certificate._robust import robust_stability
from quietloop.app._reports import analyze
from quietloop.cli import main

WITNESS = {"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0}


@pytest.fixture(scope="module")
def r5():
    return paper.table1_scenario("proposed_r5")


@pytest.fixture(scope="module")
def small_box(r5):
    """A thin box at the corner where the paper's r = 5 design loses stability."""
    plant = r5.box.plant_at(WITNESS)
    return ParameterBox(plant, {"q3": (-1.0, -0.95), "q1": (2.9, 3.0)})


def test_vertices_find_the_unstable_corner_and_simulation_confirms_it(r5):
    rep = robust_stability(r5.box, r5.law, samples=0, search_starts=0)
    assert rep.unstable and rep.vertices == 16
    assert rep.worst_params == WITNESS
    assert "unstable at" in rep.message
    # independent check: simulate the witness; the envelope grows at the abscissa
    scn = r5.with_(plant=r5.box.plant_at(rep.worst_params), t_final=60.0)
    res = scn.simulate()
    assert res.growth_rate(30.0) == pytest.approx(rep.worst_abscissa, rel=0.05)


def test_local_search_does_not_lose_the_worst_point(r5, small_box):
    rep = robust_stability(small_box, r5.law, samples=4, seed=1, search_starts=1, search_budget=8)
    assert rep.samples == 4 and 0 < rep.search_evaluations <= 8
    assert rep.worst_abscissa == pytest.approx(rep.abscissae.max())
    assert rep.points.shape == (4 + 4 + rep.search_evaluations, 2)
    assert rep.to_dict()["verdict"] == rep.verdict


def test_stable_design_claims_only_what_was_checked():
    scn = paper.table1_scenario("proposed_r2")
    box = ParameterBox(scn.plant, {"q3": (-0.1, 0.1), "q0": (-0.1, 0.1)})
    rep = robust_stability(box, scn.law, samples=2, search_starts=0)
    assert rep.verdict == "no instability found"
    assert rep.message.startswith("no instability found in 4 vertices + 2 samples + 0 search")


def test_margin_needs_the_parameter_in_the_design(small_box):
    hgo = paper.table1_scenario("hgo")
    with pytest.raises(ParameterError, match="is not a parameter of this design"):
        certified_margin(small_box, hgo.law, "h")
    with pytest.raises(ParameterError, match="is not a parameter of this design"):
        certified_margin(small_box, hgo.law, "mu")


def test_box_without_width_and_bad_samples(r5):
    point = ParameterBox(r5.plant, {"q3": (0.0, 0.0)})
    with pytest.raises(ParameterError, match="no width"):
        robust_stability(point, r5.law)
    with pytest.raises(ParameterError, match="samples"):
        robust_stability(r5.box, r5.law, samples=-1)


def test_analyze_report_schema_and_figure(r5, small_box, tmp_path):
    designs = {"proposed_r5": r5.with_(box=small_box), "hgo": paper.table1_scenario("hgo").with_(
        box=ParameterBox(paper.table1_scenario("hgo").plant, {"q3": (-0.05, 0.05)}))}
    rep = analyze(designs, samples=0, margins=False, plot_points=400)
    data = json.loads(rep.write_json(tmp_path / "a.json").read_text())
    for d in data["designs"].values():
        assert set(d) >= {"nominal_rightmost", "certificate", "verdict", "kharitonov_hurwitz",
                          "h_margin", "mu_margin", "band", "band_worst", "band_worst_box"}
        assert set(d["certificate"]) >= {"verdict", "margin", "critical_omega", "witness",
                                         "decay_rate", "omega_cutoff", "intervals", "seconds",
                                         "method"}
        assert len(d["band_worst"]) == 4 and d["band"] == [400.0, 600.0]
    # the nominal rightmost root of the delay-free loop is an eigenvalue of A
    hgo_loop = designs["hgo"].loop()
    assert data["designs"]["hgo"]["nominal_rightmost"][0][0] == pytest.approx(
        np.max(np.linalg.eigvals(hgo_loop.A).real), rel=1e-9)
    # the thin box's nominal point is the unstable corner: the witness is the nominal plant
    cert = data["designs"]["proposed_r5"]["certificate"]
    assert cert["verdict"] == "unstable" and cert["margin"] == [0.0, 0.0]
    assert cert["witness"]["abscissa"] == pytest.approx(0.0677, abs=5e-4)
    hgo = data["designs"]["hgo"]
    assert hgo["verdict"] == "robustly stable" and hgo["certificate"]["margin"][0] > 1
    # over a stable box the worst gain is at least the nominal one
    assert all(b >= n * (1 - 1e-9) for b, n in zip(hgo["band_worst_box"], hgo["band_worst"],
                                                    strict=True))
    fig = rep.frequency_figure()
    png = tmp_path / "f.png"
    fig.savefig(png)
    assert png.stat().st_size > 20_000


def test_analyze_cli_on_a_scenario_file(r5, small_box, tmp_path, capsys):
    f = tmp_path / "thin.toml"
    f.write_text(dump_scenario_toml(r5.with_(plant=small_box.plant, box=small_box, name="thin")))
    out = tmp_path / "out"
    code = main(["analyze", str(f), "--samples", "0", "--no-margins", "--quiet",
                 "--json", str(tmp_path / "a.json"), "--out", str(out), "--band", "450", "550"])
    assert code == 0
    data = json.loads((tmp_path / "a.json").read_text())
    assert data["designs"]["thin"]["band"] == [450.0, 550.0]
    assert (out / "analysis_frequency.png").exists()
    assert "unstable: stability margin m* in [0, 0]" in capsys.readouterr().out


def test_analyze_cli_rejects_an_inverted_band(capsys):
    assert main(["analyze", "--band", "600", "400", "--quiet", "--no-margins", "--samples", "0"]) == 2
    assert "band" in capsys.readouterr().err
