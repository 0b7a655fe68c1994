"""The classical high-gain observer, eq. (43), for any order.

``xi' = A_c xi + diag(ell, ell^2, ..., ell^n) a (y - xi_1)`` with ``A_c`` the
chain of integrators.  Its error dynamics have the characteristic polynomial
``ell^n p(lambda / ell)``, ``p(lambda) = lambda^n + a_1 lambda^{n-1} + ... + a_n``,
so their eigenvalues are ``ell`` times the roots of ``p``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import comb

import numpy as np

from .._errors import ParameterError, ShapeError, invalid
from .._lib import MAX_ORDER, gain_powers_fit, positive, positive_int, real_vector, require_hurwitz
from .._systems import DelaySystem
from ._base import Estimator, Tunable, estimate_names

__all__ = ["PAPER_HGO_COEFFICIENTS", "PAPER_HGO_ELL", "HighGainObserver"]

#: gains printed in (43): 110 * [1, 110 * 0.35, 110^2 * 0.05, 110^3 * 0.0024]
PAPER_HGO_ELL = 110.0
#: the normalized coefficients of (43): the gains are ell^i times these
PAPER_HGO_COEFFICIENTS = (1.0, 0.35, 0.05, 0.0024)


@dataclass(frozen=True)
class HighGainObserver(Estimator):
    """High-gain observer of order ``n``.

    Parameters
    ----------
    ell : float
        High-gain parameter (> 0); the paper uses 110.
    coefficients : sequence of float, optional
        ``a_1..a_n``; ``lambda^n + a_1 lambda^{n-1} + ... + a_n`` must be
        Hurwitz.  Default: the paper's ``(1, 0.35, 0.05, 0.0024)`` when
        ``order == 4``, else the binomial coefficients of ``(lambda + 1)^n``.
    order : int, optional
        Number of estimates.  Needed only when ``coefficients`` is omitted (then
        default 4); when both are given, ``coefficients`` must hold ``order``
        values, else a :class:`~quietloop._errors.ShapeError` (a ParameterError)
        names both.

    Raises
    ------
    ParameterError
        For ``ell <= 0``, an order out of range, empty or non-Hurwitz
        coefficients, or coefficients whose number is not ``order``.
    """

    type_name = "high_gain"
    schema = (("ell", "number", False), ("coefficients", "numbers", False))
    order_key = "coefficients"
    tunables = (Tunable("ell", label="ℓ", proposed=(0.25, 4)), Tunable("coefficients", "hurwitz"))

    ell: float = PAPER_HGO_ELL
    coefficients: tuple[float, ...] | None = None
    order: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "ell", positive("ell", self.ell, "use a positive gain, e.g. 110"))
        n = None if self.order is None else positive_int("order", self.order,
                                                         "use the relative degree", maximum=MAX_ORDER)
        if self.coefficients is None:
            n = 4 if n is None else n
            coeffs: Sequence[float] = (
                PAPER_HGO_COEFFICIENTS if n == 4 else [comb(n, i) for i in range(1, n + 1)]
            )
        else:
            coeffs = self.coefficients
        a = real_vector("coefficients", coeffs)
        if a.size < 1:
            raise ParameterError(invalid("coefficients", list(coeffs), "is empty",
                                         "give a_1..a_n, one per estimated derivative"))
        if n is not None and a.size != n:
            # an observer of another order than the one asked for is never built quietly
            raise ShapeError(invalid(
                "coefficients", a.tolist(),
                f"has {a.size} value(s), an observer of order {a.size}, but order={self.order!r}",
                f"give {n} coefficients a_1..a_{n}, one per estimated derivative, or omit order "
                "(it then follows from the coefficients)"))
        require_hurwitz("coefficients", [1.0, *a.tolist()],
                        "lambda^n + a_1 lambda^(n-1) + ... + a_n", shown=a.tolist())
        object.__setattr__(self, "coefficients", tuple(float(x) for x in a))
        object.__setattr__(self, "order", a.size)
        gain_powers_fit("ell", self.ell, a.size, float(np.max(np.abs(a))))

    @property
    def gains(self) -> np.ndarray:
        """Output-injection vector ``ell^i a_i``, i = 1..n."""
        i = np.arange(1, self.order + 1)
        return self.ell**i * np.asarray(self.coefficients)

    def error_matrix(self) -> np.ndarray:
        """Error dynamics ``A_c - gains e_1^T``."""
        n = self.order
        A = np.eye(n, k=1)
        A[:, 0] -= self.gains
        return A

    def system(self, name: str = "estimator") -> DelaySystem:
        """Observer with input ``yhat`` and outputs ``ybar_i = xi_{i+1}``.

        Parameters
        ----------
        name : str, optional
            Name of the returned system.
        """
        n = self.order
        return DelaySystem(
            self.error_matrix(), self.gains.reshape(n, 1), np.eye(n),
            inputs=["yhat"], outputs=estimate_names(n),
            states=[f"xi{i + 1}" for i in range(n)], name=name,
        )

    def to_dict(self, plant_k: float | None = None) -> dict:
        """``{"type": "high_gain", "ell", "coefficients"}``.

        Parameters
        ----------
        plant_k : float, optional
            Unused (no parameter depends on the plant).
        """
        return {"type": self.type_name, "ell": self.ell,
                "coefficients": list(self.coefficients or ())}

    @classmethod
    def from_dict(cls, data: dict, *, order: int, k: float = 1.0) -> HighGainObserver:
        """Build from ``ell`` (default the paper's) and ``coefficients``.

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
        HighGainObserver
        """
        coeffs = data.get("coefficients")
        return cls(ell=data.get("ell", PAPER_HGO_ELL), order=order,
                   coefficients=None if coeffs is None else tuple(coeffs))

    def describe(self) -> dict:
        return {"type": "high_gain", "ell": self.ell, "coefficients": list(self.coefficients)}
