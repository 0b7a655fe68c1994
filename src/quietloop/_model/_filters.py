"""The low-pass filter cascade (3) and the noise bounds of Theorems 1 and 2.

``mu xi' = G xi + B y``, ``yhat = L xi``, ``xi(0) = 0``: a chain of ``r``
first-order lags with time constants ``mu sigma_j``, so that

.. math::  \\hat y = \\prod_{j=1}^r (\\mu \\sigma_j p + 1)^{-1} y .
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._errors import ParameterError, invalid
from .._lib import MAX_ORDER, positive, positive_int, real_vector
from .._systems import DelaySystem
from ._signal_tones import Sinusoids

__all__ = ["LowPassCascade"]


@dataclass(frozen=True)
class LowPassCascade:
    """Cascade of ``r`` first-order low-pass filters, eq. (3).

    Parameters
    ----------
    r : int
        Number of filters (>= 1).
    mu : float
        Small time-scale parameter, > 0 (seconds per unit sigma).
    sigma : float or sequence of float, optional
        The ``sigma_j > 0`` (length ``r``, or one value for all); default 1.

    Raises
    ------
    ParameterError
        If ``r < 1``, ``mu <= 0`` or some ``sigma_j <= 0``.
    """

    r: int
    mu: float
    sigma: tuple[float, ...] = field(default=(1.0,))

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", positive_int("r", self.r, "use e.g. r=2 or r=5 as in Table 1",
                                                       maximum=MAX_ORDER))
        object.__setattr__(self, "mu", positive("mu", self.mu, "use a small positive mu, e.g. 0.01"))
        sig = real_vector("sigma", self.sigma)
        if sig.size == 1:
            sig = np.full(self.r, sig[0])
        sig = real_vector("sigma", sig, self.r, f"(one per filter, r={self.r})")
        bad = np.flatnonzero(sig <= 0)
        if bad.size:
            raise ParameterError(invalid(f"sigma[{bad[0]}]", float(sig[bad[0]]), "must be > 0",
                                         "use positive sigma_j, e.g. 1"))
        object.__setattr__(self, "sigma", tuple(float(s) for s in sig))

    @property
    def time_constants(self) -> np.ndarray:
        """``mu sigma_j`` in seconds."""
        return self.mu * np.asarray(self.sigma)

    @property
    def G(self) -> np.ndarray:
        """The matrix ``G`` of (3)."""
        inv = 1.0 / np.asarray(self.sigma)
        G = np.diag(-inv)
        G[np.arange(1, self.r), np.arange(self.r - 1)] = inv[1:]
        return G

    @property
    def B(self) -> np.ndarray:
        """The vector ``B = [1/sigma_1, 0, ..., 0]^T`` of (3)."""
        b = np.zeros((self.r, 1))
        b[0, 0] = 1.0 / self.sigma[0]
        return b

    def system(self, name: str = "filter", input: str = "y", output: str = "yhat") -> DelaySystem:
        """The filter as a :class:`DelaySystem` (states ``xi1..xir``, zero initial state).

        Parameters
        ----------
        name, input, output : str
            Names of the block and its signals.

        Returns
        -------
        DelaySystem
        """
        L = np.zeros((1, self.r))
        L[0, -1] = 1.0
        return DelaySystem(
            self.G / self.mu, self.B / self.mu, L, inputs=[input], outputs=[output],
            states=[f"xi{j + 1}" for j in range(self.r)], name=name,
        )

    def magnitude(self, omega: Sequence[float] | np.ndarray) -> np.ndarray:
        """Gain ``prod_j 1 / sqrt(1 + omega^2 mu^2 sigma_j^2)`` at ``omega`` rad/s.

        Parameters
        ----------
        omega : array_like
            Angular frequencies, rad/s.
        """
        w = np.asarray(omega, dtype=float)[..., None]
        return np.prod(1.0 / np.sqrt(1.0 + (w * self.time_constants) ** 2), axis=-1)

    def theorem2_bound(self, noise: Sinusoids, delta4: float = 0.0) -> float:
        """Right side of (15): the bound on ``limsup |yhat - z|`` for a sinusoid-sum noise.

        Parameters
        ----------
        noise : Sinusoids
            The noise (14).
        delta4 : float, optional
            The filter's error on the noise-free signal, (8); 0 isolates the noise part.

        Returns
        -------
        float
        """
        if not isinstance(noise, Sinusoids):
            raise ParameterError(invalid("noise", type(noise).__name__, "is not a Sinusoids",
                                         "Theorem 2 holds for sums of sinusoids (14)"))
        amps = np.abs(np.asarray(noise.amplitudes, dtype=float))
        return float(np.sum(amps * self.magnitude(np.asarray(noise.frequencies))) + delta4)

