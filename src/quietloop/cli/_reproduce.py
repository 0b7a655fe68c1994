"""``quietloop reproduce``: Table 1 and Fig. 1 of the paper, ours beside theirs.

The numbers are :func:`quietloop.app.reproduce`'s; this command writes them (``--json``),
prints the report and saves ``fig1.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ._output import OutputSteps, progress, save_figure

__all__ = ["add_parser", "cmd_reproduce"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``reproduce`` sub-command on an ``argparse`` sub-parsers object.

    Parameters
    ----------
    subparsers : argparse sub-parsers action
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_reproduce`, set as ``func``).
    """
    r = subparsers.add_parser("reproduce", help="Table 1 and Fig. 1 of the paper, ours beside theirs")
    r.add_argument("--json", metavar="PATH", help="write every number as JSON")
    r.add_argument("--out", default="out", metavar="DIR", help="folder for figures (default out)")
    r.add_argument("--no-plot", action="store_true", help="skip the figure")
    r.set_defaults(func=cmd_reproduce)
    return r


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Handler of ``quietloop reproduce``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        0, or 3 when the numbers are written but the printout or the figure failed.
    """
    from ..app import reproduce

    steps = OutputSteps("reproduce")
    start = time.perf_counter()
    rep = reproduce(progress=progress)
    if args.json:
        steps.write("--json", args.json, rep.write_json)
    steps.attempt("report printout", lambda: print(rep.format()))
    if not args.no_plot:
        png = Path(args.out) / "fig1.png"
        if steps.attempt(f"figure {png}", save_figure, rep.fig1_figure, png):
            print(f"\nFig. 1 saved to {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return steps.status()
