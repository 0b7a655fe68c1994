"""quietloop: robust output-feedback control of uncertain linear plants under
high-frequency measurement noise.

The method is that of Furtat & Nekhoroshikh, "Robust stabilization of linear
plants under uncertainties and high-frequency measurement noises": a cascade of
low-pass filters, derivatives by delayed finite differences and a static
control law, compared with classical and low-power high-gain observers.

Everything a first design needs is reachable from the package:

>>> import quietloop as ql
>>> plant = ql.Plant(Q=(1, 0.1, 2, 3, 1))
>>> law = ql.OutputFeedback(alpha=7, d=(0.9, 1.5, 2, 0.5),
...                         estimator=ql.DelayedDifferences(h=0.05, order=4),
...                         filter=ql.LowPassCascade(r=5, mu=0.01))
>>> scn = ql.Scenario("demo", plant, law, w=ql.Sinusoids([1], [500]), z0=(1, 0, 0, -1), t_final=2.0)
>>> scn.simulate().status
<Status.OK: 'ok'>

The certificate (:func:`robust_stability_margin`) and the tuner (:func:`tune`)
are imported on first use.
"""

from importlib import import_module
from typing import Any

from ._version import __version__
from .analysis import (
    RootSearchError,
    RootsResult,
    StabilityResult,
    condition4_lhs,
    loop_stability,
    points_stability,
    rightmost_roots,
    spectral_abscissa,
)
from .analysis.frequency import frequency_response, steady_state_amplitude, worst_case_band
from .analysis.polynomial import ideal_loop_robustness
from .config import dump_scenario_toml, load_scenario, packaged_scenario
from .control import OutputFeedback, closed_loop, closed_loop_state
from .errors import (
    DelayStructureError,
    GridAlignmentError,
    GridMemoryError,
    ParameterError,
    QuietloopError,
    ScenarioError,
    ShapeError,
)
from .estimators import DelayedDifferences, Estimator, HighGainObserver, LowPowerHighGainObserver
from .expressions import Expression
from .filters import LowPassCascade
from .plant import Plant
from .scenario import Scenario
from .signals import (
    BandLimitedNoise,
    Constant,
    FunctionSignal,
    SampledSignal,
    Signal,
    Sinusoids,
    Zero,
)
from .simulate import RunSummary, SimulationResult, Status, simulate
from .systems import DelaySystem, feedback, interconnect, series
from .uncertainty import ParameterBox, PlantModel

#: the heavier entry points (ball arithmetic, the tuner, deployment, campaigns), imported on
#: first use: name -> module
_LAZY = {
    "robust_stability_margin": "quietloop.analysis.certificate",
    "robust_decay_rate": "quietloop.analysis.certificate",
    "worst_case_gain": "quietloop.analysis.worst_gain",
    "CertificateResult": "quietloop.analysis.certificate",
    "tune": "quietloop.design",
    "robust_stability": "quietloop.analysis.robust",
    "DiscreteController": "quietloop.deploy",
    "controller_from_scenario": "quietloop.deploy",
    "export_c": "quietloop.deploy",
    "simulate_batch": "quietloop.campaign",
    "certified_margin": "quietloop.analysis.certified_margins",
    "point_stability": "quietloop.analysis.certificate",
    "paper": "quietloop.paper",
}


def __getattr__(name: str) -> Any:
    """Import the entry points of :data:`_LAZY` on first use (PEP 562)."""
    if name not in _LAZY:
        raise AttributeError(f"module 'quietloop' has no attribute {name!r}")
    module = import_module(_LAZY[name])
    value = module if name == "paper" else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "BandLimitedNoise",
    "Constant",
    "DelayStructureError",
    "DelaySystem",
    "DelayedDifferences",
    "Estimator",
    "Expression",
    "FunctionSignal",
    "GridAlignmentError",
    "GridMemoryError",
    "HighGainObserver",
    "LowPassCascade",
    "LowPowerHighGainObserver",
    "OutputFeedback",
    "ParameterBox",
    "ParameterError",
    "Plant",
    "PlantModel",
    "QuietloopError",
    "RootSearchError",
    "RootsResult",
    "RunSummary",
    "SampledSignal",
    "Scenario",
    "ScenarioError",
    "ShapeError",
    "Signal",
    "SimulationResult",
    "Sinusoids",
    "StabilityResult",
    "Status",
    "Zero",
    "__version__",
    "closed_loop",
    "closed_loop_state",
    "condition4_lhs",
    "dump_scenario_toml",
    "feedback",
    "frequency_response",
    "ideal_loop_robustness",
    "interconnect",
    "load_scenario",
    "loop_stability",
    "packaged_scenario",
    "points_stability",
    "rightmost_roots",
    "series",
    "simulate",
    "spectral_abscissa",
    "steady_state_amplitude",
    "worst_case_band",
]
