"""SimulationResult.stepinfo: step-response figures against analytic second-order responses."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import brentq

from quietloop import DelaySystem, ParameterError
from quietloop._model._signal_events import Impulse, Step
from quietloop._model._signal_tones import Sinusoids
from quietloop.simulation import simulate
from quietloop.simulation._result import StepInfo, step_info

ZETA, OMEGA = 0.3, 2.0
OMEGA_D = OMEGA * np.sqrt(1 - ZETA**2)


def _second_order():
    """y'' + 2 zeta omega y' + omega^2 y = omega^2 u: unit DC gain, states (y, y')."""
    A = [[0.0, 1.0], [-OMEGA**2, -2 * ZETA * OMEGA]]
    return DelaySystem(A, [[0.0], [OMEGA**2]], [[1.0, 0.0]], inputs=["u"], outputs=["y"])


def _step_response(t):
    s = ZETA / np.sqrt(1 - ZETA**2)
    return 1 - np.exp(-ZETA * OMEGA * t) * (np.cos(OMEGA_D * t) + s * np.sin(OMEGA_D * t))


def _last_exit(f, band, t_end):
    """Last time |f(t)| = band, from a dense independent evaluation refined by brentq."""
    t = np.linspace(0.0, t_end, 2_000_001)
    out = np.flatnonzero(np.abs(f(t)) > band)
    j = out[-1]
    g = lambda s: abs(f(s)) - band  # noqa: E731
    return brentq(g, t[j], t[j + 1], xtol=1e-14)


@pytest.mark.parametrize("t0", [0.0, 1.0])
def test_second_order_step_response_against_the_closed_forms(t0):
    """Peak time pi / omega_d, overshoot exp(-zeta pi / sqrt(1 - zeta^2)), settling time the
    last 2 % crossing of the analytic response.  The run is exact at its samples (delay-free,
    the step's constant integrated exactly, at t0 by superposition), dt = 1e-3: the sampled
    peak is within dt / 2 of its time and (omega_d dt)^2 of its value; the band crossing,
    interpolated linearly over one step, within |y''| dt^2 / (8 |y'|) ~ 1e-7 s (bound 1e-6;
    measured 1e-9)."""
    res = simulate(_second_order(), 20.0, inputs={"u": Step(1.0, time=t0)})
    assert res.dt == 1e-3
    info = res.stepinfo("y", window=(t0, None), final=1.0)
    assert isinstance(info, StepInfo) and info.settled and info.final_value == 1.0
    assert info.t_start == pytest.approx(t0, abs=1e-12) and info.initial_value == 0.0
    assert info.peak_time == pytest.approx(np.pi / OMEGA_D, abs=res.dt / 2)
    expected_overshoot = np.exp(-ZETA * np.pi / np.sqrt(1 - ZETA**2))
    assert info.peak == pytest.approx(1 + expected_overshoot, abs=(OMEGA_D * res.dt) ** 2)
    assert info.overshoot == pytest.approx(100 * expected_overshoot, abs=100 * (OMEGA_D * res.dt) ** 2)
    assert info.undershoot == 0.0  # starts at rest and first rises
    t_settle = _last_exit(lambda t: _step_response(t) - 1.0, 0.02, 20.0)
    assert info.settling_time == pytest.approx(t_settle, abs=1e-6)
    assert info.band == pytest.approx(0.02)
    # with the final value read from the run (MATLAB's default): y at the end is 1 to 1e-5
    # (e^(-0.6 t) 1.05 after 19 s), which moves the band's edge by that much and the crossing
    # by that over |y'| there (0.02 omega_d = 0.04): at most 2.5e-4 s
    auto = res.stepinfo("y", window=(t0, None))
    assert auto.final_value == pytest.approx(1.0, abs=1e-5)
    assert auto.settling_time == pytest.approx(t_settle, abs=2.5e-4)


def test_zero_final_value_takes_the_band_from_the_peak():
    """The impulse response y = (omega^2 / omega_d) e^(-zeta omega t) sin(omega_d t) decays
    to 0: the 2 % band is then 2 % of the peak (as MATLAB's stepinfo), peak at
    atan(omega_d / (zeta omega)) / omega_d."""
    res = simulate(_second_order(), 20.0, inputs={"u": Impulse(1.0)})
    f = lambda t: OMEGA**2 / OMEGA_D * np.exp(-ZETA * OMEGA * t) * np.sin(OMEGA_D * t)  # noqa: E731
    t_peak = np.arctan(OMEGA_D / (ZETA * OMEGA)) / OMEGA_D
    info = res.stepinfo("y", final=0.0)
    assert info.peak_time == pytest.approx(t_peak, abs=res.dt / 2)
    assert info.peak == pytest.approx(f(t_peak), rel=1e-6)  # a flat maximum: O(dt^2) low
    assert info.band == pytest.approx(0.02 * info.peak)
    # the band is 2 % of the sampled peak, 3e-7 below the true one: the crossing moves by
    # that over |y'| (~0.03 there), 1e-7 s; the linear interpolation adds less (bound 1e-6)
    assert info.settling_time == pytest.approx(_last_exit(f, 0.02 * f(t_peak), 20.0), abs=1e-6)
    assert np.isnan(info.overshoot) and np.isnan(info.undershoot)  # a step of size 0


def test_absolute_band_and_a_response_that_never_settles():
    """An undamped oscillator driven by a tone never stays within 0.01 of 0: inf and the
    flag; with an absolute band of 2 (larger than the swing) it is settled from the start."""
    osc = DelaySystem([[0.0, 1.0], [-4.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], inputs=["u"],
                      outputs=["y"])
    res = simulate(osc, 10.0, inputs={"u": Sinusoids([1.0], [3.0])}, x0=[1.0, 0.0])
    never = res.stepinfo("y", band=0.01, relative=False, final=0.0)
    assert never.settling_time == np.inf and not never.settled
    always = res.stepinfo("y", band=2.0, relative=False, final=0.0)
    assert always.settling_time == 0.0 and always.settled and always.band == 2.0
    # peak: the largest sample of |y| is the run's own maximum
    assert always.peak == pytest.approx(np.max(np.abs(res["y"])), rel=0)


def test_negative_step_overshoot_and_undershoot_by_direction():
    """y = -step response: the overshoot is measured downward, beyond -1; a response that
    first moves against the step (y = 0 -> +0.5 -> -1) has an undershoot of 50 %."""
    t = np.linspace(0.0, 20.0, 20001)
    y = -_step_response(t)
    info = step_info(t, y, "y", final=-1.0)
    assert info.overshoot == pytest.approx(100 * np.exp(-ZETA * np.pi / np.sqrt(1 - ZETA**2)),
                                           abs=1e-3)
    wrong_way = np.where(t < 1.0, 0.5 * np.sin(np.pi * t), -1.0)
    assert step_info(t, wrong_way, final=-1.0).undershoot == pytest.approx(50.0, rel=1e-6)


def test_to_dict_is_json_and_bad_arguments_are_named():
    res = simulate(_second_order(), 5.0, inputs={"u": Step(1.0)})
    info = res.stepinfo("y")
    back = json.loads(json.dumps(info.to_dict()))
    assert back["signal"] == "y" and back["peak"] == info.peak and set(back) == {
        "signal", "t_start", "peak", "peak_time", "settling_time", "settled", "overshoot",
        "undershoot", "final_value", "initial_value", "band"}
    for kwargs, name in [(dict(band=0.0), "band"), (dict(band=True), "band"),
                         (dict(relative="yes"), "relative"), (dict(final=np.nan), "final"),
                         (dict(window=(4.9999, 4.99995)), "window"), (dict(window=3.0), "window")]:
        with pytest.raises(ParameterError, match=rf"^{name}="):
            res.stepinfo("y", **kwargs)
    with pytest.raises(ParameterError, match="neither an output nor a state"):
        res.stepinfo("nope")
