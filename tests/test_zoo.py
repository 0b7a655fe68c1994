"""The plant zoo: every textbook plant in ``tests/zoo`` through the whole workflow.

certify (the verdict cross-checked by simulating the member the certificate names), tune at a
small budget with the real certifier, simulate, and export-c (compiled, equal to the Python
controller).  A feature that works only on the paper's plant fails here.
"""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from quietloop._model._control import closed_loop, closed_loop_state
from quietloop._model._uncertainty import ParameterBox
from quietloop._scenario._scenario_file import dump_scenario_toml, scenario_from_dict
from quietloop.analysis._certificate._certificate import robust_stability_margin
from quietloop.deploy import (
    DiscreteController,
    SamplePolicy,
    certify_sampled,
    compile_driver,
    export_c,
    run_driver,
    sampled_loop,
)
from quietloop.simulation import simulate
from quietloop.tuning import tune
from quietloop.tuning._file import load_design

#: the physical plants of tests/zoo_physical whose whole workflow is quick enough for the zoo
#: (the others are certified against the oracle in tests/test_physical_parameters.py: the RLC
#: circuit's tune takes 130 s and the DC motor's certificate 60-200 s)
PHYSICAL = ["cart_pendulum"]
ZOO = sorted((Path(__file__).parent / "zoo").glob("*.toml")) + [
    Path(__file__).parent / "zoo_physical" / f"{name}.toml" for name in PHYSICAL]
needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler 'cc' on PATH")


@pytest.fixture(scope="module", params=ZOO, ids=[p.stem for p in ZOO])
def zoo(request):
    scenario, spec = load_design(request.param)
    return request.param, scenario, spec


def test_the_zoo_spans_what_the_method_claims_to_cover():
    plants = [load_scenario_without_design(p) for p in ZOO]
    assert len(plants) >= 8
    n = [s.plant.n for s in plants]
    gamma = [s.plant.gamma for s in plants]
    assert min(n) == 1 and max(n) == 6 and set(range(1, 5)) <= set(gamma)
    roots = [np.roots(s.plant.Q) for s in plants]
    assert any(np.max(r.real) > 0 for r in roots)  # open-loop unstable at the nominal point
    damping = [min([-z.real / abs(z) for z in r if abs(z.imag) > 0], default=1.0) for r in roots]
    assert min(damping) < 0.05  # a lightly damped mode
    assert any(s.plant.m >= 1 for s in plants)  # a non-trivial R
    assert any("k" in s.box.names or (s.box.is_physical and not s.box.model.k.is_constant)
               for s in plants)  # an uncertain gain
    correlated = [s for s in plants if s.box.is_physical and any(
        sum(p in e.names for e in s.box.model.coefficients().values()) >= 2 for p in s.box.names)]
    assert correlated  # a physical parameter in two coefficients at once


def load_scenario_without_design(path: Path):
    data = tomllib.loads(path.read_text())
    data.pop("design", None)
    return scenario_from_dict(data, source=str(path))


def test_certify_and_cross_check_by_simulation(zoo):
    path, scn, _ = zoo
    cert = robust_stability_margin(scn.box, scn.law)
    assert cert.verdict == "robustly stable", cert.message
    dec = cert.decay_rate
    assert dec.certified and dec.lower > 0
    # the slowest member the certificate found (its decay-rate witness) simulated without noise:
    # it must decay, and no faster than the rate the certificate puts on it
    point = dec.witness.params
    plant = scn.box.plant_at(point)
    loop = closed_loop(plant, scn.law)
    x0 = closed_loop_state(loop, plant, list(scn.z0_values(point)) or [1.0])
    t_final = min(40.0, 12.0 / max(dec.lower, 0.05))
    res = simulate(loop, t_final, x0=x0)
    assert res.ok
    growth = res.growth_rate(t_final / 2)
    assert growth < 0, (path.stem, growth)
    # its slowest root is at -beta*_upper: the envelope decays at about that rate (the fit of
    # an oscillating envelope is within a factor of the rate, not to digits)
    assert -3 * dec.upper <= growth <= -0.3 * dec.lower, (growth, dec.lower, dec.upper)
    # past the certified margin the certificate finds an unstable member, and its roots agree
    hi = cert.margin[1]
    factor = 1.2 * hi
    if not np.isfinite(hi) or factor >= scn.box.scale_limit():
        return  # no witness to look for: the margin is capped by the geometry (k reaches 0)
    wide = _scaled(scn.box, factor)
    bad = robust_stability_margin(wide, scn.law, decay_rate=False, witness_roots=True)
    assert bad.verdict == "unstable", bad.message
    # its zero right of the axis is proved (ball arithmetic), and the loop's own rightmost
    # roots at the witness (an independent check, witness_roots=True) put it there too
    assert bad.witness.proved
    assert bad.witness.abscissa >= -1e-9 and wide.contains(bad.witness.params, tol=1e-9)


def _scaled(box, factor):
    """The box scaled by ``factor`` about its nominal point."""
    ref = box.nominal_point
    lo = ref - factor * (ref - box.lower)
    hi = ref + factor * (box.upper - ref)
    intervals = dict(zip(box.names, zip(lo.tolist(), hi.tolist(), strict=True), strict=True))
    if not box.is_physical:
        return ParameterBox(box.plant, intervals)
    spec = {p: (v, *intervals[p]) if p in intervals else v for p, v in box.nominal.items()}
    return ParameterBox.from_model(box.model, spec)


def test_tune_at_a_small_budget_with_the_real_certifier(zoo, tmp_path):
    _, scn, spec = zoo
    res = tune(scn, spec, workers=1, progress=False)
    assert res.status in ("met", "infeasible")
    assert res.evaluations >= spec.max_evaluations
    for c in res.evaluation.constraints:  # every line says what it rests on
        assert c.basis in ("proved", "estimate", "simulation", "search")
    if res.status == "met":
        margin = next(c for c in res.evaluation.constraints if c.name.startswith("margin"))
        assert margin.certified and margin.basis == "proved"
    # the tuned scenario is a file that loads back to the same scenario
    text = dump_scenario_toml(res.tuned)
    assert scenario_from_dict(tomllib.loads(text)) == res.tuned
    assert res.format() and res.to_dict()["status"] == res.status


def test_simulate(zoo):
    _, scn, _ = zoo
    res = scn.simulate()
    assert res.ok and np.all(np.isfinite(res["u"]))
    info = res.stepinfo("z0", band=0.05, relative=False, final=0.0)
    assert np.isfinite(info.peak) and info.peak >= abs(scn.z0_values()[0]) - 1e-12


@needs_cc
def test_export_c_compiles_and_equals_the_python_controller(zoo, tmp_path):
    _, scn, _ = zoo
    h = getattr(scn.law.estimator, "h", 0.05)
    ts = h / 10 if scn.law.order > 1 else 1e-3
    ctrl = DiscreteController(scn.law, ts, SamplePolicy(y_min=-100.0, y_max=100.0, u_min=-1e6,
                                                        u_max=1e6, max_consecutive_bad=10))
    rng = np.random.default_rng(0)
    t = ts * np.arange(5000)
    y = np.sin(3 * t) + 0.1 * rng.standard_normal(t.size)
    y[1000:1005] = np.nan  # a burst of bad samples
    u, flags = ctrl.run(y)
    exp = export_c(ctrl, tmp_path / "c", name="zoo")
    uc, fc, _ = run_driver(compile_driver(exp, tmp_path / "build"), y, tmp_path)
    np.testing.assert_array_equal(uc, u)  # the double build: the same operations in the same order
    np.testing.assert_array_equal(fc, flags)


def test_sampled_certificate_at_the_export_ts(zoo):
    # the controller as export-c writes it, at the Ts the export test uses, over the whole box:
    # a proof (or a proved witness), and the float spectral radii of the vertices and a sample
    # agree with it (an independent route: the assembled loop matrix's eigenvalues)
    _, scn, _ = zoo
    h = getattr(scn.law.estimator, "h", 0.05)
    ts = h / 10 if scn.law.order > 1 else 1e-3
    cert = certify_sampled(scn.box, scn.law, ts, margin=False)
    assert cert.proved, cert.reason
    pts = np.vstack([scn.box.vertices(), scn.box.sample(48, seed=11)])
    radii = [sampled_loop(scn.box.plant_at(p), scn.law, ts).spectral_radius for p in pts]
    if cert.verdict == "robustly stable":
        assert max(radii) < cert.rho_bound < 1
    else:
        assert cert.witness.spectral_radius > 1 and cert.witness.outside >= 1
