"""Time of the certificate against the sampled search it replaces, side by side, one core.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_certify.py``).  For each
of the paper's designs over its box Xi:

* the certificate: ``robust_stability_margin`` (margin and decay rate, rigorous, witness
  confirmed by its rightmost roots), a proof or a witness;
* the search: ``robust_stability`` with the budget ``quietloop analyze`` used before
  (16 vertices, 32 samples, 2 local searches of 24 evaluations), a search result only.

Both run in this process with one BLAS thread; each figure is the median of 3 runs (wall
and CPU time).  Writes ``benchmarks/certify_results.json``.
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
from quietloop import paper
from quietloop.analysis import robust_stability, robust_stability_margin

REPEATS = 3
HERE = Path(__file__).resolve().parent
ROWS = ("proposed_r2", "proposed_r5", "hgo", "lphgo", "lphgo_injected")


def timed(fn):
    walls, cpus, out = [], [], None
    for _ in range(REPEATS):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), out


def main() -> None:
    print(f"machine: {platform.machine()}, {platform.processor() or '?'}; python "
          f"{platform.python_version()}; numpy {np.__version__}; python-flint {flint.__version__}; "
          f"quietloop {quietloop.__version__}")
    results = {}
    with threadpool_limits(1):
        for row in ROWS:
            scn = paper.table1_scenario(row)
            cw, cc, cert = timed(lambda scn=scn: robust_stability_margin(scn.box, scn.law))
            sw, sc, search = timed(lambda scn=scn: robust_stability(
                scn.box, scn.law, samples=32, seed=0, search_starts=2, search_budget=24))
            results[row] = {
                "certificate": {"wall_s": cw, "cpu_s": cc, "verdict": cert.verdict,
                                "margin": list(cert.margin), "intervals": cert.intervals,
                                "decay_rate": [cert.decay_rate.lower, cert.decay_rate.upper]},
                "search": {"wall_s": sw, "cpu_s": sc, "verdict": search.verdict,
                           "worst_abscissa": search.worst_abscissa},
                "search_over_certificate": sw / cw,
            }
            print(f"{row:15s} certificate {cw:6.2f} s wall {cc:6.2f} s cpu  ({cert.verdict}, m* in "
                  f"[{cert.margin[0]:.4g}, {cert.margin[1]:.4g}])   search {sw:6.2f} s wall "
                  f"({search.verdict})   search/certificate {sw / cw:5.1f}x")
    path = HERE / "certify_results.json"
    path.write_text(json.dumps({"machine": platform.machine(), "repeats": REPEATS,
                                "designs": results}, indent=2))
    print(f"written {path}")


if __name__ == "__main__":
    main()
