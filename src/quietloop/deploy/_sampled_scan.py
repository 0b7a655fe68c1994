"""The sample time, certified: the sampled loop's certificate at each ``Ts = h / N``."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from .._errors import ParameterError, invalid
from .._model import OutputFeedback, ParameterBox
from ._law import controller_with_estimate
from ._sampled_certificate import MAX_PIECES, SampledCertificate, certify_sampled

__all__ = ["SampledScan", "sampled_ts_scan"]

#: the divisors tried by default
N_MAX = 10
#: the base of a design without delays (any Ts is valid there): the paper's h
FREE_BASE = 0.05


@dataclass(frozen=True)
class SampledScan:
    """The sampled certificate at ``Ts = base / N`` for ``N = 1 .. n_max``.

    Attributes
    ----------
    base : float
        ``h`` (s), or :data:`FREE_BASE` for a design without delays.
    certificates : tuple of (int, SampledCertificate)
    largest_proved : float or None
        The largest ``Ts`` tried whose sampled loop is proved robustly stable.
    all_smaller_proved : float or None
        The largest ``Ts`` from which every smaller one tried is proved too.
    seconds : float
    """

    base: float
    certificates: tuple[tuple[int, SampledCertificate], ...]
    largest_proved: float | None
    all_smaller_proved: float | None
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"base": self.base, "largest_proved": self.largest_proved,
                "all_smaller_proved": self.all_smaller_proved, "seconds": self.seconds,
                "rows": [{"N": N, **c.to_dict()} for N, c in self.certificates]}

    def format(self) -> str:
        """A table for a terminal."""
        lines = [f"{'N':>4}  {'Ts [s]':>10}  {'verdict':<16}  {'rho bound':>11}  "
                 f"{'rho search':>11}"]
        for N, c in self.certificates:
            bound = "-" if c.rho_bound is None else f"{c.rho_bound:.8f}"
            lines.append(f"{N:>4}  {c.ts:>10.6g}  {c.verdict:<16}  {bound:>11}  "
                         f"{c.rho_search:>11.8f}")
        best = ("none proved" if self.largest_proved is None else
                f"largest Ts proved: {self.largest_proved:.6g} s")
        tail = ("" if self.all_smaller_proved is None else
                f"; every Ts tried from {self.all_smaller_proved:.6g} s down is proved")
        lines.append(best + tail)
        return "\n".join(lines)


def sampled_ts_scan(box: ParameterBox, law: OutputFeedback, n_max: int = N_MAX,
                    precision: str = "double", *, max_pieces: int = MAX_PIECES,
                    time_limit: float = 60.0, progress: bool = False) -> SampledScan:
    """Certify the sampled loop over the box at every ``Ts = h / N``, ``N = 1 .. n_max``.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    n_max : int, optional
        Largest divisor.
    precision : {"double", "float"}, optional
    max_pieces, time_limit : optional
        Each certificate's budget (pieces, seconds).
    progress : bool, optional

    Returns
    -------
    SampledScan

    Raises
    ------
    ParameterError
        For a bad ``n_max`` (and as :func:`certify_sampled`).
    """
    if isinstance(n_max, bool) or int(n_max) != n_max or not 1 <= n_max <= 1000:
        raise ParameterError(invalid("n_max", n_max, "must be an integer in 1 .. 1000",
                                     f"give e.g. {N_MAX}"))
    start = time.perf_counter()
    tau = controller_with_estimate(law).tau
    base = float(tau.min()) if tau.size else FREE_BASE
    rows = []
    for N in range(1, int(n_max) + 1):
        rows.append((N, certify_sampled(box, law, base / N, precision, margin=False,
                                        max_pieces=max_pieces, time_limit=time_limit,
                                        progress=progress)))
    proved = [c.ts for _, c in rows if c.verdict == "robustly stable"]
    streak = None
    for _, c in reversed(rows):
        if c.verdict != "robustly stable":
            break
        streak = c.ts
    return SampledScan(base, tuple(rows), max(proved) if proved else None, streak,
                       time.perf_counter() - start)
