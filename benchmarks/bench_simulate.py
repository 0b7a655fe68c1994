"""Speed and accuracy of the simulator against its best-configured peers, and the batch.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_simulate.py``).
Every time is the median of at least ``REPEATS`` runs and ``MIN_TOTAL_S`` of runs in this
process (the same rule for every side), every peer run side by side with ours.  Writes
``benchmarks/results.json``.

Single runs, [0, 20] s, compared at every multiple of h = 0.05 s (saved points of
ours for every step swept, and the only ones it outputs; JiTCDDE lands a step on
each and outputs only these; the scipy method of steps ends a piece on each):

* the peers and their settings are described in ``benchmarks/peers.py``; each
  is swept over its settings and the cheapest setting with
  max |z - z_ref| <= 1e-6 is taken (within one family of settings the sweep
  goes from loose to tight tolerances and stops at the first that meets it,
  since tighter ones only cost more);
* z_ref is independent of the solver judged: JiTCDDE is judged against the
  DOP853 method of steps at rtol 1e-12, the scipy peer against JiTCDDE on the
  full model at rtol 1e-11 with every breakpoint landed on, ours against both
  (the larger error counts).  Both are cached in ``benchmarks/.cache/``.  On
  Fig. 1 the DOP853 reference (10^4 rad/s in Python) takes over an hour, so
  unless ``--dop853-fig1`` is given JiTCDDE is judged there against our direct
  path at h/400, and ours against the JiTCDDE reference only.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
# the peers (JiTCDDE, symengine, scipy's integrators) are imported where they run, not here:
# the batch's worker processes re-import this module, and a user's batch would not load them

from goals import record

import quietloop
from quietloop import paper
from quietloop.campaign import simulate_batch
from quietloop.simulation import clear_caches

HERE = Path(__file__).resolve().parent

REPEATS = 3
TARGET = 1e-6
#: a scipy setting whose first run takes longer than this is timed once (noted as repeats = 1)
SLOW_RUN_S = 10.0
H = 0.05
TIMES = np.round(np.arange(401) * H, 12)  # every multiple of h on [0, 20] s
BATCH_DT = 2e-3  # batch and campaign step (the split path's fine step for the first 0.75 s)


#: every timed setting, of every side, runs at least REPEATS times and until its runs add up to
#: MIN_TOTAL_S (at most MAX_REPEATS runs): a 2 ms run is then timed 150 times, a 0.2 s one 3
#: times, and the median of a fast run is not the luck of 3 draws on a shared machine
MIN_TOTAL_S = 0.3
MAX_REPEATS = 200


def median_time(fn, repeats=REPEATS, before=None, min_total=MIN_TOTAL_S):
    """Median wall time of ``fn()`` (and its last result) over at least ``repeats`` runs and
    ``min_total`` seconds of runs; ``before()``, if given, runs untimed before each call."""
    times, out = [], None
    while len(times) < repeats or (sum(times) < min_total and len(times) < MAX_REPEATS):
        if before is not None:
            before()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def _err(z, ref):
    return float(np.max(np.abs(np.asarray(z) - ref)))


def _ours_at(res):
    """z0 of a run at TIMES, which are its saved points (no interpolation enters)."""
    k = np.rint(TIMES / (res.dt * res.meta["save_every"])).astype(int)
    if k[-1] >= res.time.size or np.any(np.abs(res.time[k] - TIMES) > 1e-9):
        raise RuntimeError(f"comparison points are not saved points of dt = {res.dt}")
    return res["z0"][k]


def _best(curve):
    ok = [c for c in curve if c["err"] <= TARGET]
    return min(ok, key=lambda c: c["seconds"]) if ok else None


def sweep_ours(name, scn, refs, full=False):
    """Our steps, coarse to fine, up to the first that meets TARGET: the rule the peers' sweeps
    follow, so that both sides are picked alike (``full``: sweep every step anyway)."""
    curve = []
    # steps h/div; a loop with delays needs dt <= tau_min / 3 (h/3 here), a delay-free one
    # is exact for these inputs at any step and is swept from h on
    divs = (5, 10, 20, 25, 40, 50, 100, 200) if scn.loop().n_delays else (1, 2, 5, 10, 20, 40)
    for div in divs:
        dt = H / div

        def run(dt=dt, div=div):
            # outputs at the comparison points only, as JiTCDDE gives them (its TIMES)
            return scn.simulate(dt=dt, save_every=div)

        res = run()  # warm (numba cache, first-call costs)
        secs, res = median_time(run)
        z = _ours_at(res)
        # judged against both references; where the second is our own direct path (Fig. 1),
        # only against the one independent of us
        err = _err(z, refs["lft"][:, 0]) if refs["second_kind"] == "direct_fine" else max(
            _err(z, refs["lft"][:, 0]), _err(z, refs["second"][:, 0]))
        path = res.meta.get("path", "direct")
        curve.append({"dt": dt, "seconds": secs, "err": err, "path": path})
        print(f"[{name}]   ours dt={dt:.2e} ({path}): {secs * 1e3:8.2f} ms  err {err:.2e}", flush=True)
        if err <= TARGET and not full:
            break  # the peers' rule: a family is swept loose to tight up to its first success
    return curve


#: JiTCDDE's tolerances, loose to tight, three per decade: its cheapest setting that meets
#: TARGET is found to within a factor 2 (a decade-coarse sweep would overshoot by up to 10x)
JITCDDE_RTOLS = (1e-5, 5e-6, 2e-6, 1e-6, 5e-7, 2e-7, 1e-7, 1e-8, 1e-9)


def sweep_jitcdde(name, scn, loop, x0, signals, ref, lean):
    wmax = max([max(s.frequencies) for s in signals if hasattr(s, "frequencies")] + [1.0])
    curve = []
    starts = ("adjust_diff", "step_on_discontinuities") if loop.n_delays else ("adjust_diff",)
    for start in starts:
        for max_step in (None, 2 * np.pi / wmax / 4):
            for rtol in JITCDDE_RTOLS:
                def run(rtol=rtol, start=start, max_step=max_step):
                    return lean.run(x0, TIMES, rtol, max_step=max_step, start=start)[:, 0]
                secs, z = median_time(run)
                err = _err(z, ref)
                curve.append({"rtol": rtol, "atol": rtol, "start": start, "max_step": max_step,
                              "seconds": secs, "err": err})
                print(f"[{name}]   JiTCDDE rtol=atol={rtol:.0e} {start} max_step={max_step}: "
                      f"{secs * 1e3:8.1f} ms  err {err:.2e}", flush=True)
                if err <= TARGET:
                    break
    return curve


def sweep_scipy(name, scn, loop, x0, signals, ref):
    from peers import scipy_method_of_steps

    curve = []
    methods = ("RK45", "DOP853") if loop.n_delays else ("RK45", "DOP853", "LSODA", "Radau")
    for method in methods:
        for rtol in (1e-6, 1e-7, 1e-8, 1e-9):
            def run(method=method, rtol=rtol):
                return scipy_method_of_steps(loop, signals, x0, 20.0, TIMES, method, rtol)[:, 0]
            t0 = time.perf_counter()
            z = run()
            first = time.perf_counter() - t0
            if first > SLOW_RUN_S:
                secs, reps = first, 1
            else:
                secs, z = median_time(run)
                reps = REPEATS
            err = _err(z, ref)
            curve.append({"method": method, "rtol": rtol, "atol": rtol * 1e-2, "seconds": secs,
                          "repeats": reps, "err": err})
            print(f"[{name}]   scipy {method} rtol={rtol:.0e}: {secs * 1e3:8.1f} ms ({reps} runs) "
                  f"err {err:.2e}", flush=True)
            if err <= TARGET:
                break
    return curve


#: rounds in which the two best settings are timed in alternation.  A round is one JiTCDDE run
#: between two medians of ours (each over PAIRED_OURS_S of runs), and its ratio is JiTCDDE's
#: time over the mean of those two: the machine is shared and its speed drifts by up to 2x
#: within a minute, so each ratio compares runs a fraction of a second apart, and the ratio
#: reported is the median of the rounds' ratios
PAIRED_ROUNDS = 15
PAIRED_OURS_S = 0.1


def paired_rounds(name, scn, best_o, lean, x0, best_p):
    """Ours (kept caches, and as a first call) and JiTCDDE at their best settings, timed in
    alternation for :data:`PAIRED_ROUNDS` rounds."""
    div = round(H / best_o["dt"])

    def ours():
        return scn.simulate(dt=best_o["dt"], save_every=div)

    def peer():
        return lean.run(x0, TIMES, best_p["rtol"], max_step=best_p["max_step"],
                        start=best_p["start"])

    rounds = []
    for _ in range(PAIRED_ROUNDS):
        a, _ = median_time(ours, min_total=PAIRED_OURS_S)
        cold, _ = median_time(ours, before=clear_caches, min_total=PAIRED_OURS_S)
        t_p, _ = median_time(peer, repeats=1, min_total=0.0)
        b, _ = median_time(ours, min_total=PAIRED_OURS_S)
        rounds.append({"ours_s": (a + b) / 2, "ours_cold_s": cold, "jitcdde_s": t_p})
    med = {k: float(np.median([r[k] for r in rounds])) for k in rounds[0]}
    out = {**med, "rounds": rounds,
           "ratio": float(np.median([r["jitcdde_s"] / r["ours_s"] for r in rounds])),
           "ratio_cold": float(np.median([r["jitcdde_s"] / r["ours_cold_s"] for r in rounds]))}
    ratios = sorted(r["jitcdde_s"] / r["ours_s"] for r in rounds)
    print(f"[{name}]   {PAIRED_ROUNDS} paired rounds: JiTCDDE/ours from {ratios[0]:.0f} to "
          f"{ratios[-1]:.0f}, median {out['ratio']:.1f} (ours as a first call: "
          f"{out['ratio_cold']:.1f})", flush=True)
    return out


JITCDDE_MODEL = ("lean model: plant and filter/observer states only, literal coefficients, only the "
                 "states read by a delay channel taken in the past (y(i, t - tau)), noise as "
                 "symengine sin, constant_past(x0), atol = rtol, compiled once (compile time "
                 "excluded), a step landed on each comparison point")
SCIPY_MODEL = ("method of steps: one solve_ivp per piece between multiples of the shortest delay "
               "(and sums of delays, and comparison points), delayed values from the dense output "
               "of earlier pieces, atol = rtol/100")


def single(name, scn, with_scipy=True, dop853_fig1=False):
    loop = scn.loop()
    x0 = scn.initial_state(loop)
    signals = [scn.w if n == "w" else scn.f for n in loop.inputs]
    second = "direct_fine" if name == "fig1" and not dop853_fig1 else "dop853"
    from peers import cached_references

    refs = cached_references(name, scn, TIMES, HERE / ".cache", second=second)
    ref_gap = _err(refs["lft"][:, 0], refs["second"][:, 0])
    print(f"[{name}] max |z_ref(JiTCDDE full, 1e-11) - z_ref({second})| = {ref_gap:.1e}")
    from peers import LeanJitcdde

    lean = LeanJitcdde(loop, signals)  # compiled here, outside every timing
    ours = sweep_ours(name, scn, refs)
    peer = sweep_jitcdde(name, scn, loop, x0, signals, refs["second"][:, 0], lean)
    spy = sweep_scipy(name, scn, loop, x0, signals, refs["lft"][:, 0]) if with_scipy else []
    best_o, best_p, best_s = _best(ours), _best(peer), _best(spy)
    paired = None
    if best_o and best_p:  # the two best settings timed again in alternation, round by round
        paired = paired_rounds(name, scn, best_o, lean, x0, best_p)
        best_o["seconds"], best_o["cold_seconds"] = paired["ours_s"], paired["ours_cold_s"]
        best_p["seconds"] = paired["jitcdde_s"]
    ratio = paired["ratio"] if paired else None
    ratio_s = best_s["seconds"] / best_o["seconds"] if best_o and best_s else None
    summary = {
        "ours_s": best_o["seconds"] if best_o else None, "ours_err": best_o["err"] if best_o else None,
        "ours_dt": best_o["dt"] if best_o else None, "ours_path": best_o["path"] if best_o else None,
        "ours_cold_s": best_o.get("cold_seconds") if best_o else None,
        "ratio_cold": paired["ratio_cold"] if paired else None,
        "paired_rounds": paired["rounds"] if paired else None,
        "path": best_o["path"] if best_o else None,
        "jitcdde_s": best_p["seconds"] if best_p else None,
        "jitcdde_err": best_p["err"] if best_p else None,
        "jitcdde_rtol": best_p["rtol"] if best_p else None,
        "ratio": ratio,
        "scipy_s": best_s["seconds"] if best_s else None,
        "scipy_err": best_s["err"] if best_s else None,
        "ratio_scipy": ratio_s,
        "reference_gap": ref_gap,
        "references": {"scipy and ours": "JiTCDDE, full LFT model, rtol 1e-11, breakpoints landed",
                       "jitcdde": {"dop853": "method of steps, DOP853, rtol 1e-12",
                                   "direct_fine": "quietloop direct path at dt = h/400"}[second]},
        "peer_config": {
            "jitcdde": {"model": JITCDDE_MODEL, **(best_p or {})},
            "scipy": {"model": SCIPY_MODEL, **(best_s or {})} if with_scipy else
            {"model": SCIPY_MODEL, "skipped": "not run (--no-scipy, or Fig. 1 without --scipy-fig1)"},
        },
        "curve_ours": ours, "curve_jitcdde": peer, "curve_scipy": spy,
    }
    print(f"[{name}] at max|z - z_ref| <= {TARGET:g}: ours {summary['ours_s']} s, JiTCDDE "
          f"{summary['jitcdde_s']} s, scipy {summary['scipy_s']} s -> JiTCDDE/ours = "
          f"{ratio if ratio is None else round(ratio, 1)}, scipy/ours = "
          f"{ratio_s if ratio_s is None else round(ratio_s, 1)}", flush=True)
    return summary


#: per plant-run arithmetic floor of the batch (the issue's estimate: 1 ms), for the ratio
FLOOR_S_PER_PLANT = 1e-3


def _peak_rss_mib():
    return max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024


#: the first batch of a session, timed in a fresh interpreter: the library imported, nothing
#: run yet (no kernel loaded from the compile cache, no worker process, nothing kept)
FIRST_BATCH = """
import sys, time
from quietloop import paper
from quietloop.campaign import simulate_batch
scn = paper.fig1_scenario()
t0 = time.perf_counter()
simulate_batch(scn, samples=int(sys.argv[1]), seed=0, dt=float(sys.argv[2]),
               late_window=(10, 20), workers=2)
print(time.perf_counter() - t0)
"""


def batch(plants=10_000, dt=BATCH_DT, check=200):
    import subprocess

    scn = paper.fig1_scenario()
    simulate_batch(scn, samples=4, seed=99, dt=dt, late_window=(10, 20), workers=1)  # warm
    # the first batch of a session starts the worker process and loads the kernels; later
    # ones find them kept.  Both are timed, the first REPEATS times each in a new interpreter,
    # the later ones REPEATS times in a row in this process
    firsts, walls = [], []
    for rep in range(REPEATS):
        done = subprocess.run([sys.executable, "-c", FIRST_BATCH, str(plants), repr(dt)],
                              capture_output=True, text=True, check=True)
        firsts.append(float(done.stdout.split()[-1]))
        print(f"[batch] first batch of a session, run {rep + 1}: {firsts[-1]:.2f} s", flush=True)
    for rep in range(REPEATS):
        t0 = time.perf_counter()
        res = simulate_batch(scn, samples=plants, seed=0, dt=dt, late_window=(10, 20), workers=2)
        walls.append(time.perf_counter() - t0)
        print(f"[batch] worker kept, run {rep + 1}: {walls[-1]:.2f} s", flush=True)
    wall = float(np.median(walls))
    first = float(np.median(firsts))
    peak = _peak_rss_mib()
    # accuracy on `check` plants of the batch: the same path and step against the direct path
    # 8x finer (quintic error ~ dt^6: 2.6e5x smaller), compared at the common saved points
    sub = res.points[:: max(1, plants // check)][:check]
    ours = simulate_batch(scn, points=sub, dt=dt, late_window=(0, 20), workers=2, save_every=8,
                          keep_states=True)
    fine = simulate_batch(scn, points=sub, dt=dt / 8, late_window=(0, 20), workers=2,
                          save_every=64, keep_states=True, path="direct")
    err = max(float(np.max(np.abs(a[:, 0] - b[:, 0]))) for a, b in
              zip(ours.states, fine.states, strict=True))
    floor = plants * FLOOR_S_PER_PLANT / 2  # 2 cores
    print(f"[batch] {plants} plants, dt={dt:g}: median {wall:.1f} s wall on 2 cores (a worker "
          f"process and this one; {first:.1f} s as the first batch of a session) "
          f"({wall / floor:.1f}x the {floor:.0f} s floor), peak RSS "
          f"{peak:.0f} MiB, max err "
          f"({len(sub)}-plant check) {err:.2e}, unstable {res.fraction_unstable:.3f} "
          f"(verdict: {res.verdict}), paths {sorted(set(res.path))}", flush=True)
    return {"plants": plants, "wall_s": wall, "walls_s": walls, "first_wall_s": first,
            "first_walls_s": firsts, "max_err": err, "checked_plants": len(sub),
            "peak_rss_mib": peak, "dt": dt, "fraction_unstable": res.fraction_unstable,
            "verdict": res.verdict, "path": sorted(set(res.path.tolist())),
            "floor_s": floor, "ratio_to_floor": wall / floor}


def campaign(points=400, dt=BATCH_DT):
    """`quietloop campaign`'s path (run_campaign, local executor, SQLite store) against
    simulate_batch on the same plants, both on 2 cores and both starting their worker
    processes (the batch as the first of a session)."""
    import tempfile

    from quietloop.campaign import Campaign, LocalExecutor, run_campaign

    scn = paper.fig1_scenario()
    camp = Campaign.build(scn, samples=points, seed=3, chunk_size=50, t_final=20.0, dt=dt,
                          late_window=(10.0, 20.0), save_every=10)
    with tempfile.TemporaryDirectory() as tmp:
        run_campaign(Campaign.build(scn, samples=4, seed=1, chunk_size=2, t_final=20.0, dt=dt,
                                    late_window=(10.0, 20.0), save_every=10),
                     Path(tmp) / "warm.sqlite", LocalExecutor(2), progress=False)
        walls = []
        for rep in range(REPEATS):
            t0 = time.perf_counter()
            run_campaign(camp, Path(tmp) / f"c{rep}.sqlite", LocalExecutor(2), progress=False)
            walls.append(time.perf_counter() - t0)
        # the shipped campaign file as `quietloop campaign fig1` runs it: its own settings and
        # the library's default step (the accuracy target), not the benchmark's dt
        from quietloop.campaign import load_campaign

        shipped = load_campaign("fig1")
        swalls = []
        for rep in range(REPEATS):
            t0 = time.perf_counter()
            run_campaign(shipped, Path(tmp) / f"s{rep}.sqlite", LocalExecutor(2), progress=False)
            swalls.append(time.perf_counter() - t0)
    swall = float(np.median(swalls)) / shipped.n_points
    wall = float(np.median(walls))
    from quietloop.campaign import shutdown_workers

    bwalls = []
    for _ in range(REPEATS):  # each as a first batch: it starts its worker, as the campaign does
        shutdown_workers()
        t0 = time.perf_counter()
        simulate_batch(scn, samples=points, seed=3, dt=dt, late_window=(10, 20), workers=2)
        bwalls.append(time.perf_counter() - t0)
    bwall = float(np.median(bwalls))
    out = {"points": points, "wall_s": wall, "per_point_s": wall / points,
           "batch_per_plant_s": bwall / points, "ratio": (wall / points) / (bwall / points), "dt": dt,
           "shipped_per_point_s": swall, "shipped_ratio": swall / (wall / points)}
    print(f"[campaign] {points} points: {wall:.2f} s ({out['per_point_s'] * 1e3:.2f} ms/point) vs "
          f"simulate_batch {bwall:.2f} s ({out['batch_per_plant_s'] * 1e3:.2f} ms/plant): "
          f"{out['ratio']:.2f}x; the shipped fig1 campaign at the default step "
          f"{swall * 1e3:.2f} ms/point ({out['shipped_ratio']:.2f}x the benchmark's)", flush=True)
    return out


def main(argv=None):
    import argparse

    import jitcdde
    import scipy

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-scipy", action="store_true", help="skip the (slow) scipy peer")
    ap.add_argument("--dop853-fig1", action="store_true",
                    help="judge JiTCDDE on Fig. 1 against DOP853 (over an hour to compute once)")
    ap.add_argument("--scipy-fig1", action="store_true",
                    help="also run the scipy peer on Fig. 1 (10^4 rad/s noise: minutes per run)")
    ap.add_argument("--only", nargs="*", help="parts to run: fig1 table1_r5 table1_hgo batch campaign")
    ap.add_argument("--campaign-points", type=int, default=400,
                    help="points of the campaign part (and of the batch it is compared with)")
    args = ap.parse_args(argv)
    parts = set(args.only or ["fig1", "table1_r5", "table1_hgo", "batch", "campaign"])
    info = {"machine": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "quietloop": quietloop.__version__, "jitcdde": getattr(jitcdde, "__version__", "?")}
    print(json.dumps(info, indent=1))
    out = {"info": info, "single": {}}
    for name, scn in (("fig1", paper.fig1_scenario()),
                      ("table1_r5", paper.table1_scenario("proposed_r5")),
                      ("table1_hgo", paper.table1_scenario("hgo"))):
        if name in parts:
            with_scipy = not args.no_scipy and (name != "fig1" or args.scipy_fig1)
            out["single"][name] = single(name, scn, with_scipy=with_scipy,
                                         dop853_fig1=args.dop853_fig1)
    if "batch" in parts:
        out["batch"] = batch()
    if "campaign" in parts:
        out["campaign"] = campaign(points=args.campaign_points)
    path = HERE / "results.json"
    if args.only and path.exists():  # a partial run updates its parts and keeps the others
        kept = json.loads(path.read_text())
        kept["single"] = {**kept.get("single", {}), **out.pop("single")}
        out = {**kept, **out}
    path.write_text(json.dumps(out, indent=2))
    record("simulate", out)  # every run kept in history.jsonl
    print("\nratios at equal accuracy (<= 1e-6): JiTCDDE/ours, scipy/ours, JiTCDDE/ours as a first call")
    for name, s in out["single"].items():
        print(f"  {name:12s} {s['ratio']}  {s['ratio_scipy']}  {s.get('ratio_cold')}")
    for part in ("batch", "campaign"):
        if part in out:
            print(f"{part}: {out[part]}")
    print(f"written {HERE / 'results.json'}")


if __name__ == "__main__":
    main()
