"""Time-domain simulation of retarded delay systems, one loop or a stack of loops.

:func:`simulate` integrates a :class:`~quietloop.DelaySystem` exactly between grid points
(the inputs' tones taken out in closed form where it can, the step chosen for an accuracy
target :data:`DEFAULT_RTOL` by :func:`default_step`) and returns a
:class:`SimulationResult` (:class:`Status`, :class:`RunSummary`, :meth:`~SimulationResult.stepinfo`
giving :class:`StepInfo`).  :func:`simulate_reference` is the slow, readable method of steps
(scipy's DOP853 between delay breakpoints) that the fast engine is checked against.
Many plants of one box run as one stack: :func:`quietloop.campaign.simulate_batch`.
:func:`kept` lists what is kept between calls (pure functions of their keys) and
:func:`clear_caches` empties it.
"""

from ._accuracy import DEFAULT_RTOL
from ._engine import STENCIL_NODES, default_step, simulate
from ._kept import clear_caches, kept
from ._reference import simulate_reference
from ._result import RunSummary, SimulationResult, Status, StepInfo

__all__ = ["DEFAULT_RTOL", "STENCIL_NODES", "RunSummary", "SimulationResult", "Status", "StepInfo",
           "clear_caches", "default_step", "kept", "simulate", "simulate_reference"]

# names the other packages use (their face of this package)
from ._accuracy import check_rtol  # noqa: F401
from ._batch import (  # noqa: F401
           ENVELOPE_GROWTH,
           StackTask,
           refuse_events,
           run_task,
           share_tasks,
           shutdown_workers,
           start_method,
)
from ._engine import single_threaded_blas  # noqa: F401
from ._grid import aligned_step  # noqa: F401
from ._inputs import input_forcing, plan_inputs  # noqa: F401
