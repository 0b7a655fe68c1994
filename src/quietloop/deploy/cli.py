"""``quietloop export-c FILE --ts TS -o DIR``: the sampled controller of a scenario as C99.

Register it on the main parser with :func:`add_export_c_parser`; the handler
:func:`export_c_command` returns the exit status and raises
:class:`~quietloop.errors.QuietloopError` on bad input (the main CLI prints
those and exits with 2; :func:`main` here does the same standalone).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Any

__all__ = ["add_export_c_parser", "export_c_command"]


def add_export_c_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``export-c`` sub-command to an ``add_subparsers()`` object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its ``func`` default is :func:`export_c_command`).
    """
    p = subparsers.add_parser(
        "export-c", help="write the sampled controller of a TOML scenario as C99 code",
        description="Discretize the scenario's controller exactly at sample time TS (ZOH on the "
                    "sampled y, u_k applied on [t_k, t_k + TS)) and write NAME.h and NAME.c "
                    "(no heap, fixed-size arrays) into DIR.")
    p.add_argument("file", help="scenario file (.toml)")
    p.add_argument("--ts", type=float, required=True, help="sample time [s]; must divide h")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--float", dest="use_float", action="store_true",
                   help="single precision state and arithmetic (default double)")
    p.add_argument("--name", default="quietloop_ctrl",
                   help="prefix of the C identifiers (default quietloop_ctrl)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that holds other files")
    p.add_argument("--y-range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="sensor range; samples outside it are bad")
    p.add_argument("--on-bad", choices=("estimate", "hold"), default="estimate",
                   help="filter input in place of a bad sample: the controller's own estimate of "
                        "y (default) or the last valid sample")
    p.add_argument("--out-of-range", choices=("bad", "clip"), default="bad",
                   help="treat samples outside --y-range as bad (default) or clip them")
    p.add_argument("--u-range", nargs=2, type=float, metavar=("LO", "HI"), help="output clamp")
    p.add_argument("--max-bad", type=int, default=None, metavar="N",
                   help="flag a sensor fault after N bad samples in a row")
    p.add_argument("--no-loop-check", action="store_true",
                   help="skip the stability check of the sampled loop with the scenario's plant")
    p.set_defaults(func=export_c_command)
    return p


def export_c_command(args: argparse.Namespace) -> int:
    """Run ``export-c``; returns 0 (files written; stability warnings go to stderr).

    Raises
    ------
    QuietloopError
        For a bad scenario, sample time, name, policy or output folder.
    """
    from ..config import load_scenario
    from .codegen import export_c
    from .controller import SamplePolicy
    from .design import HOLD_CONVENTION, DiscretizationWarning
    from .sampled import controller_from_scenario

    scn = load_scenario(args.file)
    y_lo, y_hi = args.y_range or (None, None)
    u_lo, u_hi = args.u_range or (None, None)
    policy = SamplePolicy(y_min=y_lo, y_max=y_hi, on_bad=args.on_bad,
                          out_of_range=args.out_of_range, u_min=u_lo, u_max=u_hi,
                          max_consecutive_bad=args.max_bad)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DiscretizationWarning)
        ctrl = controller_from_scenario(scn, args.ts, policy, check_loop=not args.no_loop_check)
    for w in caught:
        print(f"quietloop export-c: warning: {w.message}", file=sys.stderr)
    out = export_c(ctrl, args.output, name=args.name,
                   precision="float" if args.use_float else "double", force=args.force,
                   note=f"From scenario {scn.name!r} ({args.file}).")
    c = ctrl.coefficients
    print(f"{scn.name}: controller sampled at Ts = {ctrl.ts:g} s ({out.precision})")
    print(f"  {HOLD_CONVENTION}")
    print(f"  {c.n_states} filter/observer state(s), ring buffer {c.buffer_len} x {c.n_signals}, "
          f"{c.lags.size} delayed tap(s)")
    print(f"  wrote {out.header} and {out.source}")
    return 0
