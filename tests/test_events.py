"""Impulses and steps in simulate(): exact jumps and superposition, against closed forms and
the method of steps (quietloop.simulation._reference, DOP853 at rtol 1e-11)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from quietloop import DelaySystem, ParameterError, paper
from quietloop._model._signal_base import Constant
from quietloop._model._signal_events import Impulse, Step
from quietloop._model._signal_tones import Sinusoids
from quietloop.simulation import simulate
from quietloop.simulation._reference import simulate_reference

#: damped oscillator x'' + 0.4 x' + 9 x = u, states (p, v), no delay
A_FREE = np.array([[0.0, 1.0], [-9.0, -0.4]])
B_FREE = np.array([0.0, 1.0])


def _free():
    return DelaySystem(A_FREE, B_FREE[:, None], np.eye(2), inputs=["u"], outputs=["p", "v"])


def _delay_loop(d21=0.0):
    """n = 3, delays 0.3 and 0.5 s, input u through B1 only (D21 = d21 * ones)."""
    rng = np.random.default_rng(7)
    A = rng.normal(size=(3, 3)) - 3.0 * np.eye(3)
    return DelaySystem(A, rng.normal(size=(3, 1)), np.eye(3), B2=0.8 * rng.normal(size=(3, 2)),
                       C2=rng.normal(size=(2, 3)), D21=np.full((2, 1), d21), tau=[0.3, 0.5],
                       inputs=["u"], outputs=["x0", "x1", "x2"])


@pytest.mark.parametrize("t0", [0.0, 0.75])
def test_impulse_response_of_a_delay_free_system_is_c_expm_b(t0):
    """x(t) = a expm(A (t - t0)) B for t >= t0 and 0 before: the jump is exact and the free
    motion is the matrix exponential of each step, so only round-off remains (1e-12)."""
    res = simulate(_free(), 3.0, inputs={"u": Impulse(2.0, time=t0)})
    assert res.ok and res.time[round(t0 / res.dt)] == pytest.approx(t0, abs=1e-12)
    after = res.time >= t0 - 1e-12
    exact = np.zeros((res.time.size, 2))
    exact[after] = 2.0 * expm(A_FREE[None] * (res.time[after] - t0)[:, None, None]) @ B_FREE
    np.testing.assert_allclose(res.states, exact, rtol=0, atol=1e-12)
    assert res.meta["events"][0] | {"path": None} == {"kind": "impulse", "input": "u",
                                                      "amplitude": 2.0, "time": t0, "path": None}


def test_impulse_on_a_delay_loop_is_the_run_from_the_jumped_state():
    """An impulse at t = 0 is x(0+) = x0 + a B1: against the method of steps started there.

    Bound 1e-9 of the peak: these 3 s runs take the step t_final / 1000 (below the default
    rtol's), measured 3e-11 from DOP853 at rtol 1e-11 (itself ~1e-11 off); 1e-9 leaves 30x
    room and fails if the jump or its time is wrong (errors of order 1).  The same bound in
    the tests below."""
    loop = _delay_loop()
    x0 = np.array([0.5, -1.0, 0.2])
    res = simulate(loop, 3.0, inputs={"u": Impulse(-1.5) + Sinusoids([1.0], [4.0])}, x0=x0,
                   history=0.3)
    t = np.round(np.arange(0, 31) * 0.1, 12)
    ref = simulate_reference(loop, 3.0, t, inputs={"u": Sinusoids([1.0], [4.0])},
                             x0=x0 - 1.5 * loop.B1[:, 0], history=0.3)
    k = np.rint(t / res.dt).astype(int)
    assert np.max(np.abs(res.states[k] - ref)) < 1e-9 * np.max(np.abs(ref))


def test_later_impulse_on_a_delay_loop_against_the_method_of_steps():
    """Impulse at t0 = 1.2 s: the reference is the method of steps from x0, plus its own
    zero-state, zero-history run from a B1 moved to t0 (linearity, on the reference's side);
    what is tested is the engine's jump, alignment and sum.  Bound as above (2e-11 measured)."""
    loop = _delay_loop()
    x0 = np.array([0.5, -1.0, 0.2])
    res = simulate(loop, 3.0, inputs={"u": Impulse(2.0, time=1.2)}, x0=x0, history=0.3)
    t = np.round(np.arange(0, 31) * 0.1, 12)
    base = simulate_reference(loop, 3.0, t, x0=x0, history=0.3)
    after = t >= 1.2 - 1e-12
    kick = simulate_reference(loop, 1.8, t[after] - 1.2, x0=2.0 * loop.B1[:, 0], history=0.0)
    ref = base.copy()
    ref[after] += kick
    k = np.rint(t / res.dt).astype(int)
    assert np.max(np.abs(res.states[k] - ref)) < 1e-9 * np.max(np.abs(ref))
    # before t0 the impulse is not there at all: the run is the base run to round-off
    assert np.max(np.abs(res.states[k[~after]] - base[~after])) < 1e-9 * np.max(np.abs(ref))


def test_later_step_on_a_delay_loop_against_the_method_of_steps():
    """A step at t0 = 0.6 s through B1 and D21 (it enters the delay channels too): the
    reference samples the discontinuous input itself, and t0, t0 + 0.3 = 3 x 0.3 and
    t0 + 0.5 = 0.3 + 0.3 + 0.5 are among its cut points, so DOP853 never steps across a jump
    of the input or of a delayed signal."""
    loop = _delay_loop(d21=0.4)
    x0 = np.array([0.5, -1.0, 0.2])
    res = simulate(loop, 3.0, inputs={"u": Step(1.5, time=0.6)}, x0=x0, history=0.3)
    t = np.round(np.arange(0, 31) * 0.1, 12)
    ref = simulate_reference(loop, 3.0, t, inputs={"u": Step(1.5, time=0.6)}, x0=x0, history=0.3)
    k = np.rint(t / res.dt).astype(int)
    assert np.max(np.abs(res.states[k] - ref)) < 1e-9 * np.max(np.abs(ref))


def test_step_at_zero_is_the_constant():
    loop = _delay_loop(d21=0.4)
    a = simulate(loop, 2.0, inputs={"u": Step(1.5)}, x0=[1.0, 0.0, 0.0])
    b = simulate(loop, 2.0, inputs={"u": Constant(1.5)}, x0=[1.0, 0.0, 0.0])
    np.testing.assert_array_equal(a.states, b.states)  # the same run: the step becomes it
    assert a.path == "split" and "events" not in a.meta


def test_impulse_plus_sinusoids_is_the_sum_of_the_separate_runs():
    """On the Fig. 1 loop (f enters the plant only): the whole input at once equals the run
    with the tones plus the zero-state run of the impulse alone, on the same step, to
    round-off relative to the peaks (the parts are the same computations, added)."""
    scn = paper.fig1_scenario().with_(t_final=4.0)
    loop = scn.loop()
    x0 = scn.initial_state(loop)
    tones = Sinusoids([1.0], [1.0])
    both = simulate(loop, 4.0, inputs={"w": scn.w, "f": Impulse(3.0, time=1.5) + tones}, x0=x0)
    assert both.ok and both.meta["events"][0]["time"] == 1.5
    parts = [simulate(loop, 4.0, inputs={"w": scn.w, "f": tones}, x0=x0, dt=both.dt),
             simulate(loop, 4.0, inputs={"f": Impulse(3.0, time=1.5)}, dt=both.dt)]
    assert all(p.dt == both.dt for p in parts)
    for name in ("z0", "z3", "e2", "u"):
        total = parts[0][name] + parts[1][name]
        np.testing.assert_allclose(both[name], total, rtol=0, atol=1e-12 * np.max(np.abs(total)))
    # and the impulse is really there: z3 jumps by the impulse's area at t = 1.5
    k = round(1.5 / both.dt)
    assert both["z3"][k] - parts[0]["z3"][k] == pytest.approx(3.0, rel=1e-12)


def test_impulse_into_a_feedthrough_is_refused_naming_the_input():
    loop = paper.fig1_scenario().loop()  # y = z + w: w feeds through into the outputs
    with pytest.raises(ParameterError, match=r"inputs\['w'\].*feeds through into the outputs"):
        simulate(loop, 1.0, inputs={"w": Impulse(1.0)})
    with pytest.raises(ParameterError, match=r"delay channels \(D21\)"):
        simulate(_delay_loop(d21=0.4), 1.0, inputs={"u": Impulse(1.0)})


def test_event_times_off_the_grid_are_refused_naming_time():
    loop = _delay_loop()
    with pytest.raises(ParameterError, match=r"^time=0\.1234.*dt=0\.01"):
        simulate(loop, 1.0, inputs={"u": Step(1.0, time=0.1234)}, dt=0.01)
    with pytest.raises(ParameterError, match=r"^time=\[0\.14142"):
        simulate(loop, 1.0, inputs={"u": Impulse(1.0, time=0.1 * np.sqrt(2))})
    # a time on a decimal grid is met by the automatic step, finer than the delays need
    res = simulate(loop, 1.0, inputs={"u": Step(1.0, time=0.1234)})
    assert abs(0.1234 / res.dt - round(0.1234 / res.dt)) < 1e-9


def test_a_diverging_part_makes_the_run_diverge():
    """x' = x from 0 with an impulse of 1 at t0 = 1: x = e^(t - 1) after it, so the threshold
    1e3 is crossed at t = 1 + ln 1e3; the base part alone never moves."""
    grow = DelaySystem([[1.0]], [[1.0]], [[1.0]], inputs=["u"], outputs=["x"])
    res = simulate(grow, 20.0, inputs={"u": Impulse(1.0, time=1.0)}, threshold=1e3, dt=1e-3)
    assert res.status == "diverged" and not res.ok
    assert res.t_end == pytest.approx(1.0 + np.log(1e3), abs=2e-3)
    assert res.time[-1] <= res.t_end and np.all(np.isfinite(res.states))
    np.testing.assert_allclose(res["x"][res.time >= 1.0], np.exp(res.time[res.time >= 1.0] - 1.0),
                               rtol=1e-12)


def test_an_event_after_the_end_changes_nothing():
    loop = _delay_loop()
    a = simulate(loop, 1.0, inputs={"u": Step(1.0, time=5.0)}, x0=[1.0, 0.0, 0.0], dt=0.01)
    b = simulate(loop, 1.0, x0=[1.0, 0.0, 0.0], dt=0.01)
    np.testing.assert_array_equal(a.states, b.states)
