"""The characteristic quasi-polynomial of a loop, with exact coefficients.

For the SISO loops :func:`~quietloop._model._control.closed_loop` builds, the plant
``Q(p) z = k R(p) u + f`` is closed by a controller ``u = K(p) y`` (filter,
estimator and law), and the characteristic function is

.. math::  \\chi(\\lambda) = Q(\\lambda) a(\\lambda) + k R(\\lambda) b(\\lambda),
           \\qquad K(\\lambda) = -b(\\lambda) / a(\\lambda),

with ``a(lambda) = det(lambda I - A_K)`` (monic, the controller's poles) and
``b(lambda) = -sum_tau e^{-lambda tau} n_tau(lambda)`` a quasi-polynomial.
Both come from the controller's own :class:`~quietloop._systems._systems.DelaySystem`
(so every estimator is served by one implementation): for a controller whose
delays act only on its output side (``B2 = 0``, ``D22 = 0``, true for the
delayed differences (22) behind the filter (3) and for any observer),

.. math::  a K = (C_1 + \\sum_k e^{-\\lambda \\tau_k} D_{12,k} C_{2,k})
                 \\operatorname{adj}(\\lambda I - A) B_1
                 + (D_{11} + \\sum_k e^{-\\lambda\\tau_k} D_{12,k} D_{21,k}) a .

The adjugate comes from the Faddeev-LeVerrier recursion in exact rational
arithmetic (``fmpq``) on the float matrices, so the coefficients carry no
rounding at all: they are the exact coefficients of the family the floats
define.  Ball evaluation (:func:`quietloop.analysis._characteristic._balls.ball_values`) then
accounts for every later rounding.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from flint import fmpq, fmpq_mat, fmpq_poly

from ..._errors import DelayStructureError, ParameterError, invalid
from ..._model import OutputFeedback
from ..._systems import DelaySystem, interconnect

__all__ = ["QuasiPolynomial", "controller_numerators", "controller_polynomials", "controller_y_to_u",
           "exact"]


def exact(x: float | fmpq) -> fmpq:
    """The float ``x`` as the exact rational it stores (an ``fmpq`` as it is).

    An ``fmpq`` is passed through rather than converted: python-flint before 0.9 has no
    ``float(fmpq)``, and the conversion would round it anyway.
    """
    if isinstance(x, fmpq):
        return x
    p, q = float(x).as_integer_ratio()
    return fmpq(p, q)


@dataclass(frozen=True)
class QuasiPolynomial:
    """``sum_k e^{-lambda tau_k} p_k(lambda)`` with exact rational coefficients.

    Parameters
    ----------
    delays : tuple of float
        Distinct delays ``tau_k >= 0`` in seconds (``0`` for the delay-free part).
    polys : tuple of fmpq_poly
        ``p_k``, one per delay.
    """

    delays: tuple[float, ...]
    polys: tuple[fmpq_poly, ...]

    @classmethod
    def from_terms(cls, terms: dict[float, fmpq_poly]) -> QuasiPolynomial:
        """Build from ``{tau: p_tau}``, dropping zero terms, delays increasing."""
        keep = sorted((t, p) for t, p in terms.items() if p != 0)
        return cls(tuple(float(t) for t, _ in keep), tuple(p for _, p in keep))

    def terms(self) -> dict[float, fmpq_poly]:
        """``{tau: p_tau}``."""
        return dict(zip(self.delays, self.polys, strict=True))

    def __add__(self, other: QuasiPolynomial) -> QuasiPolynomial:
        out = self.terms()
        for t, p in other.terms().items():
            out[t] = out.get(t, fmpq_poly([])) + p
        return QuasiPolynomial.from_terms(out)

    def times(self, poly: fmpq_poly) -> QuasiPolynomial:
        """Product with a polynomial."""
        return QuasiPolynomial.from_terms({t: p * poly for t, p in self.terms().items()})

    def scaled(self, c: float | fmpq) -> QuasiPolynomial:
        """Product with a constant."""
        c = c if isinstance(c, fmpq) else exact(c)
        return QuasiPolynomial.from_terms({t: p * c for t, p in self.terms().items()})

    @property
    def degree(self) -> int:
        """Largest polynomial degree over the terms (-1 for zero)."""
        return max((p.degree() for p in self.polys), default=-1)

    def degree_at(self, tau: float) -> int:
        """Degree of the term with delay ``tau`` (-1 when absent)."""
        return self.terms().get(float(tau), fmpq_poly([])).degree()

    def coefficient_array(self, delays: Sequence[float], degree: int) -> np.ndarray:
        """Float coefficients, shape ``(len(delays), degree + 1)``, ascending powers."""
        out = np.zeros((len(delays), degree + 1))
        index = {float(t): i for i, t in enumerate(delays)}
        for t, p in self.terms().items():
            c = [float(x) for x in p.coeffs()]
            out[index[t], : len(c)] = c
        return out

    @functools.cached_property
    def _float_terms(self) -> tuple[tuple[float, np.ndarray], ...]:
        """``(tau, coefficients in descending powers)`` per term, rounded to floats once."""
        return tuple((t, np.array([float(x) for x in p.coeffs()][::-1]))
                     for t, p in zip(self.delays, self.polys, strict=True))

    def __call__(self, s: np.ndarray | complex) -> np.ndarray:
        """Float value at complex ``s`` (vectorised)."""
        s = np.asarray(s, dtype=complex)
        out = np.zeros(s.shape, dtype=complex)
        for t, c in self._float_terms:
            out += np.polyval(c, s) * (np.exp(-s * t) if t else 1.0)
        return out


def controller_y_to_u(law: OutputFeedback, outputs: Sequence[str] = ("u",)) -> DelaySystem:
    """The controller ``y -> u`` (filter, estimator, law) as one DelaySystem.

    An estimator that reads ``u`` (input injection) has that loop closed here.
    ``outputs`` may also name the estimates ``ybar0..``.
    """
    return interconnect(law.blocks(), inputs=["y"], outputs=list(outputs), name="controller")


def _adjugate_terms(A: fmpq_mat, r: int) -> list[fmpq_mat]:
    """Faddeev-LeVerrier: ``adj(sI - A) = sum_k M_k s^(r-1-k)``, exact."""
    eye = fmpq_mat(r, r, [fmpq(int(i == j)) for i in range(r) for j in range(r)])
    mats, M = [], eye
    for k in range(1, r + 1):
        mats.append(M)
        AM = A * M
        c = -sum((AM[i, i] for i in range(r)), fmpq(0)) / k
        M = AM + eye * c
    return mats


def _mat(x: np.ndarray) -> fmpq_mat:
    rows, cols = x.shape
    return fmpq_mat(rows, cols, [exact(v) for v in x.reshape(-1)])


def controller_polynomials(law: OutputFeedback) -> tuple[fmpq_poly, QuasiPolynomial]:
    """``(a, N)`` with ``K(lambda) = N(lambda) / a(lambda)`` exactly.

    ``a`` is the monic characteristic polynomial of the controller's state
    matrix, ``N = sum_tau e^{-lambda tau} n_tau`` (so ``b = -N``).

    Raises
    ------
    DelayStructureError
        If a delay of the controller feeds its states or another delay
        (``B2 != 0`` or ``D22 != 0``): the closed form above does not hold.
    """
    a, numerators = controller_numerators(law, ("u",))
    return a, numerators["u"]


def controller_numerators(law: OutputFeedback, outputs: Sequence[str]
                          ) -> tuple[fmpq_poly, dict[str, QuasiPolynomial]]:
    """See :func:`_controller_numerators` (this caches it: laws are immutable and hashable,
    and the certificate, its decay rate and the gain bounds ask for the same law's)."""
    try:
        a, numerators = _cached_numerators(law, tuple(outputs))
        return a, dict(numerators)
    except TypeError:  # an unhashable law (e.g. a user's estimator holding arrays)
        return _controller_numerators(law, outputs)


@functools.lru_cache(maxsize=64)
def _cached_numerators(law: OutputFeedback, outputs: tuple[str, ...]
                       ) -> tuple[fmpq_poly, dict[str, QuasiPolynomial]]:
    return _controller_numerators(law, outputs)


def _controller_numerators(law: OutputFeedback, outputs: Sequence[str]
                           ) -> tuple[fmpq_poly, dict[str, QuasiPolynomial]]:
    """``(a, {output: N_o})``: every controller output ``o`` (``u``, ``ybar0 ..``) is ``N_o / a`` of ``y``.

    One system for all the outputs asked for, so that they share the denominator ``a``.

    Parameters
    ----------
    law : OutputFeedback
    outputs : sequence of str
        Outputs of :func:`controller_y_to_u`.

    Returns
    -------
    (fmpq_poly, dict of str to QuasiPolynomial)

    Raises
    ------
    DelayStructureError
        As :func:`controller_polynomials`.
    """
    K = controller_y_to_u(law, outputs)
    if np.any(K.D22) or np.any(K.B2):
        raise DelayStructureError(
            "the controller's delays feed back into its own states (B2 != 0 or D22 != 0); the "
            "certificate needs delays on the controller's output side only, as in (22)-(23). "
            "Fix: realise the estimator with delays on its output side."
        )
    r = K.n_states
    A = _mat(np.asarray(K.A)) if r else None
    a = fmpq_poly([exact(c) for c in A.charpoly().coeffs()]) if r else fmpq_poly([1])
    mats = _adjugate_terms(A, r) if r else []

    def through(C_row: np.ndarray) -> fmpq_poly:
        """``C adj(sI - A) B1`` as a polynomial (ascending)."""
        if not r:
            return fmpq_poly([])
        C, B = _mat(C_row.reshape(1, r)), _mat(np.asarray(K.B1).reshape(r, 1))
        desc = [(C * M * B)[0, 0] for M in mats]  # coefficient of s^(r-1-k)
        return fmpq_poly(desc[::-1])

    out = {}
    for row, name in enumerate(outputs):
        terms: dict[float, fmpq_poly] = {0.0: through(np.asarray(K.C1)[row])
                                         + a * exact(K.D11[row, 0])}
        for c in range(K.n_delays):
            t = float(K.tau[c])
            g = exact(K.D12[row, c])
            if g == 0:
                continue
            p = through(np.asarray(K.C2)[c]) * g + a * (g * exact(K.D21[c, 0]))
            terms[t] = terms.get(t, fmpq_poly([])) + p
        out[name] = QuasiPolynomial.from_terms(terms)
    return a, out


def check_law(law: OutputFeedback) -> None:
    """Raise a clear error unless ``law`` is an OutputFeedback."""
    if not isinstance(law, OutputFeedback):
        raise ParameterError(invalid("law", type(law).__name__, "is not an OutputFeedback",
                                     "pass quietloop._model._control.OutputFeedback(...)"))
