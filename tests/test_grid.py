"""simulate/grid.py: the memory guard that refuses a step/horizon whose grid cannot fit."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from quietloop import DelaySystem, GridMemoryError, QuietloopError
from quietloop.simulate import grid, simulate
from quietloop.simulate.grid import grid_bytes, require_grid_fits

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
