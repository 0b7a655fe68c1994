"""Analyses of closed loops: characteristic roots, robust stability, margins.

:func:`rightmost_roots` and :func:`spectral_abscissa` compute certified
rightmost characteristic roots of retarded delay loops (delays exact).
"""

from .noise import condition4_lhs
from .roots import RootSearchError, RootsResult, rightmost_roots, spectral_abscissa
from .stability import (
    STABILITY_TOL,
    StabilityResult,
    loop_stability,
    points_stability,
)

__all__ = [
    "STABILITY_TOL",
    "RootSearchError",
    "RootsResult",
    "StabilityResult",
    "condition4_lhs",
    "loop_stability",
    "points_stability",
    "rightmost_roots",
    "spectral_abscissa",
]
