"""quietloop: robust output-feedback control of uncertain linear plants under
high-frequency measurement noise.

The method is that of Furtat & Nekhoroshikh, "Robust stabilization of linear
plants under uncertainties and high-frequency measurement noises": a cascade of
low-pass filters, derivatives by delayed finite differences and a static
control law, compared with classical and low-power high-gain observers.
"""

from .errors import (
    DelayStructureError,
    GridAlignmentError,
    GridMemoryError,
    ParameterError,
    QuietloopError,
    ScenarioError,
    ShapeError,
)
from .systems import DelaySystem, feedback, interconnect, series

__version__ = "0.1.0"

__all__ = [
    "DelayStructureError",
    "DelaySystem",
    "GridAlignmentError",
    "GridMemoryError",
    "ParameterError",
    "QuietloopError",
    "ScenarioError",
    "ShapeError",
    "__version__",
    "feedback",
    "interconnect",
    "series",
]
