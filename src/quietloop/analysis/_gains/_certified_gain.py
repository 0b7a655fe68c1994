"""A proved upper bound of a closed-loop gain over the whole box and a whole band.

Every closed-loop transfer function of the loops :func:`~quietloop._model._control.closed_loop`
builds is ``H = n / d`` with ``n`` and ``d`` quasi-polynomials in ``lambda`` (the table of
:mod:`~quietloop.analysis._gains._worst_gain`, multiplied through by the controller's denominator
``a``): with ``X = Q``, ``Y = k R``, ``K = N / a`` and the estimates ``ybar_i = (P_i / a) y``,

============  =================================  ===================
 from -> to    n                                  d
============  =================================  ===================
 w -> z_i      lambda^i Y N                       X a - Y N
 w -> e_i      lambda^i Y N - P_i X               X a - Y N
 w -> u        N X                                X a - Y N
 f -> z_i      lambda^i a                         X a - Y N
 f -> e_i      lambda^i a - P_i                   X a - Y N
 f -> u        N                                  X a - Y N
============  =================================  ===================

For a box on which ``X`` and ``Y`` are affine in the parameters, ``n`` and ``d`` are affine
in the offsets ``delta`` from the nominal point, with exact rational coefficients.

**The proof.**  ``|H| < gamma`` on all of box x band iff ``|n| < gamma |d|`` there.  If for
every ``phi`` the value set of ``n - gamma e^{j phi} d`` over the box excludes 0 at every
frequency of the band, then ``|n| != gamma |d|`` everywhere (``|n| = gamma |d|`` would give
``n = gamma e^{j phi} d`` at ``phi = arg(n / d)``, or ``n = d = 0``); the set box x band is
connected and at the attained point ``|n| < gamma |d|``, so ``|n| < gamma |d|`` everywhere,
and ``d != 0`` there too.  At fixed ``(omega, phi)`` the value set is a zonotope, and 0 lies
outside it iff some direction ``u`` gives
``u.f_0 + sum_p min(lo_p u.f_p, hi_p u.f_p) > 0``.  Over a cell of ``(omega, phi)`` that
inequality is checked in ball arithmetic (python-flint's ``arb``), each term in centred form
(its value at the cell's centre plus its derivative enclosed on the cell times the
half-widths); a cell where it fails is split.  So the bound is a proof, rounding included.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import numpy as np
from flint import acb, arb, fmpq, fmpq_poly

from ..._errors import ParameterError, invalid
from ..._expressions import polynomial_shift
from ..._model import OutputFeedback, ParameterBox
from ...estimators import estimate_names
from .._characteristic._balls import ball_values, interval_ball, offset_ball
from .._characteristic._quasipoly import QuasiPolynomial, check_law, controller_numerators

__all__ = ["GainFamily", "GainProof", "gain_family", "prove_gain_bound"]

#: cells of (omega, phi) a proof may use before it gives up
MAX_CELLS = 40000


def _qp(poly: fmpq_poly) -> QuasiPolynomial:
    return QuasiPolynomial.from_terms({0.0: poly})


@dataclass(frozen=True)
class GainFamily:
    """``n = n_0 + sum_p delta_p n_p`` and ``d = d_0 + sum_p delta_p d_p`` of one transfer function.

    Attributes
    ----------
    names : tuple of str
        The parameters (box order).
    lower, upper : ndarray
        The box's offsets from the nominal point.
    rows : tuple of QuasiPolynomial
        ``n_0, n_1 .. n_p, d_0, d_1 .. d_p``, exact.
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    rows: tuple[QuasiPolynomial, ...]

    @property
    def dimension(self) -> int:
        """Number of parameters ``p``."""
        return len(self.names)

    @cached_property
    def _floats(self) -> tuple[np.ndarray, np.ndarray]:
        tau = sorted({0.0} | {t for q in self.rows for t in q.delays})
        deg = max(max(q.degree for q in self.rows), 0)
        P = np.stack([q.coefficient_array(tau, deg) for q in self.rows])
        return np.asarray(tau), P

    def values(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Float ``(n_0, n_p, d_0, d_p)`` at ``j omega``, shapes (F,), (F, p), (F,), (F, p)."""
        tau, P = self._floats
        s = 1j * np.asarray(omega, dtype=float).reshape(-1)
        powers = s[:, None] ** np.arange(P.shape[2])[None, :]
        ex = np.exp(-s[:, None] * tau[None, :])
        v = np.einsum("fk,rtk,ft->fr", powers, P, ex)
        p = self.dimension
        return v[:, 0], v[:, 1:1 + p], v[:, 1 + p], v[:, 2 + p:]

    def gain(self, omega: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
        """Float ``|n / d|`` at ``j omega`` and given offsets (default the nominal point)."""
        n0, n, d0, d = self.values(omega)
        off = np.zeros(self.dimension) if offsets is None else np.asarray(offsets, dtype=float)
        return np.abs((n0 + n @ off) / (d0 + d @ off))

    @cached_property
    def arb_rows(self) -> tuple[list[float], list[list[list[arb]]]]:
        """Exact coefficients as arb balls: ``[row][delay][power]``."""
        tau = sorted({0.0} | {t for q in self.rows for t in q.delays})
        rows = []
        for q in self.rows:
            terms = q.terms()
            rows.append([[arb(c) for c in terms.get(t, fmpq_poly([])).coeffs()] for t in tau])
        return tau, rows


def gain_family(box: ParameterBox, law: OutputFeedback, output: str, input: str) -> GainFamily:
    """The exact affine form of ``H_{input -> output}`` over ``box`` (see the module docstring).

    Parameters
    ----------
    box : ParameterBox
        A box on which ``Q`` and ``k R`` are affine in the parameters (any coefficient box
        without ``k`` and ``r_i`` together; a physical box with affine coefficients).
    law : OutputFeedback
    output : str
        ``z<i>``, ``e<i>`` or ``u``.
    input : {"w", "f"}

    Returns
    -------
    GainFamily

    Raises
    ------
    ParameterError
        For an unknown output or input, or a box the gain is not affine on.
    """
    check_law(law)
    gamma = box.plant.gamma
    valid = [f"z{i}" for i in range(gamma)] + [f"e{i}" for i in range(gamma)] + ["u"]
    if output not in valid:
        raise ParameterError(invalid("output", output, "is not an output of this loop",
                                     f"use one of {valid}"))
    if input not in ("w", "f"):
        raise ParameterError(invalid("input", input, "is not an input of the loop",
                                     "use 'w' (noise) or 'f' (disturbance)"))
    kind, i = ("u", 0) if output == "u" else (output[0], int(output[1:]))
    dim = box.dimension
    polys = box.coefficient_polynomials()
    kR = box.gain_times_r()
    origin = [Fraction(float(x)) for x in box.nominal_point]
    q = [None if polys[f"q{j}"] is None else polynomial_shift(polys[f"q{j}"], origin)
         for j in range(box.plant.n)]
    kr = None if kR is None else [polynomial_shift(p, origin) for p in kR]
    if kr is None or any(p is None or any(sum(m) > 1 for m in p) for p in (*q, *kr)):
        raise ParameterError(invalid(
            "box", dict(box.intervals), "makes Q or k R depend on the parameters in a way that is "
            "not affine", "the proved gain needs affine dependence: fix k or R, or write the "
            "coefficients as affine functions of the parameters"))
    zero = (0,) * dim
    units = [zero] + [tuple(int(k == j) for k in range(dim)) for j in range(dim)]

    def series(coeffs: list[dict]) -> list[fmpq_poly]:
        """Per unit (constant, then each parameter): the polynomial in lambda, exact."""
        return [fmpq_poly([fmpq(c.numerator, c.denominator) if (c := p.get(u, Fraction(0))) else 0
                           for p in coeffs]) for u in units]

    X = series([*q, {zero: Fraction(1)}])
    Y = series(kr)
    outs = ["u"] + ([estimate_names(gamma)[i]] if kind == "e" else [])
    a, num = controller_numerators(law, outs)
    N = num["u"]
    lam_i = fmpq_poly([0] * i + [1])
    zero_qp = QuasiPolynomial.from_terms({})
    n_rows, d_rows = [], []
    for k in range(dim + 1):
        constant = k == 0  # the terms without X or Y belong to the nominal row only
        d_rows.append(_qp(X[k] * a) + N.times(Y[k]).scaled(-1))
        if input == "w":
            if kind == "z":
                n_rows.append(N.times(Y[k] * lam_i))
            elif kind == "e":
                n_rows.append(N.times(Y[k] * lam_i) + num[outs[1]].times(X[k]).scaled(-1))
            else:
                n_rows.append(N.times(X[k]))
        else:
            if kind == "z":
                n_rows.append(_qp(lam_i * a) if constant else zero_qp)
            elif kind == "e":
                n_rows.append(_qp(lam_i * a) + num[outs[1]].scaled(-1) if constant else zero_qp)
            else:
                n_rows.append(N if constant else zero_qp)
    ref = box.nominal_point
    return GainFamily(tuple(box.names), box.lower - ref, box.upper - ref,
                      tuple(n_rows + d_rows))


@dataclass(frozen=True)
class GainProof:
    """Outcome of :func:`prove_gain_bound`.

    Attributes
    ----------
    proved : bool
        True when ``|H| < gamma`` was proved on all of box x band.
    gamma : float
        The bound tried.
    cells : int
        ``(omega, phi)`` cells accepted (or tried, when it failed).
    failed_at : tuple of float or None
        ``(omega, phi)`` of a cell that could not be proved.
    """

    proved: bool
    gamma: float
    cells: int
    failed_at: tuple[float, float] | None = None


def _direction(fam: GainFamily, omega: float, phi: float, gamma: float) -> complex:
    """The float direction that best separates 0 from the zonotope of ``n - gamma e^{j phi} d``."""
    n0, n, d0, d = fam.values(np.array([omega]))
    c = gamma * np.exp(1j * phi)
    f0 = n0[0] - c * d0[0]
    fp = n[0] - c * d[0]
    # u separates when u.z > 0 on the whole zonotope: try the edge normals (i f_p), the
    # generators themselves (the ends of a flat zonotope), the centre and the vertices (the
    # largest margin when 0 is nearest one of them)
    cands = [f0, *(1j * fp), *(-1j * fp), *fp, *(-fp)]
    if fam.dimension <= 6:
        for v in itertools.product(*zip(fam.lower, fam.upper, strict=True)):
            cands.append(f0 + fp @ np.asarray(v))
    best, best_u = -np.inf, 1.0 + 0j
    for u in cands:
        if u == 0:
            continue
        u = u / abs(u)
        proj = (np.conj(u) * fp).real
        low = (np.conj(u) * f0).real + np.sum(np.minimum(fam.lower * proj, fam.upper * proj))
        if low > best:
            best, best_u = low, complex(u)
    return best_u


def _omega_parts(tau: list[float], rows: list, w_lo: float, w_hi: float) -> tuple[list, list, list]:
    """Every row at the centre of ``[w_lo, w_hi]``, on it, and its d/dlambda on it (balls)."""
    s_mid = acb(0, arb(0.5 * (w_lo + w_hi)))
    s_box = acb(0, interval_ball(w_lo, w_hi))
    return (ball_values(rows, tau, s_mid), ball_values(rows, tau, s_box),
            ball_values(rows, tau, s_box, derivative=True))


def _cell_lower(fam: GainFamily, parts: tuple[list, list, list], gamma: float, w_lo: float,
                w_hi: float, p_lo: float, p_hi: float, u: complex) -> arb:
    """Rigorous lower bound of ``min over the cell and the box of u.(n - gamma e^{j phi} d)``."""
    pm = 0.5 * (p_lo + p_hi)
    hw = offset_ball(w_lo, w_hi, 0.5 * (w_lo + w_hi))
    hp = offset_ball(p_lo, p_hi, pm)
    at_mid, on_box, slope = parts
    g = arb(gamma)
    e_mid = acb(0, arb(pm)).exp()
    e_box = acb(0, interval_ball(p_lo, p_hi)).exp()
    ur, ui = arb(u.real), arb(u.imag)

    def dot(z: acb) -> arb:
        return ur * z.real + ui * z.imag

    p = fam.dimension
    total = arb(0)
    for k in range(p + 1):
        nk, dk = k, p + 1 + k
        centre = at_mid[nk] - g * e_mid * at_mid[dk]
        # d/d omega = j d/d lambda; d/d phi of e^{j phi} = j e^{j phi}
        d_omega = acb(0, 1) * (slope[nk] - g * e_box * slope[dk])
        d_phi = -g * acb(0, 1) * e_box * on_box[dk]
        x = dot(centre) + dot(d_omega) * hw + dot(d_phi) * hp
        if k == 0:
            total += x
        else:
            lo, hi = arb(fam.lower[k - 1]), arb(fam.upper[k - 1])
            a, b = lo * x, hi * x
            total += a if a.lower() <= b.lower() else b
    return total


def prove_gain_bound(fam: GainFamily, band: tuple[float, float], gamma: float, *,
                     max_cells: int = MAX_CELLS) -> GainProof:
    """Prove ``|H(j omega; delta)| < gamma`` for every ``omega`` in ``band`` and ``delta`` in the box.

    Parameters
    ----------
    fam : GainFamily
    band : (float, float)
        rad/s, ``lo <= hi`` (a single frequency when equal).
    gamma : float
        The bound, > 0.  The caller checks that one point of box x band has ``|H| < gamma``
        (the attained worst case): with the exclusion proved here, that makes it a bound
        everywhere (see the module docstring).
    max_cells : int
        Give up after this many ``(omega, phi)`` cells.

    Returns
    -------
    GainProof
    """
    lo, hi = float(band[0]), float(band[1])
    tau, rows = fam.arb_rows
    taus = [t for t in tau if t > 0]
    # start with cells about as wide as the delays' phase turns (the comb's teeth) allow
    n_w = 8 if hi == lo else int(min(4000, max(16, (hi - lo) * (max(taus) if taus else 0.0) / 0.5)))
    w_edges = np.linspace(lo, hi, n_w + 1) if hi > lo else np.array([lo, lo])
    p_edges = np.linspace(0.0, 2 * math.pi, 9)
    stack = [(float(a), float(b), float(c), float(d)) for (a, b), (c, d) in
             itertools.product(itertools.pairwise(w_edges), itertools.pairwise(p_edges))][::-1]
    tried = accepted = 0
    span_w = max(hi - lo, 1e-300)
    parts: dict[tuple[float, float], tuple[list, list, list]] = {}
    while stack:
        w_lo, w_hi, p_lo, p_hi = stack.pop()
        tried += 1
        if tried > max_cells:
            return GainProof(False, gamma, tried, (0.5 * (w_lo + w_hi), 0.5 * (p_lo + p_hi)))
        u = _direction(fam, 0.5 * (w_lo + w_hi), 0.5 * (p_lo + p_hi), gamma)
        key = (w_lo, w_hi)  # a cell split in phi reuses its frequency interval's balls
        if key not in parts:
            if len(parts) > 4096:
                parts.clear()
            parts[key] = _omega_parts(tau, rows, w_lo, w_hi)
        if _cell_lower(fam, parts[key], gamma, w_lo, w_hi, p_lo, p_hi, u).lower() > 0:
            accepted += 1
            continue
        split_w = (w_hi - w_lo) / span_w > (p_hi - p_lo) / (2 * math.pi) and w_hi > w_lo
        if (p_hi - p_lo) < 1e-12 and (not split_w or (w_hi - w_lo) <= 1e-12 * max(w_hi, 1.0)):
            return GainProof(False, gamma, tried, (0.5 * (w_lo + w_hi), 0.5 * (p_lo + p_hi)))
        if split_w:
            m = 0.5 * (w_lo + w_hi)
            stack += [(m, w_hi, p_lo, p_hi), (w_lo, m, p_lo, p_hi)]
        else:
            m = 0.5 * (p_lo + p_hi)
            stack += [(w_lo, w_hi, m, p_hi), (w_lo, w_hi, p_lo, m)]
    return GainProof(True, gamma, accepted, None)
