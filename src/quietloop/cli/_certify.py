"""``quietloop certify [FILE ...]``: prove or refute robust stability over the box.

The certificates are :func:`quietloop.app.certify`'s (by default of the paper's designs):
certified bounds of the stability margin m* and of the decay rate, a witness in the box when a
design is unstable, and with ``--band`` proved bounds of the noise gains.

With ``--ts T [--precision P]`` the certificate is the sampled loop's
(:func:`~quietloop.deploy.certify_sampled`): the continuous plant under a zero-order hold at
``T``, closed by exactly the controller ``export-c`` writes for that ``T`` and precision, over
every member of the box.  With ``--ts-scan`` it is made at every ``T = h / N``, ``N = 1 ..
--n-max`` (:func:`~quietloop.deploy.sampled_ts_scan`).

The exit status is the verdict (:data:`CERTIFY_STATUS`): 0 every design proved, 1 one unstable
with a witness, 4 undecided; for the scan, 0 when some ``T`` is proved for every design, 1 when
none is.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..analysis import M_SLACK, MAX_BOXES, TIME_LIMIT
from ._designs import load_designs
from ._output import (
    EXIT_INCONCLUSIVE,
    EXIT_NEGATIVE,
    EXIT_OK,
    EXIT_PARTIAL,
    EXIT_USAGE,
    OutputSteps,
    save_figure,
    write_json,
)

__all__ = ["CERTIFY_STATUS", "add_parser", "cmd_certify"]

#: ``certify``'s exit status for the verdict of the set of designs (``CertifyReport.verdict``)
CERTIFY_STATUS = {"robustly stable": EXIT_OK, "unstable": EXIT_NEGATIVE,
                  "inconclusive": EXIT_INCONCLUSIVE}

_DESCRIPTION = (
    "Prove or refute the robust stability of each design over its whole box: certified bounds "
    "of the stability margin m* (and of the decay rate), a witness in the box when a design is "
    "unstable.\n\n"
    f"Its exit status tells the verdict: {EXIT_OK} when every design is robustly stable, "
    f"{EXIT_NEGATIVE} when any design is unstable (a witness), {EXIT_INCONCLUSIVE} when none is "
    f"unstable but some are inconclusive; {EXIT_USAGE} for a usage or input error; "
    f"{EXIT_PARTIAL} when every design is robustly stable but a printout or the figure failed "
    "(an unstable or inconclusive verdict keeps its own status)."
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``certify`` sub-command on an ``argparse`` sub-parsers object.

    Parameters
    ----------
    subparsers : argparse sub-parsers action
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_certify`, set as ``func``).
    """
    c = subparsers.add_parser("certify", help="certified robust stability margin and decay rate over "
                                              "the box (a proof or a witness)",
                              description=_DESCRIPTION)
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
    _add_sampled_options(c)
    c.set_defaults(func=cmd_certify)
    return c


def _add_sampled_options(parser: argparse.ArgumentParser) -> None:
    """The ``--ts``, ``--precision``, ``--ts-scan``, ``--n-max`` and ``--decay-share`` options."""
    g = parser.add_argument_group("the deployed controller (sampled)")
    g.add_argument("--ts", type=float, default=None, metavar="T",
                   help="certify the sampled loop instead: the plant under a zero-order hold at "
                        "T seconds, closed by exactly the controller export-c writes (T must "
                        "divide h)")
    g.add_argument("--precision", choices=("double", "float"), default="double",
                   help="the C file's arithmetic whose coefficients are proved (default double)")
    g.add_argument("--ts-scan", action="store_true",
                   help="certify the sampled loop at every T = h/N, N = 1 .. --n-max, and report "
                        "the largest T proved")
    g.add_argument("--n-max", type=int, default=10, metavar="N",
                   help="largest divisor of --ts-scan (default 10)")
    g.add_argument("--decay-share", type=float, default=0.5, metavar="S",
                   help="prove the spectral radius bound at this share of the searched worst "
                        "decay rate (default 0.5; closer to 1: tighter, dearer)")


def cmd_certify(args: argparse.Namespace) -> int:
    """Handler of ``quietloop certify``: the JSON first, then the printout and the figure.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        The verdict's status (:data:`CERTIFY_STATUS`), 3 in place of 0 when a printout or
        the figure failed.
    """
    from ..app import certify

    steps = OutputSteps("certify", verdict_first=True)
    designs = load_designs(args.files)
    if args.ts is not None or args.ts_scan:
        return _cmd_sampled(args, designs)
    start = time.perf_counter()
    rep = certify(designs, beta=args.beta, scaling=args.scaling, slack=args.slack,
                  band=None if args.band is None else tuple(args.band),
                  max_boxes=args.max_boxes, time_limit=args.time_limit,
                  progress=not args.quiet)
    if args.json:
        steps.write("--json", args.json, rep.write_json)
    steps.attempt("report printout", lambda: print(rep.format()))
    png = Path(args.out) / "certificate.png"
    if steps.attempt(f"figure {png}", save_figure, rep.figure, png):
        print(f"figure: {png}")
    if args.json:
        print(f"numbers written to {args.json}")
    code = steps.status(CERTIFY_STATUS[rep.verdict])
    print(f"done in {time.perf_counter() - start:.1f} s: {rep.verdict} (exit status {code})")
    return code


def _verdict(verdicts: list[str]) -> str:
    if "unstable" in verdicts:
        return "unstable"
    if "inconclusive" in verdicts:
        return "inconclusive"
    return "robustly stable"


def _cmd_sampled(args: argparse.Namespace, designs: dict[str, Any]) -> int:
    """``certify --ts`` or ``certify --ts-scan`` on the designs; returns the exit status."""
    from ..analysis import require_box
    from ..deploy import certify_sampled, sampled_ts_scan

    steps = OutputSteps("certify", verdict_first=True)
    start = time.perf_counter()
    for key, scn in designs.items():
        require_box(key, scn)
    kw = {"max_pieces": max(1, args.max_boxes), "time_limit": args.time_limit,
          "progress": not args.quiet}
    if args.ts_scan:
        scans = {key: sampled_ts_scan(scn.box, scn.law, args.n_max, args.precision, **kw)
                 for key, scn in designs.items()}
        data = {"kind": "sampled scan", "precision": args.precision,
                "designs": {k: s.to_dict() for k, s in scans.items()}}
        code = EXIT_OK if all(s.largest_proved is not None for s in scans.values()) else EXIT_NEGATIVE
        text = "\n\n".join(f"{k}: the sampled loop at Ts = h/N over the box\n{s.format()}"
                           for k, s in scans.items())
    else:
        certs = {key: certify_sampled(scn.box, scn.law, args.ts, args.precision,
                                      decay_share=args.decay_share, **kw)
                 for key, scn in designs.items()}
        verdict = _verdict([c.verdict for c in certs.values()])
        data = {"kind": "sampled", "verdict": verdict, "ts": args.ts, "precision": args.precision,
                "designs": {k: c.to_dict() for k, c in certs.items()}}
        code = CERTIFY_STATUS[verdict]
        text = "\n\n".join(f"{k}: {c.format()}" for k, c in certs.items())
    if args.json:
        steps.write("--json", args.json, write_json(data))
    steps.attempt("report printout", lambda: print(text))
    if args.json:
        print(f"numbers written to {args.json}")
    code = steps.status(code)
    print(f"done in {time.perf_counter() - start:.1f} s (exit status {code})")
    return code
