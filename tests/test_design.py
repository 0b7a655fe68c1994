"""The tuner on tiny problems, with the float value-set stand-in as certifier (fast).

The plant is Q = s^2 + q1 s + q0 (relative degree 2, q in [0.5, 1.5]^2), the law a
one-pole filter and one delayed difference; each evaluation costs a few tens of ms.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import standin_certificate as sc
from quietloop._errors import ScenarioError
from quietloop._model._filters import LowPassCascade
from quietloop._scenario._scenario_file import scenario_from_dict
from quietloop.tuning import SearchSpace, design_spec_from_dict, tune
from quietloop.tuning._objective import MARGIN_SAFETY, Evaluator
from quietloop.tuning._space import factor_parameters, from_factor_parameters

BASE = {"name": "tiny", "t_final": 5.0, "plant": {"Q": [1.0, 1.0, 1.0]},
        "box": {"q1": [0.5, 1.5], "q0": [0.5, 1.5]},
        "controller": {"alpha": 2.0, "D": [1.0, 1.0],
                       "estimator": {"type": "delayed_differences", "h": 0.05},
                       "filter": {"r": 1, "mu": 0.05}}}
SPEC = {"band": [100.0, 300.0], "free": {"filter": {"mu": [0.01, 1.0]}},
        "objective": {"outputs": {"e1": 1.0}},
        "constraints": {"decay_rate": 0.5, "disturbance": {"max": 0.5, "omega": 1.0}},
        "starts": 1, "max_evaluations": 40, "polish": 0}


class FastStandIn:
    """The stand-in on a coarser grid (these loops have one slow dip near 1 rad/s)."""

    @staticmethod
    def robust_stability_margin(box, law, beta=0.0, scaling="nominal", rigorous=False, **_):
        return sc.robust_stability_margin(box, law, beta, points=600)


CERT = FastStandIn()


@pytest.fixture(scope="module")
def tiny():
    return scenario_from_dict(BASE)


def spec_of(scn, **changes):
    data = {**SPEC, **changes}
    return design_spec_from_dict(data, scn)


# ------------------------------------------------------------ search space
def test_factor_parameters_round_trip_and_every_point_hurwitz():
    rng = np.random.default_rng(1)
    for deg in (1, 2, 3, 4, 5):
        pairs = [complex(-rng.uniform(0.1, 3), rng.uniform(0.1, 2)) for _ in range(deg // 2)]
        roots = [z for p in pairs for z in (p, p.conjugate())] + [-rng.uniform(0.1, 3)] * (deg % 2)
        poly = np.real(np.poly(roots))
        back = from_factor_parameters(factor_parameters(poly))
        np.testing.assert_allclose(back, poly, rtol=1e-9)  # roots are recomputed: round-off only
        params = rng.uniform(0.01, 10, factor_parameters(poly).size)
        assert np.all(np.roots(from_factor_parameters(params)).real < 0)


def test_space_decodes_the_start_design(tiny):
    spec = spec_of(tiny, free={"alpha": [0.5, 8], "D": [0.5, 2], "estimator": {"h": [0.01, 0.2]},
                               "filter": {"mu": [0.01, 1], "sigma": [0.5, 2]}})
    space = SearchSpace(tiny.law, spec)
    law = space.decode(space.encode())
    assert law.alpha == pytest.approx(tiny.law.alpha, rel=1e-12)  # exp(log(x)) round-off
    np.testing.assert_allclose(law.d, tiny.law.d, rtol=1e-9)
    assert law.estimator.h == pytest.approx(0.05, rel=1e-12)
    assert space.dimension == 1 + 1 + 1 + 1 + 1  # d of degree 1 has one factor parameter


def test_Ts_makes_h_a_multiple(tiny):
    spec = spec_of(tiny, free={"estimator": {"h": [0.01, 0.2]}}, constraints={"Ts": 0.004})
    space = SearchSpace(tiny.law, spec)
    for u in (0.0, 0.37, 0.81, 1.0):
        h = space.decode(np.array([u])).estimator.h
        assert abs(h / 0.004 - round(h / 0.004)) < 1e-9


# ------------------------------------------------------------ known optimum
def test_reaches_the_optimum_of_a_dense_scan(tiny):
    spec = spec_of(tiny)
    ev = Evaluator(tiny, spec, CERT)
    mus = np.geomspace(0.01, 1.0, 41)
    objs = []
    for mu in mus:
        e = ev.evaluate(replace(tiny.law, filter=LowPassCascade(r=1, mu=float(mu))))
        objs.append(e.objective if e.feasible else math.inf)
    k = int(np.argmin(objs))
    # the objective falls with mu until the margin constraint cuts it off (measured: feasible up
    # to mu = 0.50, then not): the best grid point is interior and its right neighbour is
    # infeasible, so the optimum lies on the constraint boundary, between the two
    assert 0 < k < mus.size - 1
    assert all(math.isfinite(o) for o in objs[: k + 1]) and math.isinf(objs[k + 1])
    res = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    # the scan's grid is 12 % apart in mu; the tuner must do at least as well as the best
    # feasible grid point (it may do better: the optimum lies on the constraint boundary)
    assert res.runs[res.best_run].evaluation.feasible
    assert res.runs[res.best_run].evaluation.objective <= objs[k] * (1 + 1e-9)
    mu_t = res.tuned.law.filter.mu
    assert mus[k] * 0.999 <= mu_t <= mus[k + 1] * 1.001


# ------------------------------------------------------------ constraints
def _disturbance_closed_form(law, plant, omega):
    """|z0/f| = |Pi / (Q Pi + alpha k R S)| at j omega for the delayed differences, by hand."""
    s = 1j * omega
    Pi = np.prod([law.filter.mu * sg * s + 1 for sg in law.filter.sigma])
    Dh = (1 - np.exp(-s * law.estimator.h)) / law.estimator.h
    S = sum(di * Dh**i for i, di in enumerate(law.d))
    return abs(Pi / (np.polyval(plant.Q, s) * Pi + law.alpha * plant.k * np.polyval(plant.R, s) * S))


def test_returned_design_meets_every_constraint(tiny):
    spec = spec_of(tiny, free={"alpha": [0.5, 8], "filter": {"mu": [0.01, 1.0]}},
                   constraints={"decay_rate": 0.5, "disturbance": {"max": 0.3, "omega": 1.0}},
                   max_evaluations=60)
    res = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    assert res.status == "met", res.format()
    law = res.tuned.law
    cert = sc.robust_stability_margin(tiny.box, law, beta=0.5, points=6000)  # a finer grid
    assert cert.robust and cert.margin[0] >= 1.0
    assert _disturbance_closed_form(law, tiny.plant, 1.0) <= 0.3 * (1 + 1e-12)
    assert res.evaluation.objective < res.start_evaluation.objective  # it did tune something
    assert res.evaluation.constraints[0].value >= MARGIN_SAFETY - 1e-9


def test_an_impossible_spec_ends_infeasible(tiny):
    spec = spec_of(tiny, constraints={"decay_rate": 3.0}, max_evaluations=15)
    res = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    assert res.status == "infeasible"
    assert any(name.startswith("margin at beta = 3") for name in res.violated)
    # the design reported is the best found, and it really violates the margin constraint
    margin = next(c for c in res.evaluation.constraints if c.name.startswith("margin at beta = 3"))
    assert margin.value < margin.limit and margin.violation > 0
    assert "infeasible" in res.format().lower()


def test_same_seed_same_design(tiny):
    spec = spec_of(tiny, free={"alpha": [0.5, 8], "filter": {"mu": [0.01, 1.0]}}, starts=2,
                   max_evaluations=12, seed=7, polish=1, screen=4, **{"global": False})
    a = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    b = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    assert a.tuned.law == b.tuned.law
    assert [r.history for r in a.runs] == [r.history for r in b.runs]
    assert len(a.runs) == 3 and a.runs[2].polished and len(a.runs[2].history) <= 24
    # the polish starts from its run's best design: it can only improve on it
    src = min(a.runs[:2], key=lambda r: r.evaluation.merit)
    assert a.runs[2].evaluation.merit <= src.evaluation.merit + 1e-12


def test_a_certifier_is_passed_as_itself_and_only_the_default_travels(tiny):
    """The jobs carry None for the default certifier (each worker process uses the module it
    imports itself); a stand-in, a module or any object, keeps them in this process; a
    module's name is refused (nothing is imported by name)."""
    import types

    import quietloop.analysis._certificate._certificate as default
    from quietloop._errors import ParameterError
    from quietloop.campaign import SerialExecutor
    from quietloop.tuning._objective import certifier_handle, resolve_certifier
    from quietloop.tuning._tune import _check_executor

    assert resolve_certifier(None) is default
    assert certifier_handle(None) is None and certifier_handle(default) is None
    _check_executor(SerialExecutor(), default, None)  # the default, given as the module, travels
    module = types.ModuleType("fast_standin")
    module.robust_stability_margin = FastStandIn.robust_stability_margin
    assert certifier_handle(module) is module and certifier_handle(CERT) is CERT
    res = tune(tiny, spec_of(tiny, max_evaluations=10), certifier=module, workers=2, progress=False)
    assert res.executor == "this process" and res.status in ("met", "infeasible")
    for name in ("quietloop.analysis._certificate._certificate", "standin_certificate"):
        with pytest.raises(ParameterError, match=r"certifier='.*': is a name.*pass it"):
            tune(tiny, spec_of(tiny), certifier=name, workers=1, progress=False)


def test_bfgs_runs_and_is_deterministic(tiny):
    spec = spec_of(tiny, method="bfgs", max_evaluations=25)
    a = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    b = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    assert a.tuned.law == b.tuned.law
    # the history is the best merit so far, so it cannot rise: BFGS must actually lower it
    assert a.runs[0].history[0] == pytest.approx(a.start_evaluation.merit, rel=1e-12)
    assert a.runs[0].history[-1] < a.runs[0].history[0]
    assert a.runs[0].evaluation.objective < a.start_evaluation.objective


def test_result_plot_and_dict(tiny):
    res = tune(tiny, spec_of(tiny, max_evaluations=12, **{"global": False}), certifier=CERT,
               workers=1, progress=False)
    ax = res.plot()
    assert ax.get_xlabel().startswith("merit evaluations")
    d = res.to_dict()
    # the start design already meets this spec, so the tuner cannot end infeasible
    assert d["status"] == res.status == "met" and d["violated"] == list(res.violated) == []
    assert len(d["runs"]) == len(res.runs) == 1
    assert d["runs"][0]["history"] == list(res.runs[0].history)


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize("change, key", [
    ({"band": [300.0, 300.0]}, "design.band"),
    ({"band": [300.0, 100.0]}, "design.band"),
    ({"band": [0.0, 100.0]}, "design.band"),
    ({"free": {"filter": {"mu": [0.5, 0.01]}}}, "design.free.filter.mu"),
    ({"free": {"gain": [1, 2]}}, "design.free.gain"),
    ({"free": {"estimator": {"ell": [10, 100]}}}, "design.free.estimator.ell"),
    ({"free": {"filter": {"r": [0, 3]}}}, "design.free.filter.r"),
    ({"free": {"filter": {"mu": [0.1, 1.0]}}}, "design.free.filter.mu"),  # start 0.05 outside
    ({"objective": {"outputs": {"e7": 1.0}}}, "design.objective.outputs.e7"),
    ({"free": {}}, "design.free"),
    ({"colour": 1}, "design.colour"),
    ({"constraints": {"disturbance": {"max": 0.1}}}, "design.constraints.disturbance"),
])
def test_bad_spec_names_the_key(tiny, change, key):
    with pytest.raises(ScenarioError) as info:
        spec_of(tiny, **change)
    text = str(info.value)
    assert f"{key}=" in text and "Fix:" in text


def test_a_spec_without_a_box_is_refused():
    scn = scenario_from_dict({k: v for k, v in BASE.items() if k != "box"})
    with pytest.raises(ScenarioError, match=r"no \[box\]"):
        design_spec_from_dict(SPEC, scn)


# ------------------------------------------------------------ the real certificate
def test_stand_in_agrees_with_the_certificate_float_margin():
    from quietloop._scenario._scenario_file import packaged_scenario
    from quietloop.analysis._certificate._certificate import robust_stability_margin

    for name in ("table1_proposed_r2", "table1_proposed_r5"):
        scn = packaged_scenario(name)
        estimate = robust_stability_margin(scn.box, scn.law, 0.05, rigorous=False,
                                           decay_rate=False, witness_roots=False).margin[0]
        real = robust_stability_margin(scn.box, scn.law, 0.05, decay_rate=False,
                                       witness_roots=False)
        ours = sc.robust_stability_margin(scn.box, scn.law, 0.05).margin[0]
        # two float minimizations of the same m*(omega): measured 1e-8 apart
        assert ours == pytest.approx(estimate, rel=1e-6)
        # the rigorous certificate brackets m*: its lower bound is proved, a certified gap (the
        # slack, 1e-3) below the estimate, its upper bound a witness; the stand-in falls inside
        assert real.rigorous and real.witness is not None
        lo, hi = real.margin
        assert lo < estimate * (1 - 5e-4) and lo <= ours <= hi * (1 + 1e-6)
        assert hi - lo <= 2e-3 * hi  # and the bracket is tight enough for this to mean something


def test_cli_tune_writes_a_loadable_scenario(tmp_path):
    from quietloop._scenario._scenario_file import dump_scenario_toml, load_scenario
    from quietloop.cli import main

    scn = scenario_from_dict(BASE)
    text = dump_scenario_toml(scn) + """
[design]
band = [100.0, 300.0]
starts = 1
max_evaluations = 12

[design.free]
filter.mu = [0.01, 1.0]
estimator.h = [0.01, 0.2]

[design.objective]
outputs = { e1 = 1.0 }

[design.constraints]
decay_rate = 0.5
"""
    f = tmp_path / "tiny.toml"
    f.write_text(text)
    code = main(["tune", str(f), "--out", str(tmp_path), "--json", str(tmp_path / "t.json"),
                 "--workers", "1", "--quiet"])
    import json

    data = json.loads((tmp_path / "t.json").read_text())
    # decay rate 0.5 is within easy reach of the start design: the spec is met, exit status 0
    assert data["status"] == "met" and code == 0
    tuned = load_scenario(tmp_path / "tiny_tuned.toml")
    assert tuned.law.filter.mu == pytest.approx(data["tuned"]["law"]["filter"]["mu"], rel=1e-15)
    assert (tmp_path / "tiny_tuned_convergence.png").exists()
    lim = data["certified_limits"]["tuned"]
    # a met design is certified at its own mu: the certified mu margin reaches at least that far
    assert lim["mu"]["certified"] and lim["mu"]["lower"] >= data["tuned"]["law"]["filter"]["mu"]
    # ready for simulate: h was kept on a grid the simulator can align with its delays, and the
    # certified loop simulates as stable (exit status 0; 1 would be a failed or unstable run)
    assert main(["simulate", str(tmp_path / "tiny_tuned.toml"), "--t-final", "1"]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[100.0, 300.0]", "[300.0, 100.0]"))
    assert main(["tune", str(bad), "--out", str(tmp_path), "--quiet"]) == 2


def test_pareto_front_tightening_the_disturbance_bound_never_helps(tiny):
    from quietloop._errors import ParameterError
    from quietloop.tuning import constraint_front

    spec = spec_of(tiny, free={"alpha": [0.5, 8], "filter": {"mu": [0.01, 1.0]}}, max_evaluations=25)
    front = constraint_front(tiny, spec, [0.3, 0.6], certifier=CERT, workers=1, progress=False)
    assert front.met == (True, True)
    # a looser bound admits every design of the tighter one: the optimum cannot get worse,
    # up to what 25 evaluations of a local search leave on the table (10 %)
    assert front.objectives[1] <= front.objectives[0] * 1.1
    assert front.plot().get_yscale() == "log"
    with pytest.raises(ParameterError, match="levels"):
        constraint_front(tiny, spec, [], certifier=CERT)


def test_over_the_box_needs_a_worst_case_gain(tiny):
    from quietloop._errors import ParameterError

    spec = spec_of(tiny, objective={"outputs": {"e1": 1.0}, "over": "box"})
    with pytest.raises(ParameterError, match="worst_case_gain"):
        Evaluator(tiny, spec, CERT)


@pytest.mark.parametrize("name", ["tune_paper", "tune_hgo", "tune_lphgo"])
def test_packaged_design_problems_load_with_the_issue_spec(name):
    from quietloop.tuning import load_design

    scn, spec = load_design(name)
    assert spec.band == (400.0, 600.0) and spec.decay_rate == 0.05
    assert spec.disturbance == {"max": 0.086, "band": (1.0, 1.0), "over": "nominal"}
    assert spec.objective_outputs == {"e3": 1.0} and spec.objective_over == "nominal"
    assert dict(scn.box.intervals) == {"q3": (-1.0, 0.1), "q2": (-2.0, 2.0), "q1": (-3.0, 3.0),
                                       "q0": (-1.0, 1.0)}
    if name == "tune_paper":
        assert spec.r_range == tuple(range(1, 9)) and spec.band_gain == {"u": "start"}
    else:  # the same |w -> u| bound as the delayed differences: the printed design's
        ev = Evaluator(*load_design("tune_paper"), certifier=CERT)
        assert spec.band_gain["u"] == pytest.approx(ev.limits["u"], rel=1e-12)


# ------------------------------------------------------------ the shipped tuned design
def test_shipped_tuned_design_meets_the_paper_spec_with_the_rigorous_certificate():
    from quietloop._scenario._scenario_file import packaged_scenario
    from quietloop.analysis._certificate._certificate import robust_stability_margin
    from quietloop.analysis._frequency._band import worst_case_band
    from quietloop.tuning import load_design

    start, spec = load_design("tune_paper")
    tuned = packaged_scenario("tune_paper_tuned")
    assert tuned.box == start.box and tuned.plant == start.plant
    cert = robust_stability_margin(tuned.box, tuned.law, beta=0.05, rigorous=True, decay_rate=False)
    assert cert.verdict == "robustly stable" and cert.margin[0] > 1.0
    loop = tuned.loop()
    wc = worst_case_band(loop, spec.band, "w", ["e3", "u"])
    printed = worst_case_band(start.loop(), spec.band, "w", ["u"]).gain_worst["u"]
    assert wc.gain_worst["e3"] <= 0.15  # the goal of the issue
    assert wc.gain_worst["u"] <= printed
    f1 = abs(loop.select(inputs=["f"], outputs=["z0"]).transfer_matrix([1.0])[0, 0, 0])
    assert f1 <= 0.086


@pytest.mark.slow
def test_shipped_tuned_design_simulates_to_its_band_worst_gain():
    from quietloop._model._signal_base import Zero
    from quietloop._model._signal_tones import Sinusoids
    from quietloop._scenario._scenario_file import packaged_scenario
    from quietloop.analysis._frequency._band import worst_case_band

    tuned = packaged_scenario("tune_paper_tuned")
    wc = worst_case_band(tuned.loop(), (400.0, 600.0), "w", ["e3"])
    omega = wc.omega_worst["e3"]
    res = tuned.with_(w=Sinusoids([1.0], [omega]), f=Zero(), z0=()).simulate(t_final=60.0)
    # the slow modes (beta* >= 0.057 1/s) are barely excited by a 585 rad/s tone and the
    # fast ones are gone by 50 s: measured agreement 3e-8; 1e-5 leaves room for the
    # simulator's step error and a residual transient
    assert res.sup("e3", 50.0) == pytest.approx(wc.gain_worst["e3"], rel=1e-5)


def test_over_the_box_uses_the_exact_worst_case_gain(tiny):
    import quietloop.analysis._certificate._certificate as certificate

    spec = spec_of(tiny, objective={"outputs": {"e1": 1.0}, "over": "box"})
    e = Evaluator(tiny, spec, certificate).evaluate(tiny.law)
    ref = certificate.worst_case_gain(tiny.box, tiny.law, "e1", "w", spec.band).gain
    nominal = Evaluator(tiny, spec_of(tiny), CERT).evaluate(tiny.law).objective
    assert e.objective == pytest.approx(ref, rel=1e-9) and e.objective >= nominal * (1 - 1e-9)


# ------------------------------------------------------------ the global phase
def test_global_phase_is_deterministic_and_counts_its_optima(tiny):
    spec = spec_of(tiny, free={"alpha": [0.5, 8], "filter": {"mu": [0.01, 1.0]}}, starts=1,
                   max_evaluations=12, seed=3, polish=0,
                   **{"global": {"evaluations": 20, "points": 2}})
    a = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    b = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    assert a.tuned.law == b.tuned.law and a.optima == b.optima
    assert [r.history for r in a.runs] == [r.history for r in b.runs]
    # the start's run, then one run per global point: 2 asked for (scipy < 1.12 returns no
    # population, so there the phase gives its best member only)
    glob = [r.from_global for r in a.runs]
    assert glob[0] is False and all(glob[1:]) and 1 <= len(glob) - 1 <= 2
    assert 1 <= a.optima <= len(a.runs)
    assert a.to_dict()["optima"] == a.optima
    # the global phase's evaluations are counted with the local runs' (it made some)
    assert a.global_evaluations > 0
    assert a.evaluations == sum(len(r.history) for r in a.runs) + a.global_evaluations
    assert f"{len(a.runs)} local runs ended at {a.optima} distinct optima" in a.format()
    c = tune(tiny, replace(spec, seed=4), certifier=CERT, workers=1, progress=False)
    assert [r.history for r in c.runs] != [r.history for r in a.runs]


def test_global_phase_adds_runs_beside_the_start_run(tiny):
    # alpha far from its best: a short local run from the start stays poor; the global phase
    # searches the whole cube and starts runs of its own beside the same start run, so the best
    # run can only gain (whether its own runs beat the start's depends on the problem and on
    # scipy's version: with scipy < 1.12 the phase gives one point only)
    scn = tiny.with_(law=replace(tiny.law, alpha=7.5))
    free = {"alpha": [0.5, 8], "filter": {"mu": [0.01, 1.0]}}
    local = tune(scn, spec_of(scn, free=free, starts=1, max_evaluations=10, polish=0,
                              **{"global": False}), certifier=CERT, workers=1, progress=False)
    glob = tune(scn, spec_of(scn, free=free, starts=1, max_evaluations=10, polish=0,
                             **{"global": {"evaluations": 30, "points": 2}}),
                certifier=CERT, workers=1, progress=False)
    assert any(r.from_global for r in glob.runs) and not local.runs[0].from_global
    # the same start run: equal to rounding (on the lowest allowed versions, under xdist, its
    # merits have differed in the last digit, 1.5503568244624057 against ...4060)
    np.testing.assert_allclose(glob.runs[0].history, local.runs[0].history, rtol=1e-12)
    assert min(r.evaluation.merit for r in glob.runs) <= local.runs[0].evaluation.merit * (1 + 1e-12)
    assert 1 <= glob.optima <= len(glob.runs) and local.optima == 1


@pytest.mark.parametrize("value, key, words", [
    ({"method": "annealing"}, "design.global.method", "differential_evolution"),
    ({"evaluations": 2}, "design.global.evaluations", "global = false"),
    ({"points": 0}, "design.global.points", "points = 2"),
    ({"budget": 10}, "design.global.budget", "Fix:"),
    ("yes", "design.global", "Fix:"),
])
def test_bad_global_names_the_key_and_the_fix(tiny, value, key, words):
    with pytest.raises(ScenarioError) as info:
        spec_of(tiny, **{"global": value})
    text = str(info.value)
    assert f"{key}=" in text and "Fix:" in text and words in text


def test_global_defaults_and_off(tiny):
    on = spec_of(tiny)
    assert on.global_method == "differential_evolution" and on.global_budget == 20
    assert on.to_dict()["global"] == {"method": "differential_evolution", "evaluations": 20,
                                      "points": 2}
    off = spec_of(tiny, **{"global": False})
    assert off.global_method is None and off.to_dict()["global"] is False
