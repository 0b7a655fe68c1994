"""The streaming controller: exact discretization, ring buffer, bad samples, state I/O."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from quietloop import paper
from quietloop._errors import ParameterError, ShapeError
from quietloop._model._control import OutputFeedback
from quietloop.deploy import (
    FLAG_CLAMPED,
    FLAG_NONFINITE,
    FLAG_OUT_OF_RANGE,
    FLAG_OUTPUT_INVALID,
    FLAG_SENSOR_FAULT,
    DiscreteController,
    SamplePolicy,
    discretize_law,
)
from quietloop.estimators import DelayedDifferences
from quietloop.simulation import simulate

H = paper.H
ROWS = ("proposed_r5", "proposed_r2", "hgo", "lphgo", "lphgo_injected")


def _law(row: str) -> OutputFeedback:
    return paper.table1_scenario(row).law


def _no_filter() -> OutputFeedback:
    return OutputFeedback(paper.ALPHA, paper.D, DelayedDifferences(H, 4))


@pytest.fixture(scope="module")
def noisy():
    rng = np.random.default_rng(7)
    t = 1e-3 * np.arange(4000)
    return np.sin(500 * t) + np.cos(3 * t) + 0.2 * rng.standard_normal(t.size)


# ------------------------------------------------------------------ sample time
@pytest.mark.parametrize("ts", [0.0, -1e-4, math.nan, math.inf, "fast"])
def test_bad_sample_time(ts):
    with pytest.raises(ParameterError, match=r"ts=.*Fix: "):
        DiscreteController(_law("proposed_r5"), ts)


def test_sample_time_must_divide_h():
    with pytest.raises(ParameterError) as err:
        DiscreteController(_law("proposed_r5"), 3e-4)
    msg = str(err.value)
    assert "ts=0.0003" in msg and "does not divide the delay h = 0.05" in msg
    assert f"nearest valid sample time is {H / 167:.6g} s" in msg and f"{H / 166:.6g}" in msg
    with pytest.raises(ParameterError, match=r"nearest valid sample time is 0.05 s"):
        DiscreteController(_law("proposed_r5"), 0.07)


def test_any_sample_time_for_observers():
    ctrl = DiscreteController(_law("hgo"), 3e-4)
    assert ctrl.coefficients.buffer_len == 0 and ctrl.ts == 3e-4


def test_not_a_design():
    with pytest.raises(ParameterError, match="law="):
        DiscreteController("pid", 1e-3)
    with pytest.raises(ParameterError, match="policy="):
        DiscreteController(_law("hgo"), 1e-3, policy={"y_min": 0})


@pytest.mark.parametrize("row", ROWS)
def test_every_design_builds(row):
    ctrl = DiscreteController(_law(row), 1e-3)
    c = ctrl.coefficients
    assert c.buffer_len == (150 if row.startswith("proposed") else 0)
    assert ctrl.state_size == c.n_states + c.buffer_len * c.n_signals + 1
    assert c.injects_u == (row == "lphgo_injected")
    assert np.isfinite(ctrl.step(0.3)) and "DiscreteController(ts=0.001" in repr(ctrl)


# -------------------------------------------------------------- exactness
def test_filter_is_discretized_exactly_under_zoh():
    """A constant y is exactly ZOH: the sampled filter equals the continuous one at every t_k."""
    law = _law("proposed_r5")
    ts = 1e-3
    ctrl = DiscreteController(law, ts)
    est = []
    for _ in range(400):
        est.append(float(ctrl.coefficients.E @ np.asarray(ctrl._x)))
        ctrl.step(1.0)
    res = simulate(law.filter.system(), 0.399, inputs={"y": 1.0}, dt=ts)
    np.testing.assert_allclose(est, res["yhat"], rtol=0, atol=1e-13)
    assert res.meta["inputs"]["y"] == "exact (generator)"


def test_delayed_differences_read_the_ring_buffer_exactly(noisy):
    """Without filter, u_k = -alpha sum_i d_i ybar_i with the differences (22) of the samples."""
    law = _no_filter()
    ts = H / 25
    ctrl = DiscreteController(law, ts)
    u, _ = ctrl.run(noisy)
    M = 25
    padded = np.concatenate([np.zeros(3 * M), noisy])
    lag = [padded[3 * M - j * M: 3 * M - j * M + noisy.size] for j in range(4)]
    ybar = [lag[0], (lag[0] - lag[1]) / H, (lag[0] - 2 * lag[1] + lag[2]) / H**2,
            (lag[0] - 3 * lag[1] + 3 * lag[2] - lag[3]) / H**3]
    ref = -paper.ALPHA * sum(d * yb for d, yb in zip(paper.D, ybar, strict=True))
    np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("row", [*ROWS, "no_filter"])
def test_step_matches_the_discrete_state_space(row, noisy):
    """The O(1) step (sparse rows, ring buffer) equals the shift-register LTI model."""
    law = _no_filter() if row == "no_filter" else _law(row)
    ts = H / 20
    ctrl = DiscreteController(law, ts)
    u, _ = ctrl.run(noisy[:600])
    A, B, C, D = discretize_law(law, ts).matrices()
    X = np.zeros(A.shape[0])
    ref = np.empty(600)
    for k, y in enumerate(noisy[:600]):
        ref[k] = C @ X + D * y
        X = A @ X + B * y
    np.testing.assert_allclose(u, ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(ref)))


# ------------------------------------------------------------ bad samples
def test_bad_samples_hold_the_last_valid_sample():
    pol = SamplePolicy(y_min=-2.0, y_max=2.0, on_bad="hold", max_consecutive_bad=3)
    law = _law("proposed_r5")
    ctrl, ref = DiscreteController(law, 1e-3, pol), DiscreteController(law, 1e-3)
    seq = [0.5, 0.7, math.nan, math.inf, -math.inf, 5.0, 0.1, -3.0]
    seen = [0.5, 0.7, 0.7, 0.7, 0.7, 0.7, 0.1, 0.1]
    flags = [0, 0, FLAG_NONFINITE, FLAG_NONFINITE, FLAG_NONFINITE | FLAG_SENSOR_FAULT,
             FLAG_OUT_OF_RANGE | FLAG_SENSOR_FAULT, 0, FLAG_OUT_OF_RANGE]
    for y, v, fl in zip(seq, seen, flags, strict=True):
        assert ctrl.step(y) == ref.step(v)
        assert ctrl.flags == fl
    assert ctrl.bad_count == 5 and ctrl.consecutive_bad == 1


def test_bad_samples_use_the_estimate_by_default(noisy):
    law = _law("proposed_r5")
    ctrl, ref = DiscreteController(law, 1e-3), DiscreteController(law, 1e-3)
    assert ctrl.uses_estimate
    for y in noisy[:500]:
        ctrl.step(y)
        ref.step(y)
    for _ in range(30):
        substitute = float(ref.coefficients.E @ np.asarray(ref._x))
        assert ctrl.step(math.nan) == ref.step(substitute)
    assert ctrl.bad_count == 30 and ctrl.flags == FLAG_NONFINITE


def test_without_state_the_estimate_falls_back_to_hold():
    ctrl = DiscreteController(_no_filter(), H / 10)
    assert not ctrl.uses_estimate
    ref = DiscreteController(_no_filter(), H / 10)
    for y in (0.2, math.nan, -math.inf):
        assert ctrl.step(y) == ref.step(0.2)


def test_clip_mode_and_output_clamp():
    pol = SamplePolicy(y_min=-1.0, y_max=1.0, out_of_range="clip", u_min=-3.0, u_max=3.0)
    law = _law("hgo")
    ctrl, ref = DiscreteController(law, 1e-3, pol), DiscreteController(law, 1e-3)
    u = ctrl.step(4.0)
    r = ref.step(1.0)
    assert ctrl.flags & FLAG_OUT_OF_RANGE and ctrl.bad_count == 1
    assert u == min(max(r, -3.0), 3.0)
    us, fl = ctrl.run(np.ones(200))
    assert np.max(np.abs(us)) <= 3.0
    assert np.any(fl & FLAG_CLAMPED) and np.all((np.abs(us) < 3.0) | (fl & FLAG_CLAMPED > 0))


def test_output_never_nan_even_from_an_overflowing_state():
    ctrl = DiscreteController(_law("proposed_r5"), 1e-3, SamplePolicy(u_min=0.5, u_max=9.0))
    state = ctrl.export_state()
    state["x"] = [1e308] * len(state["x"])
    state["history"] = [[-1e308]] * len(state["history"])
    ctrl.import_state(state)
    for y in (0.1, math.nan, 1e300):
        u = ctrl.step(y)
        assert math.isfinite(u) and u == 0.5 and ctrl.flags & FLAG_OUTPUT_INVALID


@pytest.mark.parametrize("kwargs, key", [
    (dict(y_min=1.0, y_max=0.0), "y_min, y_max"),
    (dict(u_min=2.0, u_max=2.0), "u_min, u_max"),
    (dict(y_min=math.nan), "y_min"),
    (dict(on_bad="zero"), "on_bad"),
    (dict(out_of_range="hold"), "out_of_range"),
    (dict(max_consecutive_bad=0), "max_consecutive_bad"),
    (dict(y_max="high"), "y_max"),
])
def test_bad_policy(kwargs, key):
    with pytest.raises(ParameterError, match=rf"{key}=.*Fix: "):
        SamplePolicy(**kwargs)


def test_step_rejects_a_non_number():
    with pytest.raises(ParameterError, match="y="):
        DiscreteController(_law("hgo"), 1e-3).step("1.0 V")


# ------------------------------------------------------------- state I/O
@pytest.mark.parametrize("row", ["proposed_r5", "lphgo_injected"])
def test_restart_from_exported_state_is_bumpless(row, noisy):
    law = _law(row)
    pol = SamplePolicy(y_min=-5, y_max=5)
    ys = noisy.copy()
    ys[1500:1520] = np.nan
    ys[1990:2010] = 9.0  # a bad run across the restart
    whole = DiscreteController(law, 1e-3, pol)
    u_whole, f_whole = whole.run(ys)
    first = DiscreteController(law, 1e-3, pol)
    u1, _ = first.run(ys[:2000])
    text = json.dumps(first.export_state())
    second = DiscreteController(law, 1e-3, pol)
    second.import_state(text)
    assert second.consecutive_bad == 10
    u2, f2 = second.run(ys[2000:])
    np.testing.assert_array_equal(np.concatenate([u1, u2]), u_whole)
    np.testing.assert_array_equal(f2, f_whole[2000:])
    assert second.bad_count == whole.bad_count and second.steps == whole.steps


def test_reset_returns_to_the_initial_state(noisy):
    ctrl = DiscreteController(_law("proposed_r2"), 1e-3)
    a, _ = ctrl.run(noisy[:300])
    ctrl.reset()
    assert ctrl.bad_count == 0 and ctrl.steps == 0
    b, _ = ctrl.run(noisy[:300])
    np.testing.assert_array_equal(a, b)


def test_import_refuses_a_foreign_or_damaged_state():
    law = _law("proposed_r5")
    ctrl = DiscreteController(law, 1e-3)
    good = ctrl.export_state()
    for other in (DiscreteController(law, 5e-4), DiscreteController(law, 1e-3, SamplePolicy(
            u_max=1.0))):
        with pytest.raises(ParameterError, match=r"state\.fingerprint=.*Fix: "):
            other.import_state(good)
    with pytest.raises(ParameterError, match=r"state\.format"):
        ctrl.import_state({"x": []})
    with pytest.raises(ParameterError, match="not valid JSON"):
        ctrl.import_state("{x")
    with pytest.raises(ShapeError, match="history"):
        ctrl.import_state({**good, "history": good["history"][:-1]})
    with pytest.raises(ParameterError, match="finite"):
        ctrl.import_state({**good, "x": [math.nan] * 5})


def test_coefficients_are_immutable():
    c = discretize_law(_law("proposed_r5"), 1e-3)
    with pytest.raises(ValueError, match="read-only"):
        c.Phi[0, 0] = 1.0
    with pytest.raises(AttributeError):
        c.ts = 1.0  # type: ignore[misc]
    assert replace(c).fingerprint() == c.fingerprint()
