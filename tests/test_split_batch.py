"""The stacked split path: a plant's numbers are those of the plant alone, whatever its stack."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import DelaySystem, paper
from quietloop._model._control import closed_loop
from quietloop.simulation._engine import STENCIL_NODES
from quietloop.simulation._inputs import input_signals
from quietloop.simulation._loop_stack import LoopStack, forced_stack
from quietloop.simulation._run_grid import prepare_grid
from quietloop.simulation._runs import run_split
from quietloop.simulation._split import input_tones, plan_split
from quietloop.simulation._stack import split_stack


def _per_loop(loops, grid, signals, x0s, save_every, threshold=1e8):
    out = []
    for loop, x0 in zip(loops, x0s, strict=True):
        forced, hist, why = plan_split(loop, signals, None)
        assert forced is not None, why
        out.append(run_split(loop, grid, forced, hist, x0, threshold, save_every))
    return out


def _check_equal(stacked, singles, tol):
    for p, (k_end, status, idx, X, V, _U, meta) in enumerate(singles):
        assert stacked.status[p] == status and stacked.k_end[p] == k_end
        assert stacked.n_saved[p] == idx.size
        np.testing.assert_allclose(stacked.X[p, : idx.size], X, rtol=0, atol=tol)
        np.testing.assert_allclose(stacked.V[p, : idx.size], V, rtol=0, atol=tol)
        assert meta["coarse_step"] == pytest.approx(stacked.M[p] * 2e-3)


def test_fig1_box_plants_match_the_per_loop_split_path():
    scn = paper.fig1_scenario()
    box = scn.box
    pts = box.sample(12, 5)
    loops = [closed_loop(box.plant_at(p), scn.law) for p in pts]
    grid = prepare_grid(loops[0], 20.0, 2e-3, STENCIL_NODES["quintic"], None)
    signals = input_signals(loops[0], {"w": scn.w, "f": scn.f})
    x0s = np.array([scn.initial_state(lp) for lp in loops])
    stack = LoopStack.of(loops)
    omegas, U, _ = input_tones(loops[0], signals)
    forced = forced_stack(stack, omegas, U)
    assert forced.split_ok.all()
    for p, loop in enumerate(loops):  # the forced responses are those of plan_split
        single, _, _ = plan_split(loop, signals, None)
        np.testing.assert_allclose(forced.X[p], single.X, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(forced.S[p], single.S, rtol=1e-12, atol=1e-14)
    out = split_stack(stack, grid, forced, np.zeros(3), x0s, 1e8, 10)
    # each plant alone (a stack of one, as simulate runs it): the same numbers to the last bit
    _check_equal(out, _per_loop(loops, grid, signals, x0s, 10), 0.0)
    # every plant took the coarse step; sample 2, whose remainder is still rough at the first
    # switch (a slowly decaying transient), switched later, after the retry
    assert set(out.M.tolist()) == {5}
    assert out.t_switch[2] > out.t_switch[0] == 0.75


def _random_loop(seed: int, shift: float) -> DelaySystem:
    rng = np.random.default_rng(seed)
    n = 3
    A = rng.normal(size=(n, n)) - 3.0 * np.eye(n) + shift * np.eye(n)
    return DelaySystem(A, rng.normal(size=(n, 1)), np.eye(n), B2=rng.normal(size=(n, 2)) * 0.8,
                       C2=rng.normal(size=(2, n)), tau=[0.3, 0.5], inputs=["u"],
                       outputs=["x0", "x1", "x2"])


def test_diverging_and_rough_members_are_finished_like_single_runs():
    """Stable, unstable (diverging past the threshold) and a history constant, side by side."""
    from quietloop._model._signal_tones import Sinusoids

    loops = [_random_loop(s, shift) for s, shift in ((1, 0.0), (2, 6.0), (3, 0.0), (4, 4.0))]
    sig = [Sinusoids((1.0, 0.3), (40.0, 3.0), (0.2, 0.0))]
    grid = prepare_grid(loops[0], 12.0, 0.01, 6, None)
    x0s = np.array([[1.0, 0.0, -0.5]] * 4)
    stack = LoopStack.of(loops)
    omegas, U, _ = input_tones(loops[0], sig)
    forced = forced_stack(stack, omegas, U)
    out = split_stack(stack, grid, forced, np.zeros(2), x0s, 1e3, 3)
    singles = []
    for loop, x0 in zip(loops, x0s, strict=True):
        f, h, _ = plan_split(loop, sig, None)
        singles.append(run_split(loop, grid, f, h, x0, 1e3, 3))
    assert set(out.status.tolist()) == {0, 1}  # some diverged
    for p, (k_end, status, idx, X, V, _U, _meta) in enumerate(singles):
        assert out.status[p] == status and out.k_end[p] == k_end
        np.testing.assert_allclose(out.X[p, : idx.size], X, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(out.V[p, : idx.size], V, rtol=1e-11, atol=1e-11)
        assert np.all(np.isnan(out.X[p, idx.size:]))


def test_a_remainder_rough_at_the_switch_is_right_after_the_later_switch():
    """Sample 2 of box.sample(12, 5) keeps high-frequency content past 5 tau_max: its run takes
    the later switch.  Over 20 s it agrees with the direct path at dt/8 to the batch's own
    error (the bench's 200-plant check: below 1e-5)."""
    scn = paper.fig1_scenario()
    p = scn.box.sample(12, 5)[2]
    one = scn.with_(plant=scn.box.plant_at(p))
    split = one.simulate(dt=2e-3, save_every=25)
    fine = one.simulate(dt=2.5e-4, save_every=200, path="direct")
    assert split.path == "split" and split.meta["t_switch"] > 0.75
    assert split.meta["coarse_step"] == pytest.approx(0.01)
    # z0 to the batch goal (1e-5; here 2.2e-6), every state to 1e-5 of its own scale
    np.testing.assert_allclose(split["z0"], fine["z0"], rtol=0, atol=1e-5)
    scale = np.max(np.abs(fine.states), axis=0)
    assert np.all(np.max(np.abs(split.states - fine.states), axis=0) <= 1e-5 * scale)


def test_rough_plants_switch_on_their_own_schedule_in_any_stack():
    """Samples 12, 22 and 24 of box.sample(200, 0) are rough at the first switch until about
    2.0, 1.4 and 2.7 s: each gets its own later switch, the same alone as side by side."""
    scn = paper.fig1_scenario()
    pts = scn.box.sample(200, 0)[[12, 22, 24, 0]]
    loops = [closed_loop(scn.box.plant_at(p), scn.law) for p in pts]
    grid = prepare_grid(loops[0], 20.0, 2e-3, STENCIL_NODES["quintic"], None)
    signals = input_signals(loops[0], {"w": scn.w, "f": scn.f})
    x0s = np.array([scn.initial_state(lp) for lp in loops])
    omegas, U, _ = input_tones(loops[0], signals)
    stack = LoopStack.of(loops)
    together = split_stack(stack, grid, forced_stack(stack, omegas, U), np.zeros(3), x0s, 1e8, 10)
    switches = together.t_switch[:3]
    assert np.all(switches > 0.75) and len(set(switches.tolist())) == 3
    assert together.t_switch[3] == 0.75
    for p in range(4):
        one = stack.take([p])
        alone = split_stack(one, grid, forced_stack(one, omegas, U), np.zeros(3), x0s[[p]], 1e8, 10)
        assert alone.t_switch[0] == together.t_switch[p]
        assert np.array_equal(alone.X[0], together.X[p]) and np.array_equal(alone.V[0], together.V[p])
