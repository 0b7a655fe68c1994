"""Robust design: tune a control law for a box Xi and a noise band, then certify it.

``load_design(path)`` reads a scenario file with a ``[design]`` table (see
:mod:`quietloop.design.spec`); ``tune(scenario, spec)`` searches and certifies.
"""

from .files import load_design
from .objective import Evaluation, Evaluator
from .pareto import ParetoResult, pareto_front
from .result import TuneResult
from .space import SearchSpace
from .spec import DesignSpec, design_spec_from_dict
from .tune import tune

__all__ = ["DesignSpec", "Evaluation", "Evaluator", "ParetoResult", "SearchSpace", "TuneResult",
           "design_spec_from_dict", "load_design", "pareto_front", "tune"]
