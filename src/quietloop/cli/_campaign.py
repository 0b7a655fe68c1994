"""``quietloop campaign FILE``: the command line of campaigns.

The store (SQLite) is written chunk by chunk and resumed by the same command; ``summary.json``
is written before the printout and the figures (:class:`~quietloop.cli._output.OutputSteps`).
The runs go to the local cores (``--workers``) or to a Dask cluster (``--scheduler``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from .._errors import ParameterError, invalid
from .._lib import dumps as strict_dumps
from ._output import OutputSteps

__all__ = ["add_parser", "cmd_campaign"]

_HELP = "Monte Carlo / grid sweep of a scenario over the box Xi and design or signal parameters"
_EPILOG = """\
The store is written chunk by chunk; killed at any moment, the same command
resumes it (finished chunks are not recomputed).  A store made for another
scenario or campaign is refused: give a new --store or pass --overwrite.
Packaged campaigns can be named instead of a FILE (e.g. quietloop campaign fig1).
"""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``campaign`` sub-command on an ``argparse`` sub-parsers object.

    Parameters
    ----------
    subparsers : argparse sub-parsers action
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_campaign`, set as ``func``).
    """
    p = subparsers.add_parser("campaign", help=_HELP, description=_HELP, epilog=_EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="campaign file (.toml), or a packaged campaign name")
    p.add_argument("--store", metavar="PATH", default=None,
                   help="SQLite store to create or resume (default OUT/store.sqlite)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on this Dask distributed scheduler (e.g. tcp://10.0.0.5:8786) "
                   "instead of the local cores")
    p.add_argument("--timeout", metavar="S", type=float, default=10.0,
                   help="seconds to wait for the scheduler (default 10)")
    p.add_argument("--workers", metavar="N", type=int, default=None,
                   help="local worker processes (default: every core)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="folder for summary.json and the figures (default out/campaign-NAME)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing store instead of resuming it")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plot", action="store_true", help="skip the figures")
    p.set_defaults(func=cmd_campaign)
    return p


def cmd_campaign(args: argparse.Namespace) -> int:
    """Handler of ``quietloop campaign``: the store and ``summary.json`` first, then printout and figures.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        0, or 3 when the numbers are written but the printout or a figure failed.
    """
    from ..campaign import DaskExecutor, Executor, LocalExecutor, load_campaign, run_campaign

    steps = OutputSteps("campaign")
    campaign = load_campaign(args.file)
    out = Path(args.out) if args.out else Path("out") / f"campaign-{campaign.name}"
    store = Path(args.store) if args.store else out / "store.sqlite"
    executor: Executor
    if args.scheduler:
        if args.workers is not None:
            raise ParameterError(invalid("--workers", args.workers, "applies to the local cores "
                                         "only", "leave it out with --scheduler (the cluster's "
                                         "workers do the work)"))
        executor = DaskExecutor(args.scheduler, timeout=args.timeout)
    else:
        executor = LocalExecutor(args.workers)
    print(f"... campaign {campaign.name!r}: {campaign.n_points} points "
          f"({campaign.n_grid} grid x {campaign.samples} samples, seed {campaign.seed}) in "
          f"{campaign.n_chunks} chunks; store {store}; {executor.description}",
          file=sys.stderr, flush=True)
    start = time.perf_counter()
    try:
        summary = run_campaign(campaign, store, executor, progress=not args.no_progress,
                               overwrite=args.overwrite)
    finally:
        executor.close()

    def write_summary(path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(strict_dumps(summary.to_dict(), indent=2))

    path = steps.write("--out", out / "summary.json", write_summary)
    steps.attempt("summary printout", lambda: print(summary.format()))
    print(f"summary: {path}")
    if not args.no_plot:
        figures = steps.attempt("figures", summary.figures) or {}
        for key, fig in figures.items():
            png = out / f"{key}.png"
            if steps.attempt(f"figure {png}", _save, fig, png):
                print(f"figure: {png}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return steps.status()


def _save(fig: Any, png: Path) -> Path:
    fig.savefig(png, dpi=110)
    return png
