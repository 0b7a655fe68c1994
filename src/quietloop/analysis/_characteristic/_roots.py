"""Rightmost characteristic roots of a retarded delay loop, certified.

With zero inputs a retarded :class:`~quietloop._systems._systems.DelaySystem`
(``D22 = 0``) is ``x'(t) = A x(t) + sum_k A_k x(t - tau_k)``, where ``A_k``
sums ``B2[:, c] C2[c, :]`` over the channels ``c`` with delay ``tau_k``; its
characteristic function is ``Delta(l) = l I - A - sum_k A_k exp(-l tau_k)``.
The roots are found in two stages, as DDE-BIFTOOL and TDS-CONTROL do:

1. the infinitesimal generator of the solution semigroup is discretized by
   Chebyshev collocation on ``[-tau_max, 0]`` (Breda, Maset & Vermiglio,
   SIAM J. Sci. Comput. 27 (2005)); the eigenvalues of the ``(N+1) n``
   square matrix approximate the roots in a disk that grows with ``N``
   (outside it they are spurious: a chain of them sits near
   ``|l| tau_max / 2 = N``);
2. each approximation is refined by Newton's method on the augmented system
   ``[Delta(l) v; c^H v - 1] = 0`` (quadratic convergence for simple roots,
   no determinant scaling), and its normwise backward error is measured.

Roots outside the trusted disk ``|l| <= N / tau_max`` are excluded by a norm
bound instead: if ``|l| > rho``, ``Re l >= s`` and ``||A|| + sum_k ||A_k||
exp(-s tau_k) <= rho`` (norms after diagonal balancing), ``Delta(l)`` is
invertible.  ``N`` grows until the refined roots stop moving and that bound
lies left of them; :func:`rightmost_roots` states the exact criterion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from ..._errors import ParameterError, QuietloopError, invalid
from ..._systems import DelaySystem

__all__ = ["STABILITY_TOL", "RootSearchError", "RootsResult", "rightmost_roots", "spectral_abscissa"]

#: A loop is called stable only when its certified spectral abscissa is below
#: ``-STABILITY_TOL`` (1/s), and unstable only when a certified root lies right of
#: ``+STABILITY_TOL``.  The roots are refined to a relative step of 1e-10 with backward
#: errors below 1e-12, so an abscissa within 1e-9 of the imaginary axis cannot be told from
#: zero; such a loop is neither.
STABILITY_TOL = 1e-9

#: largest discretization matrix the default ``max_degree`` allows, rows
MAX_MATRIX_SIZE = 2000
_NEWTON_MAXIT = 40


class RootSearchError(QuietloopError, RuntimeError):
    """The rightmost roots could not be certified.

    A numerical failure, not a bad argument, hence a :class:`RuntimeError`
    (like SciPy's convergence errors); catch :class:`QuietloopError` for any
    quietloop failure.  ``spectrum`` holds the uncertified result.
    """

    def __init__(self, message: str, spectrum: RootsResult | None = None) -> None:
        super().__init__(message)
        self.spectrum = spectrum


@dataclass(frozen=True, eq=False)
class RootsResult:
    """Rightmost characteristic roots of a delay system.

    Attributes
    ----------
    roots : ndarray of complex, shape (r,)
        Roots sorted by decreasing real part (conjugates adjacent, positive
        imaginary part first).  The set is closed under conjugation.
    residuals : ndarray of float, shape (r,)
        Normwise backward error ``sigma_min(Delta(l)) / (|l| + ||A|| + sum_k
        ||A_k|| |exp(-l tau_k)|)`` (2-norms): the relative size of the smallest
        change of the coefficient matrices that makes ``l`` an exact root.
    converged : ndarray of bool, shape (r,)
        True where Newton converged to this root with backward error below the
        tolerance.  Where False, ``roots`` holds the discretization's
        approximation, which is *not* a verified root.
    degree : int
        Final Chebyshev degree ``N`` (0 for a delay-free system).
    certified : bool
        Every root converged and the set agreed with the previous degree's.
    movement : float
        Largest ``|l - m| / max(1, |l|)`` from a root of either of the last two
        degrees' sets to the nearest root of the other (``inf`` after one degree).
    radius : float
        Radius ``N / tau_max`` of the disk where the discretization is trusted.
    bound : float
        Every characteristic root with real part ``> bound`` is in ``roots``
        (given ``certified``): the larger of the norm bound for roots outside
        the disk and, when the set was cut at ``k``, its last real part.
    """

    roots: np.ndarray
    residuals: np.ndarray
    converged: np.ndarray
    degree: int
    certified: bool = True
    movement: float = 0.0
    radius: float = np.inf
    bound: float = -np.inf

    def __post_init__(self) -> None:
        for name, dtype in (("roots", complex), ("residuals", float), ("converged", bool)):
            arr = np.array(getattr(self, name), dtype=dtype).reshape(-1)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not self.roots.size == self.residuals.size == self.converged.size:
            raise ParameterError(invalid("residuals", self.residuals.size, f"does not match "
                                         f"{self.roots.size} roots", "give one per root"))

    def __len__(self) -> int:
        return self.roots.size

    @property
    def abscissa(self) -> float:
        """Largest real part of the roots (``-inf`` for an empty spectrum), 1/s."""
        return float(np.max(self.roots.real)) if self.roots.size else -np.inf

    @property
    def complete(self) -> bool:
        """True when certified and no root is missing between the returned ones."""
        low = float(np.min(self.roots.real)) if self.roots.size else np.inf
        return self.certified and self.bound <= low

    @property
    def abscissa_certified(self) -> bool:
        """True when certified and no root outside the set can lie right of the abscissa."""
        return self.certified and self.bound <= self.abscissa

    @property
    def stable(self) -> bool:
        """True when the abscissa is certified and below ``-STABILITY_TOL`` (every root has
        real part below it)."""
        return self.abscissa_certified and self.abscissa < -STABILITY_TOL

    @property
    def unstable(self) -> bool:
        """True when the set is certified and a converged root lies right of ``+STABILITY_TOL``.

        An approximation that did not converge confirms nothing: neither ``stable`` nor
        ``unstable`` holds then (the verdict is unknown).
        """
        return bool(self.certified and np.any(self.converged & (self.roots.real > STABILITY_TOL)))

    def to_list(self) -> list[list[float]]:
        """The roots as JSON-able ``[[re, im], ...]``."""
        return [[float(z.real), float(z.imag)] for z in self.roots]

    def plot(self, ax: Any = None) -> Any:
        """Scatter the roots in the complex plane, imaginary axis drawn; returns the axes.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw in (a new figure when omitted).
        """
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(6, 5))
        ok = self.converged
        ax.axvline(0.0, color="k", lw=0.8, label="imaginary axis")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.scatter(self.roots.real[ok], self.roots.imag[ok], marker="x", color="C0",
                   label="root" if self.certified else "root (set not certified)")
        if not np.all(ok):
            ax.scatter(self.roots.real[~ok], self.roots.imag[~ok], marker="o", facecolors="none",
                       edgecolors="C3", label="approximation, not converged")
        if np.isfinite(self.bound) and self.roots.size:
            ax.axvline(self.bound, color="C2", ls="--", lw=0.8, label="completeness bound")
        ax.set_xlabel("Re λ [1/s]")
        ax.set_ylabel("Im λ [rad/s]")
        ax.set_title(f"rightmost roots (abscissa {self.abscissa:.4g} 1/s, N = {self.degree})")
        ax.legend(loc="best")
        ax.grid(True, alpha=0.3)
        return ax


# --------------------------------------------------------------- the equation
def delay_matrices(system: DelaySystem) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """``(A, tau, [A_k])`` of the autonomous retarded equation of ``system``.

    Channels whose delays agree to 1e-12 (relative) are grouped; the distinct
    delays come out increasing, and delays whose ``A_k`` is zero are dropped.
    Raises :class:`~quietloop._errors.DelayStructureError` unless ``D22 = 0``.
    """
    system.require_retarded("rightmost_roots")
    A = np.array(system.A, dtype=float)
    taus: list[float] = []
    mats: list[np.ndarray] = []
    for c in np.argsort(system.tau, kind="stable"):
        t = float(system.tau[c])
        term = np.outer(system.B2[:, c], system.C2[c, :])
        if taus and abs(t - taus[-1]) <= 1e-12 * t:
            mats[-1] = mats[-1] + term
        else:
            taus.append(t)
            mats.append(term)
    keep = [i for i, m in enumerate(mats) if np.any(m)]
    return A, np.array([taus[i] for i in keep]), [mats[i] for i in keep]


def _chebyshev(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev-Lobatto points ``cos(j pi / N)`` and their differentiation matrix."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.r_[2.0, np.ones(N - 1), 2.0] * (-1.0) ** np.arange(N + 1)
    dx = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dx + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _barycentric_row(x: np.ndarray, point: float) -> np.ndarray:
    """Values at ``point`` of the Lagrange basis on the Chebyshev-Lobatto points ``x``."""
    w = (-1.0) ** np.arange(x.size) * np.r_[0.5, np.ones(x.size - 2), 0.5]
    diff = point - x
    hit = np.flatnonzero(np.abs(diff) <= 4 * np.finfo(float).eps)
    if hit.size:
        return np.eye(x.size)[hit[0]]
    terms = w / diff
    return terms / terms.sum()


def generator_matrix(A: np.ndarray, tau: np.ndarray, mats: list[np.ndarray], N: int) -> np.ndarray:
    """Chebyshev collocation of the infinitesimal generator, ``(N+1) n`` square.

    The unknowns are ``phi(theta_j)``, ``theta_j = tau_max (x_j - 1) / 2`` with
    ``x_j = cos(j pi / N)`` (so ``theta_0 = 0``, ``theta_N = -tau_max``).  Block
    rows ``1..N`` are ``phi'(theta_j)`` from the differentiation matrix; block
    row 0 is the splicing condition ``phi'(0) = A phi(0) + sum_k A_k phi(-tau_k)``
    with ``phi(-tau_k)`` the barycentric interpolant of the nodal values.
    ``A`` is (n, n), ``mats`` holds the ``A_k`` of the delays ``tau`` (> 0), ``N >= 1``.
    """
    n = A.shape[0]
    tmax = float(np.max(tau))
    x, D = _chebyshev(N)
    M = np.zeros(((N + 1) * n, (N + 1) * n))
    M[n:, :] = np.kron(D[1:, :] * (2.0 / tmax), np.eye(n))
    M[:n, :n] = A
    for t, Ak in zip(tau, mats, strict=True):
        M[:n, :] += np.kron(_barycentric_row(x, 1.0 - 2.0 * t / tmax), Ak)
    return M


def _delta(lam: complex, A: np.ndarray, tau: np.ndarray, mats: list[np.ndarray]) -> tuple:
    """``Delta(lam)``, ``Delta'(lam)`` and the factors ``exp(-lam tau_k)``."""
    n = A.shape[0]
    e = np.exp(-lam * tau)
    Dl = lam * np.eye(n) - A
    Dp = np.eye(n, dtype=complex)
    for ek, tk, Ak in zip(e, tau, mats, strict=True):
        Dl = Dl - ek * Ak
        Dp = Dp + (tk * ek) * Ak
    return Dl, Dp, e


def _backward_error(lam: complex, A: np.ndarray, tau: np.ndarray, mats: list[np.ndarray],
                    norms: tuple[float, np.ndarray]) -> float:
    Dl, _, e = _delta(lam, A, tau, mats)
    smin = scipy.linalg.svdvals(Dl)[-1] if Dl.size else 0.0
    scale = abs(lam) + norms[0] + float(np.sum(norms[1] * np.abs(e)))
    return float(smin / scale) if scale > 0 else float(smin)


def _newton(lam0: complex, A: np.ndarray, tau: np.ndarray, mats: list[np.ndarray],
            tol: float) -> tuple[complex, bool]:
    """Newton on ``[Delta(l) v; c^H v - 1] = 0`` from ``lam0``; (root, step criterion met)."""
    n = A.shape[0]
    Dl, _, _ = _delta(lam0, A, tau, mats)
    v = np.linalg.svd(Dl)[2][-1].conj()  # right singular vector of sigma_min
    c = v.copy()
    lam = complex(lam0)
    real = lam.imag == 0.0
    J = np.zeros((n + 1, n + 1), dtype=complex)
    J[n, :n] = c.conj()
    F = np.zeros(n + 1, dtype=complex)
    done = False
    for _ in range(_NEWTON_MAXIT):
        Dl, Dp, _ = _delta(lam, A, tau, mats)
        J[:n, :n] = Dl
        J[:n, n] = Dp @ v
        F[:n] = Dl @ v
        F[n] = c.conj() @ v - 1.0
        try:
            step = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            return lam, False
        v = v + step[:n]
        lam = lam + complex(step[n].real if real else step[n])
        if not np.isfinite(lam):
            return lam, False
        if done:  # one polishing step after the criterion was met
            return lam, True
        done = abs(step[n]) <= tol * max(1.0, abs(lam))
    return lam, done


# ------------------------------------------------------------------ helpers
def _top(values: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` rightmost values, extended to close a split conjugate pair."""
    order = np.lexsort((-values.imag, -values.real))
    if values.size <= k:
        return order
    last, nxt = values[order[k - 1]], values[order[k]]
    return order[: k + 1] if last.imag > 0 and nxt == np.conj(last) else order[:k]


def _rel_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative distance from a point of either set to the nearest point of the other."""
    if a.size == 0 or b.size == 0:
        return 0.0 if a.size == b.size else np.inf
    d = np.abs(a[:, None] - b[None, :])
    da = np.min(d, axis=1) / np.maximum(1.0, np.abs(a))
    db = np.min(d, axis=0) / np.maximum(1.0, np.abs(b))
    return float(max(da.max(), db.max()))


def _norm_sets(A: np.ndarray, mats: list[np.ndarray]) -> list[tuple[float, np.ndarray]]:
    """``(||A||, [||A_k||])`` in the 1-, 2- and inf-norms, plain and after diagonal balancing."""
    S = np.abs(A) + sum(np.abs(m) for m in mats)
    _, (d, _) = scipy.linalg.matrix_balance(S, permute=False, separate=True)
    out = []
    for scale in (np.ones_like(d), d):
        sim = [M * scale[None, :] / scale[:, None] for M in (A, *mats)]
        for order in (1, 2, np.inf):
            norms = [float(np.linalg.norm(M, order)) for M in sim]
            out.append((norms[0], np.array(norms[1:])))
    return out


def _outer_bound(radius: float, tau: np.ndarray, norm_sets: list[tuple[float, np.ndarray]]) -> float:
    """Smallest ``s`` with ``||A|| + sum ||A_k|| e^{-s tau_k} <= radius`` over the norm sets.

    A root with ``|lambda| > radius`` then has ``Re lambda < s``: otherwise
    ``||A + sum A_k e^{-lambda tau_k}|| < |lambda|`` and ``Delta(lambda)`` would be invertible.
    """
    best = np.inf
    for a, ak in norm_sets:
        if a >= radius:
            continue

        def excess(s: float, a: float = a, ak: np.ndarray = ak) -> float:
            return a + float(np.sum(ak * np.exp(np.minimum(-s * tau, 700.0)))) - radius

        hi, lo = 1.0, -1.0
        while excess(hi) > 0:  # ends: excess -> a - radius < 0 as s -> inf
            hi *= 2.0
        while excess(lo) <= 0 and lo > -1e300:
            lo *= 2.0
        if excess(lo) <= 0:  # the delay terms are negligible: nothing outside the disk is a root
            return -np.inf
        best = min(best, scipy.optimize.brentq(excess, lo, hi, xtol=1e-12, rtol=1e-12) + 1e-9)
    return best


def _refine_all(ev: np.ndarray, radius: float, k: int, A: np.ndarray, tau: np.ndarray,
                mats: list[np.ndarray], tol: float, residual_tol: float,
                norms: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """The ``k`` rightmost refined (roots, residuals, converged) from the trusted disk, and
    whether more were available (the set was cut at ``k``)."""
    trusted = ev[np.abs(ev) <= radius]
    cand = trusted[_top(trusted, k + max(4, k // 2))]
    starts = cand[cand.imag >= 0]  # the system is real: refine one of each pair, mirror the other
    lams = np.empty(starts.size, dtype=complex)
    ok = np.zeros(starts.size, dtype=bool)
    for i, z in enumerate(starts):
        others = ev[ev != z]
        gap = float(np.min(np.abs(others - z))) if others.size else np.inf
        lam, done = _newton(complex(z), A, tau, mats, tol)
        ok[i] = done and abs(lam - z) <= 0.75 * gap  # no jump to a neighbouring root
        if ok[i] and abs(lam.imag) <= tol * max(1.0, abs(lam)):
            lam = complex(lam.real, 0.0)
        ok[i] = ok[i] and _backward_error(lam, A, tau, mats, norms) <= residual_tol
        lams[i] = lam
    # two refinements on one root (or its conjugate): the one that started closer keeps it
    kept: list[complex] = []
    for i in np.argsort(np.abs(lams - starts)):
        if ok[i] and any(min(abs(r - lams[i]), abs(np.conj(r) - lams[i])) <= tol * max(1.0, abs(r))
                         for r in kept):
            ok[i] = False
        if ok[i]:
            kept.append(lams[i])
    lams = np.where(ok, lams, starts)  # a failed refinement reports its unrefined start
    res = np.array([_backward_error(z, A, tau, mats, norms) for z in lams])
    mirror = lams.imag != 0.0
    roots = np.concatenate([lams, np.conj(lams[mirror])])
    resid = np.concatenate([res, res[mirror]])
    conv = np.concatenate([ok, ok[mirror]])
    idx = _top(roots, k)
    return roots[idx], resid[idx], conv[idx], bool(trusted.size > idx.size)


def _check(name: str, value: Any, low: float, integer: bool, fix: str) -> Any:
    ok = isinstance(value, (int, np.integer)) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not np.isfinite(value) or value < low:
        kind = "an integer" if integer else "a finite number"
        raise ParameterError(invalid(name, value, f"must be {kind} >= {low:g}", fix))
    return int(value) if integer else float(value)


def _enough(spec: RootsResult, k: int, need: str) -> bool:
    """Whether the search may stop: the abscissa, or all ``k`` roots, certified."""
    if need == "abscissa":
        return spec.abscissa_certified and len(spec) > 0
    return spec.complete and len(spec) >= k


# --------------------------------------------------------------------- API
def rightmost_roots(
    system: DelaySystem,
    k: int = 10,
    *,
    max_degree: int | None = None,
    start_degree: int = 10,
    tol: float = 1e-10,
    residual_tol: float = 1e-12,
    strict: bool = True,
) -> RootsResult:
    """The ``k`` rightmost characteristic roots of a retarded delay system.

    Parameters
    ----------
    system : DelaySystem
        The loop; its inputs are ignored (set to zero).  Needs ``D22 = 0``.
    k : int, optional
        Number of roots wanted, >= 1.  If the ``k``-th root is complex and its
        conjugate would be the ``(k+1)``-th, that conjugate is returned too, so
        the set is closed under conjugation (``k`` or ``k + 1`` roots; fewer
        only for a delay-free system with fewer than ``k`` states).
    max_degree : int, optional
        Largest Chebyshev degree ``N`` tried.  Default: the largest with an
        ``(N+1) n`` matrix of at most 2000 rows (at least 2).
    start_degree : int, optional
        First degree (>= 2); then doubled (see Notes), capped at ``max_degree``.
    tol : float, optional
        Relative agreement required between degrees, and Newton's step
        tolerance, both relative to ``max(1, |lambda|)``.
    residual_tol : float, optional
        Largest backward error (see :attr:`RootsResult.residuals`) accepted for a
        root.
    strict : bool, optional
        Raise :class:`RootSearchError` when the roots cannot be certified
        (default); with False, return the last :class:`RootsResult` instead (then
        check ``certified``/``complete``; roots whose ``converged`` flag is
        False are approximations, not verified roots).

    Returns
    -------
    RootsResult
        ``complete`` is True unless ``strict=False`` and the search failed.

    Raises
    ------
    DelayStructureError
        If ``D22`` is not zero (neutral or algebraic delay loop).
    ParameterError
        For a bad ``k``, degree or tolerance.
    RootSearchError
        If ``strict`` and the roots are not certified within ``max_degree``.

    Notes
    -----
    Convergence criterion.  For ``N = start_degree, 2 start_degree, ...`` up
    to ``max_degree``, the eigenvalues of the discretized generator inside the
    trusted disk ``|lambda| <= N / tau_max`` are sorted by real part and the
    rightmost ``k + max(4, k // 2)`` are refined by Newton.  A refinement
    counts as converged when its last step was below ``tol max(1, |lambda|)``,
    its backward error is at most ``residual_tol``, and it moved less than 0.75
    times the distance from its start to the nearest other eigenvalue (it did
    not jump to a neighbouring root); of two refinements reaching one root the
    one that started closer keeps it.  The ``k`` rightmost of these, with
    unconverged ones at their unrefined approximation, form the set ``S_N``.
    The search stops, certified, at the first ``N`` where

    1. every root of ``S_N`` converged,
    2. ``S_N`` has as many roots as the previous degree's set, and every root
       of either set lies within ``tol max(1, |lambda|)`` of a root of the
       other (so at least two degrees are always computed), and
    3. ``S_N`` has at least ``k`` roots and the norm bound for roots outside
       the disk (module docstring) lies left of all of them (``complete``).

    Once 1 and 2 hold, ``N`` jumps to the degree condition 3 needs; the search
    fails early if that exceeds ``max_degree``, or if the roots all converge
    but keep moving by more than ``tol`` (and less than 1e-6) without shrinking
    tenfold per degree: an ill-conditioned (e.g. multiple) root, which needs a
    larger ``tol``.
    A system without delays needs no discretization: its roots are ``eig(A)``
    (``degree`` 0); a system without states has an empty spectrum.
    """
    return _search(system, "complete", k=k, max_degree=max_degree, start_degree=start_degree,
                   tol=tol, residual_tol=residual_tol, strict=strict)


def spectral_abscissa(system: DelaySystem, **kw: Any) -> float:
    """Largest real part of the characteristic roots, 1/s.

    Stops as soon as the rightmost root is certified (conditions 1 and 2 of
    :func:`rightmost_roots`, and the norm bound left of that root), which
    usually needs a smaller degree than certifying ``k`` roots.

    Parameters
    ----------
    system : DelaySystem
        A retarded system.
    **kw
        Keyword arguments of :func:`rightmost_roots` (default ``k=4`` here:
        refining a few roots beyond the rightmost pair makes condition 2 robust).

    Returns
    -------
    float
        ``-inf`` for a system without states.

    Raises
    ------
    RootSearchError, DelayStructureError, ParameterError
        As :func:`rightmost_roots`.
    """
    kw.setdefault("k", 4)
    return _search(system, "abscissa", **kw).abscissa


def _search(system: DelaySystem, need: str, *, k: int = 10, max_degree: int | None = None,
            start_degree: int = 10, tol: float = 1e-10, residual_tol: float = 1e-12,
            strict: bool = True) -> RootsResult:
    if not isinstance(system, DelaySystem):
        raise ParameterError(invalid("system", type(system).__name__, "is not a DelaySystem",
                                     "pass a quietloop.DelaySystem (e.g. Scenario.loop())"))
    k = _check("k", k, 1, True, "ask for at least one root, e.g. k=10")
    tol = _check("tol", tol, 0.0, False, "use e.g. 1e-10")
    residual_tol = _check("residual_tol", residual_tol, 0.0, False, "use e.g. 1e-12")
    start_degree = _check("start_degree", start_degree, 2, True, "use e.g. 10")
    A, tau, mats = delay_matrices(system)
    n = A.shape[0]
    default_max = max(2, MAX_MATRIX_SIZE // max(n, 1) - 1)
    max_degree = default_max if max_degree is None else _check(
        "max_degree", max_degree, 2, True, f"use e.g. {default_max} (matrix <= 2000 rows)")
    if n == 0:
        return RootsResult(np.zeros(0), np.zeros(0), np.zeros(0, bool), 0)
    norms = (float(np.linalg.norm(A, 2)), np.array([np.linalg.norm(m, 2) for m in mats]))
    if tau.size == 0:
        ev = np.linalg.eigvals(A)
        idx = _top(ev, k)
        res = np.array([_backward_error(z, A, tau, mats, norms) for z in ev[idx]])
        bound = float(np.min(ev[idx].real)) if idx.size < n else -np.inf
        return RootsResult(ev[idx], res, np.ones(idx.size, bool), 0, bound=bound)
    norm_sets = _norm_sets(A, mats)
    N = min(start_degree, max_degree)
    prev: np.ndarray | None = None
    history: list[tuple[int, float, bool]] = []
    extra = ""  # why the search stopped before max_degree
    with np.errstate(over="ignore", invalid="ignore"):  # Newton may wander far left
        while True:
            radius = N / float(np.max(tau))
            ev = scipy.linalg.eigvals(generator_matrix(A, tau, mats, N), check_finite=False)
            roots, res, conv, cut = _refine_all(ev, radius, k, A, tau, mats, tol, residual_tol, norms)
            bound = _outer_bound(radius, tau, norm_sets)
            if cut and roots.size:
                bound = max(bound, float(np.min(roots.real)))
            moved = np.inf if prev is None else _rel_distance(roots, prev)
            steady = prev is not None and bool(np.all(conv)) and roots.size == prev.size
            ok = steady and moved <= tol
            spec = RootsResult(roots, res, conv, N, certified=ok, movement=moved, radius=radius,
                            bound=bound)
            if _enough(spec, k, need) or N >= max_degree:
                break
            # the same roots, moving by about sqrt(eps) from degree to degree and no longer
            # shrinking: ill-conditioned roots (Newton may fail to meet residual_tol at a double
            # root, as it does with numpy 1.26 here, so convergence of each is not required)
            same = prev is not None and roots.size == prev.size
            if same and len(history) > 1 and history[-1][2] and tol < moved < 1e-6 \
                    and moved >= 0.1 * history[-1][1]:
                extra = (f"; the roots keep moving by ~{moved:.2g} from degree to degree: they "
                         f"are ill-conditioned (e.g. a multiple root), so pass tol >= {10 * moved:.1g}")
                break
            history.append((N, moved, same))
            nxt = min(2 * N, max_degree)
            if ok and roots.size and (need == "abscissa" or roots.size >= k):
                # only the norm bound is missing: go straight to the degree whose disk it needs
                edge = spec.abscissa if need == "abscissa" else float(np.min(roots.real))
                rho = min(a + float(np.sum(ak * np.exp(-edge * tau))) for a, ak in norm_sets)
                needed = float(np.ceil(1.05 * rho * float(np.max(tau))))
                if not needed <= max_degree:
                    extra = (f"; the roots found agree, but excluding further roots right of Re = "
                             f"{edge:.4g} needs degree N = {needed:.3g} > max_degree (roots outside "
                             f"the disk are now excluded only right of Re = {spec.bound:.4g})")
                    break
                nxt = max(N + 1, int(needed))
            prev = roots
            N = nxt
    if strict and not _enough(spec, k, need):
        raise RootSearchError(
            _failure_message(system, k, spec, history, (tol, residual_tol, max_degree), need, extra),
            spec)
    return spec


def _failure_message(system: DelaySystem, k: int, spec: RootsResult, history: list, limits: tuple,
                     need: str, extra: str) -> str:
    tol, residual_tol, max_degree = limits
    N, n = spec.degree, system.n_states
    what = "rightmost root" if need == "abscissa" else f"{k} rightmost roots"
    bad = int(np.sum(~spec.converged))
    worst = float(np.max(spec.residuals)) if len(spec) else float("nan")
    steps = [f"{m:.3g} at N={d}" for d, m, _ in (history + [(N, spec.movement, True)] * bool(history))[1:]]
    moves = ", ".join(steps) or "not measured (one degree only)"
    text = (
        f"rightmost_roots: the {what} of system {system.name!r} could not be certified (last "
        f"degree N={N}, a {(N + 1) * n}x{(N + 1) * n} matrix; max_degree {max_degree}): {bad} of "
        f"{len(spec)} Newton refinement(s) failed, largest backward error {worst:.3g} "
        f"(residual_tol {residual_tol:.3g}); relative movement of the roots from the previous "
        f"degree {moves} (tol {tol:.3g}); {len(spec)} root(s) of {k} wanted found in the trusted "
        f"disk |lambda| <= {spec.radius:.4g}{extra}. Fix: raise max_degree (or start_degree), ask "
        "for fewer roots (k), or pass strict=False to get the uncertified RootsResult."
    )
    return text
