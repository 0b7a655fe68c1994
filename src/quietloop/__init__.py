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

The subpackages hold the rest, each with its own curated names:
:mod:`quietloop.analysis` (roots, certificates, margins, noise gains),
:mod:`quietloop.simulation`, :mod:`quietloop.estimators`, :mod:`quietloop.tuning`,
:mod:`quietloop.campaign`, :mod:`quietloop.deploy`, :mod:`quietloop.designer` (the interactive
design page: ``ql.designer(scenario)`` in a notebook), :mod:`quietloop.app` (the paper's
example, its reproduction and reports) and :mod:`quietloop.cli` (the ``quietloop`` command
line).  The heavier ones, and the entry points listed in ``_LAZY``, are imported on first use
(``ql.tune``, ``ql.paper``, ...).
"""

import lazy_loader as _lazy

from ._errors import (
    DelayStructureError,
    GridAlignmentError,
    GridMemoryError,
    ParameterError,
    QuietloopError,
    ScenarioError,
    ShapeError,
)
from ._expressions import Expression
from ._model import (
    BandLimitedNoise,
    Constant,
    FunctionSignal,
    Impulse,
    LowPassCascade,
    OutputFeedback,
    ParameterBox,
    Plant,
    PlantModel,
    SampledSignal,
    Signal,
    Sinusoids,
    Step,
    SumSignal,
    Zero,
    closed_loop,
    closed_loop_state,
    summary_outputs,
)
from ._scenario import (
    PACKAGED_SCENARIOS,
    Scenario,
    dump_scenario_toml,
    load_scenario,
    packaged_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from ._systems import DelaySystem, feedback, interconnect, series
from ._version import __version__
from .analysis import (
    CertificateResult,
    RootSearchError,
    RootsResult,
    StabilityResult,
    certified_margin,
    condition4_lhs,
    frequency_response,
    ideal_loop_robustness,
    loop_stability,
    point_stability,
    points_stability,
    rightmost_roots,
    robust_decay_rate,
    robust_stability,
    robust_stability_margin,
    spectral_abscissa,
    steady_state_amplitude,
    worst_case_band,
    worst_case_gain,
)
from .estimators import DelayedDifferences, Estimator, HighGainObserver, LowPowerHighGainObserver
from .simulation import RunSummary, SimulationResult, Status, StepInfo, simulate

#: imported on first use (PEP 562, via lazy_loader): the subpackages that pull in more of the
#: scientific stack (the tuner, deployment, campaigns and dask, the application layer), and
#: their entry points reached from here
_LAZY = {
    "tuning": ["tune"],
    "deploy": ["DiscreteController", "controller_from_scenario", "export_c"],
    "campaign": ["simulate_batch"],
    "app": ["paper"],
}
__getattr__, __dir__, _lazy_names = _lazy.attach(
    __name__, submodules=["analysis", "app", "campaign", "cli", "deploy", "designer", "estimators",
                          "simulation", "tuning"],
    submod_attrs=_LAZY)

__all__ = [
    "PACKAGED_SCENARIOS",
    "BandLimitedNoise",
    "CertificateResult",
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
    "Impulse",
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
    "Step",
    "StepInfo",
    "SumSignal",
    "Zero",
    "__version__",
    "certified_margin",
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
    "point_stability",
    "points_stability",
    "rightmost_roots",
    "robust_decay_rate",
    "robust_stability",
    "robust_stability_margin",
    "scenario_from_dict",
    "scenario_to_dict",
    "series",
    "simulate",
    "spectral_abscissa",
    "steady_state_amplitude",
    "summary_outputs",
    "worst_case_band",
    "worst_case_gain",
    *_lazy_names,
]
