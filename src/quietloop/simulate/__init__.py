"""Time-domain simulation of retarded delay systems."""

from .batch import BatchResult, simulate_batch
from .engine import default_step, simulate
from .result import SimulationResult

__all__ = ["BatchResult", "SimulationResult", "default_step", "simulate", "simulate_batch"]
