"""What the simulator keeps between calls, in one place: every entry is a pure function of
the values it is keyed on (a step, delays, a loop's matrices, input tones), so keeping it
changes no number, only the time of a call that repeats work done before.

:func:`kept` lists them with their sizes; :func:`clear_caches` empties them all (to time a
first call, or to free memory).
"""

from __future__ import annotations

from typing import Any

from .._systems import vandermonde_inverse
from . import _grid, _split, _stack, _weights

__all__ = ["clear_caches", "kept"]


def _caches() -> dict[str, Any]:
    return {
        "common step of the delays (_common_step_of)": _grid._common_step_of,
        "breakpoint masks (_breakpoints)": _grid._breakpoints,
        "stencil limits around the breakpoints (stencil_limits)": _grid.stencil_limits,
        "interpolation stencils' inverses (_stencil_inverses)": _weights._stencil_inverses,
        "inverse Vandermonde matrices (vandermonde_inverse)": vandermonde_inverse,
        "coarse-step Lagrange table (_lagrange_table)": _split._lagrange_table,
        "coarse factors of the delays (_candidates_of)": _stack._candidates_of,
    }


def kept() -> dict[str, int]:
    """Entries held now, per cache (the name says what each holds).

    Returns
    -------
    dict of str to int
    """
    out = {name: fn.cache_info().currsize for name, fn in _caches().items()}
    out["a single loop's step propagator and weights (loop_steps)"] = len(_weights._LOOP_STEPS)
    out["a single loop's forced response to its input tones (loop_phasors)"] = len(_split._FORCED)
    return out


def clear_caches() -> None:
    """Empty every cache of :func:`kept`: the next call computes everything again, as a first
    call does (a :class:`~quietloop.Scenario` still keeps its closed loop)."""
    for fn in _caches().values():
        fn.cache_clear()
    _weights._LOOP_STEPS.clear()
    _split._FORCED.clear()
