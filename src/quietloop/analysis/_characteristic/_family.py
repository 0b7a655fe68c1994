"""The uncertain characteristic function of a loop over a box, as value sets.

Over a box of parameters ``p`` (plant coefficients, or physical parameters the
coefficients are polynomials in) the characteristic function of
:mod:`~quietloop.analysis._characteristic._quasipoly` is

.. math::  \\chi(\\lambda; p) = c(\\lambda) + \\sum_i \\delta_i g_i(\\lambda)
           + v(\\lambda; \\delta_{nl}),

where ``c`` is the characteristic function at the reference point (the
nominal point, or the box centre), ``delta_i`` is the offset of the i-th
parameter from it and ``g_i`` its generator, for every parameter that enters
``chi`` affinely (e.g. ``lambda^i a`` for a coefficient ``q_i``; ``2 lambda^2 a + b``
for a stiffness ``k_s`` with ``q2 = 2 k_s`` and ``k = k_s``).  The parameters that
enter nonlinearly (in a product or a power: ``k`` and some ``r_i`` uncertain
together, or any polynomial model) form ``v``, a polynomial in their offsets.
With ``delta = m s`` (scale ``m``, ``s`` in the box of one-sided widths) ``v`` is
written in the Bernstein basis of that box: its values are convex
combinations of the *control points* ``v_I(m) = sum_k m^k V_{I,k}``, so its value
set lies in their convex hull (for a multilinear ``v`` the control points are
the images of the vertices: the mapping theorem).  The box of ``s`` may be split
into pieces, each with its own control points, which tightens the hull; the
test is then sufficient only, which :attr:`CharacteristicFamily.method` says.
How the parts are built from a box is in
:mod:`~quietloop.analysis._characteristic._family_terms`; ball evaluation in
:mod:`~quietloop.analysis._characteristic._balls`.

At a point ``lambda`` and scale ``m`` the value set is a zonotope (plus a hull
per piece), and 0 lies outside it iff, for every piece, some direction ``n``
separates:
``-n.c > h(n) = m sum_i max(w_i^+ n.g_i, -w_i^- n.g_i) + max_I n.v_I(m)``.
For the affine part the largest excluded scale has the closed form
``m*(lambda) = max_n (-n.c) / sum_i max(...)``, attained at an edge normal
(perpendicular to some ``g_i``), or along a generator when all are parallel.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from flint import arb, fmpq_poly

from ..._errors import ParameterError, invalid
from ..._model import OutputFeedback, ParameterBox
from ._balls import BallRows
from ._family_terms import family_fields
from ._quasipoly import QuasiPolynomial, check_law, controller_polynomials, exact

__all__ = ["CharacteristicFamily", "characteristic_family", "ideal_family",
           "quasi_polynomial_family"]


@dataclass(frozen=True)
class CharacteristicFamily:
    """``chi(lambda; delta)`` over a box, ready for value-set tests.

    Attributes
    ----------
    nominal : QuasiPolynomial
        ``c``, the characteristic function at the reference point.
    generators : tuple of QuasiPolynomial
        ``g_i`` of the affine parameters.
    names : tuple of str
        Their parameter names.
    w_minus, w_plus : ndarray
        One-sided widths of the affine parameters about the reference.
    nonlinear : tuple of tuple of tuple of QuasiPolynomial
        ``nonlinear[j][I][k - 1] = V_{I,k}`` of piece ``j``: control point ``I`` at scale
        ``m`` is ``sum_k m^k V_{I,k}``.  Empty when the family is affine.
    nonlinear_names : tuple of str
        The parameters of the nonlinear part.
    reference : dict of str to float
        The point that scale 0 stands for.
    order : int
        ``N``, degree of the principal term ``lambda^N`` (coefficient 1).
    multilinear : bool
        Whether the nonlinear part has degree <= 1 in each parameter (its control
        points are the vertex images).
    """

    nominal: QuasiPolynomial
    generators: tuple[QuasiPolynomial, ...]
    names: tuple[str, ...]
    w_minus: np.ndarray
    w_plus: np.ndarray
    nonlinear: tuple[tuple[tuple[QuasiPolynomial, ...], ...], ...]
    nonlinear_names: tuple[str, ...]
    reference: dict[str, float]
    order: int
    multilinear: bool = True

    def frequency_grid(self, top: float, points: int = 1500) -> np.ndarray:
        """The scan frequencies on ``[0, top]``: ``points`` geometric plus a uniform net.

        The uniform part is fine enough (spacing about ``0.08 / tau_max``, at most 20000
        points) for the delays' phase to turn little between neighbours.

        Parameters
        ----------
        top : float
            Highest frequency (rad/s); ``[0]`` when it is not positive.
        points : int
            Points of the geometric part (from ``top * 1e-7``).

        Returns
        -------
        ndarray
            Sorted, unique, from 0 to ``top``.
        """
        if not top > 0:
            return np.array([0.0])
        taus = self.delays
        tmax = float(taus[-1]) if taus.size else 0.0
        dense = int(min(20000, max(points, top * tmax / 0.08)))
        return np.unique(np.concatenate([[0.0], np.geomspace(top * 1e-7, top, points),
                                         np.linspace(0.0, top, dense)]))

    @property
    def affine(self) -> bool:
        """True when the value set is a zonotope (closed-form margins, exact test)."""
        return not self.nonlinear

    @property
    def method(self) -> str:
        """Which test the value sets support: exact for an affine family, sufficient otherwise."""
        if self.affine:
            return "zero exclusion (exact)"
        kind = "mapping theorem" if self.multilinear else "Bernstein enclosure"
        pieces = f", {len(self.nonlinear)} pieces" if len(self.nonlinear) > 1 else ""
        return f"{kind} (sufficient{pieces})"

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(pieces, control points per piece, powers of m)`` of the nonlinear part."""
        if not self.nonlinear:
            return (0, 0, 0)
        return (len(self.nonlinear), len(self.nonlinear[0]), len(self.nonlinear[0][0]))

    @cached_property
    def delays(self) -> np.ndarray:
        """All delays that occur, increasing (0 first)."""
        ts = set()
        for q in self._all():
            ts |= set(q.delays)
        return np.array(sorted(ts | {0.0}))

    def _all(self) -> list[QuasiPolynomial]:
        return [self.nominal, *self.generators,
                *(q for piece in self.nonlinear for point in piece for q in point)]

    # ------------------------------------------------------------- floats
    @cached_property
    def _float_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        tau = self.delays
        P = np.stack([q.coefficient_array(tau, self.order) for q in self._all()])
        P.setflags(write=False)
        return tau, P

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """``(delays, P)``: float coefficients, ``P`` of shape (rows, delays, N + 1).

        Rows: nominal, generators, then the nonlinear part (piece, control point, power).
        """
        return self._float_coefficients

    def rows(self, s: np.ndarray, derivative: bool = False) -> np.ndarray:
        """Float values (or d/dlambda) of every row at complex points ``s``, shape (len(s), rows)."""
        tau, P = self.coefficients()
        R, K, n1 = P.shape
        flat = P.transpose(2, 0, 1).reshape(n1, R * K)
        s = np.asarray(s, dtype=complex).reshape(-1)
        powers = s[:, None] ** np.arange(n1)[None, :]
        ex = np.exp(-s[:, None] * tau[None, :])[:, None, :]
        poly = (powers @ flat).reshape(-1, R, K)
        if not derivative:
            return np.sum(poly * ex, axis=2)
        dpow = np.zeros_like(powers)
        dpow[:, 1:] = np.arange(1, n1) * powers[:, :-1]
        dpoly = (dpow @ flat).reshape(-1, R, K)
        return np.sum((dpoly - poly * tau[None, None, :]) * ex, axis=2)

    def member(self, offsets: np.ndarray, s: np.ndarray, derivative: bool = False) -> np.ndarray:
        """``chi`` (or d/dlambda) of the affine member ``c + sum_i offsets_i g_i`` at ``s``."""
        v = self.rows(s, derivative)
        p = len(self.generators)
        return v[:, 0] + v[:, 1:1 + p] @ np.asarray(offsets, dtype=float)

    def evaluate(self, s: np.ndarray) -> dict[str, np.ndarray]:
        """Float values at complex points ``s`` (1-D).

        Returns
        -------
        dict
            ``c`` (len,), ``g`` (len, p) and ``v`` (len, pieces, points, powers) for the
            nonlinear part (see :meth:`hull`).
        """
        vals = self.rows(s)
        p = len(self.generators)
        return {"c": vals[:, 0], "g": vals[:, 1:1 + p],
                "v": vals[:, 1 + p:].reshape(len(vals), *self.shape)}

    @staticmethod
    def hull(v: np.ndarray, m: np.ndarray | float) -> np.ndarray:
        """Control points at scale ``m``: ``sum_k m^k v[..., k - 1]``, shape (len, pieces, points).

        Parameters
        ----------
        v : ndarray
            The ``"v"`` entry of :meth:`evaluate`.
        m : float or ndarray
            One scale, or one per evaluation point.
        """
        m = np.asarray(m, dtype=float).reshape(-1, *([1] * (v.ndim - 2)))
        out = np.zeros(v.shape[:-1], dtype=complex)
        for k in range(1, v.shape[-1] + 1):
            out = out + (m**k) * v[..., k - 1]
        return out

    # -------------------------------------------------------------- balls
    @cached_property
    def ball_rows(self) -> BallRows:
        """The rows as ball polynomials (:class:`BallRows`), built once."""
        tau, rows = self.arb_coefficients()
        return BallRows(rows, tau)

    def arb_coefficients(self) -> tuple[list[float], list[list[list[arb]]]]:
        """Exact coefficients as arb balls: ``[row][delay][power]``."""
        return self._arb_coefficients

    @cached_property
    def _arb_coefficients(self) -> tuple[list[float], list[list[list[arb]]]]:
        tau = [float(t) for t in self.delays]
        rows = []
        for q in self._all():
            terms = q.terms()
            rows.append([[arb(c) for c in terms.get(t, fmpq_poly([])).coeffs()] for t in tau])
        return tau, rows

    # ------------------------------------------------------------- bounds
    def coefficient_bounds(self, m: float, beta: float) -> np.ndarray:
        """Upper bounds ``C_i`` (i < N) with ``|chi - L lambda^N| <= sum_i C_i |lambda|^i``.

        ``L`` is the principal coefficient (1, or ``d(p)`` for a rational model; bounded below
        by :meth:`lead_lower`).

        Valid for every member at scale <= ``m`` and every ``Re lambda >= -beta``
        (there ``|e^{-lambda tau}| <= e^{beta tau}``): the nonlinear part's
        coefficients are convex combinations of its control points'.  Returned as arb
        upper bounds.
        """
        tau, rows = self.arb_coefficients()
        N = self.order
        p = len(self.generators)
        wmax = [arb(max(a, b)) for a, b in zip(self.w_minus, self.w_plus, strict=True)]
        pieces, points, D = self.shape
        out = []
        mm = arb(m)
        for i in range(N):
            total = arb(0)
            for k, t in enumerate(tau):
                e = (arb(beta) * arb(t)).exp() if t else arb(1)
                c = _coef(rows[0][k], i).abs_upper()
                for j in range(p):
                    c += mm * wmax[j] * _coef(rows[1 + j][k], i).abs_upper()
                vmax = arb(0)
                for point in range(pieces * points):
                    first = 1 + p + point * D
                    y = arb(0)
                    for power in range(D, 0, -1):
                        y = (y + _coef(rows[first + power - 1][k], i).abs_upper()) * mm
                    vmax = _max_upper(vmax, y)
                total += (c + vmax) * e
            out.append(total)
        return out


    def lead_lower(self, m: float) -> arb:
        """A lower bound of the principal coefficient (of ``lambda^N``, delay 0) at scale <= ``m``.

        1 for a family whose principal term is fixed; for a rational model multiplied through
        by its common denominator ``d`` it is ``d``'s lower bound over the scaled box: each
        affine offset at its worse end, the nonlinear part at its lowest control point (its
        values are convex combinations of theirs).  Not positive: some member's principal
        term may vanish there, and no cutoff holds.
        """
        tau, rows = self.arb_coefficients()
        N = self.order
        k0 = tau.index(0.0)
        p = len(self.generators)
        pieces, points, D = self.shape
        mm = arb(m)
        low = _coef(rows[0][k0], N)
        for j in range(p):
            g = _coef(rows[1 + j][k0], N)
            low += mm * _min_lower(arb(self.w_plus[j]) * g, -arb(self.w_minus[j]) * g)
        if D:
            worst = None
            for point in range(pieces * points):
                first = 1 + p + point * D
                y = arb(0)
                for power in range(D, 0, -1):
                    y = (y + _coef(rows[first + power - 1][k0], N)) * mm
                worst = y if worst is None else _min_lower(worst, y)
            low += worst
        return low


def _min_lower(a: arb, b: arb) -> arb:
    """The one of two balls with the lower lower end (a lower bound of both, as a ball)."""
    return a if a.lower() <= b.lower() else b


def _coef(row: list[arb], i: int) -> arb:
    return row[i] if i < len(row) else arb(0)


def _max_upper(a: arb, b: arb) -> arb:
    return a if a.upper() >= b.upper() else b


def characteristic_family(box: ParameterBox, law: OutputFeedback, scaling: str = "nominal",
                          splits: int = 1) -> CharacteristicFamily:
    """The family ``chi(lambda; p)`` of the closed loop over ``box``.

    Parameters
    ----------
    box : ParameterBox
        The uncertain parameters (coefficients, or physical parameters whose
        coefficients are polynomials); its nominal point is the plant's.
    law : OutputFeedback
        The controller (any estimator).
    scaling : {"nominal", "center"}
        The point the scale ``m`` is taken about.
    splits : int
        Pieces per nonlinear parameter the Bernstein enclosure is formed on
        (``splits ** q`` pieces for ``q`` nonlinear parameters; ignored for an
        affine family).

    Returns
    -------
    CharacteristicFamily

    Raises
    ------
    ParameterError
        For an empty box, a nominal point outside the box, a bad scaling, a
        coefficient that is not a polynomial in the parameters, or too many pieces.
    DelayStructureError
        If the controller's delays feed its states (see
        :func:`~quietloop.analysis._characteristic._quasipoly.controller_polynomials`).
    """
    check_law(law)
    a, N = controller_polynomials(law)
    return _family(box, a, N.scaled(-1), scaling, splits)  # b = -N


def ideal_family(box: ParameterBox, law: OutputFeedback, scaling: str = "nominal",
                 splits: int = 1) -> CharacteristicFamily:
    """The family of the *ideal* loop ``F = Q + alpha k R D`` (exact derivatives, no delays).

    The same value-set machinery as :func:`characteristic_family`, with ``a = 1`` and
    ``b = alpha D``: a polynomial family, certified by zero exclusion for any box.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
        Supplies ``alpha`` and ``d``.
    scaling : {"nominal", "center"}
    splits : int
        As in :func:`characteristic_family`.

    Returns
    -------
    CharacteristicFamily
    """
    check_law(law)
    D = fmpq_poly([exact(c) for c in law.d]) * exact(law.alpha)
    return _family(box, fmpq_poly([1]), QuasiPolynomial.from_terms({0.0: D}), scaling, splits)


def _family(box: ParameterBox, a: fmpq_poly, B: QuasiPolynomial, scaling: str,
            splits: int) -> CharacteristicFamily:
    """``chi = Q a + k R B`` over the box (see :func:`characteristic_family`).

    Built by :func:`~quietloop.analysis._characteristic._family_terms.family_fields`.
    """
    return CharacteristicFamily(**family_fields(box, a, B, scaling, splits))


def _qp(terms: object, label: str) -> QuasiPolynomial:
    """``{tau: [c0, c1, ...]}`` (ascending powers) as an exact QuasiPolynomial."""
    if not isinstance(terms, dict) or not terms:
        raise ParameterError(invalid(label, terms, "is not a non-empty mapping {delay: coefficients}",
                                     "give e.g. {0.0: [0, 1]} for lambda"))
    out = {}
    for tau, coeffs in terms.items():
        if isinstance(tau, bool):
            raise ParameterError(invalid(f"{label} delay", tau, "is a bool", "give delays in s"))
        t = float(tau)
        if not (np.isfinite(t) and t >= 0):
            raise ParameterError(invalid(f"{label} delay", tau, "must be finite and >= 0",
                                         "give delays in seconds"))
        arr = np.asarray(coeffs, dtype=float).reshape(-1)
        if not np.all(np.isfinite(arr)):
            raise ParameterError(invalid(f"{label}[{tau!r}]", list(coeffs), "is not finite",
                                         "give finite coefficients"))
        out[t] = out.get(t, fmpq_poly([])) + fmpq_poly([exact(c) for c in arr])
    return QuasiPolynomial.from_terms(out)


def quasi_polynomial_family(nominal: dict, parameters: dict) -> CharacteristicFamily:
    """An affine family ``chi = c + sum_i (p_i - p_i^0) g_i`` given by its coefficients.

    For loops built by :func:`~quietloop._model._control.closed_loop` use
    :func:`characteristic_family`; this is for any other retarded
    quasi-polynomial family, e.g. ``lambda + a e^{-lambda tau}`` with ``a`` in
    an interval.

    Parameters
    ----------
    nominal : dict
        ``{tau: [c_0, c_1, ..., c_N]}``, ascending powers, at the reference point.
        The largest power ``N`` must appear only at ``tau = 0`` with coefficient 1.
    parameters : dict
        ``{name: {"value": p0, "interval": (lo, hi), "terms": {tau: [...]}}}``:
        ``chi`` changes by ``(p - p0) * terms``.

    Returns
    -------
    CharacteristicFamily

    Raises
    ------
    ParameterError
        For an empty parameter set, a reference value outside its interval,
        non-finite data, an uncertain leading coefficient (a generator of degree
        ``N``), a neutral family (a delayed term of degree ``N``) or a principal
        coefficient other than 1.
    """
    c = _qp(nominal, "nominal")
    N = c.degree
    if N < 1 or c.degree_at(0.0) != N:
        raise ParameterError(invalid("nominal", nominal, "has no principal term lambda^N at "
                                     "delay 0", "give the delay-free part the highest power"))
    lead = c.terms()[0.0].coeffs()[N]
    if lead != 1:
        raise ParameterError(invalid("nominal", nominal, f"has principal coefficient {lead}, "
                                     "not 1", "divide the family by its leading coefficient"))
    for t in c.delays:
        if t and c.degree_at(t) >= N:
            raise ParameterError(invalid("nominal", nominal, f"has a delayed term of degree "
                                         f"{c.degree_at(t)} >= N = {N} at tau = {t:g}: the family "
                                         "is neutral", "the certificate covers retarded "
                                         "families only (delays on lower powers)"))
    if not isinstance(parameters, dict) or not parameters:
        raise ParameterError(invalid("parameters", parameters, "is empty",
                                     "give at least one uncertain parameter"))
    gens, names, wm, wp, ref = [], [], [], [], {}
    for name, spec in parameters.items():
        try:
            p0 = float(spec["value"])
            lo, hi = (float(v) for v in spec["interval"])
            g = _qp(spec["terms"], f"parameters[{name!r}].terms")
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(invalid(f"parameters[{name!r}]", spec, "is not "
                                         "{'value': p0, 'interval': (lo, hi), 'terms': {...}}",
                                         "give those three keys")) from exc
        if not (np.isfinite([p0, lo, hi]).all() and lo <= p0 <= hi):
            raise ParameterError(invalid(f"parameters[{name!r}]", spec, "needs finite "
                                         "lo <= value <= hi", "put the reference value inside "
                                         "its interval"))
        if g.degree >= N:
            raise ParameterError(invalid(f"parameters[{name!r}].terms", spec["terms"],
                                         f"reaches the principal power lambda^{N}: the leading "
                                         "coefficient would be uncertain", "keep the principal "
                                         "term fixed (normalise the family by it)"))
        gens.append(g)
        names.append(str(name))
        wm.append(p0 - lo)
        wp.append(hi - p0)
        ref[str(name)] = p0
    return CharacteristicFamily(
        nominal=c, generators=tuple(gens), names=tuple(names), w_minus=np.array(wm),
        w_plus=np.array(wp), nonlinear=(), nonlinear_names=(), reference=ref, order=N)
