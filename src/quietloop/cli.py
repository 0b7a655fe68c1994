"""Command line: ``quietloop reproduce``, ``simulate FILE``, ``analyze [FILE]``,
``certify [FILE ...]``, ``campaign FILE``, ``export-c FILE`` and ``tune FILE``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .errors import QuietloopError

__all__ = ["main"]


def _progress(msg: str) -> None:
    print(f"... {msg}", file=sys.stderr, flush=True)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    start = time.perf_counter()
    rep = reproduce(progress=_progress)
    print(rep.format())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.no_plot:
        png = rep.plot_fig1(out / "fig1.png")
        print(f"\nFig. 1 saved to {png}")
    if args.json:
        print(f"numbers written to {rep.write_json(args.json)}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .config import load_scenario
    from .plots import plot_simulation

    scn = load_scenario(args.file)
    t_final = args.t_final or scn.t_final
    _progress(f"simulating {scn.name!r} for {t_final:g} s")
    res = scn.simulate(t_final=t_final)
    g = scn.plant.gamma
    t_from = args.window_start if args.window_start is not None else t_final / 2
    summary = {
        "scenario": scn.describe(),
        "status": res.status,
        "message": res.message,
        "t_end": res.t_end,
        "dt": res.dt,
        "window": [t_from, res.time[-1]],
        "sup_z": [res.sup(f"z{i}", t_from) for i in range(g)],
        "sup_e": [res.sup(f"e{i}", t_from) for i in range(g)],
        "sup_u": res.sup("u", t_from),
    }
    if not res.ok:
        summary["growth_rate"] = res.growth_rate()
    print(f"{scn.name}: {res.message}")
    if res.ok:
        print(f"  over [{t_from:g}, {res.time[-1]:g}] s:")
        print("  sup |z^(i)|  " + "  ".join(f"{v:.4g}" for v in summary["sup_z"]))
        print("  sup |e^(i)|  " + "  ".join(f"{v:.4g}" for v in summary["sup_e"]))
        print(f"  sup |u|      {summary['sup_u']:.4g}")
    else:
        print(f"  unstable: growth rate {summary['growth_rate']:.3g} 1/s")
    if args.png:
        names = [f"z{i}" for i in range(g)] + [f"e{i}" for i in range(g)] + ["u"]
        print(f"  figure: {plot_simulation(res, names, args.png, title=scn.name)}")
    if args.csv:
        print(f"  table: {res.to_csv(args.csv)}")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2))
        print(f"  numbers: {args.json}")
    return 0 if res.ok else 1


def _designs(files: Sequence[str]) -> dict:
    from .report import paper_designs

    if not files:
        return paper_designs()
    from .config import load_scenario

    out = {}
    for f in files:
        scn = load_scenario(f)
        out[scn.name] = scn
    return out


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .report import analyze

    lo, hi = args.band
    designs = _designs([args.file] if args.file else [])
    start = time.perf_counter()
    rep = analyze(designs, band=(lo, hi), samples=args.samples, seed=args.seed,
                  margins=not args.no_margins, progress=not args.quiet)
    print(rep.format())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"figure: {_save(rep.frequency_figure(), out / 'analysis_frequency.png')}")
    fig = rep.margins_figure()
    if fig is not None:
        print(f"figure: {_save(fig, out / 'analysis_margins.png')}")
    if args.json:
        print(f"numbers written to {rep.write_json(args.json)}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def _cmd_certify(args: argparse.Namespace) -> int:
    from .report import certify

    designs = _designs(args.files)
    start = time.perf_counter()
    rep = certify(designs)
    print(rep.format())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"figure: {_save(rep.figure(), out / 'certificate.png')}")
    if args.json:
        print(f"numbers written to {rep.write_json(args.json)}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    p = argparse.ArgumentParser(prog="quietloop", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="Table 1 and Fig. 1 of the paper, ours beside theirs")
    r.add_argument("--json", metavar="PATH", help="write every number as JSON")
    r.add_argument("--out", default="out", metavar="DIR", help="folder for figures (default out)")
    r.add_argument("--no-plot", action="store_true", help="skip the figure")
    r.set_defaults(func=_cmd_reproduce)
    s = sub.add_parser("simulate", help="simulate a TOML scenario file")
    s.add_argument("file", help="scenario file (.toml)")
    s.add_argument("--t-final", type=float, default=None, help="override the horizon [s]")
    s.add_argument("--window-start", type=float, default=None,
                   help="start of the reported window [s] (default: half the horizon)")
    s.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    s.add_argument("--png", metavar="PATH", help="save a figure of z^(i), e^(i), u")
    s.add_argument("--csv", metavar="PATH", help="write every output as CSV")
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
                                       "the box (a proof or a witness)")
    c.add_argument("files", nargs="*", help="scenario files (.toml); default: the paper's designs")
    c.add_argument("--json", metavar="PATH", help="write every number as JSON")
    c.add_argument("--out", default="out", metavar="DIR", help="folder for certificate.png")
    c.set_defaults(func=_cmd_certify)
    from .campaign.cli import add_campaign_parser
    from .deploy.cli import add_export_c_parser
    from .design.cli import add_tune_parser

    add_campaign_parser(sub)
    add_export_c_parser(sub)
    add_tune_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on a usage or input error)."""
    from threadpoolctl import threadpool_limits

    args = build_parser().parse_args(argv)
    try:
        # the matrices here are small: one BLAS thread is fastest and avoids oversubscription
        with threadpool_limits(1):
            return args.func(args)
    except QuietloopError as exc:
        print(f"quietloop {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
