"""The tuner measured: Nelder-Mead against nonsmooth BFGS, the three estimators, the Pareto front.

Run ``python benchmarks/bench_tune.py`` (``make tune-compare``); it reads the packaged specs
``tune_paper``, ``tune_hgo`` and ``tune_lphgo`` and writes ``benchmarks/tune_results.json`` and
``benchmarks/tune_pareto.png``.

1. **Estimators.**  ``tune`` on each spec (the same box, band, objective and constraints).
2. **Methods.**  Both optimizers on the paper problem at one filter order (``--r``, default
   the best order of ``make tune``), the same starts (the printed design and the same seeded
   screens) and the same budget of merit evaluations per start; reported side by side: the
   certified objective, the evaluations and the CPU seconds.
3. **Pareto front.**  The delayed differences re-tuned at several disturbance bounds ``g``.

Every design reported is re-checked with the rigorous certificate by ``tune`` itself.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import replace
from pathlib import Path

from quietloop.tuning import constraint_front, load_design, tune
from quietloop.tuning._result import law_dict

HERE = Path(__file__).resolve().parent


def summary(res) -> dict:
    """The numbers of one tune run."""
    ev = res.evaluation
    return {"status": res.status, "objective": ev.objective, "violated": res.violated,
            "constraints": {c.name: c.value for c in ev.constraints},
            "start_objective": res.start_evaluation.objective, "law": law_dict(res.tuned.law),
            "evaluations": res.evaluations, "seconds": res.seconds, "cpu_seconds": res.cpu_seconds}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--r", type=int, default=8, help="filter order for the methods and the front")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--evaluations", type=int, default=250, help="budget per start (methods, front)")
    ap.add_argument("--starts", type=int, default=2, help="starts per order (methods, estimators)")
    ap.add_argument("--polish", type=int, default=1, help="polish runs (methods, estimators)")
    ap.add_argument("--est-evaluations", type=int, default=None,
                    help="budget per start for the observers (default: their spec's)")
    ap.add_argument("--front-method", default="nelder-mead", choices=["nelder-mead", "bfgs"])
    ap.add_argument("--levels", type=float, nargs="+", default=[0.07, 0.078, 0.086, 0.1, 0.12])
    ap.add_argument("--paper-json", default="out/tune.json",
                    help="result of `make tune` to reuse for the delayed differences (if present)")
    ap.add_argument("--skip", nargs="*", default=[], choices=["methods", "estimators", "pareto"])
    args = ap.parse_args()
    import sys

    out: dict = {"command": "python benchmarks/bench_tune.py " + " ".join(sys.argv[1:]),
                 "machine": {"python": platform.python_version(), "processor": platform.processor(),
                             "cores": __import__("os").cpu_count()}}
    scn, spec = load_design("tune_paper")
    fixed = replace(spec, free={**spec.free, "filter.r": (args.r, args.r)},
                    max_evaluations=args.evaluations, starts=args.starts, polish=args.polish)
    if "estimators" not in args.skip:
        out["estimators"] = {}
        names = ["tune_hgo", "tune_lphgo"]
        made = Path(args.paper_json)
        if made.exists():  # the delayed differences were tuned by `make tune`: reuse that run
            d = json.loads(made.read_text())
            out["estimators"]["tune_paper"] = {
                "status": d["status"], "objective": d["tuned"]["objective"], "violated": d["violated"],
                "constraints": {c["name"]: c["value"] for c in d["tuned"]["constraints"]},
                "start_objective": d["start"]["objective"], "law": d["tuned"]["law"],
                "evaluations": d["evaluations"], "seconds": d["seconds"],
                "cpu_seconds": d["cpu_seconds"], "from": str(made)}
        else:
            names.insert(0, "tune_paper")
        for name in names:
            s, sp = load_design(name)
            if args.est_evaluations:
                sp = replace(sp, max_evaluations=args.est_evaluations, starts=args.starts,
                             polish=args.polish)
            res = tune(s, sp, workers=args.workers)
            out["estimators"][name] = summary(res)
            print(f"{name:12s}: {res.status}, band-worst e3 {res.evaluation.objective:.4g} "
                  f"(start {res.start_evaluation.objective:.4g}), {res.cpu_seconds:.0f} s CPU", flush=True)
    if "methods" not in args.skip:
        out["methods"] = {}
        for method in ("nelder-mead", "bfgs"):
            t0 = time.perf_counter()
            res = tune(scn, fixed, method=method, workers=args.workers)
            out["methods"][method] = summary(res)
            print(f"{method:12s} r={args.r}: {res.status}, band-worst e3 {res.evaluation.objective:.4g}, "
                  f"{res.evaluations} evaluations, {res.cpu_seconds:.0f} s CPU, "
                  f"{time.perf_counter() - t0:.0f} s wall", flush=True)
    if "pareto" not in args.skip:
        front = constraint_front(scn, replace(fixed, starts=1, polish=0, method=args.front_method),
                             args.levels, workers=args.workers)
        out["pareto"] = front.to_dict()
        out["pareto"]["evaluations_per_level"] = args.evaluations
        out["pareto"]["method"] = args.front_method
        print("front:", [f"g={g:g}: {o:.4g}{'' if m else ' (not met)'}"
                         for g, o, m in zip(front.levels, front.objectives, front.met, strict=True)])
    path = HERE / "tune_results.json"
    old = json.loads(path.read_text()) if path.exists() and args.skip else {}
    old.update(out)
    path.write_text(json.dumps(old, indent=2, default=float))
    print(f"written {path}")
    if "pareto" in old:
        print(f"figure: {plot_front(old)}")


def plot_front(res: dict) -> Path:
    """The front, with the full `make tune` design and the tuned observers at g = 0.086."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = res["pareto"]
    _, ax = plt.subplots(figsize=(7, 4.2))
    ok = [i for i, m in enumerate(fr["met"]) if m]
    ax.semilogy([fr["levels"][i] for i in ok], [fr["objectives"][i] for i in ok], "o-",
                label=f"delayed differences, r = 8, {fr.get('evaluations_per_level', '?')} "
                f"evaluations per level ({fr.get('method', 'nelder-mead')})")
    marks = {"tune_paper": ("s", "delayed differences, `make tune` (4,000 evaluations)"),
             "tune_lphgo": ("^", "low-power HGO (44) + k·u, tuned"),
             "tune_hgo": ("v", "high-gain observer (43), tuned: not met")}
    for name, (mk, text) in marks.items():
        e = res.get("estimators", {}).get(name)
        if e is not None:
            ax.semilogy([0.086], [e["objective"]], mk, ms=8, mfc="none" if e["status"] != "met" else None,
                        label=f"{text} ({e['objective']:.3g})")
    ax.semilogy([0.0859], [35.37], "kx", ms=9, label="printed r = 5 (unstable over Ξ)")
    ax.set_xlabel("disturbance bound g on |f→z(j·1)| (z per unit f)")
    ax.set_ylabel("band-worst |w→e3| over 400–600 rad/s")
    ax.set_title("certified designs: noise gain against the disturbance bound")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    out = HERE / "tune_pareto.png"
    ax.figure.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(ax.figure)
    return out


if __name__ == "__main__":
    main()
