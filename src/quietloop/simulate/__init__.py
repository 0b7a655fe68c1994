"""Time-domain simulation of retarded delay systems (many plants at once: :mod:`quietloop.campaign.batch`)."""

from .engine import default_step, simulate
from .result import SimulationResult

__all__ = ["SimulationResult", "default_step", "simulate"]
