"""Tests of quietloop.analysis._frequency (responses, steady states, worst cases in a band)
against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quietloop import paper
from quietloop._errors import ParameterError
from quietloop._model._signal_base import Constant, Zero
from quietloop._model._signal_tones import Sinusoids
from quietloop._systems._systems import DelaySystem
from quietloop.analysis._frequency._band import worst_case_band
from quietloop.analysis._frequency._frequency import FrequencyResult, frequency_response
from quietloop.analysis._frequency._steady_state import steady_state_amplitude
from quietloop.estimators import DelayedDifferences

ERRORS = [f"e{i}" for i in range(4)]


def lag_with_delay(T: float, tau: float) -> DelaySystem:
    """T y' + y = u(t - tau): the input enters through one delay channel."""
    return DelaySystem([[-1.0 / T]], [[0.0]], [[1.0]], B2=[[1.0 / T]], D21=[[1.0]], tau=[tau],
                       inputs=["u"], outputs=["y"], name="lag")


def second_order(zeta: float, wn: float) -> DelaySystem:
    """y'' + 2 zeta wn y' + wn^2 y = wn^2 u (unit DC gain)."""
    return DelaySystem([[0.0, 1.0], [-wn**2, -2 * zeta * wn]], [[0.0], [wn**2]], [[1.0, 0.0]],
                       inputs=["u"], outputs=["y"], name="resonance")


# ------------------------------------------------------------------ frequency_response
def test_lag_with_delay_matches_closed_form():
    T, tau = 0.02, 0.013
    w = np.geomspace(0.1, 1e4, 2000)
    res = frequency_response(lag_with_delay(T, tau), w, "u", "y")
    exact = np.exp(-1j * w * tau) / (1 + 1j * w * T)
    # one 1x1 solve and one exp per frequency: only round-off, condition numbers ~1
    np.testing.assert_allclose(res.response[:, 0, 0], exact, rtol=1e-12)
    np.testing.assert_allclose(res.magnitude("y"), 1 / np.sqrt(1 + (w * T) ** 2), rtol=1e-12)
    # unwrap is valid: the phase step between grid points is < 1 rad
    np.testing.assert_allclose(res.phase("y", "u"), -w * tau - np.arctan(w * T), rtol=1e-10)
    assert res.response.shape == (w.size, 1, 1)
    assert res.inputs == ("u",) and res.outputs == ("y",)


def _per_frequency_reference(sys, w):
    """One frequency at a time, the loop closed by an explicit inverse: a plain second evaluation."""
    out = []
    for wk in w:
        R = np.linalg.inv(1j * wk * np.eye(sys.n_states) - sys.A)
        P11 = sys.C1 @ R @ sys.B1 + sys.D11
        P12 = sys.C1 @ R @ sys.B2 + sys.D12
        P21 = sys.C2 @ R @ sys.B1 + sys.D21
        P22 = sys.C2 @ R @ sys.B2 + sys.D22
        Dl = np.diag(np.exp(-1j * wk * sys.tau))
        out.append(P11 + P12 @ Dl @ np.linalg.inv(np.eye(sys.n_delays) - P22 @ Dl) @ P21)
    return np.array(out)


def test_batched_response_matches_per_frequency_reference_on_proposed_r5():
    loop = paper.table1_scenario("proposed_r5").loop()
    w = np.geomspace(1.0, 1e4, 500)
    ours = frequency_response(loop, w, list(loop.inputs), list(loop.outputs)).response
    ref = _per_frequency_reference(loop, w)
    # e3 = z3 - ybar3 cancels to 1e-5 of its terms at high frequency, so compare normwise:
    # relative to the largest gain from each input (1e-10 leaves room for the explicit inverse)
    scale = np.abs(ref).max(axis=1, keepdims=True)
    assert (np.abs(ours - ref) / scale).max() < 1e-10
    # a sub-selection does fewer operations and must agree the same way
    sub = frequency_response(loop, w, "w", ["e3", "z0"]).response[:, :, 0]
    idx = [loop.outputs.index("e3"), 0]
    assert (np.abs(sub - ref[:, idx, 0]) / scale[:, :, 0]).max() < 1e-10


def test_static_system_with_delays():
    sys = DelayedDifferences(0.05, 4).system()
    w = np.linspace(1.0, 300.0, 50)
    H = frequency_response(sys, w, "yhat", "ybar1").response[:, 0, 0]
    np.testing.assert_allclose(H, (1 - np.exp(-1j * w * 0.05)) / 0.05, rtol=1e-12)


def test_plot_has_log_axes_and_units():
    res = frequency_response(lag_with_delay(0.02, 0.01), np.geomspace(1, 1e3, 50), "u", "y")
    ax = res.plot()
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert "rad/s" in ax.get_xlabel() and "|H" in ax.get_ylabel()
    assert len(ax.get_lines()) == 1


def test_frequency_response_rejects_bad_input():
    sys = lag_with_delay(0.02, 0.01)
    for bad in ([0.0, 1.0], [-1.0], [np.nan], [np.inf], [], [[1.0, 2.0]], "abc"):
        with pytest.raises(ParameterError, match="omega"):
            frequency_response(sys, bad, "u", "y")
    with pytest.raises(ParameterError, match=r"unknown name.*'u'"):
        frequency_response(sys, [1.0], "w", "y")
    with pytest.raises(ParameterError, match=r"unknown name.*'y'"):
        frequency_response(sys, [1.0], "u", ["y", "nope"])
    with pytest.raises(ParameterError, match="output"):
        frequency_response(sys, [1.0], "u", [])
    with pytest.raises(ParameterError, match="DelaySystem"):
        frequency_response("sys", [1.0], "u", "y")
    oscillator = DelaySystem([[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    with pytest.raises(ParameterError, match="pole"):
        frequency_response(oscillator, [1.0], "u0", "y0")
    res = FrequencyResult(np.array([1.0]), np.ones((1, 1, 2)), ("a", "b"), ("y",))
    with pytest.raises(ParameterError, match="ambiguous"):
        res.magnitude("y")
    with pytest.raises(ParameterError, match="output"):
        res.magnitude("z", "a")


# --------------------------------------------------------------- steady state
def test_table1_steady_state_matches_simulation():
    """The issue's check: every stable Table 1 loop, w = sin(500 t), e0..e3 over [30, 40] s."""
    stable_rows = []
    for row in paper.TABLE1_ROWS:
        scn = paper.table1_scenario(row, t_final=40.0)
        loop = scn.loop()
        if loop.is_delay_free and np.max(np.linalg.eigvals(loop.A).real) >= 0:
            continue  # unstable: no steady state
        res = scn.simulate()
        assert res.status == "ok", row  # delay loops: stable when the run finishes
        stable_rows.append(row)
        pred = steady_state_amplitude(loop, scn.w, "w", ERRORS)
        for name in ERRORS:
            assert pred[name].bound == pred[name].peak  # one tone: |H||A| exactly
            sim = res.sup(name, 30.0, 40.0)
            # 1 %: the sampled sup of the simulation under-reads by <= (omega dt)^2 / 8 and the
            # transient has decayed for > 20 time constants by 30 s (observed agreement ~1e-5)
            assert sim == pytest.approx(pred[name].peak, rel=0.01), (row, name)
    assert set(stable_rows) == set(paper.TABLE1_ROWS) - {"lphgo"}


def test_two_tone_fig1_plant_late_sup_between_peak_and_bound():
    scn = paper.fig1_scenario(t_final=40.0).with_(w=Sinusoids([1.0, 1.0], [500.0, 1000.0]), f=Zero())
    res = scn.simulate()
    assert res.ok
    pred = steady_state_amplitude(scn.loop(), scn.w, "w", ERRORS)
    for name in ERRORS:
        st = pred[name]
        assert st.commensurate and st.period == pytest.approx(2 * math.pi / 500.0, rel=1e-12)
        sim = res.sup(name, 30.0, 40.0)
        assert sim <= st.bound
        assert st.peak <= st.bound
        assert sim == pytest.approx(st.peak, rel=0.01)  # same 1 % budget as the single tone


def test_steady_state_closed_forms():
    gain = DelaySystem.gain([[1.0]], ["u"], ["y"])
    # sin t + sin 2t peaks where cos t + 2 cos 2t = 0, i.e. cos t = (sqrt(33) - 1) / 8
    c = (math.sqrt(33) - 1) / 8
    st = steady_state_amplitude(gain, Sinusoids([1.0, 1.0], [1.0, 2.0]), "u", "y")["y"]
    assert st.bound == pytest.approx(2.0, rel=1e-14)
    assert st.peak == pytest.approx(math.sqrt(1 - c * c) * (1 + 2 * c), rel=1e-9)  # Brent-polished
    assert st.commensurate and st.period == pytest.approx(2 * math.pi)
    assert float(st) == st.peak
    # a zero-frequency term is the constant A sin(phi) = 1: sup of 1 + sin 3t is 2
    st0 = steady_state_amplitude(gain, Sinusoids([2.0, 1.0], [0.0, 3.0], [math.pi / 6, 0.0]),
                                 "u", "y")["y"]
    assert st0.peak == pytest.approx(2.0, rel=1e-9) and st0.bound == pytest.approx(2.0)
    # a lag at its corner: |H| = 1/sqrt(2), amplitude 3
    one = steady_state_amplitude(lag_with_delay(0.01, 0.005), Sinusoids([3.0], [100.0]), "u", ["y"])
    assert one["y"].peak == pytest.approx(3 / math.sqrt(2), rel=1e-12)


def test_steady_state_incommensurate_uses_long_window():
    gain = DelaySystem.gain([[1.0]], ["u"], ["y"])
    st = steady_state_amplitude(gain, Sinusoids([1.0, 1.0], [1.0, math.sqrt(2)]), "u", "y")["y"]
    assert not st.commensurate and st.period is None
    assert st.span == pytest.approx(1000.0)
    # over 1000 s the two phases come within ~1e-2 rad of alignment: sup -> the bound 2
    assert 0.999 * st.bound < st.peak <= st.bound


def test_steady_state_rejects_bad_input():
    sys = lag_with_delay(0.02, 0.01)
    sig = Sinusoids([1.0], [10.0])
    with pytest.raises(ParameterError, match="signal"):
        steady_state_amplitude(sys, Constant(1.0), "u", "y")
    with pytest.raises(ParameterError, match=r"outputs.*'y'"):
        steady_state_amplitude(sys, sig, "u", "z")
    with pytest.raises(ParameterError, match="input"):
        steady_state_amplitude(sys, sig, ["u"], "y")
    with pytest.raises(ParameterError, match="period_max"):
        steady_state_amplitude(sys, sig, "u", "y", period_max=-1.0)
    with pytest.raises(ParameterError, match="samples_per_period"):
        steady_state_amplitude(sys, sig, "u", "y", samples_per_period=2)


# ----------------------------------------------------------------- worst case
def test_worst_case_finds_narrow_resonance():
    zeta, wn = 1e-4, 523.7
    res = worst_case_band(second_order(zeta, wn), (400.0, 600.0), "u", "y")
    peak = 1 / (2 * zeta * math.sqrt(1 - zeta**2))
    # half-power width 2 zeta wn ~ 0.1 rad/s, far below the grid step (~1 rad/s)
    assert res.gain_worst["y"] == pytest.approx(peak, rel=1e-6)
    assert res.omega_worst["y"] == pytest.approx(wn * math.sqrt(1 - 2 * zeta**2), rel=1e-4)
    assert res.grid_points >= 200 and res.evaluations > res.grid_points


def test_worst_case_refines_peak_between_grid_points():
    # zeta = 0.05: the peak (wn sqrt(1 - 2 zeta^2)) is 0.65 rad/s from the pole's imaginary
    # part, so Brent must find it; tol 1e-8 -> gain error ~ (tol wn / (zeta wn))^2 << 1e-10
    zeta, wn = 0.05, 523.7
    res = worst_case_band(second_order(zeta, wn), (400.0, 600.0), "u", ["y"], tol=1e-8)
    assert res.gain_worst["y"] == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta**2)), rel=1e-10)
    assert res.omega_worst["y"] == pytest.approx(wn * math.sqrt(1 - 2 * zeta**2), rel=1e-7)


def test_worst_case_finds_comb_notch_and_peaks():
    h = 0.05
    sys = DelayedDifferences(h, 4).system()
    res = worst_case_band(sys, (400.0, 600.0), "yhat", "ybar1", tol=1e-7)
    # |(1 - e^{-j w h}) / h| = 2 |sin(w h / 2)| / h: zero at 2 pi 4 / h, peaks 2/h at (2k+1) pi / h
    assert res.omega_min["ybar1"] == pytest.approx(2 * math.pi * 4 / h, rel=1e-6)
    assert res.gain_min["ybar1"] < 1e-3  # |H| ~ |omega - omega_0| near the zero
    assert res.gain_worst["ybar1"] == pytest.approx(2 / h, rel=1e-10)
    peaks = [(2 * k + 1) * math.pi / h for k in (3, 4)]  # 439.8 and 565.5 rad/s, equal heights
    assert min(abs(res.omega_worst["ybar1"] / p - 1) for p in peaks) < 1e-6
    # the grid resolves the delay phase: step <= 2 pi / (20 tau_max) with tau_max = 3 h
    assert res.grid_points >= 200


def test_worst_case_band_edges_for_monotone_gain():
    res = worst_case_band(lag_with_delay(0.02, 0.01), (10.0, 1000.0), "u", "y")
    assert res.omega_worst["y"] == pytest.approx(10.0, rel=1e-4)
    assert res.gain_worst["y"] == pytest.approx(1 / math.sqrt(1 + 0.2**2), rel=1e-6)
    assert res.omega_min["y"] == pytest.approx(1000.0, rel=1e-4)
    assert "u -> output" in res.format()


@pytest.mark.parametrize(
    ("band", "word"),
    [((500.0, 500.0), "empty"), ((600.0, 400.0), "inverted"), ((0.0, 600.0), "<= 0"),
     ((-1.0, 600.0), "<= 0"), ((400.0, np.inf), "non-finite"), ((np.nan, 600.0), "non-finite"),
     ((1.0, 2.0, 3.0), "pair"), ("ab", "pair"), (None, "pair")],
)
def test_worst_case_rejects_bad_band(band, word):
    with pytest.raises(ParameterError, match=rf"band=.*{word}"):
        worst_case_band(lag_with_delay(0.02, 0.01), band, "u", "y")


def test_worst_case_rejects_bad_names_and_tol():
    sys = lag_with_delay(0.02, 0.01)
    with pytest.raises(ParameterError, match=r"input.*'u'"):
        worst_case_band(sys, (1.0, 2.0), "x", "y")
    with pytest.raises(ParameterError, match=r"outputs.*'y'"):
        worst_case_band(sys, (1.0, 2.0), "u", ["q"])
    for tol in (0.0, -1e-4, np.nan, 0.5, True):
        with pytest.raises(ParameterError, match="tol"):
            worst_case_band(sys, (1.0, 2.0), "u", "y", tol=tol)
    with pytest.raises(ParameterError, match="max_points"):
        worst_case_band(lag_with_delay(0.02, 10.0), (1.0, 1e6), "u", "y", max_points=1000)
