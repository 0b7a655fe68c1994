"""Sums of sinusoids (14) and seeded band-limited noise: signals with an exact generator."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .._errors import ShapeError, bad_value
from ._signal_base import Exosystem, Signal, _floats, _real

__all__ = ["BandLimitedNoise", "Sinusoids"]


@dataclass(frozen=True)
class Sinusoids(Signal):
    """Sum of sinusoids ``w(t) = Σ A_i sin(ω_i t + φ_i)`` (eq. (14) of the paper).

    Parameters
    ----------
    amplitudes : sequence of float
        ``A_i`` (any real).
    frequencies : sequence of float
        ``ω_i`` in rad/s, >= 0 (``ω = 0`` gives the constant ``A sin φ``).
    phases : sequence of float, optional
        ``φ_i`` in rad (default 0).

    Raises
    ------
    ParameterError
        If a value is not finite, a frequency is negative, there is no term,
        or (``ShapeError``) the lengths differ.

    Notes
    -----
    The generator has, per term, the state ``[sin(ω t + φ), cos(ω t + φ)]``,
    the block ``[[0, ω], [-ω, 0]]`` and the output weights ``[A, 0]``.
    """

    type_name = "sinusoids"
    schema = (("amplitudes", "numbers", True), ("frequencies", "numbers", True),
              ("phases", "numbers", False))

    amplitudes: tuple[float, ...]
    frequencies: tuple[float, ...]
    phases: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        amp = _floats(self.amplitudes, "amplitudes")
        freq = _floats(self.frequencies, "frequencies")
        ph = (0.0,) * len(freq) if self.phases is None else _floats(self.phases, "phases")
        if not (len(amp) == len(freq) == len(ph)):
            raise bad_value("amplitudes, frequencies, phases", (len(amp), len(freq), len(ph)),
                            "have different lengths", "give one of each per term", ShapeError)
        if not freq:
            raise bad_value("frequencies", [], "is empty", "give at least one term, or use Zero()")
        if min(freq) < 0:
            raise bad_value("frequencies", list(freq), f"contains the negative frequency "
                            f"{min(freq):g} rad/s", "use ω >= 0 (A sin(-ω t + φ) = "
                            "A sin(ω t + π - φ): flip the phase)")
        object.__setattr__(self, "amplitudes", amp)
        object.__setattr__(self, "frequencies", freq)
        object.__setattr__(self, "phases", ph)

    @cached_property
    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.amplitudes), np.array(self.frequencies), np.array(self.phases)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros(t.shape)
        for a, w, p in zip(*self._arrays, strict=True):
            out += a * np.sin(w * t + p)
        return out

    def exosystem(self) -> Exosystem:
        """Generator with per-term state ``[sin(ω t + φ), cos(ω t + φ)]``."""
        amp, freq, ph = self._arrays
        v = freq.size
        A = np.zeros((2 * v, 2 * v))
        A[0::2, 1::2] = np.diag(freq)
        A[1::2, 0::2] = -np.diag(freq)
        C = np.zeros(2 * v)
        C[0::2] = amp

        def states(t: np.ndarray) -> np.ndarray:
            arg = np.outer(t, freq) + ph
            out = np.empty((t.size, 2 * v))
            out[:, 0::2] = np.sin(arg)
            out[:, 1::2] = np.cos(arg)
            return out

        return Exosystem(A, C, states)

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "sinusoids", "amplitudes", "frequencies" (rad/s)[, "phases" (rad)]}``."""
        out: dict[str, Any] = {"type": self.type_name, "amplitudes": list(self.amplitudes),
                               "frequencies": list(self.frequencies)}
        if any(self.phases or ()):
            out["phases"] = list(self.phases or ())
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Sinusoids:
        """Build from ``amplitudes``, ``frequencies`` and optional ``phases``.

        Parameters
        ----------
        data : dict
            The file table.

        Returns
        -------
        Sinusoids
        """
        phases = data.get("phases")
        return cls(tuple(data["amplitudes"]), tuple(data["frequencies"]),
                   None if phases is None else tuple(phases))


@dataclass(frozen=True)
class BandLimitedNoise(Signal):
    """Seeded random-phase multisine: band-limited noise with a given RMS.

    ``components`` frequencies are drawn uniformly in ``[low, high]`` rad/s
    and phases uniformly in ``[0, 2π)`` by ``numpy.random.default_rng(seed)``;
    every term has the amplitude ``rms * sqrt(2 / components)``, so that the
    mean power over a long window is ``rms**2``.

    Parameters
    ----------
    low, high : float
        Band in rad/s, ``0 < low < high``.
    rms : float
        Root-mean-square value, >= 0.
    seed : int
        Seed (>= 0); the same seed gives the same signal.
    components : int, optional
        Number of sinusoids, >= 1 (default 64).

    Raises
    ------
    ParameterError
        If the band, ``rms``, ``seed`` or ``components`` is invalid.
    """

    type_name = "band_limited"
    schema = (("low", "number", True), ("high", "number", True), ("rms", "number", True),
              ("seed", "integer", True), ("components", "integer", False))

    low: float
    high: float
    rms: float
    seed: int
    components: int = 64

    def __post_init__(self) -> None:
        low, high = _real(self.low, "low"), _real(self.high, "high")
        if not 0 < low < high:
            raise bad_value("low, high", (low, high), "must satisfy 0 < low < high (rad/s)",
                            "give a positive band with low below high")
        rms = _real(self.rms, "rms")
        if rms < 0:
            raise bad_value("rms", rms, "is negative", "give rms >= 0")
        for label, val, least in (("seed", self.seed, 0), ("components", self.components, 1)):
            if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < least:
                raise bad_value(label, val, f"must be an integer >= {least}",
                                f"give an integer >= {least}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "rms", rms)
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "components", int(self.components))

    @cached_property
    def _sinusoids(self) -> Sinusoids:
        rng = np.random.default_rng(self.seed)
        freq = rng.uniform(self.low, self.high, self.components)
        phase = rng.uniform(0.0, 2.0 * np.pi, self.components)
        amp = np.full(self.components, self.rms * math.sqrt(2.0 / self.components))
        return Sinusoids(tuple(amp), tuple(freq), tuple(phase))

    def as_sinusoids(self) -> Sinusoids:
        """The same signal as an explicit :class:`Sinusoids`."""
        return self._sinusoids

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return self._sinusoids(t)

    def exosystem(self) -> Exosystem:
        """Generator of :meth:`as_sinusoids`."""
        return self._sinusoids.exosystem()

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "band_limited", "low", "high" (rad/s), "rms", "seed", "components"}``."""
        return {"type": self.type_name, "low": self.low, "high": self.high, "rms": self.rms,
                "seed": self.seed, "components": self.components}
