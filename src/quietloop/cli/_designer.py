"""``quietloop designer [FILE]``: serve the interactive design page on this machine.

Register it on the main parser with :func:`add_parser`; the handler :func:`cmd_designer`
starts :func:`quietloop.designer.serve` (Panel, the optional extra ``quietloop[designer]``) and
returns when the server is stopped (Ctrl-C).  The command line is the layer above the
designer, so this is a plain import, made when the command runs.
"""

from __future__ import annotations

import argparse
from typing import Any

from ._output import EXIT_OK

__all__ = ["add_parser", "cmd_designer"]

_HELP = "serve the interactive design page (Panel) on 127.0.0.1 and print its URL"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``designer`` sub-command on an ``argparse`` sub-parsers object.

    Parameters
    ----------
    subparsers : argparse sub-parsers action
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_designer`, set as ``func``).
    """
    p = subparsers.add_parser(
        "designer", help=_HELP,
        description="Serve the design page: move alpha, D, h (or the observer's gains), r, mu, "
                    "sigma and the noise band and see the margin curve, the value set, the noise "
                    "gains over the box and the time response at once (float estimates); the "
                    "rigorous certificate follows in the background when the inputs rest.  The "
                    "page tunes and exports the scenario TOML, the certificate JSON and the C "
                    "controller.  Needs the optional extra quietloop[designer] (Panel).")
    p.add_argument("file", nargs="?", default=None,
                   help="scenario file (.toml, with or without [design]) or a packaged name "
                        "(default: the paper's r = 5 design, table1_proposed_r5)")
    p.add_argument("--port", type=int, default=5006, help="TCP port (default 5006; 0: any free one)")
    p.add_argument("--address", default="127.0.0.1",
                   help="interface to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.set_defaults(func=cmd_designer)
    return p


def cmd_designer(args: argparse.Namespace) -> int:
    """Run ``designer``: serve until interrupted.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        0 once the server stops.

    Raises
    ------
    QuietloopError
        For a bad scenario file, or when Panel is not installed.
    """
    from ..designer import serve  # here, so that the other commands never import the page's code

    serve(args.file, port=args.port, address=args.address, open_browser=not args.no_browser)
    return EXIT_OK
