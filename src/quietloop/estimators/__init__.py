"""Derivative estimators: each returns its dynamics as a DelaySystem.

A new estimator is a subclass of :class:`Estimator` and nothing else: its ``type_name``
registers it for the scenario files, its ``schema`` gives the keys of its table, and its
``tunables`` (:class:`Tunable`) tell the tuner, the certified margins and the designer page
which parameters it has.
"""

from ._base import TUNABLE_KINDS, Estimator, Tunable, estimate_names, estimator_from_dict, estimator_types
from ._delayed_differences import DelayedDifferences
from ._high_gain import PAPER_HGO_COEFFICIENTS, PAPER_HGO_ELL, HighGainObserver
from ._low_power import PAPER_LPHGO_ELL, PAPER_LPHGO_GAINS, LowPowerHighGainObserver

__all__ = [
    "PAPER_HGO_COEFFICIENTS",
    "PAPER_HGO_ELL",
    "PAPER_LPHGO_ELL",
    "PAPER_LPHGO_GAINS",
    "TUNABLE_KINDS",
    "DelayedDifferences",
    "Estimator",
    "HighGainObserver",
    "LowPowerHighGainObserver",
    "Tunable",
    "estimate_names",
    "estimator_from_dict",
    "estimator_types",
]
