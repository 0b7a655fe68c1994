"""Derivative estimators: each returns its dynamics as a DelaySystem."""

from ._base import Estimator, estimate_names, estimator_from_dict, estimator_types
from ._delayed_differences import DelayedDifferences
from ._high_gain import PAPER_HGO_COEFFICIENTS, PAPER_HGO_ELL, HighGainObserver
from ._low_power import PAPER_LPHGO_ELL, PAPER_LPHGO_GAINS, LowPowerHighGainObserver

__all__ = [
    "PAPER_HGO_COEFFICIENTS",
    "PAPER_HGO_ELL",
    "PAPER_LPHGO_ELL",
    "PAPER_LPHGO_GAINS",
    "DelayedDifferences",
    "Estimator",
    "HighGainObserver",
    "LowPowerHighGainObserver",
    "estimate_names",
    "estimator_from_dict",
    "estimator_types",
]
