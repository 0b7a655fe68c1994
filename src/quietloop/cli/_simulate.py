"""``quietloop simulate FILE``: one run of a TOML scenario, its summary, table and figure.

With ``--at NAME=VALUE[,...]`` the run is the member of the box at that point (e.g. a
certificate's witness).  The exit status is 0 when the run succeeded and the loop is shown
stable, 1 otherwise.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

from .._errors import ParameterError, invalid
from .._model import summary_outputs
from ._output import EXIT_NEGATIVE, EXIT_OK, OutputSteps, progress, save_figure, write_json

__all__ = ["add_parser", "cmd_simulate"]

_AT_FIX = "write NAME=VALUE[,NAME=VALUE...] with numbers, e.g. --at ks=2 or --at q3=-1,q0=0.5"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``simulate`` sub-command on an ``argparse`` sub-parsers object.

    Parameters
    ----------
    subparsers : argparse sub-parsers action
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_simulate`, set as ``func``).
    """
    s = subparsers.add_parser("simulate", help="simulate a TOML scenario file")
    s.add_argument("file", help="scenario file (.toml)")
    s.add_argument("--t-final", type=float, default=None, help="override the horizon [s]")
    s.add_argument("--rtol", type=float, default=None,
                   help="accuracy target, relative to each state's peak (default: the file's, "
                        "else 1e-6); the file's dt wins")
    s.add_argument("--window-start", type=float, default=None,
                   help="start of the reported window [s] (default: half the horizon)")
    s.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    s.add_argument("--png", metavar="PATH", help="save a figure of z^(i), e^(i), u")
    s.add_argument("--csv", metavar="PATH", help="write every output as CSV")
    s.add_argument("--at", action="append", metavar="NAME=VALUE[,NAME=VALUE...]",
                   help="simulate the member of the box at this point (e.g. a certificate's "
                        "witness): the plant, and z0 written in the parameters, there; the box's "
                        "other parameters keep their nominal values (the option may be repeated). "
                        "A point outside the box is allowed where the plant is valid, and the "
                        "printout and the JSON (at, at_inside_box) say so")
    s.set_defaults(func=cmd_simulate)
    return s


def _parse_at(texts: Sequence[str]) -> dict[str, float]:
    """The values of ``--at NAME=VALUE[,NAME=VALUE...]`` (the option may be repeated).

    Parameters
    ----------
    texts : sequence of str
        Each ``--at`` as given.

    Returns
    -------
    dict of str to float
        In the order given; the names are checked by :meth:`Scenario.at`.

    Raises
    ------
    ParameterError
        For an empty item, an item that is not ``NAME=VALUE``, a value that is not a number,
        or a name given twice; the message names ``--at``, the text and the fix.
    """
    out: dict[str, float] = {}
    for text in texts:
        for item in text.split(","):
            name, sep, value = (part.strip() for part in item.partition("="))
            if not item.strip():
                raise ParameterError(invalid("--at", text, "has an empty item", _AT_FIX))
            if not sep or not name or not value or "=" in value:
                raise ParameterError(invalid("--at", item.strip(), "is not NAME=VALUE", _AT_FIX))
            try:
                number = float(value)
            except ValueError:
                raise ParameterError("--at: " + invalid(name, value, "is not a number",
                                                        _AT_FIX)) from None
            if name in out:
                raise ParameterError(invalid("--at", text, f"gives {name} twice",
                                             "give each parameter once"))
            out[name] = number
    return out


def _scenario_at(scn: Any, texts: Sequence[str] | None) -> tuple[Any, dict[str, float] | None]:
    """``scn`` at the point of ``--at`` (with the whole point), or ``(scn, None)`` without it."""
    if not texts:
        return scn, None
    values = _parse_at(texts)
    try:
        return scn.at(values), scn.box_point(values)
    except ParameterError as exc:
        raise ParameterError(f"--at: {exc}") from exc


def _outside_box(box: Any, point: dict[str, float]) -> list[str]:
    """``"name in [lo, hi]"`` for each coordinate of ``point`` outside the box's range."""
    return [f"{name} in [{lo:g}, {hi:g}]" for name, (lo, hi) in box.intervals.items()
            if not lo <= point[name] <= hi]


def _printout(scn: Any, res: Any, verdict: Any, run: Any, summary: dict[str, Any], where: str,
              at: dict[str, float] | None, outside: list[str], t_from: float) -> None:
    """The summary of the run, as ``simulate`` prints it."""
    print(f"{scn.name}: {res.message}")
    if at is not None:
        print(f" {where}" + (f", outside the box ({', '.join(outside)})" if outside else
                             " (inside the box)"))
    print(f"  {verdict.message}")
    if res.ok:
        print(f"  over [{t_from:g}, {res.time[-1]:g}] s:")
        print("  sup |z^(i)|  " + "  ".join(f"{v:.4g}" for v in summary["sup_z"]))
        print("  sup |e^(i)|  " + "  ".join(f"{v:.4g}" for v in summary["sup_e"]))
        print(f"  sup |u|      {summary['sup_u']:.4g}")
    if not verdict.stable:
        print(f"  unstable: measured growth rate {run.growth_rate:.3g} 1/s"
              if verdict.unstable else "  not shown stable")


def cmd_simulate(args: argparse.Namespace) -> int:
    """Handler of ``quietloop simulate``: the JSON and CSV first, then the printout and figure.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        0 when the run succeeded and the loop is shown stable, 1 otherwise, 3 in place of
        either when a printout or the figure failed.
    """
    from .._scenario import load_scenario
    from ..analysis import loop_stability
    from ..app import simulation_figure

    steps = OutputSteps("simulate")
    base = load_scenario(args.file)
    scn, at = _scenario_at(base, args.at)
    outside = [] if at is None else _outside_box(base.box, at)
    where = "" if at is None else " at " + ", ".join(f"{k}={v:g}" for k, v in at.items())
    t_final = args.t_final or scn.t_final
    progress(f"simulating {scn.name!r}{where} for {t_final:g} s")
    res = scn.simulate(t_final=t_final, **({} if args.rtol is None else {"rtol": args.rtol}))
    verdict = loop_stability(scn.loop())
    g = scn.plant.gamma
    t_from = args.window_start if args.window_start is not None else t_final / 2
    names = summary_outputs(g)
    run = res.summary((t_from, float(res.time[-1])), names)
    summary = {
        "scenario": scn.describe(),
        "at": at,
        "at_inside_box": None if at is None else not outside,
        "status": str(run.status),
        "message": res.message,
        "stability": verdict.to_dict(),
        "t_end": res.t_end,
        "dt": res.dt,
        "window": list(run.window),
        "sup_z": run.sups("z", g),
        "sup_e": run.sups("e", g),
        "sup_u": run.sup["u"],
        "growth_rate": run.growth_rate,
    }
    if args.json:
        steps.write("--json", args.json, write_json(summary))
    if args.csv:
        steps.write("--csv", args.csv, res.to_csv)
    steps.attempt("summary printout", _printout, scn, res, verdict, run, summary, where, at,
                  outside, t_from)
    if args.png:
        fig = partial(simulation_figure, res, names, title=scn.name)
        if steps.attempt(f"figure {args.png}", save_figure, fig, Path(args.png), dpi=100):
            print(f"  figure: {args.png}")
    if args.csv:
        print(f"  table: {args.csv}")
    if args.json:
        print(f"  numbers: {args.json}")
    return steps.status(EXIT_OK if res.ok and verdict.stable else EXIT_NEGATIVE)
