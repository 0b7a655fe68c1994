"""An independent check of the stability of one closed loop, for the tests (no ``quietloop.analysis``).

Two methods that share nothing but the plant and the law they are given:

**A. the argument principle on the characteristic quasi-polynomial, built from the equations.**
With ``Q z = k R u``, the filter ``yhat = y / Phi(s)``, ``Phi = prod_j (mu sigma_j s + 1)``, the
delayed differences ``ybar_i = ((1 - e^{-sh}) / h)^i yhat`` and ``u = -alpha sum_i d_i ybar_i``,

.. math::  p(s) = Q(s) Phi(s) + alpha k R(s) sum_i d_i ((1 - e^{-sh}) / h)^i
               = sum_j P_j(s) e^{-j h s}.

Its principal term is ``mu^r prod sigma_j s^(n+r)``, delay-free, and every delayed term has a
lower degree in ``s`` (degree ``m < n + r``): a retarded quasi-polynomial.  On ``Re s >= 0``
``|e^{-sh}| <= 1``, so ``|p(s)/lead - s^N| <= sum_j B_j |s|^j`` with ``B_j`` the sums of the
moduli of the coefficients of ``s^j``; no zero lies outside the Cauchy radius ``rho`` of
``x^N = sum B_j x^j``, and on the half circle of radius ``Omega = 2 rho`` the relative error of the
principal term is at most 1/2.  The count of zeros in ``Re s > 0`` is then

.. math::  Z = (N pi + 2 arg(p(j Omega) / (lead (j Omega)^N)) - 2 Delta_{[0, Omega]} arg p(j w)) / (2 pi),

with the phase change along ``[0, Omega]`` followed on a grid refined until no step turns the
phase by more than 0.5 rad.

**B. the rightmost roots of the library's own closed loop.**  ``quietloop._model._control.closed_loop``
gives ``x' = A x + B2 v``, ``v_i(t) = C2_i x(t - tau_i)`` (``D22 = 0``), i.e.
``x' = A0 x + sum_k A_k x(t - tau_k)``.  Its infinitesimal generator is discretised on Chebyshev
nodes of ``[-tau_max, 0]`` (Breda, Maset and Vermiglio); the rightmost eigenvalues are refined
by Newton's method on ``det(sI - A0 - sum_k A_k e^{-s tau_k})`` (``f'/f = tr(M^-1 M')``) and kept
only where Newton converges.

:func:`check_member` runs both and raises :class:`OracleDisagreement` unless method A finds no
zero in the right half-plane exactly when method B's abscissa is negative.
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from quietloop._model._control import OutputFeedback, closed_loop
from quietloop._model._plant import Plant
from quietloop._systems._systems import DelaySystem

__all__ = [
    "DelayEquation",
    "Member",
    "OracleDisagreement",
    "QuasiPolynomial",
    "check_member",
    "delay_equation",
    "dense_verdict",
    "grid_points",
    "loop_quasipolynomial",
    "rhp_zero_count",
    "rightmost_roots",
    "verdict_at",
]


class OracleDisagreement(AssertionError):
    """The two methods disagree about one member (a bug in one of them, or a root on the axis)."""


# ============================================================== method A: the quasi-polynomial
@dataclass(frozen=True)
class QuasiPolynomial:
    """``p(s) = sum_k P_k(s) e^{-s tau_k}``: ``terms`` are ``(tau_k, coefficients, highest first)``.

    The first term must have ``tau = 0`` and carry the principal term ``lead s^N`` of the highest
    degree; every delayed term must have a lower degree (a retarded quasi-polynomial).
    """

    terms: tuple[tuple[float, np.ndarray], ...]

    def __post_init__(self) -> None:
        clean = tuple((float(t), np.trim_zeros(np.asarray(c, dtype=float), "f")) for t, c in self.terms)
        object.__setattr__(self, "terms", clean)
        tau0, c0 = clean[0]
        if tau0 != 0.0 or c0.size == 0:
            raise ValueError("the first term must be delay-free and nonzero")
        if any(t <= 0 for t, _ in clean[1:]):
            raise ValueError("delays of the other terms must be > 0")
        if any(c.size >= c0.size for _, c in clean[1:]):
            raise ValueError("not retarded: a delayed term has the degree of the principal term")

    @property
    def degree(self) -> int:
        """``N``, the degree of the principal term."""
        return self.terms[0][1].size - 1

    @property
    def lead(self) -> float:
        """The coefficient of ``s^N``."""
        return float(self.terms[0][1][0])

    def __call__(self, s: np.ndarray | complex) -> np.ndarray:
        s = np.asarray(s, dtype=complex)
        return sum(np.polyval(c, s) * (np.exp(-t * s) if t else 1.0) for t, c in self.terms)

    def cauchy_radius(self) -> float:
        """Every zero with ``Re s >= 0`` has ``|s| <= rho`` (see the module docstring).

        ``rho`` is the positive root of ``sum_j B_j x^(j - N) = 1`` (the left side decreases in
        ``x``), found by bisection between 0 and Cauchy's ``max(1, sum_j B_j)``.
        """
        N = self.degree
        B = np.zeros(N)  # B[j]: bound on the coefficient of s^j over Re s >= 0
        for _, c in self.terms:
            for j, cj in enumerate(c[::-1]):
                if j < N:
                    B[j] += abs(cj)
        B /= abs(self.lead)
        if not np.any(B):
            return 1.0
        powers = np.arange(N) - N

        def excess(x: float) -> float:
            return float(np.sum(B * x**powers)) - 1.0

        lo, hi = 0.0, max(1.0, float(B.sum()))
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if excess(mid) > 0 else (lo, mid)
            if hi - lo <= 1e-12 * hi:
                break
        return max(hi, 1e-3)


def loop_quasipolynomial(plant: Plant, law: OutputFeedback) -> QuasiPolynomial:
    """The characteristic quasi-polynomial of plant + filter + delayed differences + law.

    Built from the equations (see the module docstring), not from the library's interconnection.
    """
    est = law.estimator
    if type(est).__name__ != "DelayedDifferences":
        raise TypeError(f"the oracle models delayed differences only, not {type(est).__name__}")
    h = float(est.h)
    Phi = np.ones(1)
    if law.filter is not None:
        for sig in law.filter.sigma:
            Phi = np.polymul(Phi, [law.filter.mu * sig, 1.0])
    # sum_i d_i ((1 - z)/h)^i as a polynomial in z = e^{-sh}, ascending powers
    diff = np.zeros(len(law.d))
    power = np.ones(1)  # ((1 - z)/h)^i, ascending in z
    for i, d in enumerate(law.d):
        if i:
            power = np.convolve(power, np.array([1.0, -1.0]) / h)
        diff[: power.size] += d * power
    kR = law.alpha * plant.k * np.asarray(plant.R, dtype=float)
    head = np.polyadd(np.polymul(plant.Q, Phi), diff[0] * kR)
    terms = [(0.0, head)] + [(j * h, diff[j] * kR) for j in range(1, diff.size) if diff[j] != 0]
    return QuasiPolynomial(tuple(terms))


def _phase_change(p: QuasiPolynomial, omega_max: float, tau_max: float) -> tuple[float, float]:
    """The continuous change of ``arg p(jw)`` over ``[0, omega_max]`` and ``min |p(jw)|/scale``."""
    base = max(4096, math.ceil(omega_max * max(tau_max, 1.0 / omega_max) * 8.0))
    base = min(base, 400_000)
    w = np.unique(np.concatenate([
        np.linspace(0.0, omega_max, base),
        np.geomspace(omega_max * 1e-7, omega_max, 2048),
    ]))
    val = p(1j * w)
    if np.any(val == 0):
        raise OracleDisagreement(f"p vanishes on the imaginary axis at w = {w[val == 0][0]:g}")
    for _ in range(40):
        step = np.angle(val[1:] / val[:-1])
        bad = np.flatnonzero(np.abs(step) > 0.5)
        if bad.size == 0:
            break
        mids = 0.5 * (w[bad] + w[bad + 1])
        if np.any(np.diff(w)[bad] < 1e-13 * omega_max):
            break  # a zero on (or at rounding distance from) the axis: reported by the minimum
        w = np.insert(w, bad + 1, mids)
        val = np.insert(val, bad + 1, p(1j * mids))
    else:
        raise OracleDisagreement("the phase of p(jw) did not resolve in 40 refinements")
    step = np.angle(val[1:] / val[:-1])
    scale = sum(np.polyval(np.abs(c), w) for _, c in p.terms)  # the terms' moduli, summed
    return float(np.sum(step)), float(np.min(np.abs(val) / scale))


def rhp_zero_count(p: QuasiPolynomial) -> tuple[int, float]:
    """Method A: the number of zeros of ``p`` in ``Re s > 0``, and how close one is to the axis.

    Returns
    -------
    (int, float)
        The count and ``min_w |p(jw)| / sum_k sum_i |c_ki| w^i`` on the grid (1 at most; tiny
        means cancellation, a zero on or next to the imaginary axis, where the count is not to be
        trusted).
    """
    N = p.degree
    omega = 2.0 * p.cauchy_radius()
    tau_max = max((t for t, _ in p.terms), default=0.0)
    change, closest = _phase_change(p, omega, tau_max)
    end = float(np.angle(p(1j * omega) / (p.lead * (1j * omega) ** N)))
    z = (N * math.pi + 2.0 * end - 2.0 * change) / (2.0 * math.pi)
    count = round(z)
    if abs(z - count) > 1e-6:
        raise OracleDisagreement(f"the argument count {z} is not an integer")
    return count, closest


# =============================================================== method B: the delay equation
@dataclass(frozen=True)
class DelayEquation:
    """``x' = A0 x + sum_k A_k x(t - tau_k)``: ``delayed`` is ``((tau_k, A_k), ...)``."""

    A0: np.ndarray
    delayed: tuple[tuple[float, np.ndarray], ...] = ()

    @property
    def tau_max(self) -> float:
        return max((t for t, _ in self.delayed), default=0.0)

    def matrix(self, s: complex) -> tuple[np.ndarray, np.ndarray]:
        """``M(s) = sI - A0 - sum_k A_k e^{-s tau_k}`` and ``M'(s)``."""
        n = self.A0.shape[0]
        M = s * np.eye(n) - self.A0
        dM = np.eye(n, dtype=complex)
        for t, Ak in self.delayed:
            e = np.exp(-s * t)
            M = M - Ak * e
            dM = dM + t * Ak * e
        return M, dM

    def characteristic(self, s: complex) -> complex:
        """``det M(s)``."""
        return complex(np.linalg.det(self.matrix(s)[0]))


def delay_equation(loop: DelaySystem) -> DelayEquation:
    """The free loop (inputs zero) of a retarded :class:`DelaySystem` as a :class:`DelayEquation`."""
    if np.any(loop.D22):
        raise ValueError("the loop is not retarded (D22 != 0)")
    groups: dict[float, np.ndarray] = {}
    for i, t in enumerate(loop.tau.tolist()):
        key = next((g for g in groups if abs(g - t) <= 1e-12 * max(1.0, t)), t)
        term = np.outer(loop.B2[:, i], loop.C2[i, :])
        groups[key] = groups[key] + term if key in groups else term
    delayed = tuple(sorted((t, A) for t, A in groups.items() if np.any(A)))
    return DelayEquation(np.array(loop.A, dtype=float), delayed)


def _cheb(M: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points ``x_j = cos(j pi / M)`` and the differentiation matrix (Trefethen)."""
    x = np.cos(np.pi * np.arange(M + 1) / M)
    c = np.ones(M + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(M + 1)
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(M + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _lagrange_row(nodes: np.ndarray, at: float) -> np.ndarray:
    """Values at ``at`` of the Lagrange basis on ``nodes`` (barycentric, Chebyshev weights)."""
    M = nodes.size - 1
    w = (-1.0) ** np.arange(M + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    diff = at - nodes
    hit = np.flatnonzero(np.abs(diff) < 1e-14 * max(1.0, abs(at)))
    if hit.size:
        row = np.zeros(M + 1)
        row[hit[0]] = 1.0
        return row
    q = w / diff
    return q / q.sum()


def generator_eigenvalues(eq: DelayEquation, M: int = 24) -> np.ndarray:
    """Eigenvalues of the pseudospectral discretisation of the generator (degree ``M``)."""
    n = eq.A0.shape[0]
    if not eq.delayed:
        return np.linalg.eigvals(eq.A0)
    tau = eq.tau_max
    x, D = _cheb(M)
    theta = 0.5 * tau * (x - 1.0)  # theta_0 = 0, theta_M = -tau
    Dth = D * (2.0 / tau)
    big = np.kron(Dth, np.eye(n))
    top = np.zeros((n, n * (M + 1)))
    top[:, :n] += eq.A0
    for t, Ak in eq.delayed:
        top += np.kron(_lagrange_row(theta, -t)[None, :], Ak)
    big[:n, :] = top
    return np.linalg.eigvals(big)


def _newton(eq: DelayEquation, s0: complex, iterations: int = 40) -> complex | None:
    s = complex(s0)
    for _ in range(iterations):
        M, dM = eq.matrix(s)
        try:
            trace = np.trace(np.linalg.solve(M, dM))
        except np.linalg.LinAlgError:
            return s  # M singular: s is a root to working precision
        if trace == 0 or not np.isfinite(trace):
            return None
        step = 1.0 / trace
        s -= step
        if abs(step) <= 1e-12 * max(1.0, abs(s)):
            return s
    return None


def rightmost_roots(eq: DelayEquation, M: int = 24, keep: int = 12) -> np.ndarray:
    """Method B: the rightmost characteristic roots, Newton-refined and deduplicated.

    Parameters
    ----------
    eq : DelayEquation
    M : int
        Degree of the Chebyshev discretisation.
    keep : int
        How many of the rightmost eigenvalues (upper half-plane) to refine.

    Returns
    -------
    ndarray of complex
        Roots with ``Im >= 0``, rightmost first.
    """
    lam = generator_eigenvalues(eq, M)
    if not eq.delayed:
        out = lam[lam.imag >= -1e-12]
        return out[np.argsort(-out.real)]
    up = lam[lam.imag >= -1e-9]
    start = up[np.argsort(-up.real)][:keep]
    roots: list[complex] = []
    for s0 in start:
        s = _newton(eq, s0)
        if s is None or abs(s - s0) > 0.1 * (1.0 + abs(s0)):
            continue  # diverged, or jumped far: that eigenvalue was not a good approximation
        s = complex(s.real, abs(s.imag))
        if all(abs(s - r) > 1e-7 * (1.0 + abs(s)) for r in roots):
            roots.append(s)
    out = np.array(roots, dtype=complex)
    return out[np.argsort(-out.real)] if out.size else out


# ================================================================ one member, and a dense grid
@dataclass(frozen=True)
class Member:
    """The oracle's verdict on one closed loop."""

    rhp_zeros: int  # method A
    abscissa: float  # method B: the real part of the rightmost root
    rightmost: complex
    axis_distance: float  # method A's min |p(jw)| relative to the moduli of its terms

    @property
    def stable(self) -> bool:
        """No zero in ``Re s > 0`` (method A) and the rightmost root left of the axis (method B)."""
        return self.rhp_zeros == 0 and self.abscissa < 0


def check_member(plant: Plant, law: OutputFeedback, M: int = 24) -> Member:
    """Both methods on the loop of ``plant`` and ``law``; raises if they disagree.

    Raises
    ------
    OracleDisagreement
        If method A's count is 0 while method B finds a root with ``Re > 0`` (or the reverse), or
        if method B finds no root at all.
    """
    with _one_blas_thread():
        return _check_member(plant, law, M)


def _check_member(plant: Plant, law: OutputFeedback, M: int) -> Member:
    count, closest = rhp_zero_count(loop_quasipolynomial(plant, law))
    roots = rightmost_roots(delay_equation(closed_loop(plant, law)), M=M)
    if roots.size == 0:
        raise OracleDisagreement("method B found no root (no eigenvalue refined)")
    top = complex(roots[0])
    n_right = int(np.sum(np.where(np.abs(roots.imag) > 1e-9, 2, 1) * (roots.real > 0)))
    tiny = closest < 1e-9 or abs(top.real) < 1e-9
    if not tiny and ((count == 0) != (top.real < 0) or (count and n_right != count)):
        raise OracleDisagreement(
            f"argument count {count} but rightmost roots {roots[:4]} ({n_right} right of the axis)")
    return Member(count, top.real, top, closest)


def grid_points(scenario, points_per_axis: int) -> list[dict[str, float]]:
    """A tensor grid of the scenario's box (``points_per_axis`` per parameter, vertices included)."""
    box = scenario.box
    axes = [np.unique(np.concatenate([np.linspace(lo, hi, points_per_axis), [lo, hi]]))
            for lo, hi in zip(box.lower, box.upper, strict=True)]
    return [dict(zip(box.names, map(float, p), strict=True)) for p in itertools.product(*axes)]


def dense_verdict(scenario, points_per_axis: int = 5, M: int = 24
                  ) -> tuple[bool, dict[str, float], float]:
    """The oracle on a dense grid of the scenario's box.

    Parameters
    ----------
    scenario : quietloop Scenario
        With a ``box`` (physical or coefficient) and a delayed-differences law.
    points_per_axis : int
        Grid points per uncertain parameter (the vertices are always among them).
    M : int
        Degree of method B's discretisation.

    Returns
    -------
    (bool, dict, float)
        Whether every grid member is stable (method A: no zero in ``Re s > 0``; method B agreeing),
        the grid point with the rightmost root, and that root's real part.
    """
    worst: tuple[float, dict[str, float]] = (-math.inf, {})
    stable = True
    with _one_blas_thread():
        for point in grid_points(scenario, points_per_axis):
            member = _check_member(scenario.box.plant_at(point), scenario.law, M)
            stable &= member.stable
            if member.abscissa > worst[0]:
                worst = (member.abscissa, point)
    return stable, worst[1], worst[0]


def verdict_at(scenario, point: Mapping[str, float] | Sequence[float], M: int = 24) -> Member:
    """:func:`check_member` at one point of the scenario's box."""
    return check_member(scenario.box.plant_at(point), scenario.law, M=M)


def _one_blas_thread():
    """One BLAS thread: the matrices are small, and threads only fight over the cores (4x slower
    on two cores)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a declared dependency
        return contextlib.nullcontext()
    return threadpool_limits(1)
