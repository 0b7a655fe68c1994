"""The split path for a stack of loops of one shape at once: the batch's engine.

The batch runs one design on thousands of plants of the box.  Their loops have
the same states, delays and inputs, so everything that :mod:`quietloop.simulate.split`
does per loop is done here for the whole stack in a few array operations:

* the forced response ``M_p(j w) X_p = rhs_p`` for every plant and tone in one
  batched solve (with the same resonance test, per plant);
* the step's propagator and stencil weights, and the exact contribution of the
  remainder's initial function over the first steps, from one stacked matrix
  exponential per step size (:func:`~quietloop.discretize.polynomial_input_integrals`
  takes stacks);
* the fine phase and the coarse phase of the remainder in one compiled loop
  over the plants (:func:`~quietloop.simulate.kernel.run_kernel_stack`); the
  coarse step is chosen per plant by the same smoothness test, trying the
  largest first and retrying only the plants that fail it;
* the outputs at the saved points: the forced response from one shared phase
  matrix, the remainder read at the coarse points (or interpolated).

The arithmetic is the same as :func:`~quietloop.simulate.split.split_run`
followed by :func:`~quietloop.simulate.split.split_outputs`, plant by plant;
``tests/test_split_batch.py`` checks that they agree.  Plants whose run stops
early (diverged) or that need the fine step throughout are finished by those
per-plant functions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm

from ..discretize import polynomial_input_integrals
from .grid import breakpoint_mask
from .kernel import run_kernel_stack
from .split import (
    _DT_REF,
    _MIN_STEPS,
    _OUT_NODES,
    _RESONANCE,
    _SMOOTH,
    ForcedResponse,
    SplitRun,
    remainder_at,
    resonance_terms,
    split_outputs,
)

__all__ = ["ForcedStack", "LoopStack", "StackOutputs", "forced_stack", "split_stack"]

_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")


@dataclass(frozen=True)
class LoopStack:
    """Closed loops of one shape, their matrices stacked along a first axis of length P.

    Attributes
    ----------
    A, B1, B2, C1, C2, D11, D12, D21 : ndarray, shape (P, ., .)
        The loops' matrices (see :class:`~quietloop.systems.DelaySystem`).
    tau : ndarray, shape (q,)
        The delays, shared.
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

    @classmethod
    def of(cls, systems: list[Any]) -> LoopStack:
        """Stack loops given one by one (objects with the matrices and ``tau``)."""
        mats = {k: np.stack([np.asarray(getattr(s, k), dtype=float) for s in systems])
                for k in _MATRICES}
        return cls(**mats, tau=np.asarray(systems[0].tau, dtype=float))

    def __len__(self) -> int:
        return self.A.shape[0]

    @property
    def n_states(self) -> int:
        """States per loop."""
        return self.A.shape[1]

    @property
    def n_delays(self) -> int:
        """Delay channels."""
        return self.tau.size

    def take(self, sel: np.ndarray) -> LoopStack:
        """The loops at indices ``sel``."""
        return LoopStack(**{k: getattr(self, k)[sel] for k in _MATRICES}, tau=self.tau)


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


def forced_stack(stack: LoopStack, omegas: np.ndarray, U: np.ndarray) -> ForcedStack:
    """Forced responses of every loop of ``stack`` to the tones ``(omegas, U)``.

    The same equations and resonance figure as :func:`~quietloop.simulate.split.plan_split`,
    solved for the stack at once.
    """
    P, n = len(stack), stack.n_states
    k = omegas.size
    X = np.zeros((P, k, n), dtype=complex)
    ratio = np.full(P, np.inf)
    terms = resonance_terms(stack.A, stack.B2, stack.C2)
    eye = np.eye(n)
    for i, w in enumerate(omegas):
        E = np.exp(-1j * w * stack.tau)
        B2E = stack.B2 * E[None, None, :]
        M = 1j * w * eye - stack.A - B2E @ stack.C2
        rhs = (stack.B1 + B2E @ stack.D21) @ U[i]  # (P, n)
        try:
            X[:, i] = np.linalg.solve(M, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:  # one singular member: solve them one by one
            for p in range(P):
                try:
                    X[p, i] = np.linalg.solve(M[p], rhs[p])
                except np.linalg.LinAlgError:
                    X[p, i] = np.inf
        size = np.linalg.norm(X[:, i], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.where(size > 0, np.linalg.norm(rhs, axis=1) / ((w + terms) * size), np.inf)
        r = np.where(np.isfinite(size), r, 0.0)
        ratio = np.minimum(ratio, r)
    S = X @ np.swapaxes(stack.C2, 1, 2) + (U @ np.swapaxes(stack.D21, 1, 2))
    return ForcedStack(np.asarray(omegas, dtype=float), X, S, U, ratio)


def history_forcing_stack(stack: LoopStack, forced: ForcedStack, hist: np.ndarray, dt: float,
                          m: np.ndarray, N: int) -> np.ndarray:
    """:func:`~quietloop.simulate.split.history_forcing` for a stack: shape (P, N, n)."""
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
    size = n + k * q
    big = np.zeros((P, size, size), dtype=complex)
    big[:, :n, :n] = stack.A * dt
    for i, w in enumerate(forced.omegas):
        big[:, :n, n + i * q: n + (i + 1) * q] = stack.B2 * dt
        big[:, n + i * q: n + (i + 1) * q, n + i * q: n + (i + 1) * q] = 1j * w * dt * np.eye(q)
    Wall = expm(big)[:, :n, n:]  # (P, n, k q)
    for c in range(q):
        kc = min(int(m[c]), N)
        shift = -forced.S[:, :, c] * np.exp(-1j * forced.omegas * stack.tau[c])[None, :]  # (P, k)
        coef = np.moveaxis(Wall[:, :, c::q], 1, 2) * shift[:, :, None]  # (P, k, n)
        phase = np.exp(1j * np.outer(ks[:kc], forced.omegas))  # (kc, k)
        F[:, :kc] += _real_product(phase, coef)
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
    t_switch : float
        Start of the coarse phase.
    """

    idx: np.ndarray
    X: np.ndarray
    V: np.ndarray
    U: np.ndarray
    status: np.ndarray
    k_end: np.ndarray
    n_saved: np.ndarray
    M: np.ndarray
    t_switch: float


def _real_product(E: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """``Re(E @ Z[p])`` for every p: E (T, k) complex, Z (P, k, c) complex -> (P, T, c).

    Summed tone by tone in a fixed order with the plants side by side, not by a matrix
    product whose blocking (and so its rounding) would depend on how many plants share
    the stack: a plant's numbers are the same in any task.
    """
    P, k, c = Z.shape
    Zr = np.moveaxis(Z.real, 0, 1).reshape(k, P * c)
    Zi = np.moveaxis(Z.imag, 0, 1).reshape(k, P * c)
    out = np.zeros((E.shape[0], P * c))
    for i in range(k):
        out += E.real[:, i, None] * Zr[i]
        out -= E.imag[:, i, None] * Zi[i]
    return np.moveaxis(out.reshape(E.shape[0], P, c), 1, 0)


def _coarse_candidates(m: np.ndarray) -> list[int]:
    g = int(np.gcd.reduce(m))
    return [d for d in range(g, 0, -1) if g % d == 0 and m.min() // d >= _MIN_STEPS] or [1]


def split_stack(stack: LoopStack, grid: Any, forced: ForcedStack, hist: np.ndarray,
                x0: np.ndarray, threshold: float, save_every: int,
                t_from: float = 0.0) -> StackOutputs:
    """Split-path runs of every loop of ``stack`` on ``grid``, from states ``x0`` (P, n).

    Every plant must pass the resonance test (``forced.split_ok``); ``hist`` is the
    constant history per channel.  The saved points are every ``save_every``-th
    fine point from ``t_from`` on (the batch keeps only its late window).
    """
    from .engine import _piece_bounds, delay_weights

    P, n, q = len(stack), stack.n_states, stack.n_delays
    N, dt, nodes, m = grid.N, grid.step, grid.nodes, grid.m
    xh0 = x0 - np.real(np.sum(forced.X, axis=1))
    cands = _coarse_candidates(m)
    g = int(np.gcd.reduce(m))
    K1 = min(int(np.ceil((nodes - 1) * m.max() / g)) * g, N)
    Phi, Gam, widths, bases = delay_weights(stack.A, stack.B2, dt, nodes)
    C2 = np.ascontiguousarray(stack.C2)
    F1 = history_forcing_stack(stack, forced, hist, dt, m, K1)
    lb, rb = _piece_bounds(breakpoint_mask(m, K1 + 1, nodes - 1), K1 + 10)
    X1, S1 = np.zeros((P, K1 + 1, n)), np.zeros((P, K1 + 1, q))
    st1, ke1 = np.zeros(P, np.int64), np.zeros(P, np.int64)
    run_kernel_stack(np.ascontiguousarray(Phi), F1, Gam, widths, bases, m, C2,
                     np.zeros((K1 + 1, q)), np.zeros((1, grid.L + 1, q)), lb, rb, xh0,
                     float(threshold), 1, X1, S1, st1, ke1)
    scale = np.maximum(np.max(np.abs(S1), axis=(1, 2)),
                       np.max(np.abs(forced.S), axis=(1, 2), initial=0.0))
    tol = _SMOOTH * np.maximum(scale, 1e-300) * min(1.0, dt / _DT_REF) ** nodes
    todo = np.flatnonzero(st1 == 0) if K1 < N else np.zeros(0, np.int64)
    groups = []  # (M, plants, X2, S2, status, last coarse index)
    for M in cands:
        if M == 1 or todo.size == 0:
            break
        N2 = -(-(N - K1) // M)
        if N2 < _OUT_NODES:
            continue
        m2 = m // M
        L2 = int(m2.max()) + nodes // 2
        hist2 = S1[todo][:, K1 - M * np.arange(L2, -1, -1)]
        Phi2, Gam2, widths2, bases2 = delay_weights(stack.A[todo], stack.B2[todo], dt * M, nodes)
        mask = np.zeros(N2 + 1, dtype=bool)
        mask[0] = True
        lb2, rb2 = _piece_bounds(mask, N2 + 10)
        G = todo.size
        X2, S2 = np.zeros((G, N2 + 1, n)), np.zeros((G, N2 + 1, q))
        st2, k2 = np.zeros(G, np.int64), np.zeros(G, np.int64)
        run_kernel_stack(np.ascontiguousarray(Phi2), np.zeros((1, N2, n)), Gam2, widths2, bases2,
                         m2, np.ascontiguousarray(C2[todo]), np.zeros((N2 + 1, q)),
                         np.ascontiguousarray(hist2), lb2, rb2, np.ascontiguousarray(X1[todo, K1]),
                         float(threshold), 1, X2, S2, st2, k2)
        rough = np.max(np.abs(np.diff(S2, nodes, axis=1)), axis=(1, 2), initial=0.0)
        accept = (st2 != 0) | (rough <= tol[todo])
        groups.append((M, todo[accept], X2[accept], S2[accept], st2[accept], k2[accept]))
        todo = todo[~accept]

    first = int(np.ceil((t_from - 1e-12) / (save_every * dt))) if t_from > 0 else 0
    first = min(max(first, 0), N // save_every)
    idx = save_every * np.arange(first, N // save_every + 1)
    T = idx.size
    t = grid.t[idx]
    E = np.exp(1j * np.outer(t, forced.omegas))  # (T, k)
    U = np.real(E @ forced.U)
    X = np.full((P, T, n), np.nan)
    V = np.full((P, T, q), np.nan)
    status, k_end = st1.copy(), ke1.copy()
    n_saved = np.zeros(P, np.int64)
    Mp = np.ones(P, np.int64)
    t_switch = float(grid.t[K1])
    lone = []  # (plant, SplitRun) finished one by one

    for M, sel, X2, S2, st2, k2 in groups:
        Mp[sel] = M
        full = st2 == 0
        for j in np.flatnonzero(~full):  # diverged in the coarse phase
            p = sel[j]
            lone.append((p, SplitRun(int(st2[j]), K1 + M * int(k2[j]), K1, M, X1[p], S1[p],
                                     X2[j, : k2[j] + 1], S2[j, : k2[j] + 1], t_switch)))
        sel, X2, S2 = sel[full], X2[full], S2[full]
        if sel.size == 0:
            continue
        status[sel], k_end[sel], n_saved[sel] = 0, N, T
        Xf, Sf = forced.X[sel], forced.S[sel]
        X[sel] = _real_product(E, Xf) + remainder_at(idx, K1, M, X1[sel], X2)
        delayed = Sf * np.exp(-1j * np.outer(forced.omegas, stack.tau))[None]  # (G, k, q)
        Vp = _real_product(E, delayed)
        for c in range(q):
            j = idx - m[c]
            past = j >= 0
            vc = np.full((sel.size, T), hist[c])
            vc[:, past] = Vp[:, past, c] + remainder_at(j[past], K1, M, S1[sel][:, :, c:c + 1],
                                                        S2[:, :, c:c + 1])[:, :, 0]
            V[sel, :, c] = vc
    for p in todo:  # the fine step throughout (rare: a remainder that stays rough)
        lone.append((p, _fine_throughout(stack, grid, forced, p, xh0[p], F1[p], Phi[p], Gam[p],
                                         widths, bases, threshold)))
    if K1 == N or np.any(st1 != 0):  # no coarse phase: the fine samples are the run
        for p in np.flatnonzero((st1 != 0) | (K1 == N)):
            lone.append((p, SplitRun(int(st1[p]), int(ke1[p]), K1, 1, X1[p, : ke1[p] + 1],
                                     S1[p, : ke1[p] + 1], None, None, float(grid.t[K1]))))
    for p, run in lone:
        ip, Xr, Vr, _ = split_outputs(stack.tau, grid, forced.member(p), hist, run, save_every)
        got = max(ip.size - first, 0)
        X[p, :got], V[p, :got] = Xr[first:], Vr[first:]
        status[p], k_end[p], n_saved[p], Mp[p] = run.status, run.k_end, got, run.M
    return StackOutputs(idx, X, V, U, status, k_end, n_saved, Mp, t_switch)


def _fine_throughout(stack: LoopStack, grid: Any, forced: ForcedStack, p: int, xh0: np.ndarray,
                     F1: np.ndarray, Phi: np.ndarray, Gam: np.ndarray, widths: np.ndarray,
                     bases: np.ndarray, threshold: float) -> SplitRun:
    """One plant's remainder on the fine step over the whole horizon."""
    from .engine import _piece_bounds
    from .kernel import run_kernel

    N, n, q = grid.N, stack.n_states, stack.n_delays
    lb, rb = _piece_bounds(breakpoint_mask(grid.m, N + 1, grid.nodes - 1), N + 10)
    F = np.zeros((N, n))
    F[: F1.shape[0]] = F1
    Xf, Sf = np.zeros((N + 1, n)), np.zeros((N + 1, q))
    status, k_end = run_kernel(np.ascontiguousarray(Phi), F, Gam, widths, bases, grid.m,
                               np.ascontiguousarray(stack.C2[p]), np.zeros((N + 1, q)),
                               np.zeros((grid.L + 1, q)), lb, rb, xh0, float(threshold), 1, Xf, Sf)
    return SplitRun(status, k_end, N, 1, Xf, Sf, None, None, float(grid.t[N]))
