"""The uncertain characteristic function of a loop over a box, as value sets.

Over a box of plant coefficients the characteristic function of
:mod:`~quietloop.analysis.quasipoly` is

.. math::  \\chi(\\lambda; p) = c(\\lambda) + \\sum_i \\delta_i g_i(\\lambda)
           + v(\\lambda; \\delta_{k,r}),

where ``c`` is the characteristic function at the reference point (the
nominal plant, or the box centre), ``delta_i`` is the offset of the i-th
coefficient from it and ``g_i`` its generator: ``lambda^i a`` for ``q_i``,
``R b`` for ``k`` (when no ``r_i`` is uncertain) and ``k lambda^i b`` for
``r_i`` (when ``k`` is fixed).  With ``k`` and some ``r_i`` uncertain together
the dependence is bilinear; that part ``v`` is kept as the images of the
vertices of the (k, r) sub-box, whose convex hull contains its value set
(the mapping theorem), so the test is then sufficient only.

At a point ``lambda`` and scale ``m`` (offsets ``delta_i`` in
``[-m w_i^-, m w_i^+]``) the value set is a zonotope (plus the hull), and 0
lies outside it iff some direction ``n`` separates:
``-n.c > h(n) = m sum_i max(w_i^+ n.g_i, -w_i^- n.g_i) + max_j n.v_j``.
For the affine part the largest excluded scale has the closed form
``m*(lambda) = max_n (-n.c) / sum_i max(...)``, attained at an edge normal
(perpendicular to some ``g_i``), or along a generator when all are parallel.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from flint import acb, arb, fmpq_poly

from ..control import OutputFeedback
from ..errors import ParameterError, invalid
from ..plant import ParameterBox
from .quasipoly import QuasiPolynomial, check_law, controller_polynomials, exact

__all__ = ["CharacteristicFamily", "characteristic_family"]

SCALINGS = ("nominal", "center")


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
    bilinear : tuple of (QuasiPolynomial, QuasiPolynomial)
        ``(u_j, w_j)`` per vertex of the (k, r) sub-box: its image at scale
        ``m`` is ``m u_j + m^2 w_j``.  Empty when the family is affine.
    bilinear_names : tuple of str
    reference : dict of str to float
        The point that scale 0 stands for.
    order : int
        ``N``, degree of the principal term ``lambda^N`` (coefficient 1).
    """

    nominal: QuasiPolynomial
    generators: tuple[QuasiPolynomial, ...]
    names: tuple[str, ...]
    w_minus: np.ndarray
    w_plus: np.ndarray
    bilinear: tuple[tuple[QuasiPolynomial, QuasiPolynomial], ...]
    bilinear_names: tuple[str, ...]
    reference: dict[str, float]
    order: int

    @property
    def affine(self) -> bool:
        """True when the value set is a zonotope (closed-form margins, exact test)."""
        return not self.bilinear

    @cached_property
    def delays(self) -> np.ndarray:
        """All delays that occur, increasing (0 first)."""
        ts = set(self.nominal.delays)
        for g in self.generators:
            ts |= set(g.delays)
        for u, w in self.bilinear:
            ts |= set(u.delays) | set(w.delays)
        return np.array(sorted(ts | {0.0}))

    def _all(self) -> list[QuasiPolynomial]:
        return [self.nominal, *self.generators, *(q for pair in self.bilinear for q in pair)]

    # ------------------------------------------------------------- floats
    @cached_property
    def _float_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        tau = self.delays
        P = np.stack([q.coefficient_array(tau, self.order) for q in self._all()])
        P.setflags(write=False)
        return tau, P

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """``(delays, P)``: float coefficients, ``P`` of shape (rows, delays, N + 1).

        Rows: nominal, generators, then ``u_j, w_j`` pairs.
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
        """Float values at complex points ``s`` (1-D): keys ``c``, ``g`` (len, p), ``u``, ``w``."""
        vals = self.rows(s)
        p = len(self.generators)
        return {"c": vals[:, 0], "g": vals[:, 1:1 + p], "u": vals[:, 1 + p::2],
                "w": vals[:, 2 + p::2]}

    # -------------------------------------------------------------- balls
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
        """Upper bounds ``C_i`` (i < N) with ``|chi - lambda^N| <= sum_i C_i |lambda|^i``.

        Valid for every member at scale <= ``m`` and every ``Re lambda >= -beta``
        (there ``|e^{-lambda tau}| <= e^{beta tau}``).  Returned as arb upper
        bounds converted to floats rounded up.
        """
        tau, rows = self.arb_coefficients()
        N = self.order
        p = len(self.generators)
        wmax = [arb(max(a, b)) for a, b in zip(self.w_minus, self.w_plus, strict=True)]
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
                for j in range(len(self.bilinear)):
                    u = _coef(rows[1 + p + 2 * j][k], i).abs_upper()
                    w = _coef(rows[2 + p + 2 * j][k], i).abs_upper()
                    vmax = _max_upper(vmax, mm * u + mm * mm * w)
                total += (c + vmax) * e
            out.append(total)
        return out


def _coef(row: list[arb], i: int) -> arb:
    return row[i] if i < len(row) else arb(0)


def _max_upper(a: arb, b: arb) -> arb:
    return a if a.upper() >= b.upper() else b


def _check_scaling(scaling: str) -> str:
    if scaling not in SCALINGS:
        raise ParameterError(invalid("scaling", scaling, "is not a known scaling",
                                     "use 'nominal' (about the nominal plant) or 'center'"))
    return scaling


def characteristic_family(box: ParameterBox, law: OutputFeedback,
                          scaling: str = "nominal") -> CharacteristicFamily:
    """The family ``chi(lambda; p)`` of the closed loop over ``box``.

    Parameters
    ----------
    box : ParameterBox
        The uncertain coefficients; its plant is the nominal point.
    law : OutputFeedback
        The controller (any estimator).
    scaling : {"nominal", "center"}
        The point the scale ``m`` is taken about.

    Returns
    -------
    CharacteristicFamily

    Raises
    ------
    ParameterError
        For an empty box, a nominal point outside the box, or a bad scaling.
    DelayStructureError
        If the controller's delays feed its states (see
        :func:`~quietloop.analysis.quasipoly.controller_polynomials`).
    """
    check_law(law)
    if not isinstance(box, ParameterBox):
        raise ParameterError(invalid("box", type(box).__name__, "is not a ParameterBox",
                                     "pass ParameterBox(plant, {name: (lo, hi)})"))
    scaling = _check_scaling(scaling)
    if box.dimension == 0:
        raise ParameterError(invalid("box", dict(box.intervals), "is empty: no coefficient is "
                                     "uncertain", "give at least one interval, e.g. {'q0': (-1, 1)}"))
    plant = box.plant
    coeffs = plant.coefficients
    nominal = np.array([coeffs[name] for name in box.names])
    if not box.contains(nominal, tol=1e-12 * (1 + float(np.max(np.abs(nominal))))):
        outside = {nm: coeffs[nm] for nm, lo, hi in zip(box.names, box.lower, box.upper,
                                                         strict=True)
                   if not lo <= coeffs[nm] <= hi}
        raise ParameterError(invalid("box", dict(box.intervals), f"does not contain the nominal "
                                     f"plant (outside: {outside})", "widen the box or move the "
                                     "nominal plant inside it"))
    ref = nominal if scaling == "nominal" else 0.5 * (box.lower + box.upper)
    ref_point = dict(zip(box.names, ref.tolist(), strict=True))
    ref_plant = box.plant_at(ref)
    a, N = controller_polynomials(law)
    B = N.scaled(-1)  # b = -N
    Q = fmpq_poly([exact(c) for c in ref_plant.Q[::-1]])
    R = fmpq_poly([exact(c) for c in ref_plant.R[::-1]])
    k = exact(ref_plant.k)
    nominal_qp = QuasiPolynomial.from_terms({0.0: Q * a}) + B.times(R * k)
    order = plant.n + (a.degree())
    names = list(box.names)
    kr = [nm for nm in names if nm == "k" or nm.startswith("r")]
    bilinear_set = kr if ("k" in kr and len(kr) > 1) else []
    gens, gnames, wm, wp = [], [], [], []
    for nm, lo, hi, r0 in zip(names, box.lower, box.upper, ref, strict=True):
        if nm in bilinear_set:
            continue
        i = int(nm[1:]) if nm != "k" else -1
        if nm.startswith("q"):
            g = QuasiPolynomial.from_terms({0.0: a * fmpq_poly([0] * i + [1])})
        elif nm == "k":
            g = B.times(R)
        else:
            g = B.times(fmpq_poly([0] * i + [1]) * k)
        gens.append(g)
        gnames.append(nm)
        wm.append(r0 - lo)
        wp.append(hi - r0)
    pairs = []
    if bilinear_set:
        idx = [names.index(nm) for nm in bilinear_set]
        lo = [box.lower[i] - ref[i] for i in idx]
        hi = [box.upper[i] - ref[i] for i in idx]
        for corner in itertools.product(*zip(lo, hi, strict=True)):
            dk = exact(corner[bilinear_set.index("k")])
            dR = fmpq_poly([])
            for nm, d in zip(bilinear_set, corner, strict=True):
                if nm != "k":
                    dR += fmpq_poly([0] * int(nm[1:]) + [exact(d)])
            u = B.times(R * dk + dR * k)
            w = B.times(dR * dk)
            pairs.append((u, w))
    return CharacteristicFamily(
        nominal=nominal_qp, generators=tuple(gens), names=tuple(gnames),
        w_minus=np.array(wm, dtype=float), w_plus=np.array(wp, dtype=float),
        bilinear=tuple(pairs), bilinear_names=tuple(bilinear_set), reference=ref_point,
        order=order,
    )


def ball_values(rows: list[list[list[arb]]], tau: list[float], s: acb,
                derivative: bool = False) -> list[acb]:
    """Enclosures of every row (or its d/dlambda) at the complex ball ``s``."""
    deg = max((len(c) for row in rows for c in row), default=1)
    powers = [acb(1)]
    for _ in range(deg):
        powers.append(powers[-1] * s)
    exps = [(-s * arb(t)).exp() if t else acb(1) for t in tau]
    out = []
    for row in rows:
        total = acb(0)
        for k, coeffs in enumerate(row):
            if not coeffs:
                continue
            val = sum((c * powers[i] for i, c in enumerate(coeffs)), acb(0))
            if derivative:
                dval = sum((c * i * powers[i - 1] for i, c in enumerate(coeffs) if i), acb(0))
                val = dval - arb(tau[k]) * val if tau[k] else dval
            total += val * exps[k]
        out.append(total)
    return out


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

    For loops built by :func:`~quietloop.control.closed_loop` use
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
        w_plus=np.array(wp), bilinear=(), bilinear_names=(), reference=ref, order=N)
