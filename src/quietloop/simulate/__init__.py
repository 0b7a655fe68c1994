"""Time-domain simulation of retarded delay systems."""

from .batch import BatchResult, simulate_batch
from .engine import default_step, simulate
from .result import RunSummary, SimulationResult, Status

__all__ = [
    "BatchResult",
    "RunSummary",
    "SimulationResult",
    "Status",
    "default_step",
    "simulate",
    "simulate_batch",
]
