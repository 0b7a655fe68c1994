"""Looking for the unstable member: a float search over the box, then a proved root.

Before a certificate says "inconclusive" it looks for a member of the box that is not stable
(as MATLAB's ``robstab`` does):

1. the vertices of the box (at most :data:`MAX_VERTICES`), the reference point and a seeded
   Sobol sample (:func:`scipy.stats.qmc.Sobol`), every point's rightmost zero located by
   the argument principle on a shared frequency grid (bisection on the line ``Re = x``, all
   points at once);
2. a local search (Nelder-Mead, clipped to the box) on the rightmost zero from the worst
   points;
3. the worst member's zero refined by Newton and **proved** in ball arithmetic (Krawczyk's test,
   :func:`~quietloop.analysis._characteristic._exclusion.proved_root`) on that member's exact characteristic
   function: a witness is a member with a proved zero, never a float verdict.

The member's characteristic function is ``chi(lambda; p) = Q_p(lambda) a(lambda) - (k R)_p(lambda)
N(lambda)`` with the plant's coefficients at ``p`` (any expressions, quotients included) and the
controller's exact ``a`` and ``N``
(:func:`~quietloop.analysis._characteristic._quasipoly.controller_polynomials`);
for the proof it is multiplied by the common denominator ``d(p) > 0`` (same zeros), in exact
rationals.  The search is a search: it can miss a small unstable region, which the subdivision
of :mod:`~quietloop.analysis._certificate._subdivision` then decides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from flint import fmpq, fmpq_poly
from scipy.optimize import minimize

from ..._model import OutputFeedback, ParameterBox
from .._characteristic._exclusion import proved_root, winding_count
from .._characteristic._family import CharacteristicFamily
from .._characteristic._float_margin import search_cutoff
from .._characteristic._quasipoly import QuasiPolynomial, controller_polynomials
from .._gains._member_gain import member_cloud
from ._witness import Witness

__all__ = ["MemberSearch", "member_values", "prove_member_root", "scale_of", "search_members"]

#: vertices enumerated at most (2^12); past that the Sobol points stand in for them
MAX_VERTICES = 4096
#: points evaluated at once on the shared grid (memory: points x grid complex numbers)
CHUNK = 32


@dataclass(frozen=True)
class MemberSearch:
    """What the search found: the worst member and, where it is unstable, a proved witness.

    Attributes
    ----------
    params : dict of str to float
        The worst member found (largest rightmost zero).
    abscissa : float
        Its rightmost zero's real part (float), 1/s.
    root : (float, float) or None
        The zero, refined (real, imaginary).
    root_radius : float or None
        Half-side of the square about ``root`` that holds a zero of that member, proved in ball
        arithmetic; None when the proof did not succeed.
    scale : float
        The smallest scale of the box about the reference that holds ``params``.
    points : int
        Members evaluated (vertices, samples, local search).
    """

    params: dict[str, float]
    abscissa: float
    root: tuple[float, float] | None
    root_radius: float | None
    scale: float
    points: int

    @property
    def proved(self) -> bool:
        """True when the zero near ``root`` is proved."""
        return self.root_radius is not None

    def right_of(self, beta: float) -> bool:
        """True when a zero of the member is proved right of ``-beta`` (a witness there)."""
        return self.proved and self.root[0] - self.root_radius > -beta

    def witness(self, found_by: str | None = None) -> Witness:
        """This member as the witness of a certificate (meant for a :attr:`proved` zero).

        Parameters
        ----------
        found_by : str, optional
            How it was found (default ``"search over N members"``).

        Returns
        -------
        Witness
        """
        return Witness(params=dict(self.params),
                       root=None if self.root is None else complex(*self.root),
                       scale=self.scale, root_radius=self.root_radius,
                       proved=self.proved, abscissa=None,
                       found_by=found_by or f"search over {self.points} members")


class _Members:
    """Float values of ``chi(lambda; p)`` for many points ``p`` at once."""

    def __init__(self, box: ParameterBox, law: OutputFeedback) -> None:
        self.box = box
        a, N = controller_polynomials(law)
        self.a_asc = np.array([float(c) for c in a.coeffs()])
        self.N = N
        self.a_exact, self.N_exact = a, N

    def coefficients(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Q`` (P, n+1) and ``k R`` (P, m+1), ascending powers, at each point."""
        Qs, KRs = [], []
        for p in points:
            plant = self.box.plant_at(p)
            Qs.append(np.asarray(plant.Q, dtype=float)[::-1])
            KRs.append(plant.k * np.asarray(plant.R, dtype=float)[::-1])
        return np.array(Qs), np.array(KRs)

    def values(self, Q: np.ndarray, KR: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``chi`` at every point (rows) and every ``s`` (columns)."""
        av = np.polynomial.polynomial.polyval(s, self.a_asc)
        Nv = self.N(s)
        return (np.polynomial.polynomial.polyval(s, Q.T) * av
                - np.polynomial.polynomial.polyval(s, KR.T) * Nv)

    def derivative(self, Q: np.ndarray, KR: np.ndarray, s: complex, h: float = 1e-6) -> complex:
        """``d chi / d lambda`` of one member at ``s`` (central difference, for Newton)."""
        step = h * max(1.0, abs(s))
        hi = self.values(Q[None], KR[None], np.array([s + step]))[0, 0]
        lo = self.values(Q[None], KR[None], np.array([s - step]))[0, 0]
        return (hi - lo) / (2 * step)


def member_values(box: ParameterBox, law: OutputFeedback) -> _Members:
    """The float evaluator of the members' characteristic functions (``coefficients``, ``values``)."""
    return _Members(box, law)


def _count_right(members: _Members, Q: np.ndarray, KR: np.ndarray, x: np.ndarray,
                 fam: CharacteristicFamily, top: float, grid: np.ndarray) -> np.ndarray:
    """Zeros of each member right of ``Re = x[i]`` (argument principle on the half-disc).

    :func:`~quietloop.analysis._characteristic._exclusion.winding_count` for each member: the principal term's
    share of the arc ``N (pi + 2 theta) / 2 pi`` plus the phase left at the top, less the phase
    change up the line (every member's coefficients are real: conjugate symmetry).
    """
    out = np.empty(len(x))
    for lo in range(0, len(x), CHUNK):
        sl = slice(lo, lo + CHUNK)
        s = x[sl, None] + 1j * grid[None, :]
        av = np.polynomial.polynomial.polyval(s, members.a_asc)
        Nv = members.N(s.ravel()).reshape(s.shape)
        q = np.stack([np.polynomial.polynomial.polyval(s[i], Q[sl][i]) for i in range(s.shape[0])])
        kr = np.stack([np.polynomial.polynomial.polyval(s[i], KR[sl][i])
                       for i in range(s.shape[0])])
        c = q * av - kr * Nv
        with np.errstate(invalid="ignore", divide="ignore"):
            turn = np.sum(np.angle(c[:, 1:] / c[:, :-1]), axis=1)
        # the count of the certificate's reference member, per member (its principal coefficient
        # Q's 1 times a's, positive: the phase at the top is taken against lambda^N alone)
        for i, xi in enumerate(x[sl]):
            out[lo + i] = winding_count(fam, -xi, math.hypot(top, xi), turn[i], complex(c[i, -1]))
    return np.where(np.isfinite(out), out, 1.0)  # a zero on the grid: counted as found


#: how far right of the floor the bisection looks, 1/s (a zero further right counts as there)
REACH = 8.0


def _abscissae(members: _Members, points: np.ndarray, fam: CharacteristicFamily, floor: float,
               top: float, steps: int = 13) -> np.ndarray:
    """Each point's rightmost zero's real part, bisected in ``[floor, floor + REACH]``.

    ``floor`` where no zero lies right of it; ``floor + REACH`` where one lies further right.
    """
    Q, KR = members.coefficients(points)
    grid = fam.frequency_grid(top)
    lo = np.full(len(points), floor)
    hi = np.full(len(points), floor + REACH)
    has = _count_right(members, Q, KR, lo, fam, top, grid) >= 0.5
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        right = _count_right(members, Q, KR, mid, fam, top, grid) >= 0.5
        lo, hi = np.where(right, mid, lo), np.where(right, hi, mid)
    return np.where(has, 0.5 * (lo + hi), floor)


def _newton(members: _Members, point: np.ndarray, s0: complex, iters: int = 60) -> complex | None:
    Q, KR = members.coefficients(point[None])
    s = complex(s0)
    for _ in range(iters):
        f = members.values(Q, KR, np.array([s]))[0, 0]
        d = members.derivative(Q[0], KR[0], s)
        if d == 0 or not np.isfinite(f):
            return None
        step = f / d
        s -= step
        if abs(step) <= 1e-14 * max(1.0, abs(s)):
            return s
    # the steps stall at rounding level (a difference derivative, a chi whose terms are ~1e14):
    # accept a residual small against the size of chi's two terms there; Krawczyk then decides
    return s if abs(members.values(Q, KR, np.array([s]))[0, 0]) <= 1e-9 * _size(members, Q, KR, s) \
        else None


def _size(members: _Members, Q: np.ndarray, KR: np.ndarray, s: complex) -> float:
    """``|Q a| + |k R N|`` of one member at ``s``: the scale rounding in ``chi`` is relative to."""
    z = np.array([s])
    av = np.polynomial.polynomial.polyval(z, members.a_asc)[0]
    return float(abs(np.polynomial.polynomial.polyval(z, Q[0]) * av)[0]
                 + abs(np.polynomial.polynomial.polyval(z, KR[0]) * members.N(z))[0])


def _locate(members: _Members, point: np.ndarray, x: float, top: float,
            fam: CharacteristicFamily) -> complex | None:
    """The zero near ``Re = x`` of one member: Newton from the deepest dips of ``|chi|`` there."""
    Q, KR = members.coefficients(point[None])
    w = fam.frequency_grid(top)
    c = members.values(Q, KR, x + 1j * w)[0]
    mag = np.abs(c)
    dips = np.flatnonzero((mag[1:-1] <= mag[:-2]) & (mag[1:-1] <= mag[2:])) + 1
    dips = np.union1d(dips, [0, int(np.argmin(mag))])  # a real zero dips at omega = 0
    best = None
    for j in dips[np.argsort(mag[dips])[:8]]:
        s = _newton(members, point, complex(x, w[j]))
        if s is not None and (best is None or s.real > best.real):
            best = s
    return best


def _exact_member(box: ParameterBox, members: _Members, params: np.ndarray) -> QuasiPolynomial:
    """``d(p) chi(lambda; p)`` in exact rationals (the point's floats taken exactly)."""
    cleared = box.cleared_coefficients()
    point = [Fraction(float(v)) for v in params]

    def at(poly: dict) -> fmpq:
        total = Fraction(0)
        for mono, c in poly.items():
            term = c
            for v, e in zip(point, mono, strict=True):
                term *= v ** e
            total += term
        return fmpq(total.numerator, total.denominator)

    if cleared is not None:
        q = fmpq_poly([at(p) for p in cleared.Q])
        kr = fmpq_poly([at(p) for p in cleared.kR])
    else:  # not rational: the plant's float coefficients, exactly as floats
        plant = box.plant_at(params)
        q = fmpq_poly([fmpq(*Fraction(float(c)).as_integer_ratio()) for c in plant.Q[::-1]])
        kr = fmpq_poly([fmpq(*Fraction(float(plant.k * c)).as_integer_ratio())
                        for c in plant.R[::-1]])
    return QuasiPolynomial.from_terms({0.0: q * members.a_exact}) + members.N_exact.times(kr).scaled(-1)


def _prove(box: ParameterBox, members: _Members, params: np.ndarray, root: complex,
           order: int) -> float | None:
    """Krawczyk on the exact member: the half-side of a square about ``root`` holding a zero."""
    qp = _exact_member(box, members, params)
    fam = CharacteristicFamily(nominal=qp, generators=(), names=(), w_minus=np.zeros(0),
                               w_plus=np.zeros(0), nonlinear=(), nonlinear_names=(),
                               reference={}, order=order)
    return proved_root(fam, {}, root, None)


def prove_member_root(box: ParameterBox, members: _Members, point: np.ndarray, abscissa: float,
                      fam: CharacteristicFamily) -> tuple[complex, float] | None:
    """A zero of the member at ``point`` near ``Re = abscissa``, proved: ``(root, radius)`` or None.

    Parameters
    ----------
    box : ParameterBox
    members : _Members
        From :func:`member_values`.
    point : ndarray
        The member, in the box's name order.
    abscissa : float
        Where its rightmost zero lies (e.g. a numerical spectral abscissa), 1/s.
    fam : CharacteristicFamily
        The box's family (its order, its frequency grid and float cutoff).
    """
    top = math.sqrt(max(search_cutoff(fam, 1.0, -abscissa) ** 2 - abscissa**2, 1.0))
    if not math.isfinite(top):
        return None
    root, radius = _locate_and_prove(box, members, np.asarray(point, dtype=float), abscissa,
                                     top, fam)
    return None if radius is None else (root, radius)


def _locate_and_prove(box: ParameterBox, members: _Members, point: np.ndarray, abscissa: float,
                      top: float, fam: CharacteristicFamily
                      ) -> tuple[complex | None, float | None]:
    """The zero near ``Re = abscissa`` (Newton from the dips just left of it) and the half-side of
    the square about it where a zero is proved (None where the proof did not succeed)."""
    s = _locate(members, point, abscissa - 1e-3 * max(1.0, abs(abscissa)), top, fam)
    if s is None:
        return None, None
    root = complex(s.real, abs(s.imag))
    return root, _prove(box, members, point, root, fam.order)


def scale_of(box: ParameterBox, ref: np.ndarray, point: np.ndarray) -> float:
    """The smallest scale about ``ref`` whose box holds ``point`` (one-sided widths)."""
    wp, wm = box.upper - ref, ref - box.lower
    d = point - ref
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(d > 0, d / wp, np.where(d < 0, -d / wm, 0.0))
    r = np.where(np.isfinite(r), r, 0.0)
    return float(np.max(r, initial=0.0))


def search_members(box: ParameterBox, law: OutputFeedback, fam: CharacteristicFamily, *,
                   beta: float = 0.0, samples: int = 64, seed: int = 0, starts: int = 2,
                   evaluations: int = 60, depth: float = 1.0) -> MemberSearch:
    """Search the box for its worst member (rightmost zero) and prove that member's zero.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    fam : CharacteristicFamily
        The box's family (for its order, its frequency grid and the float cutoff).
    beta : float
        The line of interest (1/s): zeros left of ``-beta - depth`` are not resolved.
    samples : int
        Sobol points besides the vertices and the reference point (rounded up to a power of 2).
    seed : int
        Seed of the scrambled Sobol sequence (same seed, same points).
    starts : int
        Local searches, from the worst points.
    evaluations : int
        Members each local search may evaluate.
    depth : float
        How far left of ``-beta`` the zeros are resolved, 1/s (at most ``REACH``: the window
        ``[-beta - depth, -beta - depth + REACH]`` is bisected; a zero right of it counts at
        its right end).

    Returns
    -------
    MemberSearch
    """
    members = _Members(box, law)
    lower, upper = box.lower, box.upper
    ref = np.array([fam.reference[nm] for nm in box.names], dtype=float)
    dim = box.dimension
    cloud = member_cloud(box, ref, samples=samples, seed=seed, max_vertices=MAX_VERTICES)
    floor = -beta - min(float(depth), REACH)
    top = math.sqrt(max(search_cutoff(fam, 1.0, floor) ** 2 - floor**2, 1.0))
    if not math.isfinite(top):
        top = math.sqrt(max(search_cutoff(fam, 0.0, floor) ** 2 - floor**2, 1.0))
    absc = _abscissae(members, cloud, fam, floor, top)
    count = len(cloud)
    best_i = int(np.argmax(absc))
    best_p, best_x = cloud[best_i], float(absc[best_i])
    width = np.where(upper > lower, upper - lower, 1.0)
    for start in cloud[np.argsort(-absc, kind="stable")[:starts]]:
        def objective(z: np.ndarray) -> float:
            p = np.clip(lower + z * width, lower, upper)
            return -float(_abscissae(members, p[None], fam, floor, top, steps=16)[0])

        z0 = (start - lower) / width
        simplex = np.vstack([z0] + [np.clip(z0 + 0.15 * np.eye(dim)[i] * (1 - 2 * (z0[i] > 0.5)),
                                            0, 1) for i in range(dim)])
        res = minimize(objective, z0, method="Nelder-Mead",
                       options={"maxfev": evaluations, "initial_simplex": simplex,
                                "xatol": 1e-4, "fatol": 1e-5})
        count += int(res.nfev)
        if -res.fun > best_x:
            best_x, best_p = float(-res.fun), np.clip(lower + res.x * width, lower, upper)
    root, radius = None, None
    if best_x > floor:
        found, radius = _locate_and_prove(box, members, best_p, best_x, top, fam)
        root = None if found is None else (float(found.real), float(found.imag))
    return MemberSearch(params=box.point_dict(best_p), abscissa=best_x, root=root,
                        root_radius=radius, scale=scale_of(box, ref, best_p), points=count)
