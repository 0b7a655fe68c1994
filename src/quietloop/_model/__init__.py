"""The model of the loop: plant, uncertainty box, signals, filter cascade and the control law."""

# names the other packages use (their face of this package)
from ._control import (  # noqa: F401
    START_MODES,
    OutputFeedback,
    check_start,
    closed_loop,
    closed_loop_hold,
    closed_loop_state,
    controller_hold_state,
    ideal_polynomial,
    summary_outputs,
)
from ._denominators import coefficient_labels  # noqa: F401
from ._filters import LowPassCascade  # noqa: F401
from ._plant import Plant  # noqa: F401
from ._plant_model import PlantModel  # noqa: F401
from ._signal_base import Constant, Signal, SumSignal, Zero  # noqa: F401
from ._signal_events import Impulse, Step  # noqa: F401
from ._signal_sampled import FunctionSignal, SampledSignal  # noqa: F401
from ._signal_tones import BandLimitedNoise, Sinusoids  # noqa: F401
from ._signal_types import as_signal, signal_types  # noqa: F401
from ._uncertainty import ParameterBox  # noqa: F401
