"""A new estimator is a subclass of Estimator and nothing else.

A toy estimator defined here, a chain of filtered ("dirty") derivatives with one time constant
``tau``, is registered by subclassing only and then goes through what the packaged ones do:
a scenario file that names it, a simulation, the certificate and a certified margin, a tune,
and the designer's parameter list.  Its loop has no delay, so the references are independent
and exact: the closed loop written out by hand, propagated by the matrix exponential, and the
Routh-Hurwitz conditions of its characteristic polynomial over the box.

The class is defined inside a fixture and unregistered after the module's tests, so that the
other tests see the packaged estimators only.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from scipy.linalg import expm

from quietloop._errors import ParameterError, invalid
from quietloop._scenario._scenario_file import scenario_from_dict
from quietloop._systems._systems import DelaySystem
from quietloop.analysis import certified_margin, robust_stability_margin, tunable_parameters
from quietloop.designer import DesignState
from quietloop.designer._params import default_design
from quietloop.estimators import Estimator, Tunable, estimate_names, estimator_types
from quietloop.estimators._base import ESTIMATOR_TYPES
from quietloop.tuning import SearchSpace, design_spec_from_dict, tune

TYPE = "toy_dirty_derivatives_for_test"
ALPHA, D1, D0 = 2.0, 1.0, 2.0  # u = -alpha (d0 ybar0 + d1 ybar1), D(lambda) = lambda + 2
BOX = {"q1": [-0.5, 0.5], "q0": [-0.5, 0.5]}  # Q(p) = p^2 + q1 p + q0 (nominal 0, 0)


@pytest.fixture(scope="module")
def toy():
    """The toy estimator's class, registered for this module only."""

    @dataclass(frozen=True)
    class DirtyDerivatives(Estimator):
        """``ybar0 = yhat`` and ``ybar_i = s / (tau s + 1) ybar_{i-1}``: filtered derivatives."""

        type_name = TYPE
        schema = (("tau", "number", True),)
        tunables = (Tunable("tau", label="τ", proposed=(0.5, 2)),)

        tau: float
        order: int

        def __post_init__(self) -> None:
            if not (isinstance(self.tau, int | float) and self.tau > 0):
                raise ParameterError(invalid("tau", self.tau, "is not a time constant > 0",
                                             "use e.g. tau = 0.05"))
            object.__setattr__(self, "tau", float(self.tau))

        def system(self, name: str = "estimator") -> DelaySystem:
            n, q = self.order, self.order - 1
            A, B = np.zeros((q, q)), np.zeros((q, 1))
            C, D = np.zeros((n, q)), np.zeros((n, 1))
            D[0, 0] = 1.0
            for i in range(1, n):  # x_i' = (ybar_{i-1} - x_i) / tau = ybar_i
                A[i - 1], B[i - 1] = C[i - 1] / self.tau, D[i - 1] / self.tau
                A[i - 1, i - 1] -= 1.0 / self.tau
                C[i], D[i] = A[i - 1], B[i - 1]
            return DelaySystem(A, B, C, D, inputs=["yhat"], outputs=estimate_names(n),
                               states=[f"x{i}" for i in range(1, n)], name=name)

        def to_dict(self, plant_k: float | None = None) -> dict:
            return {"type": self.type_name, "tau": self.tau}

        def describe(self) -> dict:
            return {"type": self.type_name, "tau": self.tau, "order": self.order}

    yield DirtyDerivatives
    ESTIMATOR_TYPES.remove(TYPE)


def scenario_dict(tau: float, design: bool = False) -> dict:
    data = {"name": "toy", "t_final": 6.0,
            "plant": {"Q": [1.0, 0.0, 0.0], "R": [1.0], "k": 1.0, "z0": [1.0, 0.0]},
            "box": copy.deepcopy(BOX),
            "controller": {"alpha": ALPHA, "D": [D1, D0], "estimator": {"type": TYPE, "tau": tau}}}
    if design:
        data["design"] = {"band": [400.0, 600.0], "seed": 0, "starts": 1, "screen": 2, "polish": 0,
                          "max_evaluations": 20, "global": False,
                          "free": {"estimator": {"tau": [0.01, 1.0]}},
                          "objective": {"type": "band_peak", "outputs": {"e1": 1.0}}}
    return data


def characteristic(tau: float, q1: Any, q0: Any) -> tuple[Any, Any, Any, Any]:
    """Coefficients of ``(tau s + 1) Q(s) + alpha (d0 (tau s + 1) + d1 s)``, highest power
    first (by hand), for numbers or arrays of q1, q0."""
    return tau, 1.0 + tau * q1, q1 + tau * q0 + ALPHA * (D0 * tau + D1), q0 + ALPHA * D0


def robustly_stable(tau: float) -> bool:
    """Routh-Hurwitz of the cubic ``a3 s^3 + a2 s^2 + a1 s + a0`` on a fine grid of the box
    (every coefficient > 0 and ``a2 a1 > a3 a0``; the grid holds the corners, and the last
    condition is linear in q0 and a convex parabola in q1, resolved far below the tests' gaps)."""
    q1, q0 = np.meshgrid(np.linspace(*BOX["q1"], 801), np.linspace(*BOX["q0"], 3))
    a3, a2, a1, a0 = characteristic(tau, q1, q0)
    return bool(np.all((a2 > 0) & (a1 > 0) & (a0 > 0) & (a2 * a1 > a3 * a0)) and a3 > 0)


def test_a_subclass_is_all_it_takes(toy):
    assert estimator_types()[TYPE] is toy
    scn = scenario_from_dict(scenario_dict(0.05))
    assert isinstance(scn.law.estimator, toy) and scn.law.estimator.tau == 0.05
    assert tunable_parameters(scn.law) == ["alpha", "tau"]  # what the margins can scan


def test_it_simulates_as_the_closed_loop_written_by_hand(toy):
    tau = 0.05
    res = scenario_from_dict(scenario_dict(tau)).simulate()
    assert res.ok
    # states z, z', x of the estimator; y = z (no noise), u = -alpha (d0 z + d1 (z - x) / tau)
    M = np.array([[0.0, 1.0, 0.0],
                  [-ALPHA * (D0 + D1 / tau), 0.0, ALPHA * D1 / tau],
                  [1.0 / tau, 0.0, -1.0 / tau]])
    ref = np.array([(expm(M * t) @ [1.0, 0.0, 0.0])[0] for t in res.time])
    assert np.max(np.abs(res["z0"] - ref)) < 1e-5
    assert np.allclose(np.sort_complex(np.linalg.eigvals(M)),
                       np.sort_complex(np.roots(characteristic(tau, 0.0, 0.0))))


@pytest.mark.parametrize("tau", [0.05, 1.5])
def test_its_certificate_agrees_with_routh_hurwitz_over_the_box(toy, tau):
    scn = scenario_from_dict(scenario_dict(tau))
    expected = robustly_stable(tau)
    assert expected == (tau == 0.05)  # one design on each side of the boundary
    cert = robust_stability_margin(scn.box, scn.law, decay_rate=False)
    assert cert.verdict == ("robustly stable" if expected else "unstable")


def test_its_certified_margin_brackets_the_routh_hurwitz_boundary(toy):
    lo, hi = 0.05, 1.5  # bisect the boundary of robust stability in tau, independently
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if robustly_stable(mid) else (lo, mid)
    scn = scenario_from_dict(scenario_dict(0.05))
    m = certified_margin(scn.box, scn.law, "tau", rtol=1e-3)
    assert m.certified and m.upper_confirmed and m.interval_requested is None  # point proof only
    assert hi == pytest.approx(2 / 3, rel=1e-5)  # a2 a1 = a3 a0 at q1 = -0.5, q0 = 0.5
    assert m.lower <= hi and m.upper >= lo
    assert m.lower > 0.98 * lo and m.upper < 1.02 * hi


def test_it_tunes_its_declared_parameter(toy):
    data = scenario_dict(0.05, design=True)
    design = data.pop("design")
    scn = scenario_from_dict(data)
    spec = design_spec_from_dict(design, scn)
    space = SearchSpace(scn.law, spec)
    assert space.names == ("estimator.tau",)
    assert space.decode(space.encode()).estimator.tau == pytest.approx(0.05, rel=1e-12)
    assert space.decode(np.ones(1)).estimator.tau == pytest.approx(1.0, rel=1e-12)
    res = tune(scn, spec, workers=1, progress=False)
    tuned = res.tuned.law.estimator
    # the noise gain |w -> e1| ~ 1/tau pulls tau up, robust stability over the box holds it
    # below the boundary (2/3, see the margin's test)
    assert isinstance(tuned, toy) and res.status == "met"
    assert 0.05 < tuned.tau < 2 / 3 and robustly_stable(tuned.tau)
    assert res.evaluation.objective < 0.5 * res.start_evaluation.objective
    # a parameter the toy does not have is refused, naming the estimator
    wrong = copy.deepcopy(design)
    wrong["free"] = {"estimator": {"h": [0.01, 0.1]}}
    with pytest.raises(ParameterError, match="is not a parameter of the estimator DirtyDerivatives"):
        design_spec_from_dict(wrong, scn)


def test_the_designer_lists_labels_and_proposes_its_parameter(toy):
    state = DesignState.from_scenario(scenario_from_dict(scenario_dict(0.05)))
    p = state.parameter("tau")
    assert (p.path, p.kind, p.label) == (("controller", "estimator", "tau"), "float", "τ")
    assert [q.name for q in state.parameters] == ["alpha", "D", "tau", "band", "t_final"]
    free = default_design(state.data)["free"]
    assert free["estimator.tau"] == [0.025, 0.1]
    state.set("tau", "0.07")
    assert state.scenario().law.estimator.tau == 0.07
    assert "estimator.tau" in state.design_spec().free  # the proposed table validates


def test_one_registry_serves_signals_and_estimators(toy):
    from quietloop._errors import ScenarioError
    from quietloop._lib._registry import TypeRegistry
    from quietloop._model._signal_base import SIGNAL_TYPES

    assert isinstance(SIGNAL_TYPES, TypeRegistry) and isinstance(ESTIMATOR_TYPES, TypeRegistry)
    assert TYPE in ESTIMATOR_TYPES and ESTIMATOR_TYPES.get(TYPE) is toy
    with pytest.raises(ScenarioError, match=r"is not a known estimator type.*'delayed_differences'"):
        ESTIMATOR_TYPES.get("kalman")
    with pytest.raises(ScenarioError, match="is not a known signal type"):
        SIGNAL_TYPES.get(["not", "a", "name"])
    with pytest.raises(ParameterError, match="already taken by DirtyDerivatives"):
        type("Other", (toy,), {"type_name": TYPE})


def test_declarations_that_would_be_misread_are_refused():
    with pytest.raises(ParameterError, match="is not a kind of tunable parameter"):
        Tunable("h", "log")
    with pytest.raises(ParameterError, match="0 < lower <= 1 <= upper"):
        Tunable("h", proposed=(2.0, 4.0))
    with pytest.raises(ParameterError, match="the law or the filter"):
        type("Clash", (Estimator,), {"tunables": (Tunable("mu"),)})
    with pytest.raises(ParameterError, match="distinct Tunable entries"):
        type("Twice", (Estimator,), {"tunables": (Tunable("a"), Tunable("a"))})
