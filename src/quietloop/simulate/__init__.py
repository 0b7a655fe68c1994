"""Time-domain simulation of retarded delay systems (many plants at once: :mod:`quietloop.campaign.batch`)."""

from .engine import default_step, simulate
from .result import RunSummary, SimulationResult, Status

__all__ = ["RunSummary", "SimulationResult", "Status", "default_step", "simulate"]
