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
  otherwise ``M`` is lowered and phase 2 run again.  When no coarse step
  passes, phase 1 is run on past the last rough sample (by half again) and
  the coarse steps tried once more from there (a slowly decaying transient
  of the high-frequency roots); failing that, the fine step runs throughout.
  Below ``dt = _DT_REF`` the test tightens as ``(dt / _DT_REF)^r``, so
  refining ``dt`` refines both phases; above it the remainder's error has a
  floor of about ``1e-9`` of the signals' scale.
  Convergence studies of the stencils themselves use ``path="direct"``;
* **outputs** on the fine grid: ``x_p`` exactly, ``x_h`` at fine points inside
  phase 2 by degree-7 Lagrange interpolation of the coarse samples (there
  ``x_h`` holds only the loop's slow modes).

The integration is :func:`quietloop.simulation._stack.split_stack`, for one
loop or a stack of them; this module holds the forced response and the pieces
of the outputs.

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

from .._model import BandLimitedNoise, Constant, Signal, Sinusoids, SumSignal, Zero
from .._systems import DelaySystem
from ._lru import KeptLRU

__all__ = ["ForcedResponse", "SplitRun", "constant_history", "forced_phasors", "input_tones",
           "loop_phasors", "plan_split", "remainder_at", "signal_tones", "split_outputs"]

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
    X, S, ratio = loop_phasors(system, omegas, U)
    for w, r in zip(omegas, ratio[0], strict=True):
        if not r >= _RESONANCE:
            return None, None, resonance_reason(w, r)
    return ForcedResponse(omegas, X[0], S[0], U, float(np.min(ratio[0], initial=np.inf))), hist, \
        "split"


#: forced responses of single loops kept between calls (least recently used dropped first)
_FORCED = KeptLRU(16)


def loop_phasors(system: DelaySystem, omegas: np.ndarray,
                 U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`forced_phasors` of one loop (a stack of one), kept between calls: a pure
    function of the loop's matrices and delays and of the tones ``(omegas, U)``, so a loop
    simulated again under the same inputs (other initial states, the benchmark's repeats)
    reuses it.  The arrays are read-only."""
    mats = [np.asarray(getattr(system, k), dtype=float) for k in ("A", "B1", "B2", "C2", "D21")]
    tau = np.asarray(system.tau, dtype=float)
    key = (tuple(a.shape for a in mats), *(a.tobytes() for a in mats), tau.tobytes(),
           np.asarray(omegas, dtype=float).tobytes(), np.asarray(U, dtype=complex).tobytes(),
           U.shape)

    def build() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        got = forced_phasors(*(a[None] for a in mats), tau, omegas, U)
        for a in got:
            a.flags.writeable = False
        return got

    return _FORCED.get(key, build)


def forced_phasors(A: np.ndarray, B1: np.ndarray, B2: np.ndarray, C2: np.ndarray,
                   D21: np.ndarray, tau: np.ndarray, omegas: np.ndarray,
                   U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forced response of a stack of loops (first axis P) to the tones ``(omegas, U)``.

    ``M(j w) X_w = (B1 + B2 E(w) D21) U_w`` per loop and tone, one batched solve a tone.
    Each tone's resonance figure is its amplification against the size of M's terms,
    ``||rhs|| / ((w + ||A|| + sum_c ||B2_c|| ||C2_c||) ||X_w||)``: small means ``j w`` is
    close to a root that the input excites, and ``x_p`` and ``x_h`` would be large and
    cancel (0 where ``M(j w)`` is singular).

    Returns
    -------
    X : ndarray, shape (P, k, n), complex
        State phasors.
    S : ndarray, shape (P, k, q), complex
        Phasors of ``s_p = C2 x_p + D21 u``.
    ratio : ndarray, shape (P, k)
        The resonance figure of each loop and tone.
    """
    P, n = A.shape[0], A.shape[-1]
    k = omegas.size
    X = np.zeros((P, k, n), dtype=complex)
    ratio = np.zeros((P, k))
    terms = resonance_terms(A, B2, C2)
    eye = np.eye(n)
    for i, w in enumerate(omegas):
        B2E = B2 * np.exp(-1j * w * tau)[None, None, :]
        M = 1j * w * eye - A - B2E @ C2
        rhs = (B1 + B2E @ D21) @ U[i]  # (P, n)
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
        ratio[:, i] = np.where(np.isfinite(size), r, 0.0)
    S = X @ np.swapaxes(C2, 1, 2) + U @ np.swapaxes(D21, 1, 2)
    return X, S, ratio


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


def _gather(a: np.ndarray, rows: np.ndarray, at: np.ndarray, cols: slice) -> np.ndarray:
    """``a[rows][:, at, cols]`` for sorted, distinct ``rows``, gathering only those samples
    (one index along time when the rows are every row)."""
    if rows.size == a.shape[0] and (rows.size == 0 or rows[-1] == rows.size - 1):
        return a[:, at, cols]
    return a[rows[:, None], at[None, :], cols]


def remainder_at(fine: np.ndarray, K1: int, M: int, Y1: np.ndarray,
                 Y2: np.ndarray | None, rows: np.ndarray | None = None,
                 cols: slice = slice(None), rows2: np.ndarray | None = None) -> np.ndarray:
    """Remainder samples of a stack of runs at fine grid indices, shape (runs, len(fine), cols).

    ``Y1`` (., K1 + 1, cols) holds the fine samples, ``Y2`` (., N2 + 1, cols) the coarse
    ones at fine indices ``K1 + M j``: a fine index that is a coarse point is read as is,
    others interpolate the coarse samples (degree-7 Lagrange).  ``rows`` (sorted, distinct)
    picks the runs' rows of ``Y1`` (and of ``Y2`` unless ``rows2`` does) and ``cols`` the
    columns of both, gathering only the samples asked for.
    """
    fine = np.asarray(fine, dtype=np.int64)
    R = np.arange(Y1.shape[0]) if rows is None else np.asarray(rows)
    R2 = R if rows2 is None else np.asarray(rows2)
    if Y2 is None:
        return _gather(Y1, R, fine, cols)
    early = fine <= K1
    off = fine[~early] - K1
    j, r = np.divmod(off, M)
    head = _gather(Y1, R, fine[early], cols)
    if not np.any(r):
        tail = _gather(Y2, R2, j, cols)
    else:
        sub = Y2[R2][:, :, cols]
        runs, count, width = sub.shape
        flat = np.moveaxis(sub, 0, 1).reshape(count, runs * width)  # runs side by side
        got = _interpolate(flat, off, M, _OUT_NODES)
        tail = np.moveaxis(got.reshape(off.size, runs, width), 1, 0)
    if not early.any():
        return tail
    if early.all():
        return head
    if not early[head.shape[1]:].any():  # sorted indices: the fine samples come first
        return np.concatenate((head, tail), axis=1)
    out = np.empty((R.size, fine.size, head.shape[2]))
    out[:, early], out[:, ~early] = head, tail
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
