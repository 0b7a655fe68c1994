"""Time of the sampled loop's certificate beside the continuous one, and the float check it adds to.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_sampled.py``).  On the paper's
r = 2 design over its box Xi, at Ts = h/10 and h/3 (the largest h/N proved):

* the sampled certificate, ``deploy.certify_sampled`` (the controller exactly as export-c
  writes it; proof of robust stability with a spectral radius bound, no margin), and with the
  margin m* bracket;
* the continuous certificate, ``analysis.robust_stability_margin`` (margin and decay rate);
* the nominal float check export-c made before (``deploy.sampled_loop`` eigenvalues at one plant,
  a check of one member only, no proof), for scale.

No peer proves robust stability of a sampled delay-based loop over a parameter box, so the
ratios are against quietloop's own continuous certificate.  One BLAS thread; each figure is the
median of 3 runs after one warm-up (the symbolic delta polynomials are cached per plant order,
as in a session).  Writes ``benchmarks/sampled_results.json``.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path

import flint
import numpy as np
from threadpoolctl import threadpool_limits

import quietloop
from quietloop._scenario._scenario_file import packaged_scenario
from quietloop.analysis import robust_stability_margin
from quietloop.deploy import certify_sampled, sampled_loop

REPEATS = 3
HERE = Path(__file__).resolve().parent


def timed(fn):
    fn()
    walls, out = [], None
    for _ in range(REPEATS):
        w = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - w)
    return statistics.median(walls), out


def main() -> None:
    print(f"machine: {platform.machine()}, {platform.processor() or '?'}; python "
          f"{platform.python_version()}; numpy {np.__version__}; python-flint {flint.__version__}; "
          f"quietloop {quietloop.__version__}")
    scn = packaged_scenario("table1_proposed_r2")
    box, law, h = scn.box, scn.law, scn.law.estimator.h
    results = {}
    with threadpool_limits(1):
        cont, cc = timed(lambda: robust_stability_margin(box, law))
        results["continuous certificate"] = {"seconds": cont, "verdict": cc.verdict}
        for N in (10, 3):
            ts = h / N
            t, c = timed(lambda ts=ts: certify_sampled(box, law, ts, margin=False))
            tm, cm = timed(lambda ts=ts: certify_sampled(box, law, ts, margin=True))
            tf, _ = timed(lambda ts=ts: sampled_loop(scn.plant, law, ts).spectral_radius)
            results[f"h/{N}"] = {"ts": ts, "sampled certificate": t, "with margin": tm,
                                 "nominal float check": tf, "verdict": c.verdict,
                                 "rho_bound": c.rho_bound, "margin": list(cm.margin),
                                 "pieces": c.pieces}
    print(f"continuous certificate (m* and beta*): {cont:.3f} s, {cc.verdict}")
    for key, r in results.items():
        if key.startswith("h/"):
            print(f"sampled at Ts = {key} = {r['ts']:g} s: {r['verdict']}, rho <= {r['rho_bound']:.8g}"
                  f", {r['pieces']} pieces")
            print(f"  certificate {r['sampled certificate']:.3f} s "
                  f"({r['sampled certificate'] / cont:.1f}x the continuous one); with m* "
                  f"{r['margin']} {r['with margin']:.3f} s; the nominal float check "
                  f"{1e3 * r['nominal float check']:.2f} ms")
    (HERE / "sampled_results.json").write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
