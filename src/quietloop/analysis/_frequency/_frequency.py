"""Frequency responses of delay systems, and the evaluation the frequency analyses share.

Exact delay factors ``e^{-j omega tau}`` throughout (no Padé).  For a
:class:`~quietloop._systems._systems.DelaySystem` with ``P(s) = C (sI - A)^{-1} B + D`` split
into the blocks of the external and the delay channels,

.. math::

    H(j\\omega) = P_{11} + P_{12} \\Delta (I - P_{22} \\Delta)^{-1} P_{21},
    \\qquad \\Delta = \\operatorname{diag}(e^{-j\\omega\\tau_i}),

evaluated for all frequencies at once (linear solves batched over stacked
``(len(omega), n, n)`` arrays), under :func:`frequency_response`,
:func:`~quietloop.analysis._frequency._steady_state.steady_state_amplitude` and
:func:`~quietloop.analysis._frequency._band.worst_case_band`.  The argument checks and the
counting evaluator of all three are here.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._errors import ParameterError, ShapeError, invalid
from ..._lib import reject_bool
from ..._systems import DelaySystem

__all__ = ["FrequencyResult", "frequency_response"]

_CHUNK = 4096  # frequencies per batched solve (bounds the memory of the stacked arrays)
#: local extrema refined per output in worst_case_band (and maxima polished per output in
#: steady_state_amplitude)
_MAX_CANDIDATES = 20


# ----------------------------------------------------------------- validation
def _system(system: Any) -> DelaySystem:
    if not isinstance(system, DelaySystem):
        raise ParameterError(invalid("system", type(system).__name__, "is not a DelaySystem",
                                     "pass a quietloop._systems._systems.DelaySystem (e.g. scenario.loop())"))
    return system


def _names(label: str, value: Any, valid: Sequence[str], single: bool = False) -> list[str]:
    """``value`` (a name or, unless ``single``, a list of names) as a list, checked against ``valid``."""
    names = [value] if isinstance(value, str) else None if single else value
    try:
        names = list(names)
    except TypeError:
        names = None
    if not names or not all(isinstance(n, str) for n in names):
        what = "one signal name" if single else "a signal name or a non-empty list of names"
        raise ParameterError(invalid(label, value, f"is not {what}", f"use names among {list(valid)}"))
    if unknown := [n for n in names if n not in valid]:
        raise ParameterError(invalid(label, value, f"has the unknown name(s) {unknown}",
                                     f"use names among {list(valid)}"))
    return names


def _real(value: Any) -> bool:  # a real number, not a bool
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _omega(omega: Any) -> np.ndarray:
    reject_bool("omega", omega, "pass frequencies in rad/s")
    if isinstance(omega, str | bytes):
        raise ParameterError(invalid("omega", omega, "is not an array of real numbers",
                                     "pass frequencies in rad/s"))
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid("omega", omega, "is not an array of real numbers",
                                     "pass frequencies in rad/s")) from exc
    if w.ndim > 1 or w.size == 0:
        raise ShapeError(invalid("omega", w.tolist(), "is not a non-empty 1-D array",
                                 "pass a 1-D array of frequencies"))
    w = np.atleast_1d(w)
    bad = ~np.isfinite(w) | (w <= 0)
    if np.any(bad):
        raise ParameterError(invalid("omega", w[bad][:5].tolist(), "has frequencies that are not finite "
                                     "and > 0 (rad/s)", "use e.g. numpy.geomspace(1, 1e4, 500)"))
    return w


# -------------------------------------------------------- batched evaluation
class _Evaluator:
    """``H(j omega)`` of a system restricted to some inputs and outputs, counting evaluations."""

    def __init__(self, system: DelaySystem, inputs: list[str], outputs: list[str]) -> None:
        self.system = system.select(inputs=inputs, outputs=outputs)
        self.calls = 0  # number of frequencies evaluated

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """Response at ``omega`` (rad/s, >= 0), shape (len(omega), p, m)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        self.calls += w.size
        return self.system.transfer_matrix(w)


# ----------------------------------------------------------- frequency response
@dataclass(frozen=True, eq=False)
class FrequencyResult:
    """Frequency response between named signals.

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Angular frequencies in rad/s.
    response : ndarray of complex, shape (N, n_out, n_in)
        ``H(j omega)``, exact delays included.
    inputs, outputs : tuple of str
        Names of the columns and rows of ``response``.
    """

    omega: np.ndarray
    response: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def __post_init__(self) -> None:
        for key in ("omega", "response"):
            object.__setattr__(self, key, np.array(getattr(self, key)))
            getattr(self, key).setflags(write=False)

    def _column(self, output: str, input: str | None) -> np.ndarray:
        if output not in self.outputs:
            raise ParameterError(invalid("output", output, "is not in this result",
                                         f"use one of {list(self.outputs)}"))
        if input is None:
            if len(self.inputs) != 1:
                raise ParameterError(invalid("input", None, f"is ambiguous: the result has inputs "
                                             f"{list(self.inputs)}", "name the input"))
            input = self.inputs[0]
        if input not in self.inputs:
            raise ParameterError(invalid("input", input, "is not in this result",
                                         f"use one of {list(self.inputs)}"))
        return self.response[:, self.outputs.index(output), self.inputs.index(input)]

    def magnitude(self, output: str, input: str | None = None) -> np.ndarray:
        """``|H(j omega)|`` from ``input`` to ``output``.

        Parameters
        ----------
        output : str
            Output name.
        input : str, optional
            Input name (optional when the response has one input).

        Returns
        -------
        ndarray
            One value per frequency.
        """
        return np.abs(self._column(output, input))

    def phase(self, output: str, input: str | None = None, *, unwrap: bool = True) -> np.ndarray:
        """``arg H(j omega)`` in rad from ``input`` to ``output``.

        Parameters
        ----------
        output : str
            Output name.
        input : str, optional
            Input name (optional when the response has one input).
        unwrap : bool
            Unwrap along omega (default), else in ``(-pi, pi]``.

        Returns
        -------
        ndarray
            One value per frequency.
        """
        ang = np.angle(self._column(output, input))
        return np.unwrap(ang) if unwrap else ang

    def plot(self, ax: Any = None, outputs: Sequence[str] | None = None) -> Any:
        """Log-log magnitude ``|H(j omega)|`` against omega, one line per input/output pair.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure).
        outputs : sequence of str, optional
            Outputs to draw (default: all).

        Returns
        -------
        matplotlib Axes
        """
        chosen = _names("outputs", list(self.outputs) if outputs is None else outputs, self.outputs)
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots()
        for out in chosen:
            for inp in self.inputs:
                ax.loglog(self.omega, self.magnitude(out, inp), label=f"{inp} → {out}")
        ax.set_xlabel("angular frequency ω (rad/s)")
        ax.set_ylabel("gain |H(jω)| (output units per input unit)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        return ax


def frequency_response(
    system: DelaySystem, omega: Any, input: str | Sequence[str], output: str | Sequence[str]
) -> FrequencyResult:
    """Frequency response ``H(j omega)`` from named inputs to named outputs, exact delays.

    Parameters
    ----------
    system : DelaySystem
        The system, e.g. ``scenario.loop()``.
    omega : array_like
        Angular frequencies in rad/s, each finite and > 0.
    input, output : str or sequence of str
        Input and output names of ``system``.

    Returns
    -------
    FrequencyResult
        ``response`` has shape (len(omega), len(outputs), len(inputs)).

    Raises
    ------
    ParameterError
        For a frequency that is not finite and > 0, an unknown name (the
        message lists the valid ones), or a frequency on an imaginary-axis pole.

    Notes
    -----
    The solves are batched (stacked ``numpy.linalg.solve``, 4096 frequencies at a
    time) and only the requested channels are formed; the result equals
    :meth:`DelaySystem.frequency_response` up to round-off.
    """
    system = _system(system)
    w = _omega(omega)
    ins = _names("input", input, system.inputs)
    outs = _names("output", output, system.outputs)
    return FrequencyResult(w, _Evaluator(system, ins, outs)(w), tuple(ins), tuple(outs))
