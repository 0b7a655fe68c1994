"""``python -m quietloop.campaign FILE [options]`` (see :mod:`quietloop.campaign.cli_main`)."""

from __future__ import annotations

from .cli_main import main

if __name__ == "__main__":
    raise SystemExit(main())
