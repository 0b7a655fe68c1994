"""Speed and accuracy of the simulator against JiTCDDE, and the 10,000-plant batch.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_simulate.py``).
Every figure is the median of ``REPEATS`` runs in this process, with the peer
run side by side.  Writes ``benchmarks/results.json``.

Single runs: the reference z_ref is JiTCDDE at rtol 1e-11 (computed once per
scenario, then cached in ``benchmarks/.cache/`` keyed by the scenario's hash) (its own error is
about 5 x rtol, see tests/test_reference.py).  Ours is timed at several steps,
JiTCDDE at several tolerances; the ratio compares the cheapest setting of
each whose max |z - z_ref| over [0, 20] s is <= 1e-6.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np
import symengine

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import quietloop
from quietloop import paper
from quietloop.signals import Sinusoids
from quietloop.simulate import simulate_batch
from reference import jitcdde_solve

REPEATS = 3
TARGET = 1e-6
HERE = Path(__file__).resolve().parent


def median_time(fn, repeats=REPEATS):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def sym(signal):
    def expr(t):
        if not isinstance(signal, Sinusoids):
            return 0
        return sum(a * symengine.sin(w * t + p) for a, w, p in
                   zip(signal.amplitudes, signal.frequencies, signal.phases, strict=True))
    return expr


def _max_err_on_common_grid(res, times, ref):
    """max |z - z_ref| at the reference times that lie on the run's grid (every 0.01 s here),
    so no interpolation error enters the comparison."""
    k = np.rint(times / res.dt).astype(int)
    on_grid = (np.abs(k * res.dt - times) < 1e-9) & (k < res.time.size)
    return float(np.max(np.abs(res["z0"][k[on_grid]] - ref[on_grid])))


def single(name, scn):
    loop = scn.loop()
    x0 = scn.initial_state(loop)
    iz = loop.states.index("plant.z0")
    times = np.linspace(0.0, 20.0, 4001)
    inputs = {k: sym(getattr(scn, k)) for k in ("w", "f") if isinstance(getattr(scn, k), Sinusoids)}
    wmax = max([max(getattr(scn, k).frequencies) for k in ("w", "f")
                if isinstance(getattr(scn, k), Sinusoids)] + [1.0])
    max_step = 2 * np.pi / wmax / 4
    key = hashlib.sha256(json.dumps(scn.describe(), sort_keys=True).encode()).hexdigest()[:16]
    cache = HERE / ".cache" / f"ref_{name}_{key}.npy"
    if cache.exists():
        ref = np.load(cache)
        print(f"[{name}] reference: JiTCDDE rtol 1e-11, cached in {cache.name}", flush=True)
    else:
        print(f"[{name}] reference: JiTCDDE rtol 1e-11 ...", flush=True)
        t0 = time.perf_counter()
        ref = jitcdde_solve(loop, x0, times, inputs=inputs, rtol=1e-11, atol=1e-13,
                            max_step=max_step)[:, iz]
        print(f"[{name}]   took {time.perf_counter() - t0:.1f} s", flush=True)
        cache.parent.mkdir(exist_ok=True)
        np.save(cache, ref)
    ours = []
    h = 0.05
    for div in (10, 25, 50, 100, 200):
        dt = h / div

        def run(dt=dt):
            return scn.simulate(dt=dt, save_every=1)

        scn.simulate(dt=dt)  # warm (numba cache, first-call costs)
        secs, res = median_time(run)
        err = _max_err_on_common_grid(res, times, ref)
        ours.append({"dt": dt, "seconds": secs, "err": err})
        print(f"[{name}]   ours dt={dt:.2e}: {secs * 1e3:8.2f} ms  err {err:.2e}", flush=True)
    peer = []
    for rtol in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        def runj(rtol=rtol):
            return jitcdde_solve(loop, x0, times, inputs=inputs, rtol=rtol, atol=rtol * 1e-2,
                                 max_step=max_step)[:, iz]
        runj()  # compile once
        secs, z = median_time(runj)
        err = float(np.max(np.abs(z - ref)[::2]))  # the same 0.01 s points as ours
        peer.append({"rtol": rtol, "seconds": secs, "err": err})
        print(f"[{name}]   JiTCDDE rtol={rtol:.0e}: {secs * 1e3:8.1f} ms  err {err:.2e}", flush=True)
    ok_ours = [o for o in ours if o["err"] <= TARGET]
    ok_peer = [p for p in peer if p["err"] <= TARGET]
    best_o = min(ok_ours, key=lambda o: o["seconds"]) if ok_ours else None
    best_p = min(ok_peer, key=lambda p: p["seconds"]) if ok_peer else None
    ratio = best_p["seconds"] / best_o["seconds"] if best_o and best_p else None
    summary = {
        "ours_s": best_o["seconds"] if best_o else None, "ours_err": best_o["err"] if best_o else None,
        "ours_dt": best_o["dt"] if best_o else None,
        "jitcdde_s": best_p["seconds"] if best_p else None,
        "jitcdde_err": best_p["err"] if best_p else None,
        "jitcdde_rtol": best_p["rtol"] if best_p else None,
        "ratio": ratio, "curve_ours": ours, "curve_jitcdde": peer,
    }
    print(f"[{name}] at max|z - z_ref| <= {TARGET:g}: ours {summary['ours_s']} s, JiTCDDE "
          f"{summary['jitcdde_s']} s -> JiTCDDE/ours = {ratio if ratio is None else round(ratio, 1)}",
          flush=True)
    return summary


def batch(plants=10_000, dt=1e-3):
    scn = paper.fig1_scenario()
    # the simulation is timed: stability (the spectral verdict, 10-55x a run) is not decided here
    simulate_batch(scn, samples=4, seed=99, dt=dt, late_window=(10, 20), workers=1,
                   stability=False)  # warm
    t0 = time.perf_counter()
    res = simulate_batch(scn, samples=plants, seed=0, dt=dt, late_window=(10, 20), workers=2,
                         stability=False)
    wall = time.perf_counter() - t0
    peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    # accuracy: 20 plants of the batch re-run 8x finer (quintic error ~ dt^6: 2.6e5 x smaller)
    sub = res.points[:: max(1, plants // 20)][:20]
    coarse = simulate_batch(scn, points=sub, dt=dt, late_window=(0, 20), workers=1, save_every=1,
                            keep_states=True, stability=False)
    fine = simulate_batch(scn, points=sub, dt=dt / 8, late_window=(0, 20), workers=1, save_every=8,
                          keep_states=True, stability=False)
    err = max(float(np.max(np.abs(a[:, 0] - b[:, 0]))) for a, b in
              zip(coarse.states, fine.states, strict=True))
    print(f"[batch] {plants} plants, dt={dt:g}: {wall:.1f} s wall on 2 workers, peak RSS {peak:.0f} MiB, "
          f"max err (20-plant check) {err:.2e}, finished {np.mean(res.status == 'ok'):.3f}",
          flush=True)
    return {"plants": plants, "wall_s": wall, "max_err": err, "peak_rss_mib": peak, "dt": dt,
            "fraction_finished": float(np.mean(res.status == "ok"))}


def main():
    import jitcdde

    info = {"machine": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "quietloop": quietloop.__version__, "jitcdde": getattr(jitcdde, "__version__", "?")}
    print(json.dumps(info, indent=1))
    out = {"info": info, "single": {}}
    for name, scn in (("fig1", paper.fig1_scenario()),
                      ("table1_r5", paper.table1_scenario("proposed_r5")),
                      ("table1_hgo", paper.table1_scenario("hgo"))):
        out["single"][name] = single(name, scn)
    out["batch"] = batch()
    (HERE / "results.json").write_text(json.dumps(out, indent=2))
    print("\nratios JiTCDDE/ours at equal accuracy (<= 1e-6):")
    for name, s in out["single"].items():
        print(f"  {name:12s} {s['ratio']}")
    print(f"batch: {out['batch']}")
    print(f"written {HERE / 'results.json'}")


if __name__ == "__main__":
    main()
