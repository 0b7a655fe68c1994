"""Exact robust-Hurwitz verdicts for the ideal loop polynomial over the box Ξ.

With exact derivatives the loop (21) of the paper has the characteristic
polynomial

.. math::

    F(\\lambda) = Q(\\lambda) + \\alpha k R(\\lambda) D(\\lambda),

monic of degree ``n`` (``deg R D = m + γ - 1 = n - 1``), so its degree never
drops over Ξ.  :func:`ideal_loop_robustness` decides whether *every* member of
the family ``{F(·, ξ) : ξ ∈ Ξ}`` is Hurwitz:

* only ``q_i`` uncertain: the coefficient of ``λ^i`` is ``q_i + (α k R D)_i``,
  each in its own interval, and **Kharitonov's theorem** applies: the family is
  robustly Hurwitz iff its four Kharitonov polynomials are, each tested with an
  exact Routh array (:func:`routh_hurwitz`).
* ``k`` or some ``r_i`` uncertain: the coefficients are dependent and the
  **zero-exclusion** principle is used: the family is robustly Hurwitz iff one
  member is Hurwitz and ``0`` is not in the value set ``F(jω, Ξ)`` for any
  ``ω >= 0``.  With ``k`` *or* the ``r_i`` uncertain (not both) ``F`` is affine
  in the parameters, the value set is the zonotope spanned by the parameter
  directions, and the test is exact.  With both, ``F`` is bilinear (terms
  ``k r_i``); the products are overbounded by intervals, which gives an affine
  family containing the true one (the mapping theorem's convex hull), and the
  ``k`` interval is bisected until either every piece excludes zero or a corner
  of a piece gives a non-Hurwitz ``F``.

The frequency sweep covers ``[0, ω_max]`` with ``ω_max`` the Cauchy bound
``1 + max_i max_Ξ |a_i|`` (beyond it ``|λ^n|`` exceeds the rest for every member).
The signed distance of ``0`` to the value set is Lipschitz in ``ω`` with a
computable constant, and grid intervals are bisected until that bound proves
the distance positive in between: a positive verdict is a proof (up to the
floating-point evaluation of the polygons), not a sampled guess.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal

import numpy as np

from ..._errors import ParameterError, ShapeError, invalid
from ..._model import OutputFeedback, ParameterBox

__all__ = ["IdealLoopResult", "ideal_loop_robustness", "kharitonov_polynomials", "routh_hurwitz"]

#: choice of bound for the coefficient of λ^i, by i mod 4 (L = lower, U = upper)
KHARITONOV_PATTERNS: dict[str, str] = {"K1": "LLUU", "K2": "UULL", "K3": "LUUL", "K4": "ULLU"}
_MAX_CORNERS = 4096
_MAX_EVALUATIONS = 400_000
_MAX_DEPTH = 14


# ---------------------------------------------------------------- exact tests
def _coefficient_vector(value: Any, label: str) -> np.ndarray:
    """A non-empty, finite, 1-D float array (descending coefficients)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid(label, value, "is not a sequence of real numbers",
                                     "give the coefficients as floats, highest power first")) from exc
    if arr.ndim != 1 or arr.size == 0:
        raise ShapeError(invalid(label, np.asarray(value).tolist(), f"has shape {arr.shape}",
                                 "give a non-empty 1-D list of coefficients, highest power first"))
    if not np.all(np.isfinite(arr)):
        raise ParameterError(invalid(label, arr.tolist(), "contains NaN or infinity",
                                     "use finite coefficients"))
    return arr


def routh_hurwitz(coefficients_descending: Sequence[float]) -> bool:
    """Whether a real polynomial is (strictly) Hurwitz, by an exact Routh array.

    Every float coefficient is converted to the :class:`fractions.Fraction` of
    its exact binary value, so the array is computed without rounding: the
    answer is exact for the polynomial whose coefficients are the given floats.

    Parameters
    ----------
    coefficients_descending : sequence of float
        ``a_n, …, a_0``, highest power first.

    Returns
    -------
    bool
        ``True`` iff ``a_n != 0`` and every root has real part ``< 0``.  A
        nonzero constant (no roots) is Hurwitz.  Returns ``False`` when

        * the leading coefficient is zero (the stated degree is not attained;
          trim leading zeros first to test the lower-degree polynomial),
        * any coefficient is zero or of the other sign than ``a_n`` (necessary
          condition), or
        * an entry of the first column of the Routh array is ``<= 0``.  A zero
          there (a premature zero or a zero row) always means a root with
          ``Re >= 0``, so returning ``False`` is exact, not conservative.

    Raises
    ------
    ParameterError
        If the input is empty, not 1-D, or not finite.

    Examples
    --------
    >>> routh_hurwitz([1, 3, 3, 1]), routh_hurwitz([1, 0, 1]), routh_hurwitz([1, 1, 2, 8])
    (True, False, False)
    """
    arr = _coefficient_vector(coefficients_descending, "coefficients_descending")
    a = [Fraction(float(x)) for x in arr]
    if a[0] == 0:
        return False
    if a[0] < 0:
        a = [-x for x in a]
    if any(x <= 0 for x in a):
        return False
    n = len(a) - 1
    previous, current = a[0::2], a[1::2]
    for _ in range(n):
        if not current or current[0] <= 0:
            return False
        padded = [*current[1:], *([Fraction(0)] * len(previous))]
        nxt = [previous[i + 1] - previous[0] * padded[i] / current[0] for i in range(len(previous) - 1)]
        previous, current = current, nxt
    return True


def kharitonov_polynomials(lower: Sequence[float], upper: Sequence[float]) -> list[np.ndarray]:
    """The four Kharitonov polynomials of an interval polynomial.

    Parameters
    ----------
    lower, upper : sequence of float
        Bounds of the coefficients, *descending* powers (as :func:`routh_hurwitz`
        and ``numpy.roots``), same length ``n + 1``, ``lower <= upper``.

    Returns
    -------
    list of numpy.ndarray
        ``[K1, K2, K3, K4]``, each in descending powers.  In ascending powers
        the coefficient of ``λ^i`` is the lower (L) or upper (U) bound by
        ``i mod 4``: K1 ``LLUU``, K2 ``UULL``, K3 ``LUUL``, K4 ``ULLU`` (see
        :data:`KHARITONOV_PATTERNS`).  The interval polynomial (every
        coefficient varying independently, leading interval not containing 0)
        is robustly Hurwitz iff all four are Hurwitz.

    Raises
    ------
    ParameterError
        If the bounds are not finite, differ in length (``ShapeError``), or a
        lower bound exceeds its upper bound.
    """
    lo = _coefficient_vector(lower, "lower")[::-1]
    hi = _coefficient_vector(upper, "upper")[::-1]
    if lo.size != hi.size:
        raise ShapeError(invalid("upper", hi[::-1].tolist(), f"has {hi.size} coefficients but lower "
                                 f"has {lo.size}", "give both bounds for every power"))
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise ParameterError(invalid("lower", lo[::-1].tolist(), f"exceeds upper at powers {bad}",
                                     "give lower <= upper for every coefficient"))
    out = []
    for pattern in KHARITONOV_PATTERNS.values():
        pick = np.array([pattern[i % 4] == "U" for i in range(lo.size)])
        out.append(np.where(pick, hi, lo)[::-1].copy())
    return out


# ------------------------------------------------------------------- verdict
def _jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays and nested containers into JSON-able python objects."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        x = float(value)
        return x if np.isfinite(x) else str(x)
    return value


@dataclass(frozen=True)
class IdealLoopResult:
    """Robust-Hurwitz verdict for ``F = Q + α k R D`` over a box.

    Attributes
    ----------
    hurwitz : bool
        ``True``: every member of the family is Hurwitz (proved).  ``False``:
        not proved; ``details["conclusive"]`` says whether it is disproved
        (a witness or a frequency where ``0`` lies in the exact value set) or
        undecided (multilinear subdivision budget exhausted).
    method : {"kharitonov", "zero-exclusion"}
    details : dict
        Kharitonov: ``polynomials`` (name, descending coefficients, hurwitz,
        corner), ``failing``, coefficient bounds.  Zero-exclusion:
        ``dependence`` (``"affine"`` or ``"multilinear"``), ``omega_max``,
        ``worst_omega``, ``distance`` (from 0 to the value set there),
        ``margin`` (min over ω of that distance divided by
        ``Σ_i max|a_i| ω^i``, in [0, 1]), ``pieces``, ``evaluations``, and on
        failure ``failure_omega``.
    witness : dict or None
        A box point ``{name: value}`` where ``F`` is not Hurwitz (checked by
        :func:`routh_hurwitz`), when one was found.
    """

    hurwitz: bool
    method: Literal["kharitonov", "zero-exclusion"]
    details: dict[str, Any] = field(default_factory=dict)
    witness: dict[str, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dictionary of the verdict."""
        return _jsonable({"hurwitz": self.hurwitz, "method": self.method, "details": self.details,
                          "witness": self.witness})


# ------------------------------------------------------------ the family of F
@dataclass(frozen=True)
class _Family:
    """``F_asc(t) = base + t @ E`` (ascending coefficients) with ``t`` in ``[lower, upper]``."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    base: np.ndarray
    E: np.ndarray

    @property
    def half(self) -> np.ndarray:
        """Half-widths of the parameter intervals."""
        return 0.5 * (self.upper - self.lower)

    @property
    def centre(self) -> np.ndarray:
        """Coefficients (ascending) at the centre of the parameter box."""
        return self.base + 0.5 * (self.lower + self.upper) @ self.E

    def magnitude(self) -> np.ndarray:
        """``max |a_i|`` over the family, per power (ascending)."""
        return np.abs(self.centre) + self.half @ np.abs(self.E)


def _shift(d_asc: np.ndarray, power: int, size: int) -> np.ndarray:
    """Ascending coefficients of ``λ^power`` times ``d_asc``, padded to ``size``."""
    out = np.zeros(size)
    out[power:power + d_asc.size] = d_asc
    return out


def _family(box: ParameterBox, law: OutputFeedback, k_range: tuple[float, float]) -> _Family:
    """Affine family of ``F`` in ``q_i``, ``r_i``, ``k`` (exact) and remainders ``e_i`` (on ``k_range``)."""
    plant, n, m = box.plant, box.plant.n, box.plant.m
    nominal, ivs = plant.coefficients, box.intervals
    d = np.asarray(law.d, dtype=float)
    base = np.zeros(n + 1)
    base[n] = 1.0
    names, lo, hi, rows = [], [], [], []
    for i in range(n):
        if f"q{i}" in ivs:
            names.append(f"q{i}")
            lo.append(ivs[f"q{i}"][0])
            hi.append(ivs[f"q{i}"][1])
            rows.append(_shift(np.ones(1), i, n + 1))
        else:
            base[i] += nominal[f"q{i}"]
    # k r_i = k_c r_i + (k - k_c) r_c + (k - k_c)(r_i - r_c) - k_c r_c: affine plus a small
    # bilinear remainder e_i, boxed by |k - k_c| |r_i - r_c| (zero when k is fixed)
    k_c, k_half = 0.5 * (k_range[0] + k_range[1]), 0.5 * (k_range[1] - k_range[0])
    r_k = np.zeros(m + 1)
    r_k[m] = 1.0
    for i in range(m):
        if f"r{i}" not in ivs:
            r_k[i] = nominal[f"r{i}"]
            continue
        r_lo, r_hi = ivs[f"r{i}"]
        r_c, bound = 0.5 * (r_lo + r_hi), k_half * 0.5 * (r_hi - r_lo)
        r_k[i] = r_c
        base -= law.alpha * k_c * r_c * _shift(d, i, n + 1)
        names += [f"r{i}", f"e{i}"]
        lo += [r_lo, -bound]
        hi += [r_hi, bound]
        rows += [law.alpha * k_c * _shift(d, i, n + 1), law.alpha * _shift(d, i, n + 1)]
    names.append("k")
    lo.append(k_range[0])
    hi.append(k_range[1])
    rows.append(law.alpha * _shift(np.convolve(r_k, d), 0, n + 1))
    return _Family(tuple(names), np.array(lo), np.array(hi), base, np.array(rows))


def _f_descending(box: ParameterBox, law: OutputFeedback, point: np.ndarray) -> np.ndarray:
    """Coefficients (descending) of ``F`` at a box point (values in ``box.names`` order)."""
    plant = box.plant
    c = dict(plant.coefficients)
    c.update(zip(box.names, (float(x) for x in point), strict=True))
    q = np.array([*(c[f"q{i}"] for i in range(plant.n)), 1.0])
    r = np.array([*(c[f"r{i}"] for i in range(plant.m)), 1.0])
    f = q.copy()
    rd = law.alpha * c["k"] * np.convolve(r, np.asarray(law.d, dtype=float))
    f[:rd.size] += rd
    return f[::-1]


def _as_point(box: ParameterBox, point: np.ndarray) -> dict[str, float]:
    """A point as ``{name: value}`` in the box's name order."""
    return {name: float(x) for name, x in zip(box.names, point, strict=True)}


# ------------------------------------------------------------ zonotope sweep
def _signed_distance(fam: _Family, omega: np.ndarray) -> np.ndarray:
    """Signed distance of 0 to the value set ``F(jω, family)`` (> 0 outside, < 0 inside)."""
    powers = np.arange(fam.base.size)
    V = (1j * omega[:, None]) ** powers
    c = V @ fam.centre
    G = (V @ fam.E.T) * fam.half
    ang = np.angle(G)
    G = np.where((ang < 0) | (ang >= np.pi), -G, G)
    G = np.take_along_axis(G, np.argsort(np.angle(G), axis=1), axis=1)
    steps = np.concatenate([2 * G, -2 * G], axis=1)
    start = (c - G.sum(axis=1))[:, None]
    verts = np.concatenate([start, start + np.cumsum(steps, axis=1)[:, :-1]], axis=1)
    length2 = np.abs(steps) ** 2
    safe = np.where(length2 > 0, length2, 1.0)
    t = np.clip(-np.real(np.conj(steps) * verts) / safe, 0.0, 1.0)
    outside = np.min(np.abs(verts + t * steps), axis=1)
    line = np.where(length2 > 0, -np.imag(np.conj(steps) * verts) / np.sqrt(safe), np.inf)
    depth = np.min(line, axis=1)
    inside = np.isfinite(depth) & (depth > 0)
    return np.where(inside, -depth, outside)


def _sweep(fam: _Family) -> dict[str, Any]:
    """Certified zero-exclusion sweep over ``[0, ω_max]``; see the module docstring."""
    A = fam.magnitude()
    n = A.size - 1
    omega_max = 1.0 + float(np.max(A[:n]))
    grid = np.unique(np.concatenate([np.linspace(0.0, omega_max, 1025),
                                     np.geomspace(1e-4 * omega_max, omega_max, 513)]))
    seen_w, seen_s = [grid], [_signed_distance(fam, grid)]
    out: dict[str, Any] = {"omega_max": omega_max, "certified": False}

    def fail(w: np.ndarray, s: np.ndarray) -> dict[str, Any]:
        """Record the frequency where 0 lies deepest in the value set."""
        i = int(np.argmin(s))
        out.update(excluded=False, failure_omega=float(w[i]), failure_depth=float(-s[i]),
                   evaluations=int(sum(x.size for x in seen_w)))
        return out

    if np.any(seen_s[0] <= 0):
        return fail(seen_w[0], seen_s[0])
    a, b, sa, sb = grid[:-1], grid[1:], seen_s[0][:-1], seen_s[0][1:]
    deriv = np.arange(1, n + 1) * A[1:]
    while a.size:
        lipschitz = np.polyval(deriv[::-1], b)
        todo = sa + sb <= lipschitz * (b - a)
        a, b, sa, sb = a[todo], b[todo], sa[todo], sb[todo]
        if not a.size:
            break
        if sum(x.size for x in seen_w) + a.size > _MAX_EVALUATIONS:
            w, s = np.concatenate(seen_w), np.concatenate(seen_s)
            out.update(excluded=None, evaluations=int(w.size), closest_omega=float(w[np.argmin(s)]),
                       closest_distance=float(np.min(s)))
            return out
        mid = 0.5 * (a + b)
        sm = _signed_distance(fam, mid)
        seen_w.append(mid)
        seen_s.append(sm)
        if np.any(sm <= 0):
            return fail(mid, sm)
        a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
        sa, sb = np.concatenate([sa, sm]), np.concatenate([sm, sb])
    w, s = np.concatenate(seen_w), np.concatenate(seen_s)
    order = np.argsort(w)
    w, s = w[order], s[order]
    for _ in range(2):  # local refinement of the normalised minimum
        i = int(np.argmin(s / np.maximum(np.polyval(A[::-1], w), 1e-300)))
        local = np.linspace(w[max(i - 1, 0)], w[min(i + 1, w.size - 1)], 257)
        w, s = np.concatenate([w, local]), np.concatenate([s, _signed_distance(fam, local)])
        order = np.argsort(w)
        w, s = w[order], s[order]
    norm = s / np.maximum(np.polyval(A[::-1], w), 1e-300)
    i = int(np.argmin(norm))
    out.update(excluded=True, certified=True, worst_omega=float(w[i]), distance=float(s[i]),
               margin=float(norm[i]), evaluations=int(w.size))
    return out


# ------------------------------------------------------------ witness search
def _corners(lower: np.ndarray, upper: np.ndarray, seed: int = 0) -> np.ndarray:
    """All corners of a box, or a seeded random subset of ``_MAX_CORNERS`` of them."""
    p = lower.size
    if 2**p <= _MAX_CORNERS:
        bits = (np.arange(2**p)[:, None] >> np.arange(p)[::-1]) & 1
    else:
        bits = np.random.default_rng(seed).integers(0, 2, (_MAX_CORNERS, p))
    return np.where(bits == 1, upper, lower)


def _first_unstable(box: ParameterBox, law: OutputFeedback, points: np.ndarray) -> np.ndarray | None:
    """The first point whose ``F`` fails :func:`routh_hurwitz`, or ``None``."""
    for x in points:
        if not routh_hurwitz(_f_descending(box, law, x)):
            return np.asarray(x, dtype=float)
    return None


def _axis_point(box: ParameterBox, law: OutputFeedback, fam: _Family, omega: float) -> np.ndarray | None:
    """A box point whose ``F`` vanishes at ``jω`` (exact family), by linear programming."""
    from scipy.optimize import linprog

    V = (1j * omega) ** np.arange(fam.base.size)
    g, c = fam.E @ V * fam.half, V @ fam.centre
    res = linprog(np.zeros(g.size), A_eq=np.vstack([g.real, g.imag]), b_eq=[-c.real, -c.imag],
                  bounds=[(-1.0, 1.0)] * g.size, method="highs")
    if not res.success:
        return None
    t = dict(zip(fam.names, 0.5 * (fam.lower + fam.upper) + res.x * fam.half, strict=True))
    return np.array([t[name] for name in box.names])  # k is fixed in an exact family: e_i = 0


def _near_axis(box: ParameterBox, law: OutputFeedback, x: np.ndarray) -> np.ndarray | None:
    """Probe around a point with a root on the imaginary axis for a strictly unstable one.

    Large steps come first, so that a clearly unstable point is preferred to a marginal one.
    """
    lo, hi = box.lower, box.upper
    width = np.where(hi > lo, hi - lo, 0.0)
    rng = np.random.default_rng(1)
    directions = [x - 0.5 * (lo + hi), *np.eye(x.size), *-np.eye(x.size),
                  *rng.standard_normal((32, x.size))]
    candidates = [np.clip(x + step * width * u / max(np.linalg.norm(u), 1e-300), lo, hi)
                  for step in (0.2, 0.05, 1e-2, 1e-3, 1e-4, 1e-6) for u in directions]
    return _first_unstable(box, law, np.array(candidates))


# -------------------------------------------------------------------- driver
def _kharitonov(box: ParameterBox, law: OutputFeedback) -> IdealLoopResult:
    """Verdict for a box of ``q_i`` only: an interval polynomial, by Kharitonov's theorem."""
    fam = _family(box, law, box.intervals.get("k", (box.plant.k, box.plant.k)))  # k fixed here
    low, high = fam.lower[:, None] * fam.E, fam.upper[:, None] * fam.E
    lo_asc = fam.base + np.minimum(low, high).sum(axis=0)
    hi_asc = fam.base + np.maximum(low, high).sum(axis=0)
    polys = kharitonov_polynomials(lo_asc[::-1], hi_asc[::-1])
    entries, witness = [], None
    for (name, pattern), poly in zip(KHARITONOV_PATTERNS.items(), polys, strict=True):
        corner = {}
        for label, (a, b) in box.intervals.items():
            upper = label.startswith("q") and pattern[int(label[1:]) % 4] == "U"
            corner[label] = float(b if upper else a)  # r<i>, k have zero width here
        ok = routh_hurwitz(poly)
        entries.append({"name": name, "coefficients": poly.tolist(), "hurwitz": ok, "corner": corner})
        if not ok and witness is None:
            witness = corner
    failing = [e["name"] for e in entries if not e["hurwitz"]]
    details = {"polynomials": entries, "failing": failing, "conclusive": True,
               "coefficient_lower": lo_asc[::-1].tolist(), "coefficient_upper": hi_asc[::-1].tolist()}
    return IdealLoopResult(not failing, "kharitonov", details, witness)


def _physical(box: ParameterBox, law: OutputFeedback) -> IdealLoopResult:
    """A box of physical parameters: zero exclusion on the polynomial family of ``F``.

    The coefficients are polynomials in the parameters, so the certificate's value-set test
    (:func:`~quietloop.analysis._characteristic._family.ideal_family`) decides: exact when ``F`` is affine in
    them, sufficient otherwise (``details["method"]``).
    """
    from .._characteristic._family import ideal_family
    from ._certificate import certify_family

    def abscissa(params: dict[str, float]) -> float:
        try:
            roots = np.roots(_f_descending_plant(box.plant_at(params), law))
        except ParameterError:
            return float("nan")
        return float(np.max(roots.real))

    cert = certify_family(ideal_family(box, law), 0.0, decay_rate=False, abscissa=abscissa,
                          scale_limit=box.scale_limit())
    details = {"dependence": "affine" if cert.family.affine else "polynomial",
               "method": cert.method, "conclusive": cert.verdict != "inconclusive",
               "margin": list(cert.margin), "critical_omega": cert.critical_omega,
               "reason": cert.reason, "notes": list(cert.notes)}
    witness = None
    if cert.verdict == "unstable" and cert.witness is not None:
        witness = dict(cert.witness.params)
    return IdealLoopResult(cert.verdict == "robustly stable", "zero-exclusion", details, witness)


def _f_descending_plant(plant: Any, law: OutputFeedback) -> np.ndarray:
    """Descending coefficients of ``F = Q + alpha k R D`` for one plant."""
    f = np.asarray(plant.Q, dtype=float)[::-1].copy()
    rd = law.alpha * plant.k * np.convolve(np.asarray(plant.R, dtype=float)[::-1],
                                           np.asarray(law.d, dtype=float))
    f[:rd.size] += rd
    return f[::-1]


def ideal_loop_robustness(box: ParameterBox, law: OutputFeedback) -> IdealLoopResult:
    """Whether ``F(λ) = Q(λ) + α k R(λ) D(λ)`` is Hurwitz for every point of the box.

    Parameters
    ----------
    box : ParameterBox
        The uncertainty set Ξ (any of ``q_i``, ``r_i``, ``k``); coefficients
        not in it keep the nominal plant's values.
    law : OutputFeedback
        Supplies ``α`` and ``D``; its order must be the plant's relative degree.

    Returns
    -------
    IdealLoopResult
        ``method="kharitonov"`` when only ``q_i`` vary (exact), otherwise
        ``"zero-exclusion"`` (exact for affine dependence; for ``k`` together
        with ``r_i`` a subdivision of the ``k`` interval, reported in
        ``details["pieces"]``; for a box of physical parameters the certificate's
        value-set test on ``F``, ``details["method"]`` saying exact or sufficient).

    Raises
    ------
    ParameterError
        If ``box``/``law`` have the wrong type, the law's order differs from
        the relative degree, or the box has no width at all (a single point).

    Examples
    --------
    >>> from quietloop import paper
    >>> from quietloop.estimators import DelayedDifferences
    >>> law = OutputFeedback(paper.ALPHA, paper.D, DelayedDifferences(0.05, 4))
    >>> ideal_loop_robustness(paper.box(), law).hurwitz
    True
    """
    if not isinstance(box, ParameterBox):
        raise ParameterError(invalid("box", type(box).__name__, "is not a ParameterBox",
                                     "pass ParameterBox(plant, {name: (lower, upper)})"))
    if not isinstance(law, OutputFeedback):
        raise ParameterError(invalid("law", type(law).__name__, "is not an OutputFeedback",
                                     "pass OutputFeedback(alpha, d, estimator)"))
    if law.order != box.plant.gamma:
        raise ParameterError(invalid("law.d", list(law.d), f"has {law.order} entries but the plant's "
                                     f"relative degree is {box.plant.gamma}, so F is not monic of "
                                     f"degree n = {box.plant.n}", f"give {box.plant.gamma} gains d_i"))
    varying = [name for name, (a, b) in box.intervals.items() if b > a]
    if box.is_physical and varying:
        return _physical(box, law)
    if not varying:
        raise ParameterError(invalid("box", dict(box.intervals), "has no width at all: it is a single "
                                     "point, not a box", "check the single polynomial with "
                                     "routh_hurwitz(ideal_polynomial(box.plant_at(...), law)), or "
                                     "give at least one interval with lower < upper"))
    if all(name.startswith("q") for name in varying):
        return _kharitonov(box, law)
    k_lo, k_hi = box.intervals.get("k", (box.plant.k, box.plant.k))
    multilinear = k_hi > k_lo and any(name.startswith("r") for name in varying)
    dependence = "multilinear" if multilinear else "affine"
    centre = 0.5 * (box.lower + box.upper)
    if not routh_hurwitz(_f_descending(box, law, centre)):
        details = {"dependence": dependence, "conclusive": True,
                   "failure": "F at the centre of the box is not Hurwitz"}
        return IdealLoopResult(False, "zero-exclusion", details, _as_point(box, centre))
    corners = _corners(box.lower, box.upper)
    k_col = box.names.index("k") if "k" in box.names else None
    pieces, done, margins = [(k_lo, k_hi, 0)], [], []
    evaluations = 0
    while pieces:
        ka, kb, depth = pieces.pop()
        fam = _family(box, law, (ka, kb))
        res = _sweep(fam)
        evaluations += res["evaluations"]
        if res["excluded"]:
            done.append((ka, kb))
            margins.append(res)
            continue
        base = {"dependence": dependence, "omega_max": res["omega_max"], "evaluations": evaluations}
        local = corners.copy()
        if k_col is not None:
            local[:, k_col] = np.where(corners[:, k_col] == k_lo, ka, kb)
        found, exact_fail = _first_unstable(box, law, local), None
        if found is None:  # an exact affine slice (k fixed) of the family
            k_mid = 0.5 * (ka + kb)
            cut, cut_res = (_family(box, law, (k_mid, k_mid)), None) if multilinear else (fam, res)
            cut_res = _sweep(cut) if cut_res is None else cut_res
            if cut_res["excluded"] is False:
                exact_fail = cut_res["failure_omega"]
                axis = _axis_point(box, law, cut, exact_fail)
                found = None if axis is None else _near_axis(box, law, np.clip(axis, box.lower, box.upper))
        if exact_fail is None and not multilinear and res["excluded"] is False:
            exact_fail = res["failure_omega"]
        if found is not None or exact_fail is not None or not multilinear:
            base.update(conclusive=found is not None or exact_fail is not None, pieces=len(done) + 1,
                        k_piece=[ka, kb])
            if exact_fail is not None:
                base["failure_omega"] = exact_fail  # 0 lies in the exact value set there
            elif "failure_omega" in res:
                base["hull_failure_omega"] = res["failure_omega"]  # 0 in the overbounding hull
            base.update({key: res[key] for key in ("closest_omega", "closest_distance") if key in res})
            return IdealLoopResult(False, "zero-exclusion", base,
                                     None if found is None else _as_point(box, found))
        if depth >= _MAX_DEPTH:
            base.update(conclusive=False, pieces=len(done) + len(pieces) + 1, k_piece=[ka, kb],
                        closest_omega=res.get("closest_omega", res.get("failure_omega")),
                        failure="subdivision depth exhausted: no corner is unstable but the hull of "
                        f"k in [{ka:.6g}, {kb:.6g}] still meets 0")
            return IdealLoopResult(False, "zero-exclusion", base, None)
        mid = 0.5 * (ka + kb)
        pieces += [(ka, mid, depth + 1), (mid, kb, depth + 1)]
    worst = min(margins, key=lambda r: r["margin"])
    details = {"dependence": dependence, "conclusive": True, "omega_max": worst["omega_max"],
               "worst_omega": worst["worst_omega"], "distance": worst["distance"],
               "margin": worst["margin"], "pieces": len(done), "subdivided": len(done) > 1,
               "evaluations": evaluations}
    return IdealLoopResult(True, "zero-exclusion", details, None)
