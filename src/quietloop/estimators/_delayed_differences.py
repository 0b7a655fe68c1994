"""Derivatives by delayed finite differences, eq. (22)/(23).

``ybar^(0) = yhat`` and ``ybar^(j)(t) = (ybar^(j-1)(t) - ybar^(j-1)(t-h)) / h``.
Unrolled, this is (23):

.. math::  \\bar y^{(i)}(t) = h^{-i} \\sum_{j=0}^{i} (-1)^j \\binom{i}{j} \\hat y(t - jh),

realised here with one delay channel per lag ``j h`` (j = 1..order-1) so that
the result is a *retarded* system (``D22 = 0``); the chained form (22) would
feed a delayed signal into another delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import comb

import numpy as np

from .._errors import ParameterError, invalid
from .._lib import MAX_ORDER, positive, positive_int
from .._systems import DelaySystem
from ._base import Estimator, Tunable, estimate_names

__all__ = ["DelayedDifferences", "largest_step", "smallest_step"]


def smallest_step(order: int) -> float:
    """Smallest ``h`` for which the highest difference keeps a correct digit.

    ``ybar^(g) = h^-g sum_j (-1)^j C(g, j) yhat(t - jh)`` with ``g = order - 1``: rounding
    each sample by a relative ``eps`` (2^-52) leaves an error up to ``2^g eps |yhat| / h^g``.
    For a signal whose g-th derivative is as large as itself (unit time scale) nothing is
    left of the estimate once that reaches 1, i.e. below ``h = 2 eps^(1/g)`` (1.2e-5 s for
    order 4).

    Parameters
    ----------
    order : int
        Number of estimates (the relative degree).

    Returns
    -------
    float
        The bound in seconds (0 for order 1, which has no difference).
    """
    g = order - 1
    return 2.0 * math.pow(np.finfo(float).eps, 1.0 / g) if g > 0 else 0.0


def largest_step(order: int) -> float:
    """Largest ``h`` for which ``h^(order-1)`` and the delays stay far from overflow.

    Parameters
    ----------
    order : int
        Number of estimates (the relative degree).

    Returns
    -------
    float
        ``(largest double / 2^order)^(1/(order-1))`` seconds (infinite for order 1).
    """
    g = order - 1
    return math.pow(np.finfo(float).max / 2.0**order, 1.0 / g) if g > 0 else math.inf


@dataclass(frozen=True)
class DelayedDifferences(Estimator):
    """Backward differences of step ``h`` of the filtered output.

    Parameters
    ----------
    h : float
        Difference step in seconds (> 0).
    order : int
        Number of estimates ``ybar0..ybar{order-1}`` (the relative degree).

    Raises
    ------
    ParameterError
        If ``h`` is not a finite number > 0, if ``order`` is not an integer in
        [1, 64], or if ``h`` is so small (or large) that the weights ``1/h^i``
        overflow or that rounding alone swamps the highest difference
        (see :func:`smallest_step`).

    Notes
    -----
    The history of ``yhat`` before t = 0 is zero unless the simulation is
    given another one (``simulate(..., history=...)``), which matches the
    filter's ``xi(0) = 0``.
    """

    type_name = "delayed_differences"
    schema = (("h", "number", True),)
    #: h: a step of the delays, kept a multiple of the sample time when tuned
    tunables = (Tunable("h", "step", proposed=(0.25, 2)),)

    h: float
    order: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "h", positive("h", self.h, "use a small positive step, e.g. 0.05"))
        object.__setattr__(self, "order", positive_int("order", self.order,
                                                       "use the relative degree of the plant",
                                                       maximum=MAX_ORDER))
        g = self.order - 1
        if g and self.h < smallest_step(self.order):
            raise ParameterError(invalid(
                "h", self.h, f"is so small that the weights 1/h^{g} of the highest difference "
                f"amplify the rounding of yhat (relative 2^-52) by 2^{g}/h^{g}, beyond the size "
                f"of the estimate: ybar{g} would carry no correct digit (or the weights overflow)",
                f"use h >= {smallest_step(self.order):.3g} s for order={self.order} (the paper "
                "uses h = 0.05)"))
        if g and self.h > largest_step(self.order):
            raise ParameterError(invalid(
                "h", self.h, f"is so large that h^{g} overflows (and the delays up to "
                f"{g}h are beyond any horizon)", f"use h <= {largest_step(self.order):.3g} s"))

    def weights(self) -> np.ndarray:
        """Matrix ``W[i, j] = h^-i (-1)^j C(i, j)`` so that ``ybar_i = sum_j W[i, j] yhat(t - jh)``."""
        W = np.zeros((self.order, self.order))
        for i in range(self.order):
            for j in range(i + 1):
                W[i, j] = (-1) ** j * comb(i, j) / self.h**i
        return W

    def system(self, name: str = "estimator") -> DelaySystem:
        """Static system with delay channels ``yhat(t - j h)``, j = 1..order-1.

        The delays are the products ``j * h`` in floating point (one rounding each), so that
        the simulator's grid recognises them as the integer multiples of one base delay ``h``
        that they are (:func:`quietloop.simulation._grid.aligned_step`), whatever ``h``.

        Parameters
        ----------
        name : str, optional
            Name of the returned system.
        """
        W = self.weights()
        q = self.order - 1
        return DelaySystem(
            np.zeros((0, 0)), None, None, W[:, :1],
            D12=W[:, 1:], D21=np.ones((q, 1)), tau=[j * self.h for j in range(1, q + 1)],
            inputs=["yhat"], outputs=estimate_names(self.order), name=name,
        )

    def to_dict(self, plant_k: float | None = None) -> dict:
        """``{"type": "delayed_differences", "h": h}`` (the order comes from the law).

        Parameters
        ----------
        plant_k : float, optional
            Unused (no parameter depends on the plant).
        """
        return {"type": self.type_name, "h": self.h}

    @classmethod
    def from_dict(cls, data: dict, *, order: int, k: float = 1.0) -> DelayedDifferences:
        """Build from ``h``; see :meth:`Estimator.from_dict`.

        Parameters
        ----------
        data : dict
            The file table.
        order : int
            Number of estimates.
        k : float, optional
            Unused.

        Returns
        -------
        DelayedDifferences
        """
        return cls(h=data["h"], order=order)

    def describe(self) -> dict:
        return {"type": "delayed_differences", "h": self.h, "order": self.order}
