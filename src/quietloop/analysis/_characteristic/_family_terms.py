"""How the family of a loop over a box is built: its nominal part, generators and control points.

The plant's coefficients (cleared of a common denominator) are polynomials in the box's
parameters; shifted to the reference point (:func:`_shifted_plant`) every monomial of the
offsets has a quasi-polynomial coefficient ``Q_mono a + k R_mono B``.  The constant one is the
nominal part ``c``, those of the parameters that enter affinely are the generators ``g_i``
(with one-sided widths rounded up), and the rest, in the parameters that enter nonlinearly,
is written in the Bernstein basis of (each piece of) their box: the control points
(:func:`_control_points`).  :func:`family_fields` returns them as the fields of a
:class:`~quietloop.analysis._characteristic._family.CharacteristicFamily`; the family and what
it stands for are described in :mod:`quietloop.analysis._characteristic._family`.
"""

from __future__ import annotations

import functools
import itertools
from fractions import Fraction
from typing import Any

import numpy as np
from flint import fmpq, fmpq_poly

from ..._errors import ParameterError, invalid
from ..._expressions import bernstein_monomial, polynomial_degrees, polynomial_shift
from ..._model import ParameterBox, coefficient_labels
from ._quasipoly import QuasiPolynomial

__all__ = ["MAX_PIECES", "SCALINGS", "family_fields"]

SCALINGS = ("nominal", "center")
#: largest number of pieces the nonlinear part's box is split into
MAX_PIECES = 256


def _check_scaling(scaling: str) -> str:
    if scaling not in SCALINGS:
        raise ParameterError(invalid("scaling", scaling, "is not a known scaling",
                                     "use 'nominal' (about the nominal plant) or 'center'"))
    return scaling


def _fmpq(x: Fraction) -> fmpq:
    return fmpq(x.numerator, x.denominator)


def _width_up(a: float, b: float) -> float:
    """``a - b`` rounded up: a float width never smaller than the exact one, so a proof over
    the widths covers the whole box."""
    w = a - b
    if Fraction(w) < Fraction(a) - Fraction(b):
        w = float(np.nextafter(w, np.inf))
    return w


def _lam(i: int, c: Fraction) -> fmpq_poly:
    """``c lambda^i`` as an exact polynomial."""
    return fmpq_poly([0] * i + [_fmpq(c)])


def _control_points(terms: dict[tuple[int, ...], QuasiPolynomial], lower: list[Fraction],
                    upper: list[Fraction], splits: int
                    ) -> tuple[tuple[tuple[QuasiPolynomial, ...], ...], ...]:
    """Bernstein control points of ``sum_a s^a G_a`` (``|a| >= 1``) per piece of the s-box.

    Each point is ``(V_1, ..., V_D)``: its value at scale ``m`` is ``sum_k m^k V_k``
    (the term ``s^a`` of total degree ``|a|`` scales as ``m^|a|``).
    """
    q = len(lower)
    deg = polynomial_degrees(dict.fromkeys(terms, Fraction(1)), q)
    D = max(sum(a) for a in terms)
    pieces = []
    cuts = [[lower[i] + (upper[i] - lower[i]) * Fraction(j, splits) for j in range(splits + 1)]
            for i in range(q)]
    for cell in itertools.product(range(splits), repeat=q):
        lo = [cuts[i][cell[i]] for i in range(q)]
        hi = [cuts[i][cell[i] + 1] for i in range(q)]
        points = []
        for index in itertools.product(*(range(d + 1) for d in deg)):
            by_power: list[QuasiPolynomial] = [QuasiPolynomial.from_terms({}) for _ in range(D)]
            for a, G in terms.items():
                beta = Fraction(1)
                for i in range(q):
                    beta *= bernstein_monomial(a[i], index[i], deg[i], lo[i], hi[i])
                if beta:
                    by_power[sum(a) - 1] = by_power[sum(a) - 1] + G.scaled(_fmpq(beta))
            points.append(tuple(by_power))
        pieces.append(tuple(points))
    return tuple(pieces)


@functools.lru_cache(maxsize=16)
def _shifted_plant(box: ParameterBox, scaling: str) -> tuple[np.ndarray, tuple[dict, ...],
                                                              tuple[dict, ...], tuple]:
    """``(reference, Q's coefficients, k R's coefficients, monomials)``: the plant's coefficient
    polynomials shifted to the reference point, and the monomials that occur.

    They depend on the box alone (immutable and hashable), so they are kept for the next family
    of the same box: a design page that moves the controller's sliders asks for them on every
    move.  The polynomials are shared: read them, never change them.
    """
    nominal = box.nominal_point
    if not box.contains(nominal, tol=1e-12 * (1 + float(np.max(np.abs(nominal))))):
        outside = {nm: float(v) for nm, v, lo, hi in zip(box.names, nominal, box.lower, box.upper,
                                                           strict=True) if not lo <= v <= hi}
        raise ParameterError(invalid("box", dict(box.intervals), f"does not contain the nominal "
                                     f"point (outside: {outside})", "widen the box or move the "
                                     "nominal point inside it"))
    # d Q and d k R with d > 0 on the box the common denominator (d = 1 for a polynomial model):
    # the same zeros in lambda for every member, polynomial in the parameters
    cleared = box.cleared_coefficients()
    if cleared is None:
        polys = box.coefficient_polynomials()
        model = box.plant_model
        n, m = box.plant.n, box.plant.m
        labels = coefficient_labels(n, m)
        bad = [nm for nm, v in polys.items() if v is None]
        raise ParameterError(invalid(
            labels[bad[0]], model.coefficients()[bad[0]].text, "is not a ratio of polynomials in "
            "the parameters (a non-integer or too large power), which the certificate cannot "
            "enclose", "write it with sums, products, quotients and integer powers of the "
            "parameters"))
    ref = box.reference(scaling)
    origin = [Fraction(float(x)) for x in ref]
    # Q(lambda; delta) and k R(lambda; delta), coefficient by coefficient, shifted to the reference
    q_polys = [polynomial_shift(p, origin) for p in cleared.Q]
    kr_polys = [polynomial_shift(p, origin) for p in cleared.kR]
    monomials = sorted({mono for p in (*q_polys, *kr_polys) for mono in p})
    ref = np.array(ref, dtype=float)
    ref.setflags(write=False)
    return ref, tuple(q_polys), tuple(kr_polys), tuple(monomials)


def family_fields(box: ParameterBox, a: fmpq_poly, B: QuasiPolynomial, scaling: str,
                  splits: int) -> dict[str, Any]:
    """The fields of the family ``chi = Q a + k R B`` over the box.

    Parameters
    ----------
    box : ParameterBox
        The uncertain parameters.
    a : fmpq_poly
        The polynomial that multiplies ``Q`` (exact).
    B : QuasiPolynomial
        The quasi-polynomial that multiplies ``k R``.
    scaling : {"nominal", "center"}
        The point the scale ``m`` is taken about.
    splits : int
        Pieces per nonlinear parameter of the Bernstein enclosure.

    Returns
    -------
    dict
        The keyword arguments of
        :class:`~quietloop.analysis._characteristic._family.CharacteristicFamily`: ``nominal``,
        ``generators``, ``names``, ``w_minus``, ``w_plus``, ``nonlinear``, ``nonlinear_names``,
        ``reference``, ``order`` and ``multilinear``.

    Raises
    ------
    ParameterError
        As :func:`~quietloop.analysis._characteristic._family.characteristic_family` says.
    """
    if not isinstance(box, ParameterBox):
        raise ParameterError(invalid("box", type(box).__name__, "is not a ParameterBox",
                                     "pass ParameterBox(plant, {name: (lo, hi)})"))
    scaling = _check_scaling(scaling)
    if box.dimension == 0:
        raise ParameterError(invalid("box", dict(box.intervals), "is empty: no parameter is "
                                     "uncertain", "give at least one interval, e.g. {'q0': (-1, 1)}"))
    ref, q_polys, kr_polys, monomials = _shifted_plant(box, scaling)
    names = list(box.names)
    dim = len(names)
    n = box.plant.n
    terms: dict[tuple[int, ...], QuasiPolynomial] = {}
    for mono in monomials:
        qa = fmpq_poly([])
        for i, p in enumerate(q_polys):
            if mono in p:
                qa += _lam(i, p[mono])
        rb = fmpq_poly([])
        for i, p in enumerate(kr_polys):
            if mono in p:
                rb += _lam(i, p[mono])
        terms[mono] = QuasiPolynomial.from_terms({0.0: qa * a}) + B.times(rb)
    zero = (0,) * dim
    nominal_qp = terms.pop(zero, QuasiPolynomial.from_terms({}))
    nonlinear_idx = sorted({i for mono in terms if sum(mono) >= 2 for i in range(dim) if mono[i]})
    order = n + a.degree()
    gens, gnames, wm, wp = [], [], [], []
    for i, (nm, lo, hi, r0) in enumerate(zip(names, box.lower, box.upper, ref, strict=True)):
        if i in nonlinear_idx:
            continue
        unit = tuple(int(j == i) for j in range(dim))
        gens.append(terms.get(unit, QuasiPolynomial.from_terms({})))
        gnames.append(nm)
        wm.append(_width_up(r0, lo))
        wp.append(_width_up(hi, r0))
    pieces: tuple = ()
    multilinear = True
    if nonlinear_idx:
        if not isinstance(splits, int) or splits < 1 or splits ** len(nonlinear_idx) > MAX_PIECES:
            raise ParameterError(invalid("splits", splits, f"must be an integer >= 1 with at most "
                                         f"{MAX_PIECES} pieces for {len(nonlinear_idx)} nonlinear "
                                         "parameter(s)", "use a smaller number of splits"))
        sub = {tuple(mono[i] for i in nonlinear_idx): G for mono, G in terms.items()
               if any(mono[i] for i in nonlinear_idx)}
        # exact offsets of the box's ends from the reference (a float difference would round)
        lower = [Fraction(float(box.lower[i])) - Fraction(float(ref[i])) for i in nonlinear_idx]
        upper = [Fraction(float(box.upper[i])) - Fraction(float(ref[i])) for i in nonlinear_idx]
        pieces = _control_points(sub, lower, upper, splits)
        multilinear = all(d <= 1 for d in polynomial_degrees(dict.fromkeys(sub, Fraction(1)),
                                                             len(nonlinear_idx)))
    ref_point = dict(zip(names, ref.tolist(), strict=True))
    return dict(
        nominal=nominal_qp, generators=tuple(gens), names=tuple(gnames),
        w_minus=np.array(wm, dtype=float), w_plus=np.array(wp, dtype=float),
        nonlinear=pieces, nonlinear_names=tuple(names[i] for i in nonlinear_idx),
        reference=ref_point, order=order, multilinear=multilinear,
    )
