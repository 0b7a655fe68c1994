"""``quietloop tune FILE --pareto OBJ1 OBJ2``: the trade-off front of two objectives.

Prints the front as a table, writes it as strict JSON with ``--json`` (schema
``docs/schema/pareto.schema.json``) and its figure ``NAME_pareto.png`` to ``--out``.  Exit
status: that of the chosen design (the knee) as for a tune, 1 when no point was left on the
front, 2 for a bad ``--pareto`` or ``--levels``, 3 in place of 0 or 1 when a printout or the
figure failed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from .._errors import ParameterError, invalid
from ._cli_export import EXIT_INCONCLUSIVE, EXIT_NEGATIVE, EXIT_OK, OutputSteps

__all__ = ["PARETO_HELP", "cmd_pareto"]

_EXIT = {"met": EXIT_OK, "infeasible": EXIT_NEGATIVE, "undecided": EXIT_INCONCLUSIVE}

PARETO_HELP = ("trade two objectives off instead of one tune: tune OBJ1 with OBJ2 as a limit at "
               "--levels levels, keep the non-dominated designs. OBJ is TYPE:OUTPUT, e.g. peak:u, "
               "band_peak:e3, band_rms:e3 (OBJ1 only), settling (output z0, the spec's band) or "
               "settling:z0:0.05 (band 0.05); over is the spec's own for that type, else box")


def cmd_pareto(args: argparse.Namespace) -> int:
    """Handler of ``quietloop tune FILE --pareto OBJ1 OBJ2``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by :func:`~quietloop.app._cli_tune.add_tune_parser`.

    Returns
    -------
    int
        The exit status (see the module docstring).
    """
    from ..tuning._file import load_design
    from ..tuning._front import pareto_front, parse_objective

    if args.levels < 1:
        raise ParameterError(invalid("--levels", args.levels, "must be >= 1", "give e.g. --levels 5"))
    steps = OutputSteps("tune --pareto")
    scenario, spec = load_design(args.file)
    targets = [parse_objective(o, spec, scenario, second=i == 1) for i, o in enumerate(args.pareto)]
    if (targets[0].type, targets[0].output) == (targets[1].type, targets[1].output):
        raise ParameterError(invalid("--pareto", " ".join(args.pareto), "names one objective twice",
                                     "give two different objectives, e.g. --pareto peak:u settling"))
    start = time.perf_counter()
    front = pareto_front(scenario, spec, targets, args.levels, seed=args.seed,
                         method=args.method, workers=args.workers, progress=not args.quiet,
                         executor=getattr(args, "tune_executor", None))
    out = Path(args.out)
    if args.json:
        data = front.to_dict()
        steps.write("--json", args.json,
                    lambda path: path.write_text(json.dumps(data, indent=2, allow_nan=False)))
    steps.attempt("front printout", lambda: print(front.format()))
    png = out / f"{scenario.name}_pareto.png"
    if steps.attempt(f"figure {png}", _figure, front, png):
        print(f"figure: {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    code = EXIT_NEGATIVE if front.chosen is None else _EXIT[front.front[front.chosen].status]
    return steps.status(code)


def _figure(front: Any, png: Path) -> Path:
    """Save the front's plot."""
    import matplotlib.pyplot as plt

    png.parent.mkdir(parents=True, exist_ok=True)
    ax = front.plot()
    try:
        ax.figure.savefig(png, dpi=120, bbox_inches="tight")
    finally:
        plt.close(ax.figure)
    return png
