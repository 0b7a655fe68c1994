"""Noise gains over a box whose parameters enter nonlinearly: a search over its members.

Where ``Q(j omega)`` and ``k R(j omega)`` are not affine in the parameters (products, powers,
quotients of physical parameters), the closed form of :mod:`~quietloop.analysis._gains._worst_gain`
(the worst case over the box's edges at each frequency) does not apply.  The worst case is then
*searched*: every vertex of the box (at most ``2^10``), the nominal point and a seeded Sobol
sample, each member's transfer function evaluated exactly at each frequency.  The largest value
found is attained (a lower bound of the worst case), and the result says it is a search.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.stats import qmc

from ..._model import ParameterBox

__all__ = ["member_cloud", "member_gains", "transfer_terms"]

#: vertices enumerated at most, and Sobol points added
MAX_VERTICES = 1024
SAMPLES = 64


def transfer_terms(kind: str, i: int, input: str, s: np.ndarray, av: np.ndarray, Nv: np.ndarray,
                   Mv: np.ndarray | None, kR: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` with ``H = (A + B Q) / (C + D Q)`` at ``s`` for one output and input.

    ``av``, ``Nv``, ``Mv`` are the controller's denominator, its numerator and the estimate's
    numerator at ``s``; ``kR`` the plant's ``k R(s)``.
    """
    zero = np.zeros_like(s)
    if kind in ("z", "e"):
        M = Mv if kind == "e" else zero  # the estimate's transfer times a
        if input == "w":
            A, B = s**i * kR * Nv, -M
        else:
            A, B = s**i * av - M, zero
    else:
        A, B = (zero, Nv) if input == "w" else (Nv, zero)
    return A, B, -kR * Nv, av


def member_cloud(box: ParameterBox, first: np.ndarray | None = None, *, samples: int = SAMPLES,
                 seed: int = 0, max_vertices: int = MAX_VERTICES) -> np.ndarray:
    """The members searched: ``first`` (default the nominal point), the vertices (when there are
    at most ``max_vertices``) and ``samples`` seeded Sobol points (rounded up to a power of 2;
    none for 0), in the box's name order."""
    pts = [np.asarray(box.nominal_point if first is None else first, dtype=float)[None]]
    if 2**box.dimension <= max_vertices:
        pts.append(box.vertices())
    if samples > 0:
        sob = qmc.Sobol(box.dimension, scramble=True, seed=seed).random_base2(
            max(1, math.ceil(math.log2(samples))))
        pts.append(box.lower + (box.upper - box.lower) * sob)
    return np.vstack(pts)


def member_gains(loop: Any, points: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``|H(j omega)|`` of each member (rows) at each frequency (columns).

    Parameters
    ----------
    loop : _Loop
        The frequency-independent parts of :mod:`~quietloop.analysis._gains._worst_gain`.
    points : ndarray, shape (P, p)
        Members, in the box's name order.
    omega : ndarray
        rad/s.
    """
    s = 1j * np.asarray(omega, dtype=float)
    av = np.polyval(loop.a_desc, s)
    Nv = loop.N(s)
    Mv = loop.M(s) if loop.kind == "e" else None
    out = np.empty((len(points), s.size))
    for row, p in enumerate(points):
        plant = loop.box.plant_at(p)
        kR = plant.k * np.polyval(plant.R, s)
        Q = np.polyval(plant.Q, s)
        A, B, C, D = transfer_terms(loop.kind, loop.index, loop.input, s, av, Nv, Mv, kR)
        out[row] = np.abs((A + B * Q) / (C + D * Q))
    return out
