"""``quietloop analyze [FILE]``: stability over the box, margins, roots and noise gains.

The analyses are :func:`quietloop.app.analyze`'s (by default of the paper's designs); this
command writes them (``--json``), prints the report and saves ``analysis_frequency.png`` and
``analysis_margins.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ._designs import load_designs
from ._output import OutputSteps, save_figure

__all__ = ["add_parser", "cmd_analyze"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``analyze`` sub-command on an ``argparse`` sub-parsers object.

    Parameters
    ----------
    subparsers : argparse sub-parsers action
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_analyze`, set as ``func``).
    """
    a = subparsers.add_parser("analyze", help="stability over the box, margins, roots, noise gains")
    a.add_argument("file", nargs="?", help="scenario file (.toml); default: the paper's designs")
    a.add_argument("--band", nargs=2, type=float, default=(400.0, 600.0), metavar=("LO", "HI"),
                   help="noise band in rad/s for the worst case (default 400 600)")
    a.add_argument("--samples", type=int, default=32,
                   help="box samples of the fallback search (used only where the certificate "
                        "cannot decide)")
    a.add_argument("--seed", type=int, default=0, help="seed of the box samples")
    a.add_argument("--no-margins", action="store_true", help="skip the certified h and mu margins")
    a.add_argument("--json", metavar="PATH", help="write every number as JSON")
    a.add_argument("--out", default="out", metavar="DIR", help="folder for figures (default out)")
    a.add_argument("--quiet", action="store_true", help="no progress bars")
    a.set_defaults(func=cmd_analyze)
    return a


def cmd_analyze(args: argparse.Namespace) -> int:
    """Handler of ``quietloop analyze``: the JSON first, then the printout and the figures.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        0, or 3 when the numbers are written but the printout or a figure failed.
    """
    from ..app import analyze

    steps = OutputSteps("analyze")
    lo, hi = args.band
    designs = load_designs([args.file] if args.file else [])
    start = time.perf_counter()
    rep = analyze(designs, band=(lo, hi), samples=args.samples, seed=args.seed,
                  margins=not args.no_margins, progress=not args.quiet)
    if args.json:
        steps.write("--json", args.json, rep.write_json)
    steps.attempt("report printout", lambda: print(rep.format()))
    out = Path(args.out)
    png = out / "analysis_frequency.png"
    if steps.attempt(f"figure {png}", save_figure, rep.frequency_figure, png):
        print(f"figure: {png}")
    png = out / "analysis_margins.png"

    def margins() -> Path | None:  # no figure when no design has h or mu margins
        fig = rep.margins_figure()
        return None if fig is None else save_figure(lambda: fig, png)

    if steps.attempt(f"figure {png}", margins):
        print(f"figure: {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return steps.status()
