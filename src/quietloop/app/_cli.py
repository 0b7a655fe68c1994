"""The ``quietloop`` command line.

Commands: ``quietloop reproduce``, ``simulate FILE``, ``analyze [FILE]``, ``certify [FILE ...]``,
``campaign FILE``, ``export-c FILE``, ``tune FILE`` and ``designer [FILE]`` (the interactive
design page); ``quietloop COMMAND --help`` describes each.

Every command writes its numbers first (JSON, TOML, CSV, C files) and prints and draws after:
a printout or a figure that fails is reported on stderr with the exception's message, the
command goes on with what it can still do, and the exit status says so.

Exit status:

* 0: done (certify: every design is proved robustly stable over its box).
* 1: ran, and the verdict is negative (simulate: the run failed or the loop is not shown
  stable; tune: the spec is not met; certify: a design is unstable, with a witness in its box).
* 2: usage or input error; the message names the option or key, the value and the fix.
* 3: the numbers are written, but a printout or a figure failed (stderr says which and why);
  read the verdict from the numbers. For certify, 3 only replaces 0: an unstable or
  inconclusive verdict keeps its status 1 or 4, since the verdict matters more than a figure.
* 4: ran, and the verdict is undecided (certify: no design is unstable, but at least one is
  inconclusive, neither proved nor refuted).
"""

from __future__ import annotations

import argparse
import re
import sys
import textwrap
import time
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from .._control import summary_outputs
from .._errors import ParameterError, QuietloopError, invalid
from .._strict_json import dumps as strict_dumps
from .._version import __version__
from ..analysis._exclusion import M_SLACK
from ..analysis._subdivision import MAX_BOXES, TIME_LIMIT
from ._cli_export import (
    EXIT_INCONCLUSIVE,
    EXIT_NEGATIVE,
    EXIT_OK,
    EXIT_PARTIAL,
    EXIT_USAGE,
    OutputSteps,
    check_output_paths,
)

__all__ = ["build_parser", "main"]


def _plain_text(text: str) -> str:
    """reST markup of a docstring removed for the terminal: ``x`` and :role:`x` become x.

    Parameters
    ----------
    text : str
        A docstring (or part of one).

    Returns
    -------
    str
    """
    text = re.sub(r":[\w.:-]+:`~?([^`<]*?)\s*(?:<[^>]*>)?`", r"\1", text)
    return text.replace("``", "")


_DOC, _, _STATUS = (__doc__ or "").partition("\nExit status:\n")  # (no docstring under -OO)
_DESCRIPTION = _plain_text(_DOC).strip()
#: the exit-status list of the module docstring, the epilog of every command's ``--help``
EXIT_STATUS_HELP = "exit status:\n" + _plain_text(_STATUS).strip()


class _HelpFormatter(argparse.HelpFormatter):
    """Fills each paragraph of a description or epilog on its own; "* " items stay list items."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        lines: list[str] = []
        for para in re.split(r"\n\s*\n", text.strip()):
            for item in re.split(r"\n(?=\s*\* )", para):
                hang = "  " if item.lstrip().startswith("* ") else ""
                lines.append(textwrap.fill(" ".join(item.split()), width, initial_indent=indent,
                                           subsequent_indent=indent + hang))
            lines.append("")
        return "\n".join(lines).rstrip()


def _progress(msg: str) -> None:
    print(f"... {msg}", file=sys.stderr, flush=True)


def _write_json(data: Any) -> Callable[[Path], Any]:
    """A writer for :meth:`OutputSteps.write`: ``data`` as indented JSON."""
    return lambda path: path.write_text(strict_dumps(data, indent=2))


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ._reproduce import reproduce

    steps = OutputSteps("reproduce")
    start = time.perf_counter()
    rep = reproduce(progress=_progress)
    if args.json:
        steps.write("--json", args.json, rep.write_json)
    steps.attempt("report printout", lambda: print(rep.format()))
    if not args.no_plot:
        png = Path(args.out) / "fig1.png"
        if steps.attempt(f"figure {png}", _save, rep.fig1_figure, png):
            print(f"\nFig. 1 saved to {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return steps.status()


_AT_FIX = "write NAME=VALUE[,NAME=VALUE...] with numbers, e.g. --at ks=2 or --at q3=-1,q0=0.5"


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


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .._scenario_file import load_scenario
    from ..analysis._stability import loop_stability
    from ._plots import simulation_figure

    steps = OutputSteps("simulate")
    base = load_scenario(args.file)
    scn, at = _scenario_at(base, args.at)
    outside = [] if at is None else _outside_box(base.box, at)
    where = "" if at is None else " at " + ", ".join(f"{k}={v:g}" for k, v in at.items())
    t_final = args.t_final or scn.t_final
    _progress(f"simulating {scn.name!r}{where} for {t_final:g} s")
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
        steps.write("--json", args.json, _write_json(summary))
    if args.csv:
        steps.write("--csv", args.csv, res.to_csv)

    def printout() -> None:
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

    steps.attempt("summary printout", printout)
    if args.png:
        fig = partial(simulation_figure, res, names, title=scn.name)
        if steps.attempt(f"figure {args.png}", _save, fig, Path(args.png), dpi=100):
            print(f"  figure: {args.png}")
    if args.csv:
        print(f"  table: {args.csv}")
    if args.json:
        print(f"  numbers: {args.json}")
    return steps.status(EXIT_OK if res.ok and verdict.stable else EXIT_NEGATIVE)


def _designs(files: Sequence[str]) -> dict:
    from ._reports import paper_designs

    if not files:
        return paper_designs()
    from .._scenario_file import load_scenario

    out = {}
    for f in files:
        scn = load_scenario(f)
        out[scn.name] = scn
    return out


def _save(figure: Any, path: Path, dpi: int = 110) -> Path:
    """Draw ``figure()`` and save it at ``path`` (its folder made if missing)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    figure().savefig(path, dpi=dpi)
    return path


def _cmd_analyze(args: argparse.Namespace) -> int:
    from ._reports import analyze

    steps = OutputSteps("analyze")
    lo, hi = args.band
    designs = _designs([args.file] if args.file else [])
    start = time.perf_counter()
    rep = analyze(designs, band=(lo, hi), samples=args.samples, seed=args.seed,
                  margins=not args.no_margins, progress=not args.quiet)
    if args.json:
        steps.write("--json", args.json, rep.write_json)
    steps.attempt("report printout", lambda: print(rep.format()))
    out = Path(args.out)
    png = out / "analysis_frequency.png"
    if steps.attempt(f"figure {png}", _save, rep.frequency_figure, png):
        print(f"figure: {png}")
    png = out / "analysis_margins.png"

    def margins() -> Path | None:  # no figure when no design has h or mu margins
        fig = rep.margins_figure()
        return None if fig is None else _save(lambda: fig, png)

    if steps.attempt(f"figure {png}", margins):
        print(f"figure: {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return steps.status()


#: ``certify``'s exit status for the verdict of the set of designs (``CertifyReport.verdict``)
CERTIFY_STATUS = {"robustly stable": EXIT_OK, "unstable": EXIT_NEGATIVE,
                  "inconclusive": EXIT_INCONCLUSIVE}

_CERTIFY_DESCRIPTION = (
    "Prove or refute the robust stability of each design over its whole box: certified bounds "
    "of the stability margin m* (and of the decay rate), a witness in the box when a design is "
    "unstable.\n\n"
    f"Its exit status tells the verdict: {EXIT_OK} when every design is robustly stable, "
    f"{EXIT_NEGATIVE} when any design is unstable (a witness), {EXIT_INCONCLUSIVE} when none is "
    f"unstable but some are inconclusive; {EXIT_USAGE} for a usage or input error; "
    f"{EXIT_PARTIAL} when every design is robustly stable but a printout or the figure failed "
    "(an unstable or inconclusive verdict keeps its own status)."
)


def _cmd_certify(args: argparse.Namespace) -> int:
    from ._reports import certify

    steps = OutputSteps("certify", verdict_first=True)
    designs = _designs(args.files)
    if args.ts is not None or args.ts_scan:
        from ._cli_sampled import sampled_certify_command

        return sampled_certify_command(args, designs)
    start = time.perf_counter()
    rep = certify(designs, beta=args.beta, scaling=args.scaling, slack=args.slack,
                  band=None if args.band is None else tuple(args.band),
                  max_boxes=args.max_boxes, time_limit=args.time_limit,
                  progress=not args.quiet)
    if args.json:
        steps.write("--json", args.json, rep.write_json)
    steps.attempt("report printout", lambda: print(rep.format()))
    png = Path(args.out) / "certificate.png"
    if steps.attempt(f"figure {png}", _save, rep.figure, png):
        print(f"figure: {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    code = steps.status(CERTIFY_STATUS[rep.verdict])
    print(f"done in {time.perf_counter() - start:.1f} s: {rep.verdict} (exit status {code})")
    return code


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests).

    Returns
    -------
    argparse.ArgumentParser
        Its description is the module docstring without reST markup; every command's
        ``--help`` ends with the exit statuses.
    """
    p = argparse.ArgumentParser(prog="quietloop", description=_DESCRIPTION,
                                epilog=EXIT_STATUS_HELP, formatter_class=_HelpFormatter)
    p.add_argument("--version", action="version", version=f"quietloop {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="Table 1 and Fig. 1 of the paper, ours beside theirs")
    r.add_argument("--json", metavar="PATH", help="write every number as JSON")
    r.add_argument("--out", default="out", metavar="DIR", help="folder for figures (default out)")
    r.add_argument("--no-plot", action="store_true", help="skip the figure")
    r.set_defaults(func=_cmd_reproduce)
    s = sub.add_parser("simulate", help="simulate a TOML scenario file")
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
    s.set_defaults(func=_cmd_simulate)
    a = sub.add_parser("analyze", help="stability over the box, margins, roots, noise gains")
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
    a.set_defaults(func=_cmd_analyze)
    c = sub.add_parser("certify", help="certified robust stability margin and decay rate over "
                                       "the box (a proof or a witness)",
                       description=_CERTIFY_DESCRIPTION)
    c.add_argument("files", nargs="*", help="scenario files (.toml); default: the paper's designs")
    c.add_argument("--json", metavar="PATH", help="write every number as JSON")
    c.add_argument("--out", default="out", metavar="DIR", help="folder for certificate.png")
    c.add_argument("--beta", type=float, default=0.0, metavar="B",
                   help="certify every root left of Re s = -B [1/s] instead of plain stability "
                        "(default 0; must stay below the controller's slowest pole)")
    c.add_argument("--scaling", choices=("nominal", "center"), default="nominal",
                   help="scale the box about the nominal plant (default) or about its centre")
    c.add_argument("--band", nargs=2, type=float, default=None, metavar=("LO", "HI"),
                   help="also prove, per output, an upper bound of the worst |w -> output| over "
                        "the box and this noise band (rad/s); added to the JSON as gains")
    c.add_argument("--slack", type=float, default=M_SLACK, metavar="S",
                   help="relative gap between the certified lower bound of m* and its float "
                        f"estimate (default {M_SLACK:g}; smaller: tighter, more intervals)")
    c.add_argument("--max-boxes", type=int, default=MAX_BOXES, metavar="N",
                   help="for a plant whose parameters multiply or divide: pieces the box may be "
                        f"subdivided into before 'inconclusive' (default {MAX_BOXES}; 0: none)")
    c.add_argument("--time-limit", type=float, default=TIME_LIMIT, metavar="S",
                   help=f"seconds the subdivision may take per design (default {TIME_LIMIT:g})")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    from ._cli_sampled import add_sampled_options

    add_sampled_options(c)
    c.set_defaults(func=_cmd_certify)
    from ._cli_campaign import add_campaign_parser
    from ._cli_designer import add_designer_parser
    from ._cli_export import add_export_c_parser
    from ._cli_tune import add_tune_parser

    add_campaign_parser(sub)
    add_export_c_parser(sub)
    add_tune_parser(sub)
    add_designer_parser(sub)
    for command in sub.choices.values():  # one exit-status list, one way of wrapping text
        command.epilog = f"{command.epilog}\n\n{EXIT_STATUS_HELP}" if command.epilog else EXIT_STATUS_HELP
        command.formatter_class = _HelpFormatter
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (see the module docstring: 0 to 4).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        2 on a usage or input error; otherwise the command's status.
    """
    from threadpoolctl import threadpool_limits

    args = build_parser().parse_args(argv)
    try:
        # the matrices here are small: one BLAS thread is fastest and avoids oversubscription
        with threadpool_limits(1):
            check_output_paths(args)  # before the work: a long run never loses its numbers
            return args.func(args)
    except QuietloopError as exc:
        print(f"quietloop {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    raise SystemExit(main())
