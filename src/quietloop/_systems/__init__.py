"""Linear systems with delays: the state-space model, interconnections, the python-control bridge,
matrix exponentials.
"""

# names the other packages use (their face of this package)
from ._exponentials import (  # noqa: F401
    augmented_exponential,
    multiple_step,
    polynomial_input_integrals,
    stencil_weights,
    step_integrals,
    tone_integrals,
    vandermonde_inverse,
)
from ._interconnect import feedback, interconnect, series  # noqa: F401
from ._systems import DelaySystem  # noqa: F401
