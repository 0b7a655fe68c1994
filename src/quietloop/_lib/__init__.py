"""Small helpers every layer uses: argument checks, progress bars, strict JSON, the type registry."""

# names the other packages use (their face of this package)
from ._progress import progress_bar  # noqa: F401
from ._registry import TypeRegistry  # noqa: F401
from ._strict_json import dumps, strict_json  # noqa: F401
from ._validation import (  # noqa: F401
    MAX_ORDER,
    gain_powers_fit,
    positive,
    positive_int,
    real_number,
    real_vector,
    reject_bool,
    require_hurwitz,
)
