"""Time-domain specs of the tuner (peak, settling), the search over the box, and early validation.

The references are direct simulations of the closed loop (:func:`quietloop.simulation`) at the
points the search reports, and the stand-in certifier of ``test_design`` keeps the tunes fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from quietloop._errors import ParameterError, ScenarioError
from quietloop._model._control import closed_loop, closed_loop_state
from quietloop._scenario._scenario_file import scenario_from_dict
from quietloop.simulation import simulate
from quietloop.tuning import design_spec_from_dict, tune
from quietloop.tuning._timedomain import peak_search, run_at, settling_search
from test_design import BASE, CERT, SPEC

KICK = {**BASE, "plant": {**BASE["plant"], "z0": [1.0, 0.0]},
        "signals": {"f": {"type": "impulse", "amplitude": 0.5}}}


@pytest.fixture(scope="module")
def kicked():
    return scenario_from_dict(KICK)


def direct(scn, law, point=None):
    """The run, built by hand from the closed loop (independent of timedomain.run_at)."""
    plant = scn.plant if point is None else scn.box.plant_at(point)
    loop = closed_loop(plant, law)
    x0 = closed_loop_state(loop, plant, list(scn.z0))
    return simulate(loop, scn.t_final, inputs={"w": scn.w, "f": scn.f}, x0=x0)


def test_nominal_peak_and_settling_are_those_of_the_run(kicked):
    res = direct(kicked, kicked.law)
    got = peak_search(kicked, kicked.law, "u")
    assert got.basis == "simulation" and got.point is None and got.runs == 1
    assert got.value == np.max(np.abs(res["u"]))
    st = settling_search(kicked, kicked.law, {"output": "z0", "band": 0.05, "final": 0.0})
    z = np.abs(res["z0"])
    outside = res.time[z > 0.05]
    # the run leaves the band for the last time at the last outside sample (the crossing is
    # interpolated between it and the next one)
    assert outside[-1] <= st.value <= res.time[np.searchsorted(res.time, outside[-1]) + 1]


def test_box_search_reports_its_worst_point_and_beats_every_vertex(kicked):
    got = peak_search(kicked, kicked.law, "u", over="box", samples=6)
    assert got.basis == "search" and set(got.point) == set(kicked.box.names)
    point = np.array([got.point[n] for n in kicked.box.names])
    assert kicked.box.contains(point)
    # the value is the peak of the run at the reported point (an independent simulation)
    assert np.max(np.abs(direct(kicked, kicked.law, point)["u"])) == pytest.approx(got.value, rel=1e-12)
    for v in kicked.box.vertices():
        assert np.max(np.abs(direct(kicked, kicked.law, v)["u"])) <= got.value * (1 + 1e-12)
    # inside an optimizer only the vertices and the nominal point are tried
    quick = peak_search(kicked, kicked.law, "u", over="box", thorough=False)
    assert quick.runs == 1 + len(kicked.box.vertices()) and quick.value <= got.value


def test_spec_parses_and_refuses_the_time_domain_tables(kicked):
    cons = {**SPEC["constraints"], "peak": {"u": 20.0, "over": "box", "samples": 3},
            "settling": {"time": 3.0, "band": 0.05}}
    spec = design_spec_from_dict({**SPEC, "constraints": cons}, kicked)
    assert spec.peak == {"limits": {"u": 20.0}, "over": "box", "samples": 3}
    assert spec.settling == {"output": "z0", "time": 3.0, "band": 0.05, "final": 0.0,
                             "over": "nominal", "samples": 16}
    bad = [({"peak": {"w": 1.0}}, "design.constraints.peak.w"),
           ({"peak": {"over": "box"}}, "bounds no output"),
           ({"peak": {"u": -1.0}}, "design.constraints.peak.u"),
           ({"settling": {"band": 0.1}}, "design.constraints.settling.time"),
           ({"settling": {"time": 9.0, "band": 0.1}}, "t_final"),
           ({"settling": {"time": 1.0, "band": 0.1, "output": "q"}}, "settling.output"),
           ({"settling": {"time": 1.0, "band": 0.1, "over": "all"}}, "settling.over")]
    for extra, needle in bad:
        with pytest.raises(ScenarioError, match=needle.replace(".", r"\.")):
            design_spec_from_dict({**SPEC, "constraints": {**SPEC["constraints"], **extra}}, kicked)


def test_tune_reports_each_line_with_its_basis_and_the_binding_constraint(kicked):
    cons = {**SPEC["constraints"], "peak": {"u": 1e6, "over": "box", "samples": 2},
            "settling": {"time": 4.5, "band": 0.2}}
    spec = design_spec_from_dict({**SPEC, "constraints": cons, "max_evaluations": 12}, kicked)
    res = tune(kicked, spec, certifier=CERT, workers=1, progress=False)
    lines = {c.name: c for c in res.evaluation.constraints}
    assert lines["peak |u| box"].basis == "search" and lines["peak |u| box"].where is not None
    assert lines["settling z0 to +-0.2 nominal"].basis == "simulation"
    binding = res.binding
    assert binding[0]["ratio"] == max(b["ratio"] for b in binding)  # tightest first
    text = res.format()
    assert "binding constraint:" in text and "(search)" in text and "worst point found" in text
    d = res.to_dict()
    assert d["binding"][0]["name"] == binding[0]["name"]
    line = next(c for c in d["tuned"]["constraints"] if c["name"] == "peak |u| box")
    assert line["basis"] == "search" and line["search"]["samples"] == 2
    assert line["search"]["worst_point"] == line["where"]
    # an impossible peak bound: infeasible, and the report says by how much it is violated
    cons["peak"] = {"u": 1e-6, "over": "nominal"}
    spec = design_spec_from_dict({**SPEC, "constraints": cons, "max_evaluations": 10}, kicked)
    res = tune(kicked, spec, certifier=CERT, workers=1, progress=False)
    assert res.status == "infeasible" and "peak |u| nominal" in res.violated
    assert res.binding[0]["name"] == "peak |u| nominal" and res.binding[0]["ratio"] > 1
    assert "violated by" in res.format()


def test_a_spec_that_cannot_be_evaluated_fails_before_the_first_run():
    # k and r0 uncertain together: the exact worst case over the box is not available, and
    # the tuner says so at once instead of "infeasible (evaluation failed)" after every run
    data = {**BASE, "plant": {"Q": [1.0, 1.0, 1.0], "R": [1.0, 2.0]},
            "box": {"k": [0.8, 1.2], "r0": [1.5, 2.5]},
            "controller": {**BASE["controller"], "D": [1.0]}}
    data["controller"]["estimator"] = {"type": "delayed_differences", "h": 0.05}
    scn = scenario_from_dict(data)
    spec = design_spec_from_dict({**SPEC, "objective": {"outputs": {"e0": 1.0}, "over": "box"}}, scn)
    calls = []

    class Counting:
        @staticmethod
        def robust_stability_margin(box, law, **kwargs):
            calls.append(1)
            return CERT.robust_stability_margin(box, law, **kwargs)

        from quietloop.analysis._gains._worst_gain import worst_case_gain

    with pytest.raises(ParameterError, match="cannot be evaluated on the start design"):
        tune(scn, spec, certifier=Counting(), workers=1, progress=False)
    assert len(calls) <= 1  # one probe of the start design, no run
    assert run_at(scn, scn.law).ok


# ------------------------------------------------------------- time-domain objectives
def test_peak_and_settling_objectives_parse_and_refuse_with_the_key_and_the_fix(kicked):
    spec = design_spec_from_dict({**SPEC, "objective": {"type": "peak", "output": "u",
                                                        "over": "box", "samples": 4}}, kicked)
    assert (spec.objective_type, spec.objective_outputs, spec.objective_over) == ("peak", {"u": 1.0}, "box")
    assert spec.objective_time == {"samples": 4}
    spec = design_spec_from_dict({**SPEC, "objective": {"type": "settling", "band": 0.1}}, kicked)
    assert spec.objective_outputs == {"z0": 1.0}
    assert spec.objective_time == {"samples": 16, "output": "z0", "band": 0.1, "final": 0.0}
    bad = [({"type": "peek", "output": "u"}, "design.objective.type", "peak"),
           ({"type": "peak", "output": "q"}, "design.objective.output", "use one of"),
           ({"type": "peak", "output": "u", "outputs": {"u": 1.0}}, "design.objective.output",
            "one of output or outputs"),
           ({"type": "settling"}, "design.objective.band", "band = 0.05"),
           ({"type": "settling", "band": -1.0}, "design.objective.band", "band"),
           ({"type": "settling", "band": 0.1, "outputs": {"u": 1.0}}, "design.objective.outputs",
            'output = "z0"'),
           ({"type": "band_peak", "outputs": {"u": 1.0}, "band": 0.1}, "design.objective.band",
            "remove it"),
           ({"type": "peak", "output": "u", "over": "all"}, "design.objective.over", "nominal"),
           ({"type": "peak", "output": "u", "samples": -2}, "design.objective.samples", "samples")]
    for obj, key, fix in bad:
        with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as info:
            design_spec_from_dict({**SPEC, "objective": obj}, kicked)
        assert fix in str(info.value), (obj, str(info.value))


def test_a_peak_objective_is_the_runs_peak_and_is_labelled_search_over_the_box(kicked):
    spec = design_spec_from_dict({**SPEC, "objective": {"type": "peak", "output": "u",
                                                        "over": "box", "samples": 4},
                                  "max_evaluations": 10}, kicked)
    res = tune(kicked, spec, certifier=CERT, workers=1, progress=False)
    ev = res.evaluation
    assert ev.objective_basis == "search"
    found = ev.objective_search["u"]
    assert found["samples"] == 4 and set(found["worst_point"]) == set(kicked.box.names)
    point = np.array([found["worst_point"][n] for n in kicked.box.names])
    # the objective is the peak of an independent simulation at the reported worst point
    assert ev.objective == pytest.approx(np.max(np.abs(direct(kicked, res.tuned.law, point)["u"])),
                                         rel=1e-12)
    assert "objective peak |u|" in res.format() and "(search box)" in res.format()
    d = res.to_dict()
    assert d["tuned"]["objective_basis"] == "search"
    # the published schema holds for a searched objective and searched lines
    import json
    from pathlib import Path

    import jsonschema

    schema = json.loads((Path(__file__).parents[1] / "docs/schema/tune.schema.json").read_text())
    jsonschema.validate(json.loads(json.dumps(d, allow_nan=False)), schema)
    # nominal: the run at the nominal plant, labelled simulation
    spec = design_spec_from_dict({**SPEC, "objective": {"type": "settling", "band": 0.2},
                                  "max_evaluations": 10}, kicked)
    res = tune(kicked, spec, certifier=CERT, workers=1, progress=False)
    st = settling_search(kicked, res.tuned.law, {"output": "z0", "band": 0.2, "final": 0.0})
    assert res.evaluation.objective == st.value and res.evaluation.objective_basis == "simulation"


# ------------------------------------------------------------- the search against a dense grid
def test_search_points_are_a_seeded_scrambled_sobol_net():
    from quietloop.tuning._timedomain import search_points

    p = search_points([0.5], [2.0], 16, seed=3)
    assert p.shape == (16, 1) and np.all((p >= 0.5) & (p <= 2.0))
    # a (0, m, 1)-net: 16 points, exactly one in each of 16 equal intervals (independent draws
    # leave some empty with probability 1 - 16!/16^16 > 0.999)
    assert np.array_equal(np.sort(np.floor((p[:, 0] - 0.5) / 1.5 * 16)), np.arange(16))
    q = search_points([0.0, 0.0], [1.0, 1.0], 16, seed=3)
    for j in range(2):
        assert np.array_equal(np.sort(np.floor(q[:, j] * 16)), np.arange(16))
    assert np.array_equal(q, search_points([0, 0], [1, 1], 16, seed=3))
    assert not np.array_equal(q, search_points([0, 0], [1, 1], 16, seed=4))


#: the search's worst must reach the dense grid's maximum within this relative tolerance
DENSE_RTOL = 1e-3


@pytest.mark.parametrize("name", ["two_mass_spring", "lightly_damped"])
def test_search_reaches_the_maximum_of_a_dense_grid_on_zoo_plants(name):
    from pathlib import Path

    from quietloop.tuning import load_design
    from quietloop.tuning._timedomain import _settling

    scn, _ = load_design(Path(__file__).parent / "zoo" / f"{name}.toml")
    box = scn.box
    # 400 points: a regular grid (1 parameter) or 20 x 20 (2), independent of the Sobol points
    axes = [np.linspace(lo, hi, 400 if box.dimension == 1 else 20) for lo, hi in
            zip(box.lower, box.upper, strict=True)]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(box.dimension, -1).T
    def dense_run(p):  # built by hand, z0 evaluated at the point (z0 = [0, 1, 0, -ks] here)
        plant = box.plant_at(p)
        loop = closed_loop(plant, scn.law)
        return simulate(loop, scn.t_final, inputs={"w": scn.w, "f": scn.f},
                        x0=closed_loop_state(loop, plant, list(scn.z0_values(p))))

    runs = [dense_run(p) for p in grid]
    st = {"output": "z0", "band": 0.05, "final": 0.0}
    for figure, search in [(lambda r: float(np.max(np.abs(r["e1"]))),
                            lambda: peak_search(scn, scn.law, "e1", over="box")),
                           (lambda r: _settling(r, st, scn.t_final),
                            lambda: settling_search(scn, scn.law, st, over="box"))]:
        dense = max(figure(r) for r in runs)
        got = search()
        assert got.basis == "search" and got.samples == 16
        assert got.value >= dense * (1 - DENSE_RTOL), (name, got.value, dense)
        assert got.runs < 60  # and it took far fewer runs than the grid


def test_a_warning_of_every_evaluation_is_given_once_per_tune(kicked):
    import warnings

    # dt = 0.03 does not divide h = 0.05: the simulator warns at every run of the peak line
    scn = kicked.with_(dt=0.03)
    cons = {**SPEC["constraints"], "peak": {"u": 1e6, "over": "nominal"}}
    spec = design_spec_from_dict({**SPEC, "constraints": cons, "max_evaluations": 10}, scn)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tune(scn, spec, certifier=CERT, workers=1, progress=False)
    said = [str(w.message) for w in caught if "does not divide every delay" in str(w.message)]
    assert len(said) == 1, said
    times = int(said[0].split("given ")[1].split(" times")[0])
    assert times >= 10  # one per evaluation of the run, at least
