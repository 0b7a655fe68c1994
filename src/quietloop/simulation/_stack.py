"""The split path for a stack of loops of one shape at once: the batch's engine.

The batch runs one design on thousands of plants of the box.  Their loops have
the same states, delays and inputs, so everything that :mod:`quietloop.simulation._split`
does per loop is done here for the whole stack in a few array operations:

* the forced response ``M_p(j w) X_p = rhs_p`` for every plant and tone in one
  batched solve (with the same resonance test, per plant);
* the step's propagator and stencil weights from one stacked matrix exponential
  (:func:`~quietloop._systems._exponentials.augmented_exponential` takes stacks), the coarse
  steps' from its powers (:func:`~quietloop._systems._exponentials.multiple_step`), and the exact
  contribution of the remainder's initial function over the first steps from one
  more;
* the fine phase and the coarse phase of the remainder in one compiled loop
  over the plants (:func:`~quietloop.simulation._kernel.run_kernel_stack`); the
  coarse step is chosen per plant by the same smoothness test, trying the
  largest first and retrying only the plants that fail it;
* the outputs at the saved points: the forced response from one shared phase
  matrix, the remainder read at the coarse points (or interpolated).

A single run is a stack of one (:func:`quietloop.simulation.simulate` calls
:func:`split_stack` too), so there is one implementation of the split path; a
plant's numbers do not depend on the other plants of its stack (no operation
mixes plants or changes its rounding with the stack's size), which
``tests/test_split_batch.py`` checks.  Plants whose run stops early (diverged)
or that need the fine step throughout are finished one by one
(:func:`~quietloop.simulation._split.split_outputs`).

The stacks themselves (:class:`~quietloop.simulation._loop_stack.LoopStack`, the forced
responses, the history's forcing, the saved samples) are in
:mod:`quietloop.simulation._loop_stack`; this module holds :func:`split_stack` and its phases.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache, reduce
from math import gcd
from typing import Any

import numpy as np

from ._grid import stencil_limits
from ._kernel import last_rough, on_coarse_points, run_kernel_stack, saved_remainder
from ._loop_stack import (
    ForcedStack,
    LoopStack,
    StackOutputs,
    history_forcing_stack,
    real_product,
    take_rows,
)
from ._split import _DT_REF, _MIN_STEPS, _OUT_NODES, _SMOOTH, SplitRun, remainder_at, split_outputs
from ._weights import LoopSteps, loop_steps

__all__ = ["split_stack"]


def _coarse_candidates(m: np.ndarray) -> tuple[int, ...]:
    return _candidates_of(tuple(int(v) for v in m))


@lru_cache(maxsize=64)
def _candidates_of(m: tuple[int, ...]) -> tuple[int, ...]:
    """Coarse factors to try for the delays ``m`` in steps, largest first (kept: integers)."""
    g = reduce(gcd, m)
    return tuple(d for d in range(g, 0, -1) if g % d == 0 and min(m) // d >= _MIN_STEPS) or (1,)


@dataclass(frozen=True)
class _Group:
    """Plants that switched to the coarse step ``M`` at fine index ``K1``."""

    K1: int
    M: int
    sel: np.ndarray  # plant indices
    X1: np.ndarray  # (., K1 + 1, n) fine samples of this and other groups' plants
    S1: np.ndarray
    rows1: np.ndarray  # the group's rows of X1 and S1
    X2: np.ndarray  # (., ., n) coarse samples: row r at coarse index x2_from + r x2_stride
    S2: np.ndarray  # (., N2 + 1, q) every coarse sample
    rows2: np.ndarray  # the group's rows of X2 and S2
    status: np.ndarray
    k2: np.ndarray  # last coarse index reached
    x2_from: int = 0
    x2_stride: int = 1

    @property
    def every_row(self) -> bool:
        """Whether X2 holds every coarse sample."""
        return self.x2_from == 0 and self.x2_stride == 1


def _fine_phase(stack, grid, sel, K1, xh0, F1, Phi, Gam, widths, bases, threshold):
    """The remainder of plants ``sel`` on the fine step up to index ``K1``."""
    n, q, m, nodes = stack.n_states, stack.n_delays, grid.m, grid.nodes
    G = sel.size
    if F1.shape[1] == K1 and F1.flags.c_contiguous and sel.size == len(F1):
        F = take_rows(F1, sel)  # every plant, in order: F1 itself
    else:
        F = np.zeros((G, K1, n))
        F[:, : min(K1, F1.shape[1])] = F1[sel, :K1]
    lb, rb = stencil_limits(tuple(m.tolist()), K1 + 1, nodes - 1, K1 + 10)
    X1, S1 = np.zeros((G, K1 + 1, n)), np.zeros((G, K1 + 1, q))
    st, ke = np.zeros(G, np.int64), np.zeros(G, np.int64)
    run_kernel_stack(np.ascontiguousarray(take_rows(Phi, sel)), np.ascontiguousarray(F),
                     np.ascontiguousarray(take_rows(Gam, sel)), widths, bases, m,
                     np.ascontiguousarray(take_rows(stack.C2, sel)), np.zeros((K1 + 1, q)),
                     np.zeros((1, grid.L + 1, q)), lb, rb, np.ascontiguousarray(xh0[sel]),
                     float(threshold), 1, 0, X1, S1, st, ke)
    return X1, S1, st, ke


def _coarse_phase(stack, grid, sel, K1, M, X1, S1, threshold, weights, x_rows=(0, 1)):
    """The remainder of plants ``sel`` on the coarse step ``M dt`` from fine index ``K1``; the
    states kept at the coarse indices ``x_rows[0] + r x_rows[1]`` (every one by default), the
    delay channels at all of them."""
    n, q, nodes = stack.n_states, stack.n_delays, grid.nodes
    N2 = -(-(grid.N - K1) // M)  # the coarse grid covers the fine end
    m2 = grid.m // M
    L2 = int(m2.max()) + nodes // 2
    hist2 = S1[:, K1 - M * np.arange(L2, -1, -1)]  # s_h at coarse points T1 - L2 dt2 .. T1
    Phi2, Gam2, widths2, bases2 = weights(M, sel)
    # the restart is the only breakpoint: stencils do not reach into the history buffer
    lb2, rb2 = stencil_limits((), N2 + 1, 0, N2 + 10)
    G = sel.size
    x_from, x_stride = x_rows
    X2 = np.zeros((G, (N2 - x_from) // x_stride + 1 if x_from <= N2 else 0, n))
    S2 = np.zeros((G, N2 + 1, q))
    st2, k2 = np.zeros(G, np.int64), np.zeros(G, np.int64)
    run_kernel_stack(np.ascontiguousarray(Phi2), np.zeros((1, N2, n)), Gam2, widths2, bases2, m2,
                     np.ascontiguousarray(take_rows(stack.C2, sel)), np.zeros((N2 + 1, q)),
                     np.ascontiguousarray(hist2), lb2, rb2, np.ascontiguousarray(X1[:, K1]),
                     float(threshold), x_stride, x_from, X2, S2, st2, k2)
    return X2, S2, st2, k2


@dataclass
class _SplitRuns:
    """What one :func:`split_stack` call shares between its attempts, and the runs they leave.

    Attributes
    ----------
    stack, grid, forced, threshold
        As :func:`split_stack` takes them.
    idx : ndarray
        The saved fine indices.
    xh0 : ndarray, shape (P, n)
        The remainder's initial states.
    F1 : ndarray
        The exact contribution of the remainder's initial function over the first steps.
    steps : LoopSteps
        The fine step's weights, and the coarse steps' on demand.
    cands : list of int
        The coarse factors to try, largest first.
    groups : list of _Group
        The plants finished on a coarse step, group by group.
    lone : list of (int, SplitRun)
        The plants finished one by one.
    """

    stack: LoopStack
    grid: Any
    forced: ForcedStack
    threshold: float
    idx: np.ndarray
    xh0: np.ndarray
    F1: np.ndarray
    steps: LoopSteps
    cands: list[int]
    groups: list[_Group] = field(default_factory=list)
    lone: list[tuple[int, SplitRun]] = field(default_factory=list)

    def weights(self, M: int, sel: np.ndarray) -> tuple:
        """Every plant's weights on the coarse step ``M dt``, built once, from E by powers;
        the rows of plants ``sel``."""
        Phi2, Gam2, w2, b2 = self.steps.coarse(M, self.stack.n_states, self.stack.n_delays,
                                               self.grid.nodes)
        return take_rows(Phi2, sel), np.ascontiguousarray(take_rows(Gam2, sel)), w2, b2


def split_stack(stack: LoopStack, grid: Any, forced: ForcedStack, hist: np.ndarray,
                x0: np.ndarray, threshold: float, save_every: int,
                t_from: float = 0.0) -> StackOutputs:
    """Split-path runs of every loop of ``stack`` on ``grid``, from states ``x0`` (P, n).

    Every plant must pass the resonance test (``forced.split_ok``); ``hist`` is the
    constant history per channel.  The saved points are every ``save_every``-th
    fine point from ``t_from`` on (the batch keeps only its late window).

    The remainder runs on the fine step to ``K1`` (past every breakpoint), then on
    the largest coarse step whose samples pass the smoothness test (module
    docstring of :mod:`quietloop.simulation._split`).  A plant that fails it for every
    coarse step gets one more try: the fine phase runs on past the last rough
    coarse sample (a transient of the high-frequency roots), and the coarse steps
    are tried again from there; failing that, the fine step runs throughout.

    Parameters
    ----------
    stack : LoopStack
        The loops.
    grid : Grid
        Their grid (:func:`~quietloop.simulation._run_grid.prepare_grid`).
    forced : ForcedStack
        The forced response of the tone inputs, per plant.
    hist : numpy.ndarray
        The constant history of each delay channel.
    x0 : numpy.ndarray, shape (P, n)
        The initial states.
    threshold : float
        A run stops when ``max |x_i|`` exceeds it.
    save_every : int
        Keep every ``save_every``-th fine point.
    t_from : float, optional
        Keep the points from this time on.

    Returns
    -------
    StackOutputs
    """
    P = len(stack)
    N, dt, nodes, m = grid.N, grid.step, grid.nodes, grid.m
    first, idx = _saved_indices(grid, save_every, t_from)
    xh0 = x0 - np.real(np.sum(forced.X, axis=1))
    cands = [M for M in _coarse_candidates(m) if M > 1]
    g = int(np.gcd.reduce(m))
    K1 = min(int(np.ceil((nodes - 1) * m.max() / g)) * g, N)
    # a single loop's step data is kept between calls (a pure function of A, B2, dt, nodes)
    steps = loop_steps(stack.A, stack.B2, dt, nodes, keep=P == 1)
    F1 = history_forcing_stack(stack, forced, hist, dt, m, K1, steps)
    runs = _SplitRuns(stack, grid, forced, threshold, idx, xh0, F1, steps, cands)
    rough, until = _attempt(runs, np.arange(P), K1)
    _retry_rough(runs, rough, until, K1, g)
    return _outputs(stack, grid, forced, hist, save_every, first, idx, runs.groups, runs.lone)


def _attempt(runs: _SplitRuns, todo: np.ndarray, K1: int) -> tuple[np.ndarray, np.ndarray]:
    """Fine phase to K1 and the coarse steps from there for plants ``todo``; the plants
    no coarse step suits, and the fine index of each one's last rough sample."""
    grid, N = runs.grid, runs.grid.N
    Phi, Gam, widths, bases = runs.steps.weights
    X1, S1, st1, ke1 = _fine_phase(runs.stack, grid, todo, K1, runs.xh0, runs.F1, Phi, Gam, widths,
                                   bases, runs.threshold)
    for j in np.flatnonzero((st1 != 0) | (K1 == N)):  # no coarse phase: the fine samples
        runs.lone.append((int(todo[j]), SplitRun(int(st1[j]), int(ke1[j]), K1, 1,
                                                 X1[j, : ke1[j] + 1], S1[j, : ke1[j] + 1], None,
                                                 None, float(grid.t[K1]))))
    live = np.flatnonzero((st1 == 0) & (K1 < N))
    return _coarse_steps(runs, todo[live], K1, take_rows(X1, live), take_rows(S1, live))


def _coarse_steps(runs: _SplitRuns, sel: np.ndarray, K1: int, X1: np.ndarray, S1: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The coarse steps from fine index ``K1`` for plants ``sel`` (their fine samples ``X1``,
    ``S1``), largest first, each plant grouped with the first that suits it; the plants none
    suits, and the fine index of each one's last rough sample."""
    stack, grid, idx, threshold = runs.stack, runs.grid, runs.idx, runs.threshold
    N, dt, nodes, m = grid.N, grid.step, grid.nodes, grid.m
    scale = np.maximum(np.max(np.abs(S1), axis=(1, 2), initial=0.0),
                       np.max(np.abs(runs.forced.S[sel]), axis=(1, 2), initial=0.0))
    # finer steps than _DT_REF tighten the test as dt^r (the fine stencils' own order)
    tol = _SMOOTH * np.maximum(scale, 1e-300) * min(1.0, dt / _DT_REF) ** nodes
    rough_until = np.zeros(sel.size, np.int64)  # fine index of the last rough sample
    left = np.arange(sel.size)
    for M in runs.cands:
        if left.size == 0 or -(-(N - K1) // M) < _OUT_NODES:
            continue
        x_rows = _coarse_rows(idx, m, K1, M, -(-(N - K1) // M))
        X2, S2, st2, k2 = _coarse_phase(stack, grid, sel[left], K1, M, take_rows(X1, left),
                                        take_rows(S1, left), threshold, runs.weights, x_rows)
        last = np.empty(left.size, np.int64)  # last coarse index of a rough r-th difference
        last_rough(S2, nodes, np.ascontiguousarray(tol[left]), last)
        accept = (st2 != 0) | (last < 0)
        rough_until[left] = np.maximum(rough_until[left],
                                       np.where(accept, 0, K1 + M * (last + nodes)))
        # the group keeps the arrays whole and which of their rows are its plants
        done = accept & (st2 == 0)
        a = left[done]
        runs.groups.append(_Group(K1, M, sel[a], X1, S1, a, X2, S2, np.flatnonzero(done),
                                  st2[done], k2[done], *x_rows))
        stopped = np.flatnonzero(accept & (st2 != 0))
        if stopped.size:  # diverged: finished one by one, from every coarse sample (rare)
            b = left[stopped]
            if x_rows != (0, 1):  # run again keeping them all (the same numbers)
                X2, S2, st2, k2 = _coarse_phase(stack, grid, sel[b], K1, M, take_rows(X1, b),
                                                take_rows(S1, b), threshold, runs.weights)
                stopped = np.arange(b.size)
            runs.groups.append(_Group(K1, M, sel[b], X1, S1, b, X2, S2, stopped, st2[stopped],
                                      k2[stopped]))
        left = left[~accept]
    return sel[left], rough_until[left]


def _retry_rough(runs: _SplitRuns, rough: np.ndarray, until: np.ndarray, K1: int, g: int) -> None:
    """One more try for the plants no coarse step suited (``rough``, their last rough samples
    at ``until``), else the fine step throughout.

    Each rough plant's own next switch is past its last rough sample by half again, on a coarse
    point of every candidate (so a plant's run does not depend on the others of its stack);
    beyond half the run, and after a second failure, the fine step runs throughout.
    """
    N = runs.grid.N
    nxt = np.maximum(np.ceil(1.5 * until / g).astype(np.int64) * g, K1 + g)
    for K2 in np.unique(nxt):
        plants = rough[nxt == K2]
        if not runs.cands or K2 > N // 2:
            _attempt(runs, plants, N)  # the fine phase to the end: no coarse phase, the fine samples
        else:
            _attempt(runs, _attempt(runs, plants, int(K2))[0], N)


def _saved_indices(grid: Any, save_every: int, t_from: float) -> tuple[int, np.ndarray]:
    """The saved fine indices (every ``save_every``-th from ``t_from`` on), and the first's
    number in the run's every ``save_every``-th."""
    N = grid.N
    first = int(np.ceil((t_from - 1e-12) / (save_every * grid.step))) if t_from > 0 else 0
    first = min(max(first, 0), N // save_every)
    return first, save_every * np.arange(first, N // save_every + 1)


def _coarse_rows(idx: np.ndarray, m: np.ndarray, K1: int, M: int, N2: int) -> tuple[int, int]:
    """The coarse indices whose states the saved points ``idx`` read, ``(from, stride)``.

    Where every saved point and its delayed points lie on the fine samples or on coarse points
    (:func:`~quietloop.simulation._kernel.on_coarse_points`, the test ``saved_remainder`` makes),
    the states are read at the coarse indices ``(f - K1) / M`` of the saved points ``f > K1``: an
    arithmetic progression.
    Else the samples are interpolated and every coarse state is needed, ``(0, 1)``.
    """
    if not on_coarse_points(idx, m, K1, M):
        return 0, 1
    late = idx[idx > K1]
    if late.size == 0:
        return N2 + 1, 1  # none
    jj = (late - K1) // M
    step = int(jj[1] - jj[0]) if jj.size > 1 else 1
    if step < 1 or np.any(np.diff(jj) != step):
        return 0, 1
    return int(jj[0]), step


def _outputs(stack: LoopStack, grid: Any, forced: ForcedStack, hist: np.ndarray, save_every: int,
             first: int, idx: np.ndarray, groups: list[_Group],
             lone: list[tuple[int, SplitRun]]) -> StackOutputs:
    """Saved samples of every plant (the fine indices ``idx``, from the run's ``first``-th
    saved point): the groups in stacked operations, the rest one by one."""
    P, n, q, N, m = len(stack), stack.n_states, stack.n_delays, grid.N, grid.m
    T = idx.size
    E = np.exp(1j * np.outer(grid.t[idx], forced.omegas))  # (T, k)
    U = np.real(E @ forced.U)
    X = np.empty((P, T, n))
    V = np.empty((P, T, q))
    status, k_end = np.zeros(P, np.int64), np.zeros(P, np.int64)
    n_saved, Mp = np.zeros(P, np.int64), np.ones(P, np.int64)
    t_switch = np.full(P, np.nan)
    delay_phase = np.exp(-1j * np.outer(forced.omegas, stack.tau))[None]  # (1, k, q)
    for gr in groups:
        full = gr.status == 0
        for j in np.flatnonzero(~full):  # diverged in the coarse phase
            r1, r2, k2 = gr.rows1[j], gr.rows2[j], int(gr.k2[j])
            # the last coarse step may pass t_final (N - K1 need not be a multiple of M): the
            # run ends at N at the latest
            lone.append((int(gr.sel[j]), SplitRun(int(gr.status[j]), min(N, gr.K1 + gr.M * k2), gr.K1,
                                                  gr.M, gr.X1[r1], gr.S1[r1], gr.X2[r2, : k2 + 1],
                                                  gr.S2[r2, : k2 + 1], float(grid.t[gr.K1]))))
        sel = gr.sel[full]
        if sel.size == 0:
            continue
        r1, r2 = gr.rows1[full], gr.rows2[full]
        status[sel], k_end[sel], n_saved[sel], Mp[sel] = 0, N, T, gr.M
        t_switch[sel] = grid.t[gr.K1]
        every = sel.size == P  # the groups' plants are sorted and distinct: all of them, in order
        Xr = np.empty((sel.size, T, n))
        Vg = V if every else np.empty((sel.size, T, q))
        # saved points on coarse points (or in the fine phase): read off in one compiled pass;
        # else the coarse samples are interpolated
        if not saved_remainder(idx, m, gr.K1, gr.M, gr.X1, gr.S1, r1, gr.X2, gr.S2, r2,
                               np.asarray(hist, dtype=float), gr.x2_from, gr.x2_stride, Xr, Vg):
            if not gr.every_row:  # _coarse_rows keeps every row unless saved_remainder reads them
                raise RuntimeError("internal error: coarse states needed between the rows kept")
            Xr = remainder_at(idx, gr.K1, gr.M, gr.X1, gr.X2, r1, rows2=r2)
            for c in range(q):  # a call a channel: the interpolation's rounding is its own
                j = idx - m[c]
                past = j >= 0
                Vg[:, ~past, c] = hist[c]
                Vg[:, past, c] = remainder_at(j[past], gr.K1, gr.M, gr.S1, gr.S2, r1,
                                              slice(c, c + 1), r2)[:, :, 0]
        Xg = real_product(E, take_rows(forced.X, sel), Xr)
        if idx.size and idx[0] >= m.max():  # every saved point past every delay (the window)
            real_product(E, take_rows(forced.S, sel) * delay_phase, Vg)
        else:
            Vp = real_product(E, take_rows(forced.S, sel) * delay_phase)
            Vg += np.where((idx[:, None] >= m[None, :])[None], Vp, 0.0)
        if every:
            X = Xg
        else:
            X[sel], V[sel] = Xg, Vg
    for p, run in lone:
        ip, Xr, Vr, _ = split_outputs(stack.tau, grid, forced.member(p), hist, run, save_every)
        got = max(ip.size - first, 0)
        X[p, :got], V[p, :got] = Xr[first:], Vr[first:]
        X[p, got:], V[p, got:] = np.nan, np.nan
        status[p], k_end[p], n_saved[p], Mp[p] = run.status, run.k_end, got, run.M
        t_switch[p] = run.t_switch
    return StackOutputs(idx, X, V, U, status, k_end, n_saved, Mp, t_switch)
