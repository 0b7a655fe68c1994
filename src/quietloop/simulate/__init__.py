"""Time-domain simulation of retarded delay systems."""

from .engine import default_step, simulate
from .result import SimulationResult

__all__ = ["SimulationResult", "default_step", "simulate"]
