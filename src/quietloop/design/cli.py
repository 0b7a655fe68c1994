"""``quietloop tune FILE``: the command line of the tuner.

Wire it into the main parser with :func:`add_tune_parser`::

    from .design.cli import add_tune_parser
    add_tune_parser(sub)          # sub = parser.add_subparsers(...)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import ParameterError, invalid

__all__ = ["add_tune_parser", "cmd_tune"]

_HELP = "tune a design for the box Xi and a noise band ([design] table), then certify it"


def add_tune_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``tune`` sub-command on an ``argparse`` sub-parsers object.

    Parameters
    ----------
    subparsers : argparse sub-parsers action
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_tune`, set as ``func``).
    """
    p = subparsers.add_parser("tune", help=_HELP, description=_HELP)
    p.add_argument("file", help="scenario file with a [design] table, or a packaged name "
                   "(e.g. tune_paper)")
    p.add_argument("--json", metavar="PATH", help="write the result (designs, checks, history) as JSON")
    p.add_argument("--out", metavar="DIR", default="out",
                   help="folder for the tuned scenario and the convergence figure (default out)")
    p.add_argument("--seed", type=int, default=None, help="override design.seed")
    p.add_argument("--method", choices=["nelder-mead", "bfgs"], default=None,
                   help="override design.method")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_tune)
    return p


def cmd_tune(args: argparse.Namespace) -> int:
    """Handler of ``quietloop tune``; returns 0 when the spec is met, 1 when infeasible."""
    from ..config import dump_scenario_toml
    from .files import load_design
    from .tune import tune

    scenario, spec = load_design(args.file)
    start = time.perf_counter()
    res = tune(scenario, spec, seed=args.seed, method=args.method, workers=args.workers,
               progress=not args.quiet)
    print(res.format())
    from .report import certified_limits

    limits = {"start": certified_limits(scenario, scenario.law),
              "tuned": certified_limits(scenario, res.tuned.law)}
    for which in ("start", "tuned"):
        for p, m in limits[which].items():
            if "error" not in m:
                print(f"  {which}: largest certified {p} = {m['lower']:.5g} (design {m['design']:.5g}; "
                      f"a witness is unstable at {m['upper']:.5g})")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        toml = out / f"{res.tuned.name}.toml"
        toml.write_text(dump_scenario_toml(res.tuned))
    except OSError as exc:
        raise ParameterError(invalid("--out", str(out), f"cannot be written ({exc})",
                                     "give a writable folder")) from exc
    print(f"tuned scenario: {toml}")
    import matplotlib.pyplot as plt

    ax = res.plot()
    png = out / f"{res.tuned.name}_convergence.png"
    ax.figure.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(ax.figure)
    print(f"figure: {png}")
    if args.json:
        Path(args.json).write_text(json.dumps({**res.to_dict(), "certified_limits": limits},
                                              indent=2, default=float))
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0 if res.status == "met" else 1
