"""``python -m quietloop.campaign.cli_main FILE [options]``: the campaign command on its own.

The same as ``quietloop campaign FILE [options]`` (used by the tests, and
handy before the sub-command is wired into the main CLI).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..errors import QuietloopError
from .cli import add_campaign_parser

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` as the arguments of ``quietloop campaign`` and run it (exit status)."""
    parser = argparse.ArgumentParser(prog="quietloop")
    add_campaign_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["campaign", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except QuietloopError as exc:
        print(f"quietloop campaign: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
