"""simulate/grid.py: the memory guard that refuses a step/horizon whose grid cannot fit."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from quietloop import DelaySystem, GridMemoryError, QuietloopError
from quietloop.simulation import _grid as grid
from quietloop.simulation import simulate
from quietloop.simulation._grid import grid_bytes, require_grid_fits

SMALL = DelaySystem([[-1.0]], [[1.0]], [[1.0]], B2=[[0.5]], C2=[[1.0]], tau=[0.1],
                    inputs=["u"], outputs=["x"])


def _estimate(sys, t_final, dt):
    return grid_bytes(t_final, dt, float(sys.tau.max()), sys.n_states, sys.n_inputs,
                      sys.n_delays, sys.n_outputs, 6)


@pytest.mark.parametrize("which", ["small", "fig1"])
def test_estimate_bounds_the_measured_peak(which, fig1):
    """The guard's estimate must be above what a run really allocates (else it lets through a
    run that cannot fit), and not absurdly above (else it refuses runs that fit): between the
    traced peak and 3x it.  5e5 steps make the grid dominate every other allocation."""
    if which == "small":
        sys, inputs = SMALL, {"u": 1.0}
    else:
        sys, inputs = fig1.loop(), {"w": fig1.w, "f": fig1.f}
    simulate(sys, 0.5, inputs=inputs, dt=1e-4)  # compile and warm outside the measurement
    tracemalloc.start()
    try:
        simulate(sys, 50.0, inputs=inputs, dt=1e-4)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    est = _estimate(sys, 50.0, 1e-4)
    assert peak <= est <= 3 * peak, (peak / 1e6, est / 1e6)


def test_horizon_of_1e6_s_at_the_default_step_is_refused_with_the_memory(fig1):
    """t_final = 1e-6 picks dt = 1e-9: 1.5e8 steps per 0.15 s delay (it used to try to allocate
    several GiB of history and die with a raw MemoryError)."""
    with pytest.raises(GridMemoryError) as exc:
        simulate(fig1.loop(), 1e-6)
    msg = str(exc.value)
    assert "t_final=1e-06" in msg and "1.5e+08 steps per delay" in msg and "GiB" in msg
    assert "Fix:" in msg


def test_tiny_step_is_refused_with_the_memory_it_would_need(fig1):
    loop = fig1.loop()
    need = _estimate(loop, 20.0, 1e-9) / 2**30
    with pytest.raises(GridMemoryError, match=r"dt=1e-09 with t_final=20\.0") as exc:
        simulate(loop, 20.0, dt=1e-9)
    assert f"{need:.3g} GiB" in str(exc.value)
    assert isinstance(exc.value, QuietloopError)


def test_huge_horizon_does_not_overflow_before_the_check():
    with pytest.raises(GridMemoryError, match="t_final=1e"):
        simulate(SMALL, 1e300, inputs={"u": 1.0})


def test_limit_is_the_smaller_of_the_constant_and_half_the_memory(monkeypatch):
    monkeypatch.setattr(grid, "MEMORY_LIMIT", 1000)
    assert grid.memory_limit() == 1000
    with pytest.raises(GridMemoryError, match="GiB"):
        require_grid_fits(SMALL, 1.0, 1e-3, 6)
    monkeypatch.setattr(grid, "MEMORY_LIMIT", 2**80)
    assert grid.memory_limit() < 2**80  # half the physical memory then decides
    require_grid_fits(SMALL, 1.0, 1e-3, 6)


def test_run_just_inside_the_delay_bound_is_accepted():
    dt = 0.1 / grid.MAX_DELAY_STEPS
    require_grid_fits(SMALL, 10 * dt, dt, 6)  # 1e7 steps of history: allowed
    with pytest.raises(GridMemoryError, match="history buffer"):
        require_grid_fits(SMALL, 10 * dt, dt / 2, 6)
    assert np.isfinite(grid_bytes(10 * dt, dt, 0.1, 1, 1, 1, 1))


# ------------------------------------------------------------- common step of the delays
def _loop_with_h(scn, h):
    """The scenario's loop with the delayed differences of step ``h`` (delays h, 2h, 3h)."""
    from dataclasses import replace

    from quietloop import DelayedDifferences

    law = replace(scn.law, estimator=DelayedDifferences(h=float(h), order=scn.law.estimator.order))
    return scn.with_(law=law)


@pytest.mark.parametrize("h", [0.0734628301, 0.1 + 1e-13, 0.9353626456371247, np.pi / 10, 1 / 3])
def test_multiples_of_an_awkward_h_share_h_as_their_step(h):
    """h, 2h, 3h rounded in floating point: 3 * h is not 3 times h in exact fractions, so the
    gcd of the fractions used to be ~1e-14 s (GridAlignmentError); h itself is the step."""
    tau = np.array([h, 2 * h, 3 * h])
    assert grid._common_step(tau) == h
    dt = grid.aligned_step(tau, 1e-3)
    steps = grid.delay_steps(tau, dt)
    assert steps is not None and dt <= 1e-3 * (1 + 1e-12)  # aligned_step allows 1e-12 above
    assert steps.tolist() == [steps[0], 2 * steps[0], 3 * steps[0]]
    # a few ulps of rounding in m dt (m <= ~3000): far inside 1e-12
    np.testing.assert_allclose(steps * dt, tau, rtol=1e-12, atol=0)
    # the step is the largest aligned one not above the target: one more step per h is too many
    assert h / (steps[0] - 1) > 1e-3


@pytest.mark.parametrize(("tau", "step"), [((0.03, 0.05), 0.01), ((0.5, 0.123), 0.001),
                                           ((0.15, 0.1, 0.25), 0.05), ((0.2,), 0.2)])
def test_genuinely_different_delays_keep_their_gcd(tau, step):
    """Decimal delays: the largest common step is their gcd as decimals (0.5 and 0.123 need
    the fraction route: 0.123 / 0.5 has no small divisor)."""
    assert grid._common_step(np.array(tau)) == pytest.approx(step, rel=1e-12)


def test_incommensurate_delays_are_refused():
    """0.1 and 0.1 sqrt 2 have no common step above 1e-6 of the delays."""
    from quietloop import GridAlignmentError

    with pytest.raises(GridAlignmentError, match="no common step"):
        grid.aligned_step(np.array([0.1, 0.1 * np.sqrt(2)]), 1e-3)


def test_loops_with_random_h_all_simulate(fig1):
    """40 h drawn in [0.02, 1] (26 of them used to fail with GridAlignmentError): every loop
    simulates, and its delays in steps times dt are its delays, h, 2h, 3h, to 1e-12."""
    for h in np.random.default_rng(0).uniform(0.02, 1, 40):
        scn = _loop_with_h(fig1, h)
        loop = scn.loop()
        np.testing.assert_array_equal(loop.tau, [h, 2 * h, 3 * h])  # built as exact j * h
        res = scn.simulate(t_final=0.5)
        assert res.ok, (h, res.message)
        steps = np.array(res.meta["delay_steps"])
        np.testing.assert_allclose(steps * res.dt, loop.tau, rtol=1e-12, atol=0)


def test_smooth_count_is_the_next_5_smooth_integer():
    """Against a brute-force search: the automatic step's count of steps per common step is
    rounded up to the next 2^a 3^b 5^c (so coarse steps exist), never by more than 25 %."""
    def brute(n):
        while True:
            m = n
            for p in (2, 3, 5):
                while m % p == 0:
                    m //= p
            if m == 1:
                return n
            n += 1

    for n in [*range(1, 3000), 59, 51, 1_000_003, 10**9 + 7]:
        got = grid._smooth_count(n)
        assert got == brute(n) and got <= 1.25 * n
    assert grid._smooth_count(10**300) == 10**300  # far beyond any grid: left to the guard
