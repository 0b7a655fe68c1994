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
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache, reduce
from math import gcd
from typing import Any

import numpy as np

from .._systems import polynomial_input_integrals, tone_integrals
from ._grid import stencil_limits
from ._kernel import last_rough, on_coarse_points, run_kernel_stack, saved_remainder, tone_sum
from ._split import (
    _DT_REF,
    _MIN_STEPS,
    _OUT_NODES,
    _RESONANCE,
    _SMOOTH,
    ForcedResponse,
    SplitRun,
    forced_phasors,
    remainder_at,
    split_outputs,
)
from ._weights import LoopSteps, loop_steps

__all__ = ["ForcedStack", "LoopStack", "StackOutputs", "forced_stack", "split_stack", "take_rows"]

_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")


@dataclass(frozen=True)
class LoopStack:
    """Closed loops of one shape, their matrices stacked along a first axis of length P.

    :meth:`member` gives one of them as the same kind of object with the stack axis
    dropped: a light holder of what the simulator's inner steps read, without building a
    :class:`~quietloop._systems._systems.DelaySystem`.

    Attributes
    ----------
    A, B1, B2, C1, C2, D11, D12, D21 : ndarray, shape (P, ., .)
        The loops' matrices (see :class:`~quietloop._systems._systems.DelaySystem`); (., .) for a member.
    tau : ndarray, shape (q,)
        The delays, shared.
    inputs, outputs : tuple of str
        Names of the inputs and outputs (for the direct path's input plan), shared.
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    tau: np.ndarray
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    @classmethod
    def of(cls, systems: list[Any]) -> LoopStack:
        """Stack loops given one by one (objects with the matrices and ``tau``)."""
        if len(systems) == 1:  # a single run: views with a stack axis, no copies
            mats = {k: np.asarray(getattr(systems[0], k), dtype=float)[None] for k in _MATRICES}
        else:
            mats = {k: np.stack([np.asarray(getattr(s, k), dtype=float) for s in systems])
                    for k in _MATRICES}
        first = systems[0]
        return cls(**mats, tau=np.asarray(first.tau, dtype=float),
                   inputs=tuple(getattr(first, "inputs", ())),
                   outputs=tuple(getattr(first, "outputs", ())))

    def __len__(self) -> int:
        return self.A.shape[0]

    @property
    def n_states(self) -> int:
        """States per loop."""
        return self.A.shape[-1]

    @property
    def n_inputs(self) -> int:
        """Inputs per loop."""
        return self.B1.shape[-1]

    @property
    def n_delays(self) -> int:
        """Delay channels."""
        return self.tau.size

    def take(self, sel: np.ndarray) -> LoopStack:
        """The loops at indices ``sel``."""
        return LoopStack(**{k: getattr(self, k)[sel] for k in _MATRICES}, tau=self.tau,
                         inputs=self.inputs, outputs=self.outputs)

    def member(self, p: int) -> LoopStack:
        """Loop ``p`` alone: its matrices without the stack axis."""
        return LoopStack(**{k: getattr(self, k)[p] for k in _MATRICES}, tau=self.tau,
                         inputs=self.inputs, outputs=self.outputs)


@dataclass(frozen=True)
class ForcedStack:
    """Forced responses of a stack, ``x_p = Re sum_k X[p, k] e^{j w_k t}``.

    Attributes
    ----------
    omegas : ndarray, shape (k,)
    X : ndarray, shape (P, k, n), complex
    S : ndarray, shape (P, k, q), complex
        Phasors of ``s_p = C2 x_p + D21 u``.
    U : ndarray, shape (k, m), complex
        Input phasors (shared).
    ratio : ndarray, shape (P,)
        Each plant's smallest amplification ratio (the resonance test's figure; 0 where
        ``M(j w)`` is singular).
    """

    omegas: np.ndarray
    X: np.ndarray
    S: np.ndarray
    U: np.ndarray
    ratio: np.ndarray

    @property
    def split_ok(self) -> np.ndarray:
        """Plants on which the split path applies (no input frequency near a root)."""
        return self.ratio >= _RESONANCE

    def member(self, p: int) -> ForcedResponse:
        """Plant ``p``'s forced response."""
        return ForcedResponse(self.omegas, self.X[p], self.S[p], self.U, float(self.ratio[p]))

    def take(self, sel: np.ndarray) -> ForcedStack:
        """The plants at indices ``sel``."""
        return ForcedStack(self.omegas, self.X[sel], self.S[sel], self.U, self.ratio[sel])

    @classmethod
    def of(cls, forced: ForcedResponse) -> ForcedStack:
        """A stack of one forced response."""
        return cls(forced.omegas, forced.X[None], forced.S[None], forced.U,
                   np.array([forced.conditioning]))


def forced_stack(stack: LoopStack, omegas: np.ndarray, U: np.ndarray) -> ForcedStack:
    """Forced responses of every loop of ``stack`` to the tones ``(omegas, U)``
    (:func:`~quietloop.simulation._split.forced_phasors`; ``ratio`` is each plant's worst tone)."""
    X, S, ratio = forced_phasors(stack.A, stack.B1, stack.B2, stack.C2, stack.D21, stack.tau,
                                 omegas, U)
    return ForcedStack(np.asarray(omegas, dtype=float), X, S, U,
                       np.min(ratio, axis=1, initial=np.inf))


def history_forcing_stack(stack: LoopStack, forced: ForcedStack, hist: np.ndarray, dt: float,
                          m: np.ndarray, N: int, steps: LoopSteps) -> np.ndarray:
    """Exact contribution of the remainder's initial function over each of the first steps.

    Row ``[p, k]`` is ``int_0^dt e^{A (dt - s)} sum_c B2[:, c] phi_h,c(t_k + s - tau_c) ds`` for
    the channels with ``k < m_c`` (their delayed argument is still negative), zero after: the
    constant part of ``phi_h`` by the step integral ``Psi_0``, its tones by
    :func:`~quietloop._systems._exponentials.tone_integrals` (a resolvent, or where that would lose
    accuracy one complex exponential of ``[[A dt, B2 dt, ...], [0, j w_1 dt I, ...], ...]``).
    Shape (P, N, n).
    """
    P, n, q = len(stack), stack.n_states, stack.n_delays
    F = np.zeros((P, N, n))
    kmax = min(int(m.max()), N)
    ks = np.arange(kmax) * dt
    if np.any(hist):
        _, Psi = polynomial_input_integrals(stack.A, stack.B2, dt, 0)
        for c in range(q):
            F[:, : min(m[c], N)] += (Psi[0][:, :, c] * hist[c])[:, None, :]
    k = forced.omegas.size
    if k == 0:
        return F

    def build() -> np.ndarray:
        W = tone_integrals(stack.A, stack.B2, steps.E[:, :n, :n], dt, forced.omegas)  # (P, k, n, q)
        return np.ascontiguousarray(np.moveaxis(W, 3, 0))  # (q, P, k, n)

    W = steps.forcing(forced.omegas.tobytes(), build)
    phase = np.exp(1j * np.outer(ks, forced.omegas))  # (kmax, k)
    shift = -forced.S * np.exp(-1j * np.outer(forced.omegas, stack.tau))[None]  # (P, k, q)
    for c in range(q):
        kc = min(int(m[c]), N)
        _real_product(phase[:kc], W[c] * shift[:, :, c, None], F[:, :kc])
    return F


@dataclass(frozen=True)
class StackOutputs:
    """Saved samples of a stack of split runs.

    Attributes
    ----------
    idx : ndarray, shape (T,)
        Fine grid indices of the saved points (every ``save_every``-th, from ``t_from``).
    X : ndarray, shape (P, T, n)
        States; rows past a plant's ``n_saved`` are NaN.
    V : ndarray, shape (P, T, q)
        Delayed signals, likewise.
    U : ndarray, shape (T, m)
        Inputs (shared).
    status, k_end, n_saved, M : ndarray of int, shape (P,)
        Kernel status, last fine index reached, saved rows and the coarse factor
        (1: the fine step throughout).
    t_switch : ndarray, shape (P,)
        Start of each plant's coarse phase (its horizon when there is none).
    """

    idx: np.ndarray
    X: np.ndarray
    V: np.ndarray
    U: np.ndarray
    status: np.ndarray
    k_end: np.ndarray
    n_saved: np.ndarray
    M: np.ndarray
    t_switch: np.ndarray


def _real_product(E: np.ndarray, Z: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``out + Re(E @ Z[p])`` for every p: E (T, k) complex, Z (P, k, c) complex -> (P, T, c).

    Summed tone by tone in a fixed order (:func:`~quietloop.simulation._kernel.tone_sum`),
    not by a matrix product whose blocking (and so its rounding) would depend on how
    many plants share the stack: a plant's numbers are the same in any task.
    """
    P, _, c = Z.shape
    if out is None:
        out = np.zeros((P, E.shape[0], c))
    tone_sum(np.ascontiguousarray(E.real), np.ascontiguousarray(E.imag),
             np.ascontiguousarray(Z.real), np.ascontiguousarray(Z.imag), out)
    return out


def take_rows(a: np.ndarray, rows: np.ndarray, axis: int = 0) -> np.ndarray:
    """``a`` at the sorted, distinct indices ``rows`` along ``axis``, without a copy when they
    are all of them (in order)."""
    if rows.size == a.shape[axis] and (rows.size == 0 or (rows[0] == 0 and rows[-1] == rows.size - 1)):
        return a
    return np.take(a, rows, axis=axis)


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
    """
    P = len(stack)
    N, dt, nodes, m = grid.N, grid.step, grid.nodes, grid.m
    first, idx = _saved_indices(grid, save_every, t_from)
    xh0 = x0 - np.real(np.sum(forced.X, axis=1))
    cands = [M for M in _coarse_candidates(m) if M > 1]
    g = int(np.gcd.reduce(m))
    K1 = min(int(np.ceil((nodes - 1) * m.max() / g)) * g, N)
    n, q = stack.n_states, stack.n_delays
    # a single loop's step data is kept between calls (a pure function of A, B2, dt, nodes)
    steps = loop_steps(stack.A, stack.B2, dt, nodes, keep=P == 1)
    Phi, Gam, widths, bases = steps.weights
    F1 = history_forcing_stack(stack, forced, hist, dt, m, K1, steps)

    def weights(M: int, sel: np.ndarray) -> tuple:
        # every plant's weights on this step, built once, from E by powers
        Phi2, Gam2, w2, b2 = steps.coarse(M, n, q, nodes)
        return take_rows(Phi2, sel), np.ascontiguousarray(take_rows(Gam2, sel)), w2, b2

    groups: list[_Group] = []
    lone: list[tuple[int, SplitRun]] = []  # finished one by one

    def attempt(todo: np.ndarray, K1: int) -> tuple[np.ndarray, np.ndarray]:
        """Fine phase to K1 and the coarse steps from there for plants ``todo``; the plants
        no coarse step suits, and the fine index of each one's last rough sample."""
        X1, S1, st1, ke1 = _fine_phase(stack, grid, todo, K1, xh0, F1, Phi, Gam, widths, bases,
                                       threshold)
        for j in np.flatnonzero((st1 != 0) | (K1 == N)):  # no coarse phase: the fine samples
            lone.append((int(todo[j]), SplitRun(int(st1[j]), int(ke1[j]), K1, 1,
                                                X1[j, : ke1[j] + 1], S1[j, : ke1[j] + 1], None,
                                                None, float(grid.t[K1]))))
        live = np.flatnonzero((st1 == 0) & (K1 < N))
        sel, X1, S1 = todo[live], take_rows(X1, live), take_rows(S1, live)
        scale = np.maximum(np.max(np.abs(S1), axis=(1, 2), initial=0.0),
                           np.max(np.abs(forced.S[sel]), axis=(1, 2), initial=0.0))
        # finer steps than _DT_REF tighten the test as dt^r (the fine stencils' own order)
        tol = _SMOOTH * np.maximum(scale, 1e-300) * min(1.0, dt / _DT_REF) ** nodes
        rough_until = np.zeros(sel.size, np.int64)  # fine index of the last rough sample
        left = np.arange(sel.size)
        for M in cands:
            if left.size == 0 or -(-(N - K1) // M) < _OUT_NODES:
                continue
            x_rows = _coarse_rows(idx, m, K1, M, -(-(N - K1) // M))
            X2, S2, st2, k2 = _coarse_phase(stack, grid, sel[left], K1, M, take_rows(X1, left),
                                            take_rows(S1, left), threshold, weights, x_rows)
            last = np.empty(left.size, np.int64)  # last coarse index of a rough r-th difference
            last_rough(S2, nodes, np.ascontiguousarray(tol[left]), last)
            accept = (st2 != 0) | (last < 0)
            rough_until[left] = np.maximum(rough_until[left],
                                           np.where(accept, 0, K1 + M * (last + nodes)))
            # the group keeps the arrays whole and which of their rows are its plants
            done = accept & (st2 == 0)
            a = left[done]
            groups.append(_Group(K1, M, sel[a], X1, S1, a, X2, S2, np.flatnonzero(done),
                                 st2[done], k2[done], *x_rows))
            stopped = np.flatnonzero(accept & (st2 != 0))
            if stopped.size:  # diverged: finished one by one, from every coarse sample (rare)
                b = left[stopped]
                if x_rows != (0, 1):  # run again keeping them all (the same numbers)
                    X2, S2, st2, k2 = _coarse_phase(stack, grid, sel[b], K1, M, take_rows(X1, b),
                                                    take_rows(S1, b), threshold, weights)
                    stopped = np.arange(b.size)
                groups.append(_Group(K1, M, sel[b], X1, S1, b, X2, S2, stopped, st2[stopped],
                                     k2[stopped]))
            left = left[~accept]
        return sel[left], rough_until[left]

    def throughout(plants: np.ndarray) -> None:
        attempt(plants, N)  # the fine phase to the end: no coarse phase, the fine samples

    rough, until = attempt(np.arange(P), K1)
    # each rough plant's own next switch: past its last rough sample by half again, on a coarse
    # point of every candidate (so a plant's run does not depend on the others of its stack);
    # beyond half the run, and after a second failure, the fine step runs throughout
    nxt = np.maximum(np.ceil(1.5 * until / g).astype(np.int64) * g, K1 + g)
    for K2 in np.unique(nxt):
        plants = rough[nxt == K2]
        if not cands or K2 > N // 2:
            throughout(plants)
        else:
            throughout(attempt(plants, int(K2))[0])
    return _outputs(stack, grid, forced, hist, save_every, first, idx, groups, lone)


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
        Xg = _real_product(E, take_rows(forced.X, sel), Xr)
        if idx.size and idx[0] >= m.max():  # every saved point past every delay (the window)
            _real_product(E, take_rows(forced.S, sel) * delay_phase, Vg)
        else:
            Vp = _real_product(E, take_rows(forced.S, sel) * delay_phase)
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
