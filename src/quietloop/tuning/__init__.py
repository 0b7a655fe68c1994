"""Robust design: tune a control law for a box Xi and a noise band, then certify it.

``load_design(path)`` reads a scenario file with a ``[design]`` table (see
:mod:`quietloop.tuning._spec`); ``tune(scenario, spec)`` searches and certifies.
"""

from ._constraint_front import ConstraintFront, constraint_front
from ._file import load_design
from ._front import ParetoFront, pareto_front
from ._objective import Constraint, Evaluation, Evaluator
from ._result import TuneResult
from ._space import SearchSpace
from ._spec import DesignSpec, design_spec_from_dict
from ._table import design_report
from ._tune import tune

__all__ = ["Constraint", "ConstraintFront", "DesignSpec", "Evaluation", "Evaluator", "ParetoFront",
           "SearchSpace", "TuneResult", "constraint_front", "design_report", "design_spec_from_dict",
           "load_design", "pareto_front", "tune"]

# names the other packages use (their face of this package)
from ._file import design_table, tuned_toml  # noqa: F401
from ._front import parse_objective  # noqa: F401
from ._table import certified_limits  # noqa: F401
