"""``quietloop certify FILE --ts T [--precision P]`` and ``--ts-scan``: the deployed, sampled loop.

With ``--ts`` the certificate is the sampled loop's
(:func:`~quietloop.deploy.certify_sampled`): the continuous plant under a zero-order hold at
``T``, closed by exactly the controller ``export-c`` writes for that ``T`` and precision, over
every member of the box.  With ``--ts-scan`` it is made at every ``T = h / N``, ``N = 1 ..
--n-max`` (:func:`~quietloop.deploy.sampled_ts_scan`).  The exit status is certify's (0 every
design proved, 1 one unstable with a witness, 4 undecided); for the scan, 0 when some ``T`` is
proved for every design, 1 when none is.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from .._strict_json import dumps
from ._cli_export import EXIT_INCONCLUSIVE, EXIT_NEGATIVE, EXIT_OK, OutputSteps

__all__ = ["add_sampled_options", "sampled_certify_command"]

_STATUS = {"robustly stable": EXIT_OK, "unstable": EXIT_NEGATIVE, "inconclusive": EXIT_INCONCLUSIVE}


def add_sampled_options(parser: argparse.ArgumentParser) -> None:
    """The ``--ts``, ``--precision``, ``--ts-scan``, ``--n-max`` and ``--decay-share`` options.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        ``certify``'s parser.
    """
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


def _verdict(verdicts: list[str]) -> str:
    if "unstable" in verdicts:
        return "unstable"
    if "inconclusive" in verdicts:
        return "inconclusive"
    return "robustly stable"


def sampled_certify_command(args: argparse.Namespace, designs: dict[str, Any]) -> int:
    """Run ``certify --ts`` or ``certify --ts-scan`` on the designs; returns the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        certify's arguments.
    designs : dict of str to Scenario

    Returns
    -------
    int
    """
    from ..analysis._certify_report import require_box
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
        code = _STATUS[verdict]
        text = "\n\n".join(f"{k}: {c.format()}" for k, c in certs.items())
    if args.json:
        steps.write("--json", args.json, lambda p: Path(p).write_text(dumps(data, indent=2)))
    steps.attempt("report printout", lambda: print(text))
    if args.json:
        print(f"numbers written to {args.json}")
    code = steps.status(code)
    print(f"done in {time.perf_counter() - start:.1f} s (exit status {code})")
    return code
