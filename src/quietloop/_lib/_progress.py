"""Progress bars for long analyses (stderr, off unless asked)."""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str, enabled: bool = True) -> Any:
    """A tqdm bar with rate and ETA on stderr; a silent stand-in when disabled."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=not enabled, file=sys.stderr, leave=False,
                dynamic_ncols=True)
