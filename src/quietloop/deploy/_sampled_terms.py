"""The sampled loop's characteristic function on a circle ``|z| = rho``, in ball arithmetic.

The loop of :func:`~quietloop.deploy.sampled_loop` is the plant under a zero-order hold,
``y = c (zI - Phi)^{-1} Gam u``, closed by the discrete controller of ``export-c``:
``u_k = C1 x_k + D11 y_k + sum_c D12_c s_{g_c}(k - m_c)``, ``s_g = C2_g x + D21_g y`` (a ring
buffer), ``x_{k+1} = Phi_c x_k + Gy y_k + Gu u_k``.  Eliminating the controller's state and the
buffer (Schur complements, with ``w_g(z) = sum_{c: g_c = g} D12_c z^{-m_c}``) gives

.. math::

    \\det(zI - A_{loop}) = z^{L n_s}\\, T^{n + n_c}\\, G(z),\\qquad
    G = D_\\delta(\\delta)\\, a(z) - N_\\delta(\\delta)\\, b(z),

in the delta variable ``delta = (z - 1) / T``, where ``D_delta``, ``N_delta`` are the plant's
(:mod:`~quietloop.deploy._sampled_plant`), ``F = (Phi_c - I) / T``, ``p_c = det(delta I - F)``,
``s_{v,w} = v adj(delta I - F) w`` (exact polynomials with rational coefficients) and

.. math::

    a &= p_c - s_{C_1, G_u/T} - \\sum_g w_g\\, s_{C_{2,g}, G_u/T}, \\\\
    b &= s_{C_1, G_y/T} + \\sum_g w_g\\, s_{C_{2,g}, G_y/T}
         + \\Big(D_{11} + \\sum_g w_g D_{21,g}\\Big) p_c.

``L`` is the buffer's length, ``n_s`` its signals, ``n_c`` the controller's states.  So on the
circle the loop has a zero exactly where ``G`` has one, and the loop's zeros inside the circle
number ``L n_s`` plus the winding number of ``G`` around it.  Every coefficient of the
controller is the exact binary number the C file holds (``double``, or rounded to ``float``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from flint import acb, arb, fmpq, fmpq_mat

from ._law import ControllerCoefficients

__all__ = ["ControllerTerms", "controller_terms", "rounded"]


def _q(x: float) -> fmpq:
    num, den = float(x).as_integer_ratio()
    return fmpq(num, den)


def rounded(coeffs: ControllerCoefficients, precision: str) -> ControllerCoefficients:
    """The coefficients as the C file holds them: unchanged for ``double``, each rounded to the
    nearest ``float`` (IEEE single) for ``float``."""
    if precision == "double":
        return coeffs

    def r(arr: np.ndarray) -> np.ndarray:
        out = np.asarray(arr, dtype=np.float32).astype(np.float64)
        out.setflags(write=False)
        return out

    return replace(coeffs, Phi=r(coeffs.Phi), Gy=r(coeffs.Gy), Gu=r(coeffs.Gu), C1=r(coeffs.C1),
                   D11=float(np.float32(coeffs.D11)), D12=r(coeffs.D12), C2=r(coeffs.C2),
                   D21=r(coeffs.D21))


def _poly_arb(coeffs: list) -> list[arb]:
    return [arb(int(c.p)) / int(c.q) for c in coeffs]


def _horner(coeffs: list[arb], x: acb) -> acb:
    acc = acb(0)
    for c in reversed(coeffs):
        acc = acc * x + c
    return acc


@dataclass(frozen=True)
class ControllerTerms:
    """The controller's part of ``G``: exact polynomials in ``delta``, and the delay weights.

    Attributes
    ----------
    ts : float
    n_states, buffer_len, n_signals : int
    p_c : list of arb
        ``det(delta I - F)``, ascending (exact rationals as balls).
    s_u, s_y : list of list of arb
        ``s_u[0] = s_{C1, Gu/T}``, ``s_u[1 + g] = s_{C2_g, Gu/T}``; likewise ``s_y`` for ``Gy``.
    delays : tuple of (int, int, arb)
        ``(lag, signal, weight)`` per delay channel.
    d11 : arb
    d21 : tuple of arb
    """

    ts: float
    n_states: int
    buffer_len: int
    n_signals: int
    p_c: list
    s_u: list
    s_y: list
    delays: tuple
    d11: arb
    d21: tuple

    def at(self, z: acb, delta: acb) -> tuple[acb, acb]:
        """``a(z)``, ``b(z)`` at a point or ball ``z`` (``delta = (z - 1) / T`` given with it)."""
        pc = _horner(self.p_c, delta)
        w = [acb(0)] * self.n_signals
        for lag, g, weight in self.delays:
            w[g] += weight * z ** (-lag)
        su = [_horner(c, delta) for c in self.s_u]
        sy = [_horner(c, delta) for c in self.s_y]
        a = pc - su[0]
        b = sy[0] + self.d11 * pc
        for g in range(self.n_signals):
            a -= w[g] * su[1 + g]
            b += w[g] * (sy[1 + g] + self.d21[g] * pc)
        return a, b

    def jet(self, z: acb, delta: acb) -> tuple[acb, acb, acb, acb]:
        """``a``, ``b`` and their derivatives ``da/dz``, ``db/dz`` at a point or ball ``z``."""
        T = arb(self.ts)
        pc, dpc = _horner_jet(self.p_c, delta)
        w = [acb(0)] * self.n_signals
        dw = [acb(0)] * self.n_signals
        for lag, g, weight in self.delays:
            zm = z ** (-lag)
            w[g] += weight * zm
            dw[g] -= weight * lag * zm / z
        su = [_horner_jet(c, delta) for c in self.s_u]
        sy = [_horner_jet(c, delta) for c in self.s_y]
        a = pc - su[0][0]
        da = (dpc - su[0][1]) / T
        b = sy[0][0] + self.d11 * pc
        db = (sy[0][1] + self.d11 * dpc) / T
        for g in range(self.n_signals):
            a -= w[g] * su[1 + g][0]
            da -= w[g] * su[1 + g][1] / T + dw[g] * su[1 + g][0]
            yb = sy[1 + g][0] + self.d21[g] * pc
            dyb = (sy[1 + g][1] + self.d21[g] * dpc) / T
            b += w[g] * yb
            db += w[g] * dyb + dw[g] * yb
        return a, b, da, db


def _horner_jet(coeffs: list[arb], x: acb) -> tuple[acb, acb]:
    """A polynomial and its derivative at ``x`` (Horner)."""
    p, dp = acb(0), acb(0)
    for c in reversed(coeffs):
        dp = dp * x + p
        p = p * x + c
    return p, dp


def _adj_form(F: fmpq_mat, pc: list, v: np.ndarray, w: list[fmpq]) -> list:
    """``v adj(delta I - F) w`` = ``det(delta I - F + w v) - det(delta I - F)``, ascending."""
    n = F.nrows()
    if n == 0:
        return []
    M = fmpq_mat(n, n)
    for i in range(n):
        for j in range(n):
            M[i, j] = F[i, j] - w[i] * _q(v[j])
    up = M.charpoly().coeffs()
    up = up + [fmpq(0)] * (n + 1 - len(up))
    pcs = pc + [fmpq(0)] * (n + 1 - len(pc))
    out = [up[i] - pcs[i] for i in range(n + 1)]
    return out[:n]


def controller_terms(coeffs: ControllerCoefficients) -> ControllerTerms:
    """The exact controller part of the sampled loop's characteristic function.

    Parameters
    ----------
    coeffs : ControllerCoefficients
        As :func:`rounded` gives them (the C file's numbers).

    Returns
    -------
    ControllerTerms
    """
    c = coeffs
    n = c.n_states
    t = _q(c.ts)
    F = fmpq_mat(n, n)
    for i in range(n):
        for j in range(n):
            F[i, j] = (_q(c.Phi[i, j]) - (1 if i == j else 0)) / t
    pc = F.charpoly().coeffs() if n else [fmpq(1)]
    gu = [_q(x) / t for x in c.Gu]
    gy = [_q(x) / t for x in c.Gy]
    rows = [np.asarray(c.C1, dtype=float)] + [np.asarray(c.C2[g], dtype=float)
                                               for g in range(c.n_signals)]
    s_u = [_poly_arb(_adj_form(F, pc, v, gu)) for v in rows]
    s_y = [_poly_arb(_adj_form(F, pc, v, gy)) for v in rows]
    delays = tuple((int(m), int(g), arb(float(wt))) for m, g, wt in zip(c.lags, c.signal, c.D12,
                                                                        strict=True))
    return ControllerTerms(float(c.ts), n, c.buffer_len, c.n_signals, _poly_arb(pc), s_u, s_y,
                           delays, arb(float(c.D11)), tuple(arb(float(x)) for x in c.D21))
