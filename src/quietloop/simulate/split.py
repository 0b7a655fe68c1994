"""The split path: the exact forced response taken out of the step.

For inputs that are sums of sinusoids and constants, ``u(t) = Re sum_w U_w e^{j w t}``,
the loop has the periodic (forced) solution

.. math::

    x_p(t) = \\operatorname{Re} \\sum_w X_w e^{j w t},\\qquad
    M(j w) X_w = (B_1 + B_2 E(w) D_{21}) U_w,\\quad
    M(s) = sI - A - B_2 E(s) C_2,\\ E(s) = \\operatorname{diag}(e^{-s\\tau_c}),

with the delays exact.  The remainder ``x_h = x - x_p`` obeys the *homogeneous*
delay equation ``x_h' = A x_h + B_2 v_h``, ``v_h(t) = s_h(t - tau)``,
``s_h = C_2 x_h`` (the input cancels), from ``x_h(0) = x0 - x_p(0)`` and the
initial function ``phi_h = phi - s_p`` on ``[-tau_max, 0)``, itself a sum of
sinusoids known in closed form.  So:

* **first delay intervals** (t < tau_c for channel c): the delayed term is
  ``B_2 phi_h(t - tau_c)``, integrated *exactly* over each step (one complex
  exponential per frequency), no interpolation;
* **phase 1**, ``[0, T1]`` with ``T1 >= (nodes - 1) tau_max`` (past every
  breakpoint the stencils must avoid): the fine step ``dt``, because ``x_h``
  still carries the noise frequencies there, decaying on the loop's
  high-frequency root chains;
* **phase 2**, ``[T1, t_final]``: a coarse step ``M dt`` dividing every delay
  (at least ``_MIN_STEPS`` steps per delay), started from the exact fine samples of
  ``s_h`` (the coarse points are fine points, so the history needs no
  resampling).  The coarse step is accepted when the r-th differences of
  ``s_h`` on it (r = 6 quintic, 4 cubic) are below ``_SMOOTH`` times its
  scale (the stencil's interpolation error is about 0.005-0.02 of them);
  otherwise ``M`` is lowered and phase 2 run again, down to ``M = 1`` (the
  fine step throughout).  Below ``dt = _DT_REF`` the test tightens as
  ``(dt / _DT_REF)^r``, so refining ``dt`` refines both phases; above it the
  remainder's error has a floor of about ``1e-9`` of the signals' scale.
  Convergence studies of the stencils themselves use ``path="direct"``;
* **outputs** on the fine grid: ``x_p`` exactly, ``x_h`` at fine points inside
  phase 2 by degree-7 Lagrange interpolation of the coarse samples (there
  ``x_h`` holds only the loop's slow modes).

Fallbacks (``plan_split`` returns the reason, the result says ``path="direct"``):
an input without a closed-form sum of tones (band-limited with many tones,
sampled, function signals), a history given as a function, a loop without
delays (the direct path is already exact for these inputs), and a frequency
close to a characteristic root that the input excites, judged by the amplification
``||rhs_w|| / ||X_w|| < _RESONANCE (w + ||A|| + sum_c ||B2_c|| ||C2_c||)``: there ``x_p``
and ``x_h`` would be large and cancel.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.linalg import expm

from ..discretize import polynomial_input_integrals
from ..signals import BandLimitedNoise, Constant, Signal, Sinusoids, SumSignal, Zero
from ..systems import DelaySystem
from .kernel import run_kernel

__all__ = ["ForcedResponse", "SplitRun", "constant_history", "input_tones", "plan_split", "remainder_at",
           "signal_tones", "split_outputs", "split_run"]

#: ||rhs|| / ||X_w|| relative to the size of M(j w)'s terms below which w counts as resonant.
_RESONANCE = 1e-7
#: More distinct input frequencies than this: the direct path (the exact generator) runs.
_MAX_TONES = 64
#: Accept a coarse step when max |r-th difference of s_h| (r = stencil nodes) <= _SMOOTH * scale
#: of s: the stencil's interpolation error is about 0.005 (quintic) or 0.02 (cubic) of it.
_SMOOTH = 1e-8
#: Steps below this tighten the smoothness test as (dt / _DT_REF)^r.
_DT_REF = 1e-3
#: Fewest coarse steps per delay tried (the kernel needs 3; 5 keeps the first try plausible).
_MIN_STEPS = 5
#: Nodes of the Lagrange interpolation of x_h at fine points inside phase 2.
_OUT_NODES = 8


def signal_tones(signal: Signal) -> list[tuple[float, complex]] | None:
    """``[(w, U)]`` with ``signal(t) = Re sum U e^{j w t}`` (w >= 0), or None without a closed form."""
    if isinstance(signal, Zero):
        return []
    if isinstance(signal, Constant):
        return [(0.0, complex(signal.value))]
    if isinstance(signal, Sinusoids):
        # a sin(w t + p) = Re(a e^{j(p - pi/2)} e^{j w t}); negative w folds onto +|w|
        out = []
        for a, w, p in zip(signal.amplitudes, signal.frequencies, signal.phases, strict=True):
            z = a * np.exp(1j * (p - np.pi / 2))
            if w < 0:
                w, z = -w, -np.conj(z)
            if w == 0:
                out.append((0.0, complex(np.real(z))))
            else:
                out.append((float(w), complex(z)))
        return out
    if isinstance(signal, BandLimitedNoise):
        return signal_tones(signal.as_sinusoids())
    if isinstance(signal, SumSignal):
        parts = [signal_tones(p) for p in signal.parts]
        if any(p is None for p in parts):
            return None
        return [t for p in parts for t in p]  # type: ignore[union-attr]
    return None


@dataclass(frozen=True)
class ForcedResponse:
    """The exact periodic response ``x_p(t) = Re sum_k X[k] e^{j w_k t}`` of a delay loop.

    Attributes
    ----------
    omegas : ndarray, shape (k,)
        Input frequencies in rad/s (0 for constants).
    X : ndarray, shape (k, n), complex
        State phasors.
    S : ndarray, shape (k, q), complex
        Phasors of the delay-channel signals ``s_p = C2 x_p + D21 u``.
    U : ndarray, shape (k, m), complex
        Input phasors.
    conditioning : float
        Smallest ``||rhs_w|| / ||X_w||`` over the frequencies, relative to the size of M's terms.
    """

    omegas: np.ndarray
    X: np.ndarray
    S: np.ndarray
    U: np.ndarray
    conditioning: float

    def _phase(self, t: np.ndarray) -> np.ndarray:
        return np.exp(1j * np.outer(np.asarray(t, dtype=float), self.omegas))

    def states(self, t: np.ndarray) -> np.ndarray:
        """``x_p`` at times ``t``, shape (len(t), n)."""
        return np.real(self._phase(t) @ self.X)

    def channels(self, t: np.ndarray) -> np.ndarray:
        """``s_p`` at times ``t`` (any sign), shape (len(t), q)."""
        return np.real(self._phase(t) @ self.S)

    def at(self, t: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``x_p(t)``, ``u(t)`` and the delayed ``s_p,c(t - tau_c)`` from one phase matrix."""
        E = self._phase(t)
        delayed = np.real(E @ (self.S * np.exp(-1j * np.outer(self.omegas, tau))))
        return np.real(E @ self.X), np.real(E @ self.U), delayed

    def inputs(self, t: np.ndarray) -> np.ndarray:
        """``u`` at times ``t`` from its phasors, shape (len(t), m)."""
        return np.real(self._phase(t) @ self.U)

    def remainder_history(self, t: np.ndarray, history: np.ndarray) -> np.ndarray:
        """Initial function of the remainder, ``phi_h(t) = phi - s_p(t)`` for t < 0, shape (len(t), q)."""
        return np.asarray(history, dtype=float)[None, :] - self.channels(t)


def input_tones(
    system: DelaySystem, signals: list[Signal]
) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """Input frequencies and phasors ``(omegas (k,), U (k, m))`` of tone inputs, or None and why."""
    tones: dict[float, np.ndarray] = {}
    for i, sig in enumerate(signals):
        got = signal_tones(sig)
        if got is None:
            return None, None, f"input {system.inputs[i]!r} ({type(sig).__name__}) is not a sum of tones"
        for w, z in got:
            tones.setdefault(w, np.zeros(system.n_inputs, dtype=complex))[i] += z
    if len(tones) > _MAX_TONES:
        return None, None, f"{len(tones)} input frequencies (more than {_MAX_TONES})"
    omegas = np.array(sorted(tones), dtype=float)
    U = np.array([tones[w] for w in omegas]).reshape(omegas.size, system.n_inputs)
    return omegas, U, "split"


def constant_history(system: DelaySystem, history: Any) -> np.ndarray | None:
    """The history as one constant per channel, or None when it is a function."""
    if history is not None and callable(history):
        return None
    q = system.n_delays
    # a constant per channel (validated by the caller: a scalar or q values)
    return np.zeros(q) if history is None else np.broadcast_to(
        np.asarray(history, dtype=float).reshape(-1), (q,)).astype(float)


def resonance_terms(A: np.ndarray, B2: np.ndarray, C2: np.ndarray) -> np.ndarray:
    """Size of ``M(j w)``'s terms less ``w``: ``||A|| + sum_c ||B2_c|| ||C2_c||`` (stacks too)."""
    return np.linalg.norm(A, axis=(-2, -1)) + np.sum(
        np.linalg.norm(B2, axis=-2) * np.linalg.norm(C2, axis=-1), axis=-1)


def resonance_reason(w: float, ratio: float) -> str:
    """Why the split path does not run: ``w`` is near a root the input excites."""
    return (f"input frequency {w:g} rad/s is near a characteristic root "
            f"(amplification: ||rhs|| / ||x_p|| = {ratio:.1e} of the size of "
            f"M(jw)'s terms, below {_RESONANCE:g})")


def plan_split(
    system: DelaySystem, signals: list[Signal], history: Any
) -> tuple[ForcedResponse | None, np.ndarray | None, str]:
    """Forced response, constant history per channel and why; ``(None, None, reason)`` to fall back."""
    if system.n_delays == 0:
        return None, None, "no delays: the direct path is exact for these inputs"
    hist = constant_history(system, history)
    if hist is None:
        return None, None, "history given as a function"
    omegas, U, reason = input_tones(system, signals)
    if omegas is None or U is None:
        return None, None, reason
    n = system.n_states
    A, B1, B2, C2, D21 = system.A, system.B1, system.B2, system.C2, system.D21
    X = np.zeros((omegas.size, n), dtype=complex)
    worst = np.inf
    # The forced response is judged by its amplification against the size of M's terms:
    # ||rhs|| / ((w + ||A|| + sum_c ||B2_c|| ||C2_c||) ||X||) small means jw is close to a root
    # that the input excites, and x_p and x_h would be large and cancel.
    terms = float(resonance_terms(A, B2, C2))
    for k, w in enumerate(omegas):
        E = np.exp(-1j * w * system.tau)
        M = 1j * w * np.eye(n) - A - (B2 * E[None, :]) @ C2
        rhs = (B1 + (B2 * E[None, :]) @ D21) @ U[k]
        try:
            X[k] = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            X[k] = np.inf
        size = float(np.linalg.norm(X[k]))
        ratio = float(np.linalg.norm(rhs)) / ((w + terms) * size) if size > 0 else np.inf
        if not np.isfinite(size):
            ratio = 0.0
        worst = min(worst, ratio)
        if not ratio >= _RESONANCE:
            return None, None, resonance_reason(w, ratio)
    S = X @ C2.T + U @ D21.T
    return ForcedResponse(omegas, X, S, U, float(worst)), hist, "split"


def history_forcing(
    system: DelaySystem, forced: ForcedResponse, hist: np.ndarray, dt: float, m: np.ndarray,
    N: int,
) -> np.ndarray:
    """Exact contribution of the remainder's initial function over each of the first steps.

    Row k is ``int_0^dt e^{A (dt - s)} sum_c B2[:, c] phi_h,c(t_k + s - tau_c) ds`` for the
    channels with ``k < m_c`` (their delayed argument is still negative), zero after.
    """
    n, q = system.n_states, system.n_delays
    F = np.zeros((N, n))
    kmax = min(int(m.max()), N)
    ks = np.arange(kmax) * dt
    B2 = system.B2
    if np.any(hist):  # constant part of phi_h: the plain step integral Psi_0
        _, Psi = polynomial_input_integrals(system.A, B2, dt, 0)
        for c in range(q):
            F[: min(m[c], N)] += Psi[0][:, c] * hist[c]
    k = forced.omegas.size
    if k == 0:
        return F
    # int_0^dt e^{A(dt-s)} B2 e^{j w s} ds for every tone from ONE complex exponential of
    # [[A, B2, B2, ...], [0, j w_1 I, 0, ...], [0, 0, j w_2 I, ...], ...]
    big = np.zeros((n + k * q, n + k * q), dtype=complex)
    big[:n, :n] = system.A * dt
    for i, w in enumerate(forced.omegas):
        big[:n, n + i * q: n + (i + 1) * q] = B2 * dt
        big[n + i * q: n + (i + 1) * q, n + i * q: n + (i + 1) * q] = 1j * w * dt * np.eye(q)
    Wall = expm(big)[:n, n:]
    for c in range(q):
        kc = min(int(m[c]), N)
        # phi_h,c(t - tau_c) = -Re sum_w S_wc e^{-j w tau_c} e^{j w t} on the first m_c steps
        coef = np.stack([Wall[:, i * q + c] * (-forced.S[i, c] * np.exp(-1j * w * system.tau[c]))
                         for i, w in enumerate(forced.omegas)])  # (k, n)
        F[:kc] += np.real(np.exp(1j * np.outer(ks[:kc], forced.omegas)) @ coef)
    return F


def _kernel(system, Phi, F, Gam, widths, bases, m, hist, mask_lb, mask_rb, x_init, threshold):
    N = F.shape[0]
    q = system.n_delays
    X = np.zeros((N + 1, system.n_states))
    S = np.zeros((N + 1, q))
    status, k_end = run_kernel(np.ascontiguousarray(Phi), F, Gam, widths, bases, m,
                               np.ascontiguousarray(system.C2), np.zeros((N + 1, q)), hist,
                               mask_lb, mask_rb, x_init, float(threshold), 1, X, S)
    return status, k_end, X, S


@lru_cache(maxsize=64)
def _lagrange_table(nodes: int, M: int) -> np.ndarray:
    """``T[d, r, i]``: weight of node i at x = d + r/M for nodes at 0..nodes-1."""
    x = np.arange(nodes)[:, None] + np.arange(M)[None, :] / M
    table = np.ones((nodes, M, nodes))
    for i in range(nodes):
        for ll in range(nodes):
            if ll != i:
                table[:, :, i] *= (x - ll) / (i - ll)
    table.flags.writeable = False
    return table


def _interpolate(Y: np.ndarray, offsets: np.ndarray, M: int, nodes: int) -> np.ndarray:
    """Rows of ``Y`` (samples every M fine steps) at fine ``offsets`` by centred Lagrange."""
    count, cols = Y.shape
    nodes = min(nodes, count)
    half = nodes // 2 - 1
    table = _lagrange_table(nodes, M)
    if offsets.size * 4 < count * M:  # few points: gather their stencils
        j0, r = np.divmod(offsets, M)
        a = np.clip(j0 - half, 0, count - nodes)
        W = table[np.minimum(j0 - a, nodes - 1), r]
        out = W[:, :1] * Y[a]
        for i in range(1, nodes):
            out += W[:, i: i + 1] * Y[a + i]
        return out
    full = np.empty((count * M, cols))
    inner = count - nodes + 1  # coarse intervals whose centred stencil fits
    # node by node in a fixed order (not a matrix product, whose rounding would depend on how
    # many columns, i.e. runs side by side, there are)
    W = table[half]  # (M, nodes)
    acc = np.zeros((inner, M, cols))
    for i in range(nodes):
        acc += W[None, :, i, None] * Y[i: i + inner, None, :]
    full[half * M:(half + inner) * M] = acc.reshape(-1, cols)
    for j0 in [*range(half), *range(half + inner, count)]:
        a = min(max(j0 - half, 0), count - nodes)
        full[j0 * M:(j0 + 1) * M] = table[min(j0 - a, nodes - 1)] @ Y[a: a + nodes]
    return full[offsets]


def remainder_at(fine: np.ndarray, K1: int, M: int, Y1: np.ndarray,
                 Y2: np.ndarray | None) -> np.ndarray:
    """Remainder samples of a stack of runs at fine grid indices, shape (runs, len(fine), cols).

    ``Y1`` (runs, K1 + 1, cols) holds the fine samples, ``Y2`` (runs, N2 + 1, cols) the
    coarse ones at fine indices ``K1 + M j``: a fine index that is a coarse point is read
    as is, others interpolate the coarse samples (degree-7 Lagrange).
    """
    fine = np.asarray(fine, dtype=np.int64)
    if Y2 is None:
        return Y1[:, fine]
    runs, _, cols = Y1.shape
    out = np.empty((runs, fine.size, cols))
    early = fine <= K1
    out[:, early] = Y1[:, fine[early]]
    off = fine[~early] - K1
    j, r = np.divmod(off, M)
    if not np.any(r):
        out[:, ~early] = Y2[:, j]
    else:
        flat = np.moveaxis(Y2, 0, 1).reshape(Y2.shape[1], runs * cols)  # runs side by side
        got = _interpolate(flat, off, M, _OUT_NODES)
        out[:, ~early] = np.moveaxis(got.reshape(off.size, runs, cols), 1, 0)
    return out


@dataclass(frozen=True)
class SplitRun:
    """The remainder: fine samples up to ``K1``, coarse ones (every ``M`` fine steps) after."""

    status: int
    k_end: int  # last fine index reached
    K1: int
    M: int  # coarse step = M dt (1: no coarse phase)
    X1: np.ndarray  # x_h at fine indices 0..K1 (0..k_end without a coarse phase)
    S1: np.ndarray
    X2: np.ndarray | None  # x_h at fine indices K1 + M j
    S2: np.ndarray | None
    t_switch: float

    def _at(self, fine: np.ndarray, Y1: np.ndarray, Y2: np.ndarray | None) -> np.ndarray:
        return remainder_at(fine, self.K1, self.M, Y1[None], None if Y2 is None else Y2[None])[0]

    def states(self, fine: np.ndarray) -> np.ndarray:
        """``x_h`` at fine grid indices (<= k_end)."""
        return self._at(fine, self.X1, self.X2)

    def channels(self, fine: np.ndarray, c: int | None = None) -> np.ndarray:
        """``s_h`` at fine grid indices (<= k_end): every channel, or channel ``c`` (1-D)."""
        if c is None:
            return self._at(fine, self.S1, self.S2)
        sl = slice(c, c + 1)
        return self._at(fine, self.S1[:, sl], None if self.S2 is None else self.S2[:, sl])[:, 0]


def split_run(
    system: DelaySystem, grid: Any, forced: ForcedResponse, hist: np.ndarray, x0: np.ndarray,
    threshold: float, delay_weights: Any,
) -> SplitRun:
    """Integrate the remainder on ``grid`` (fine) and, after the breakpoints, on a coarse step."""
    from .engine import _piece_bounds
    from .grid import breakpoint_mask

    n, q, N, dt, nodes = system.n_states, system.n_delays, grid.N, grid.step, grid.nodes
    m = grid.m
    xh0 = x0 - forced.states(np.zeros(1))[0]
    # coarse factors: divisors of gcd(m) leaving >= _MIN_STEPS steps per delay, largest first
    g = int(np.gcd.reduce(m))
    cands = [d for d in range(g, 0, -1) if g % d == 0 and m.min() // d >= _MIN_STEPS] or [1]
    K1 = int(np.ceil((nodes - 1) * m.max() / g)) * g  # a coarse point for every candidate
    K1 = min(K1, N)
    Phi, Gam, widths, bases = delay_weights(dt)
    F1 = history_forcing(system, forced, hist, dt, m, K1)
    L = grid.L
    zeros_hist = np.zeros((L + 1, q))
    lb, rb = _piece_bounds(breakpoint_mask(m, K1 + 1, nodes - 1), K1 + 10)
    status, k_end, X1, S1 = _kernel(system, Phi, F1, Gam, widths, bases, m, zeros_hist, lb, rb,
                                    xh0, threshold)
    if status != 0 or K1 == N:
        return SplitRun(status, k_end, K1, 1, X1, S1, None, None, float(grid.t[K1]))
    scale = max(float(np.max(np.abs(S1))), float(np.max(np.abs(forced.S))) if forced.S.size else 0.0,
                1e-300)
    # finer steps than _DT_REF tighten the test as dt^r (the fine stencils' own order), so the
    # error keeps falling with dt on both phases
    tol = _SMOOTH * scale * min(1.0, dt / _DT_REF) ** nodes
    chosen = None
    for M in cands:
        if M == 1:
            break
        N2 = -(-(N - K1) // M)  # the coarse grid covers the fine end
        if N2 < _OUT_NODES:
            continue
        m2 = m // M
        L2 = int(m2.max()) + nodes // 2
        hist2 = S1[K1 - M * np.arange(L2, -1, -1)]  # s_h at coarse points T1 - L2 dt2 .. T1
        Phi2, Gam2, widths2, bases2 = delay_weights(dt * M)
        mask = np.zeros(N2 + 1, dtype=bool)
        mask[0] = True  # the restart: stencils do not reach into the history buffer
        lb2, rb2 = _piece_bounds(mask, N2 + 10)
        st2, k2, X2, S2 = _kernel(system, Phi2, np.zeros((N2, n)), Gam2, widths2, bases2, m2,
                                  hist2, lb2, rb2, X1[K1], threshold)
        if st2 != 0 or np.max(np.abs(np.diff(S2[: k2 + 1], nodes, axis=0)), initial=0.0) <= tol:
            chosen = (M, N2, st2, k2, X2, S2)
            break
    if chosen is None:  # the fine step throughout
        lb, rb = _piece_bounds(breakpoint_mask(m, N + 1, nodes - 1), N + 10)
        F = np.zeros((N, n))
        F[:K1] = F1
        status, k_end, X, S = _kernel(system, Phi, F, Gam, widths, bases, m, zeros_hist, lb, rb,
                                      xh0, threshold)
        return SplitRun(status, k_end, N, 1, X, S, None, None, float(grid.t[N]))
    M, N2, st2, k2, X2, S2 = chosen
    # the coarse points are fine points K1 + M j; the fine end is the last coarse point reached
    # (or N when phase 2 finished: the fine grid may end between coarse points)
    k_end = K1 + M * k2 if st2 != 0 else N
    return SplitRun(st2, k_end, K1, M, X1[: K1 + 1], S1[: K1 + 1], X2[: k2 + 1], S2[: k2 + 1],
                    float(grid.t[K1]))


def split_outputs(
    tau: np.ndarray, grid: Any, forced: ForcedResponse, hist: np.ndarray, run: SplitRun,
    save_every: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Saved fine indices, states, delayed signals and inputs of a split run.

    ``x = x_p + x_h`` and ``v_c = s_p,c(t - tau_c) + s_h,c(t - tau_c)`` (the constant history
    before the signal starts), at every ``save_every``-th fine point up to ``run.k_end``.
    """
    idx = save_every * np.arange(run.k_end // save_every + 1)
    Xp, U, Vp = forced.at(grid.t[idx], tau)
    X = Xp + run.states(idx)
    V = np.empty((idx.size, tau.size))
    for c in range(tau.size):
        j = idx - grid.m[c]
        past = j >= 0
        V[~past, c] = hist[c]
        V[past, c] = Vp[past, c] + run.channels(j[past], c)
    return idx, X, V, U
