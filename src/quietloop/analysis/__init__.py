"""Analyses of closed loops: characteristic roots, robust stability, margins.

:func:`rightmost_roots` and :func:`spectral_abscissa` compute certified
rightmost characteristic roots of retarded delay loops (delays exact).
"""

from .roots import RootSearchError, Spectrum, rightmost_roots, spectral_abscissa

__all__ = ["RootSearchError", "Spectrum", "rightmost_roots", "spectral_abscissa"]
