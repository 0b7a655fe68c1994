"""``quietloop tune FILE``: the command line of the tuner, and ``tune FILE --pareto OBJ1 OBJ2``.

The runs go to the local cores (``--workers``), or with ``--scheduler ADDRESS`` (``--executor
dask``) to a Dask distributed cluster, with the same result for the same seed; the printout
and the JSON's ``executor`` say where they went.

The tuned scenario (TOML, with the ``[design]`` table it was tuned for, so that it tunes
again as it is) and the JSON are written before the printout and the figure; a
printout or figure that fails is reported and gives exit status 3
(:class:`~quietloop.cli._output.OutputSteps`).

Exit status: 0 when the spec is met (every provable line proved), 1 when it is not (a line is
shown violated: a certificate line by its witness), 4 when it is undecided (no line shown
violated, but the certificate was inconclusive on one: ``certify``'s
:data:`~quietloop.cli._output.EXIT_INCONCLUSIVE`), 2 for a usage or input error, 3 in
place of 0 or 1 when a printout or the figure failed (an undecided result keeps its 4: it
must not read as a verdict).  The JSON is strict (no NaN or Infinity: ``null``, with each
line's ``reason``).

``--pareto OBJ1 OBJ2``: the trade-off front of two objectives.  Prints the front as a table,
writes it as strict JSON with ``--json`` (schema ``docs/schema/pareto.schema.json``) and its
figure ``NAME_pareto.png`` to ``--out``.  Exit status: that of the chosen design (the knee) as
for a tune, 1 when no point was left on the front, 2 for a bad ``--pareto`` or ``--levels``, 3
in place of 0 or 1 when a printout or the figure failed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from .._errors import ParameterError, invalid
from ._output import EXIT_INCONCLUSIVE, EXIT_NEGATIVE, EXIT_OK, OutputSteps

__all__ = ["PARETO_HELP", "add_parser", "cmd_pareto", "cmd_tune"]

#: exit status of each status of :class:`~quietloop.tuning._result.TuneResult`
_EXIT = {"met": EXIT_OK, "infeasible": EXIT_NEGATIVE, "undecided": EXIT_INCONCLUSIVE}

_HELP = "tune a design for the box Xi and a noise band ([design] table), then certify it"

PARETO_HELP = ("trade two objectives off instead of one tune: tune OBJ1 with OBJ2 as a limit at "
               "--levels levels, keep the non-dominated designs. OBJ is TYPE:OUTPUT, e.g. peak:u, "
               "band_peak:e3, band_rms:e3 (OBJ1 only), settling (output z0, the spec's band) or "
               "settling:z0:0.05 (band 0.05); over is the spec's own for that type, else box")



def add_parser(subparsers: Any) -> argparse.ArgumentParser:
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
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: every core)")
    p.add_argument("--executor", choices=["local", "dask"], default=None,
                   help="where the runs go: local processes (default) or a Dask cluster "
                   "(needs --scheduler)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on this Dask distributed scheduler (e.g. tcp://10.0.0.5:8786) "
                   "instead of the local cores (implies --executor dask)")
    p.add_argument("--timeout", metavar="S", type=float, default=10.0,
                   help="seconds to wait for the scheduler (default 10)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--pareto", nargs=2, metavar=("OBJ1", "OBJ2"), default=None, help=PARETO_HELP)
    p.add_argument("--levels", default="5", metavar="N|L1,L2,...",
                   help="levels of OBJ2 for --pareto: a number spread between its end points "
                   "(default 5), or the levels themselves, comma-separated (e.g. 12,19,24)")
    p.set_defaults(func=cmd_tune)
    return p


def _limit_line(which: str, parameter: str, m: dict[str, Any]) -> str:
    """One certified limit of :func:`~quietloop.tuning._table.certified_limits` in words.

    ``lower`` is None when no value was proved (not even the scan's lowest), ``upper`` is
    None or infinite when no witness was found up to the scan's limit, and an entry with
    ``error`` could not be computed at all.
    """
    if "error" in m:
        return f"  {which}: no certified {parameter} ({m['error']})"
    lower, upper, design = m.get("lower"), m.get("upper"), m.get("design")
    proved = (f"largest certified {parameter} = {lower:.5g}" if lower is not None else
              f"no {parameter} certified (not even the smallest value tried)")
    interval = m.get("interval_proved")
    if lower is not None and interval:
        part = "" if m.get("interval_complete") else " (part of the interval asked: the budget ran out)"
        proved = f"every {parameter} in [{interval[0]:.5g}, {interval[1]:.5g}] proved{part}"
    where = "" if design is None else f" (design {design:.5g})"
    if upper is None or not math.isfinite(upper):
        witness = "no unstable witness found"
    elif m.get("upper_confirmed"):
        witness = f"a witness is unstable at {upper:.5g} (its roots confirm it)"
    else:
        witness = f"unstable at {upper:.5g} by the float estimate (not confirmed by roots)"
    return f"  {which}: {proved}{where}; {witness}"


def _executor(args: argparse.Namespace) -> Any:
    """The executor of ``--executor`` / ``--scheduler``, started (None: the local processes of
    ``--workers``, as :func:`~quietloop.tuning._tune.tune` runs them by default).

    Raises
    ------
    ParameterError
        For ``--executor dask`` without ``--scheduler``, ``--scheduler`` with ``--executor
        local``, ``--workers`` with a scheduler, or a scheduler that does not answer.
    """
    kind = getattr(args, "executor", None) or ("dask" if getattr(args, "scheduler", None)
                                               else "local")
    scheduler = getattr(args, "scheduler", None)
    if kind == "local":
        if scheduler:
            raise ParameterError(invalid("--scheduler", scheduler, "applies to --executor dask only",
                                         "leave out --executor local, or leave out --scheduler "
                                         "to use the local cores"))
        return None
    if not scheduler:
        raise ParameterError(invalid("--executor", kind, "needs --scheduler ADDRESS",
                                     "give e.g. --scheduler tcp://10.0.0.5:8786, or leave out "
                                     "--executor dask to use the local cores"))
    if args.workers is not None:
        raise ParameterError(invalid("--workers", args.workers, "applies to the local cores only",
                                     "leave it out with --scheduler (the cluster's workers do "
                                     "the work)"))
    from ..campaign import DaskExecutor

    executor = DaskExecutor(scheduler, timeout=args.timeout)
    executor.start()  # an address with no scheduler fails now, before any run
    return executor


def _front_pool(args: argparse.Namespace) -> Any:
    """One pool of local processes for all the tunes of a front (None for ``--workers 1``):
    its workers start once and keep their compiled kernels, where each tune would start its
    own; the results are those of the default pool (collected in job order)."""
    if args.workers == 1:
        return None
    from ..campaign import LocalExecutor

    return LocalExecutor(args.workers)


def cmd_tune(args: argparse.Namespace) -> int:
    """Handler of ``quietloop tune``.

    Writes the tuned scenario (TOML) and, with ``--json``, the result first, then the
    printout and the convergence figure (:class:`~quietloop.cli._output.OutputSteps`).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        0 when the spec is met, 1 when a line is shown violated, 4 when the result is
        undecided (an inconclusive certificate, nothing shown violated), 3 in place of 0 or 1
        when the results are written but a printout or the figure failed.
    """
    from ..tuning import certified_limits, design_table, load_design, tune, tuned_toml

    if getattr(args, "pareto", None):
        args.tune_executor = _executor(args) or _front_pool(args)  # every tune of the front
        try:
            return cmd_pareto(args)
        finally:
            if args.tune_executor is not None:
                args.tune_executor.close()
    scenario, spec = load_design(args.file)  # a bad file fails before a cluster is reached
    executor = _executor(args)
    try:
        if executor is not None:
            print(f"... tune {scenario.name}: the runs go to {executor.description}",
                  file=sys.stderr, flush=True)
        start = time.perf_counter()
        res = tune(scenario, spec, seed=args.seed, method=args.method, workers=args.workers,
                   progress=not args.quiet, executor=executor)
    finally:
        if executor is not None:
            executor.close()
    steps = OutputSteps("tune")
    limits = {"start": certified_limits(scenario, scenario.law),
              "tuned": certified_limits(scenario, res.tuned.law)}
    out = Path(args.out)

    def write_toml(path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(tuned_toml(res.tuned, design_table(args.file)))

    toml = steps.write("--out", out / f"{res.tuned.name}.toml", write_toml)
    if args.json:
        from .._lib import strict_json

        data = {**res.to_dict(), "certified_limits": strict_json(limits)}
        steps.write("--json", args.json,
                    lambda path: path.write_text(json.dumps(data, indent=2, allow_nan=False)))
    steps.attempt("result printout", lambda: print(res.format()))
    lines = [(which, p, m) for which in ("start", "tuned") for p, m in limits[which].items()]
    steps.attempt("printout of the certified limits",
                  lambda: print("\n".join(_limit_line(*line) for line in lines)))
    print(f"tuned scenario: {toml}")
    png = out / f"{res.tuned.name}_convergence.png"
    if steps.attempt(f"figure {png}", _convergence_figure, res, png):
        print(f"figure: {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return steps.status(_EXIT[res.status])


def _convergence_figure(res: Any, png: Path) -> Path:
    """Save the tuner's convergence plot."""
    import matplotlib.pyplot as plt

    ax = res.plot()
    try:
        ax.figure.savefig(png, dpi=120, bbox_inches="tight")
    finally:
        plt.close(ax.figure)
    return png


def cmd_pareto(args: argparse.Namespace) -> int:
    """Handler of ``quietloop tune FILE --pareto OBJ1 OBJ2``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by :func:`add_parser`.

    Returns
    -------
    int
        The exit status (see the module docstring: ``--pareto``).
    """
    from ..tuning import load_design, pareto_front, parse_objective

    levels = _levels(args.levels)
    steps = OutputSteps("tune --pareto")
    scenario, spec = load_design(args.file)
    targets = [parse_objective(o, spec, scenario, second=i == 1) for i, o in enumerate(args.pareto)]
    if (targets[0].type, targets[0].output) == (targets[1].type, targets[1].output):
        raise ParameterError(invalid("--pareto", " ".join(args.pareto), "names one objective twice",
                                     "give two different objectives, e.g. --pareto peak:u settling"))
    start = time.perf_counter()
    executor = getattr(args, "tune_executor", None)
    front = pareto_front(scenario, spec, targets, levels, seed=args.seed,
                         method=args.method, progress=not args.quiet, executor=executor,
                         workers=args.workers if executor is None else None)
    out = Path(args.out)
    if args.json:
        data = front.to_dict()
        steps.write("--json", args.json,
                    lambda path: path.write_text(json.dumps(data, indent=2, allow_nan=False)))
    steps.attempt("front printout", lambda: print(front.format()))
    png = out / f"{scenario.name}_pareto.png"
    if steps.attempt(f"figure {png}", _front_figure, front, png):
        print(f"figure: {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    code = EXIT_NEGATIVE if front.chosen is None else _EXIT[front.front[front.chosen].status]
    return steps.status(code)


def _front_figure(front: Any, png: Path) -> Path:
    """Save the front's plot."""
    import matplotlib.pyplot as plt

    png.parent.mkdir(parents=True, exist_ok=True)
    ax = front.plot()
    try:
        ax.figure.savefig(png, dpi=120, bbox_inches="tight")
    finally:
        plt.close(ax.figure)
    return png


def _levels(text: str) -> int | list[float]:
    """``--levels``: a count >= 1, or comma-separated levels > 0."""
    fix = "give a count, e.g. --levels 5, or the levels, e.g. --levels 12,19,24"
    try:
        values = [float(v) for v in text.split(",") if v.strip()] if "," in text else [int(text)]
    except ValueError:
        values = []
    if not values:
        raise ParameterError(invalid("--levels", text, "is neither a count nor numbers", fix))
    if "," not in text:
        if values[0] < 1:
            raise ParameterError(invalid("--levels", text, "must be >= 1", fix))
        return int(values[0])
    if not all(0 < v < float("inf") for v in values):
        raise ParameterError(invalid("--levels", text, "must be numbers > 0", fix))
    return values
