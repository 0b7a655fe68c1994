"""The controller's hold start (``start = "hold"``): simulation, DiscreteController and file.

The C export of the hold start is compared bit for bit in ``test_deploy_codegen.py``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from quietloop import paper
from quietloop._errors import ParameterError, ScenarioError
from quietloop._model._control import controller_hold_state
from quietloop._scenario._scenario_file import packaged_scenario, scenario_from_dict
from quietloop.deploy import DiscreteController, simulate_sampled

#: a maglev-type plant z'' = z + u (one unstable pole at 1/s) started from z(0) = 0.1
MAGLEV = {"name": "maglev", "t_final": 1.0,
          "plant": {"Q": [1.0, 0.0, -1.0], "R": [1.0], "k": 1.0, "z0": [0.1]},
          "controller": {"alpha": 10.0, "D": [1.0, 2.0],
                         "estimator": {"type": "delayed_differences", "h": 0.01},
                         "filter": {"r": 2, "mu": 0.002, "sigma": 1.0}}}
Y0 = 0.1
#: u(0) of the hold start: the differences are 0, so u = -alpha d_0 y0 = -10 * 2 * 0.1
U0_HOLD = -2.0


def _maglev(start: str):
    return scenario_from_dict({**MAGLEV, "controller": {**MAGLEV["controller"], "start": start}})


@pytest.fixture(scope="module")
def maglev_runs():
    return {start: _maglev(start).simulate(dt=1e-5) for start in ("zero", "hold")}


# ------------------------------------------------------------------ the rest point
def test_filter_rest_state_is_y0():
    law = paper.table1_scenario("proposed_r5").law
    rest = controller_hold_state(law)
    assert sorted(rest) == [f"filter.xi{j}" for j in range(1, 6)]
    # -G^{-1} B of a chain of unit-DC-gain lags: every state 1 (rounding of one solve)
    np.testing.assert_allclose(list(rest.values()), 1.0, rtol=1e-14)


@pytest.mark.parametrize("row", ["hgo", "lphgo", "lphgo_injected"])
def test_observer_rest_state_estimates_y0_and_zero_derivatives(row):
    law = paper.table1_scenario(row).law
    rest = controller_hold_state(law)
    est = law.estimator.system("estimator")
    x = np.array([rest[f"estimator.{s}"] for s in est.states])
    ybar = est.C1 @ x
    # the solve with gains up to ell^4 = 1.5e8 loses about 8 digits of 16
    np.testing.assert_allclose(ybar, [1.0, 0.0, 0.0, 0.0], atol=1e-6)


# ------------------------------------------------------------------ scenario and file
def test_file_start_round_trip_and_default():
    assert scenario_from_dict(MAGLEV).start == "zero"
    hold = _maglev("hold")
    assert hold.start == "hold"
    assert hold.to_dict()["controller"]["start"] == "hold"
    assert "start" not in scenario_from_dict(MAGLEV).to_dict()["controller"]
    assert scenario_from_dict(hold.to_dict()) == hold


@pytest.mark.parametrize("value", ["warm", 1.0])
def test_file_start_bad_value_names_key_value_and_fix(value):
    with pytest.raises(ScenarioError) as err:
        _maglev(value)
    text = str(err.value)
    assert "controller.start" in text
    assert '"hold"' in text or "string" in text


def test_python_start_bad_value():
    with pytest.raises(ParameterError, match=r"start.*hold"):
        _maglev("zero").with_(start="warm")


def test_hold_initial_state_and_history():
    scn = _maglev("hold")
    x0 = scn.initial_state()
    loop = scn.loop()
    for j in (1, 2):
        assert x0[loop.states.index(f"filter.xi{j}")] == pytest.approx(Y0, rel=1e-14)
    # the delay channels read yhat(t - h), yhat(t - 2h): y0 for t < 0, so every difference is 0
    np.testing.assert_allclose(scn.initial_history(), Y0, rtol=1e-14)
    assert _maglev("zero").initial_history() is None


def test_two_mass_impulse_starts_at_zero_either_way():
    """y(0) = x2(0) = 0 (and the noise is 0 at t = 0): the hold start is the zero start."""
    scn = packaged_scenario("two_mass_spring")
    hold = scn.with_(start="hold")
    np.testing.assert_array_equal(hold.initial_state(), scn.initial_state())
    np.testing.assert_array_equal(hold.initial_history(), 0.0)


def test_batch_refuses_the_hold_start_by_name():
    from quietloop.simulation._batch import refuse_events

    refuse_events(packaged_scenario("two_mass_spring"))
    with pytest.raises(ParameterError, match=r"scenario\.start"):
        refuse_events(packaged_scenario("two_mass_spring").with_(start="hold"))


# ------------------------------------------------------------------ the kick
def test_hold_removes_the_kick_of_an_offset_start(maglev_runs):
    zero, hold = maglev_runs["zero"], maglev_runs["hold"]
    assert zero.status == hold.status == "ok"
    peak_zero = float(np.max(np.abs(zero["u"])))
    peak_hold = float(np.max(np.abs(hold["u"])))
    # measured 97.2 and 2.00: the zero start's history makes z(0) = 0.1 a step of yhat,
    # differentiated by 1/h; the hold start only asks for the law's -alpha d_0 y0
    assert peak_zero > 90.0
    assert peak_hold == pytest.approx(abs(U0_HOLD), rel=1e-6)
    assert hold["u"][0] == pytest.approx(U0_HOLD, rel=1e-9)
    # both bring the plant back (the start changes the transient, not the loop): the slow
    # closed-loop pole is at -2.8/s, so by t = 1 s |z| is below a fifth of z(0) (measured 0.012)
    assert abs(hold["z0"][-1]) < 0.2 * Y0 and abs(zero["z0"][-1]) < 0.2 * Y0


@pytest.mark.parametrize("start", ["zero", "hold"])
def test_continuous_and_sampled_agree(maglev_runs, start):
    """Sampled at Ts, the loop departs from the continuous one by O(Ts) (the two holds).

    Measured for the hold start: max |u_k - u(t_k)| = 8.9e-3 at Ts = 1e-3 and 8.9e-4 at
    Ts = 1e-4 (first order).  A start that did not match (sampled zero start against the
    continuous hold start) differs by 95 at the first sample.
    """
    cont = maglev_runs[start]
    errs = []
    for ts in (1e-3, 1e-4):
        samp = simulate_sampled(_maglev(start), ts)
        errs.append(float(np.max(np.abs(np.interp(samp.time, cont.time, cont["u"]) - samp["u"]))))
    peak = float(np.max(np.abs(cont["u"])))
    # at Ts = 1e-4: 1e-3 of the peak |u| (measured 4.5e-4 of 2.0 for hold, 7.4e-4 of 97 for zero)
    assert errs[1] <= 1e-3 * peak
    assert 5.0 < errs[0] / errs[1] < 20.0  # first order in Ts: the holds, not the start


# ------------------------------------------------------------------ DiscreteController
def _ctrl(start="hold", row="proposed_r5", ts=1e-4):
    return DiscreteController(paper.table1_scenario(row).law, ts, start=start)


def test_first_step_initialises_from_the_sample():
    ctrl = _ctrl()
    assert not ctrl.started
    u = ctrl.step(0.3)
    assert ctrl.started
    law = ctrl.law
    # every difference of a constant history is 0: u = -alpha d_0 y0 up to the rounding of
    # the weights (~1e5 times 1/h^3 cancelling) times eps
    assert u == pytest.approx(-law.alpha * law.d[0] * 0.3, rel=1e-9)
    zero = _ctrl("zero")
    assert zero.step(0.3) == 0.0  # the zero start: filter at 0, D11 = 0


def test_reset_returns_to_not_started_and_repeats_bit_for_bit():
    ctrl = _ctrl()
    y = 0.5 + 0.1 * np.sin(np.arange(3000) * 0.01)
    u1, _ = ctrl.run(y)
    ctrl.reset()
    assert not ctrl.started
    u2, _ = ctrl.run(y)
    np.testing.assert_array_equal(u1, u2)


def test_export_import_keeps_the_start():
    y = 0.5 + 0.1 * np.sin(np.arange(2000) * 0.01)
    ref = _ctrl()
    u_ref, _ = ref.run(y)
    a = _ctrl()
    a.run(y[:700])
    state = json.dumps(a.export_state())
    assert a.export_state()["started"] is True and a.export_state()["start"] == "hold"
    b = _ctrl()
    b.import_state(state)
    u_b, _ = b.run(y[700:])
    np.testing.assert_array_equal(u_b, u_ref[700:])
    # a state exported before the first sample starts from the next one
    c = _ctrl()
    c.import_state(_ctrl().export_state())
    assert not c.started
    np.testing.assert_array_equal(c.run(y)[0], u_ref)
    # a state never moves between starts
    with pytest.raises(ParameterError, match="start"):
        _ctrl("zero").import_state(state)


def test_sampled_maglev_peaks():
    peaks = {s: float(np.max(np.abs(simulate_sampled(_maglev(s), 1e-4)["u"])))
             for s in ("zero", "hold")}
    # measured 97.2 and 2.00, as in continuous time
    assert peaks["zero"] > 90.0
    assert peaks["hold"] == pytest.approx(2.0, rel=1e-6)
