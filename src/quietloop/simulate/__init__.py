"""Time-domain simulation of retarded delay systems (many plants at once: :mod:`quietloop.campaign.batch`)."""

from .accuracy import DEFAULT_RTOL
from .engine import default_step, simulate
from .result import RunSummary, SimulationResult, Status, StepInfo

__all__ = ["DEFAULT_RTOL", "RunSummary", "SimulationResult", "Status", "StepInfo", "default_step",
           "simulate"]
