"""What a person waits for: the certificate's estimates and proof, and the band-worst gain.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_interactive.py``).  Every
figure is the median of ``REPEATS`` calls in this process with one BLAS thread, each call
*cold*: the controller's exact polynomials (cached per law inside the package, since a law
is immutable) are dropped before every call, as when a design page moves a slider and the
law is new.  What depends on the box alone (its coefficient polynomials shifted to the
reference, kept per box) stays, as it does while the sliders move: the box does not change.
Rows, for each of the paper's designs over its box Xi:

* ``float_margin``: ``robust_stability_margin(rigorous=False, decay_rate=False)``, the
  float estimate of m* with its witness (its zero proved in ball arithmetic);
* ``float_margin_decay``: the same with the decay rate's float bracket;
* ``rigorous``: the certificate as ``quietloop certify`` computes it, m* and beta* proved;
* ``worst_gain``: ``worst_case_gain(box, law, "e3", "w", (400, 600))``, the exact
  maximum over box and band (float search).

Writes ``benchmarks/interactive_results.json`` (this run) and appends it to
``benchmarks/history.jsonl`` (every run, with the machine and the time).
"""

from __future__ import annotations

import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))

from goals import record

import quietloop as ql
from quietloop import paper
from quietloop.analysis._characteristic import _quasipoly

HERE = Path(__file__).resolve().parent
REPEATS = 7
ROWS = ("proposed_r2", "proposed_r5", "hgo", "lphgo", "lphgo_injected")


def cold_median(fn, repeats: int = REPEATS) -> tuple[float, object]:
    """Median wall time of ``fn`` with the per-law caches dropped before each call."""
    times, out = [], None
    for _ in range(repeats):
        _quasipoly._cached_numerators.cache_clear()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> dict:
    results: dict = {}
    with threadpool_limits(1):
        for row in ROWS:
            scn = paper.table1_scenario(row)
            box, law = scn.box, scn.law
            ql.robust_stability_margin(box, law)  # compile / load every kernel once
            ql.worst_case_gain(box, law, "e3", "w", (400.0, 600.0))
            def margin(box=box, law=law, **kw):
                return ql.robust_stability_margin(box, law, **kw)

            def gain(box=box, law=law):
                return ql.worst_case_gain(box, law, "e3", "w", (400.0, 600.0))

            t_m, c_m = cold_median(lambda: margin(rigorous=False, decay_rate=False))
            t_b, c_b = cold_median(lambda: margin(rigorous=False))
            t_r, c_r = cold_median(margin, 3)
            t_g, g = cold_median(gain)
            results[row] = {
                "float_margin_s": t_m, "float_margin": list(c_m.margin),
                "float_margin_decay_s": t_b,
                "float_decay": [c_b.decay_rate.lower, c_b.decay_rate.upper],
                "rigorous_s": t_r, "verdict": c_r.verdict, "margin": list(c_r.margin),
                "decay_rate": [c_r.decay_rate.lower, c_r.decay_rate.upper],
                "intervals": c_r.intervals,
                "worst_gain_s": t_g, "worst_gain": g.gain, "worst_gain_omega": g.omega,
            }
            print(f"{row:15s} float m* {t_m * 1e3:6.1f} ms   + beta* {t_b * 1e3:6.1f} ms   "
                  f"rigorous {t_r * 1e3:6.1f} ms ({c_r.verdict}, m* in [{c_r.margin[0]:.4g}, "
                  f"{c_r.margin[1]:.4g}])   worst |w->e3| {t_g * 1e3:6.1f} ms ({g.gain:.6g})",
                  flush=True)
    out = {"machine": platform.machine(), "python": platform.python_version(),
           "numpy": np.__version__, "quietloop": ql.__version__, "repeats": REPEATS,
           "designs": results}
    (HERE / "interactive_results.json").write_text(json.dumps(out, indent=2))
    record("interactive", out)
    return out


if __name__ == "__main__":
    main()
