"""The step's propagator and the delayed-signal stencil weights, for one loop or a stack.

Over one step the loop ``x' = A x + B2 v`` with the delayed signals ``v`` interpolated
through ``nodes`` grid points integrates exactly: the propagator ``Phi = exp(A dt)`` and,
per stencil variant, the weights of each node.  Both come from one augmented matrix
exponential (:func:`~quietloop._systems._exponentials.augmented_exponential`); the single-run engine
and the stacked engine read them from here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .._systems import augmented_exponential, multiple_step, step_integrals, vandermonde_inverse
from ._kernel import stencil_offsets, stencil_widths
from ._lru import KeptLRU

__all__ = ["LoopSteps", "delay_weights", "loop_steps", "weights_from"]


def delay_weights(
    A: np.ndarray, B2: np.ndarray, dt: float, nodes: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Propagator and delayed-signal stencil weights of ``x' = A x + B2 v`` on step ``dt``.

    ``A`` (..., n, n) and ``B2`` (..., n, q) may be stacks of loops; the weights are then
    (..., variants, q, nodes, n), one exponential per loop in one call.

    Returns
    -------
    Phi, Gam, widths, bases
        What :func:`~quietloop.simulation._kernel.run_kernel` reads.
    """
    return weights_from(augmented_exponential(A, B2, dt, nodes - 1), B2.shape[-2], B2.shape[-1],
                        nodes)


def weights_from(E: np.ndarray, n: int, q: int, nodes: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`delay_weights` from the augmented exponential ``E`` of the step
    (:func:`~quietloop._systems._exponentials.augmented_exponential`, degree ``nodes - 1``)."""
    widths, bases, V = _stencil_inverses(nodes)
    Phi, Psi = step_integrals(E, n, q, nodes - 1)
    # every stencil's Lagrange weights in one product: Gam[., var, c, j, :] =
    # sum_p V[var, p, j] Psi_p[:, c] (V holds each stencil's inverse Vandermonde, zero-padded)
    Gam = np.einsum("vpj,...pnq->...vqjn", V, np.stack(Psi, axis=-3))
    return Phi, Gam, widths, bases


@lru_cache(maxsize=8)
def _stencil_inverses(nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Widths, first variant of each width, and the zero-padded inverse Vandermonde matrices
    ``V[var, p, j]`` of every stencil variant
    (:func:`~quietloop._systems._exponentials.vandermonde_inverse`)."""
    widths = stencil_widths(nodes)
    sets, bases = [], []
    for w in widths:
        bases.append(len(sets))
        sets += [tuple(float(v) for v in range(off, off + w)) for off in stencil_offsets(w)]
    V = np.zeros((len(sets), nodes, nodes))
    for var, ns in enumerate(sets):
        V[var, : len(ns), : len(ns)] = vandermonde_inverse(ns)
    out = (np.array(widths, dtype=np.int64), np.array(bases, dtype=np.int64), V)
    for a in out:
        a.flags.writeable = False
    return out


@dataclass(frozen=True)
class LoopSteps:
    """What one loop's runs on one step share: a pure function of ``(A, B2, dt, nodes)``.

    The fine step's augmented exponential ``E`` and weights, and on demand those of the
    coarse steps ``M dt`` (:meth:`coarse`) and the tone integrals of the history forcing for
    a set of input frequencies (:meth:`forcing`).  Kept between calls by
    :func:`loop_steps` for single loops, so a loop simulated again on the same step (another
    initial state, other amplitudes, the benchmark's repeats) skips every matrix
    exponential; JiTCDDE's compiled model is its counterpart.
    """

    E: np.ndarray
    weights: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    _coarse: KeptLRU = field(default_factory=lambda: KeptLRU(_KEEP), repr=False, compare=False)
    _forcing: KeptLRU = field(default_factory=lambda: KeptLRU(_KEEP), repr=False, compare=False)

    def coarse(self, M: int, n: int, q: int, nodes: int) -> tuple:
        """Weights of the step ``M dt`` (:func:`~quietloop._systems._exponentials.multiple_step`)."""
        return self._coarse.get(M, lambda: _frozen(weights_from(
            multiple_step(self.E, n, q, nodes - 1, M), n, q, nodes)))

    def forcing(self, key: bytes, build: Callable[[], np.ndarray]) -> np.ndarray:
        """The history forcing's tone integrals for the frequencies ``key`` (built by ``build``)."""
        return self._forcing.get(key, lambda: _frozen((build(),))[0])


#: single loops' step data kept between calls, and per loop its coarse steps and tone sets
_KEEP = 16
_LOOP_STEPS = KeptLRU(_KEEP)


def _frozen(arrays: tuple) -> tuple:
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return arrays


def _steps(A: np.ndarray, B2: np.ndarray, dt: float, nodes: int) -> LoopSteps:
    E = augmented_exponential(A, B2, dt, nodes - 1)
    return LoopSteps(E, weights_from(E, B2.shape[-2], B2.shape[-1], nodes))


def loop_steps(A: np.ndarray, B2: np.ndarray, dt: float, nodes: int, keep: bool) -> LoopSteps:
    """The step data of ``x' = A x + B2 v`` on ``dt`` (stacks too); kept between calls only
    with ``keep`` (single loops: a batch's plants differ, and keeping them would only fill
    memory).  Kept entries are read-only."""
    if not keep:
        return _steps(A, B2, dt, nodes)

    def build() -> LoopSteps:
        got = _steps(A, B2, dt, nodes)
        _frozen((got.E, *got.weights))
        return got

    return _LOOP_STEPS.get((A.shape, B2.shape, A.tobytes(), B2.tobytes(), float(dt), int(nodes)),
                           build)
