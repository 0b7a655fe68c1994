"""The modified ("low-power") high-gain observer, eq. (44), for any order n >= 2.

Astolfi & Marconi's observer is a chain of ``n - 1`` two-dimensional blocks
with gains of powers ``ell`` and ``ell^2`` only:

.. math::

    \\dot\\eta_i = A \\eta_i + N \\eta_{i+1}
                 + \\operatorname{diag}(\\ell, \\ell^2) K_i (e_i - [1\\;0]\\eta_i),

with ``A = [[0, 1], [0, 0]]``, ``N = [[0, 0], [0, 1]]`` (so ``N eta_{i+1}``
adds the second component of the next block), ``e_1 = y`` and
``e_i = [0 1] eta_{i-1}``; the last block has no ``N`` term.  The estimates are
``ybar_j = eta_{j+1,1}`` (j = 0..n-2) and ``ybar_{n-1} = eta_{n-1,2}``.

With ``inject_input=True`` the known input channel ``k u`` (``k`` the nominal
high-frequency gain) also enters the second state of the last block, which
is where the observer's model of ``z^(n)`` sits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._errors import ParameterError, ShapeError, invalid
from .._lib import MAX_ORDER, gain_powers_fit, positive, positive_int, real_vector
from .._systems import DelaySystem
from ._base import Estimator, Tunable, estimate_names

__all__ = ["PAPER_LPHGO_ELL", "PAPER_LPHGO_GAINS", "LowPowerHighGainObserver"]

#: gains printed in (44): K_1 = (0.5, 0.16), K_2 = (0.5, 0.0525), K_3 = (0.5, 0.0171), ell = 110
PAPER_LPHGO_ELL = 110.0
PAPER_LPHGO_GAINS = ((0.5, 0.16), (0.5, 0.0525), (0.5, 0.0171))


@dataclass(frozen=True)
class LowPowerHighGainObserver(Estimator):
    """Low-power high-gain observer of order ``n`` (``n - 1`` blocks).

    Parameters
    ----------
    ell : float
        High-gain parameter (> 0).
    gains : sequence of (float, float), optional
        ``K_i = (k_i1, k_i2)`` for each of the ``n - 1`` blocks.  Default: the
        paper's gains (order 4); other orders must give them.
    order : int, optional
        Number of estimates (>= 2); inferred from ``gains`` when omitted.  When both are
        given they must agree (never silently changed).
    inject_input : bool, optional
        Feed ``k u`` into the last block (input ``"u"``).
    k : float, optional
        Gain of the injected input (the plant's nominal ``k``), > 0.

    Raises
    ------
    ParameterError
        For ``order < 2``, missing gains, or an observer whose error dynamics
        (for a chain-of-integrators plant) are not asymptotically stable.
    """

    type_name = "low_power_high_gain"
    schema = (("ell", "number", False), ("gains", "pairs", False), ("inject_input", "boolean", False),
              ("k", "number", False))
    order_key = "gains"
    tunables = (Tunable("ell", label="ℓ", proposed=(0.25, 4)), Tunable("gains", "factors"))

    ell: float = PAPER_LPHGO_ELL
    gains: tuple[tuple[float, float], ...] | None = None
    order: int | None = None
    inject_input: bool = False
    k: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "ell", positive("ell", self.ell, "use a positive gain, e.g. 110"))
        object.__setattr__(self, "k", positive("k", self.k, "use the plant's nominal k > 0"))
        if self.order is not None:
            positive_int("order", self.order, "use the relative degree (>= 2)", minimum=2,
                         maximum=MAX_ORDER)
        if self.gains is None:
            if self.order not in (None, 4):
                raise ParameterError(invalid(
                    "gains", None, f"has no default for order={self.order!r} (only the paper's "
                    "order 4 has printed gains)", f"pass {max(self.order - 1, 1)} pairs (k1, k2)"))
            gains: Sequence = PAPER_LPHGO_GAINS
        else:
            gains = self.gains
        K = real_vector("gains", gains)
        if K.size % 2 or K.size < 2:
            raise ShapeError(
                f"gains={np.asarray(gains).tolist()!r} must be pairs (k_i1, k_i2), one per block. "
                "Fix: give a list of (k1, k2) pairs, n - 1 of them for order n."
            )
        K = K.reshape(-1, 2)
        order = K.shape[0] + 1
        # an observer of another order than the one asked for is never built quietly
        if self.order is not None and self.order != order:
            raise ShapeError(
                f"gains has {K.shape[0]} pair(s), i.e. order {order}, but order={self.order!r}. "
                "Fix: give order - 1 pairs, or omit order."
            )
        object.__setattr__(self, "gains", tuple((float(a), float(b)) for a, b in K))
        object.__setattr__(self, "order", order)
        object.__setattr__(self, "inject_input", bool(self.inject_input))
        gain_powers_fit("ell", self.ell, 2, float(np.max(np.abs(K))))
        eig = np.linalg.eigvals(self.system().A)
        if np.max(eig.real) >= 0:
            raise ParameterError(
                f"gains={[list(g) for g in self.gains]!r} with ell={self.ell:g}: the observer's "
                f"error dynamics are not stable (rightmost eigenvalue {eig[np.argmax(eig.real)]:.4g})."
                " Fix: choose gains that make each block's polynomial lambda^2 + k1 lambda + k2 "
                "Hurwitz with enough separation between blocks."
            )

    def system(self, name: str = "estimator") -> DelaySystem:
        """Observer with input ``yhat`` (and ``u`` when injecting).

        Parameters
        ----------
        name : str, optional
            Name of the returned system.
        """
        nb = self.order - 1
        size = 2 * nb
        A = np.zeros((size, size))
        B = np.zeros((size, 2))
        for i, (k1, k2) in enumerate(self.gains):
            r = 2 * i
            A[r, r + 1] = 1.0
            A[r, r] -= self.ell * k1
            A[r + 1, r] -= self.ell**2 * k2
            if i + 1 < nb:
                A[r + 1, r + 3] += 1.0  # N eta_{i+1}
            if i == 0:
                B[r, 0], B[r + 1, 0] = self.ell * k1, self.ell**2 * k2
            else:
                A[r, r - 1] += self.ell * k1  # e_i = second component of eta_{i-1}
                A[r + 1, r - 1] += self.ell**2 * k2
        B[size - 1, 1] = self.k
        C = np.zeros((self.order, size))
        for j in range(self.order - 1):
            C[j, 2 * j] = 1.0
        C[self.order - 1, size - 1] = 1.0
        inputs = ["yhat", "u"] if self.inject_input else ["yhat"]
        states = [f"eta{i + 1}_{c}" for i in range(nb) for c in (1, 2)]
        return DelaySystem(A, B[:, : len(inputs)], C, inputs=inputs,
                           outputs=estimate_names(self.order), states=states, name=name)

    @property
    def uses_input(self) -> bool:
        return self.inject_input

    def to_dict(self, plant_k: float | None = None) -> dict:
        """``{"type": "low_power_high_gain", "ell", "gains", "inject_input"[, "k"]}``.

        Parameters
        ----------
        plant_k : float, optional
            ``k`` is written only when it differs from this.

        Returns
        -------
        dict
        """
        out = {"type": self.type_name, "ell": self.ell, "gains": [list(g) for g in self.gains or ()],
               "inject_input": self.inject_input}
        if plant_k is None or self.k != plant_k:
            out["k"] = self.k
        return out

    @classmethod
    def from_dict(cls, data: dict, *, order: int, k: float = 1.0) -> LowPowerHighGainObserver:
        """Build from ``ell``, ``gains``, ``inject_input`` and ``k`` (default: the plant's).

        Parameters
        ----------
        data : dict
            The file table.
        order : int
            Number of estimates.
        k : float, optional
            The plant's high-frequency gain, used when the table has no ``k``.

        Returns
        -------
        LowPowerHighGainObserver
        """
        gains = data.get("gains")
        return cls(ell=data.get("ell", PAPER_LPHGO_ELL), order=order,
                   inject_input=data.get("inject_input", False), k=data.get("k", k),
                   gains=None if gains is None else tuple(tuple(g) for g in gains))

    def describe(self) -> dict:
        return {"type": "low_power_high_gain", "ell": self.ell,
                "gains": [list(g) for g in self.gains], "inject_input": self.inject_input,
                "k": self.k}
