"""The ACC benchmark: what this law can reach, and why not the textbook targets.

The benchmark (``src/quietloop/scenarios/acc_benchmark.toml``): two unit masses and a spring
ks in [0.5, 2], a unit impulse on mass 2; the textbook targets for every ks are |u| <= 1 and
|x2| <= 0.1 after 15 s.  This script draws two figures:

* ``acc_mechanism.png``: the start of u(t) after the impulse for three stiffnesses, the law's
  terms ``-alpha d_i ybar_i`` (the third difference dominates), and the peak |u| against the
  step h beside the estimate ``alpha d3 / h^2`` (the third backward difference of the ramp
  that the impulse starts in x2, ``(t - 3(t-h) + ...)/h^3``, peaks at ``1/h^2`` at t = h);
* ``acc_front.png``: the trade-off front written by
  ``quietloop tune acc_benchmark --pareto peak:u settling --json FRONT``, with the textbook
  targets and the points a user first found by hand (peak 56 at 14.7 s, 23 at 19 s, 15 at 45 s).

    python examples/acc_benchmark.py [--front out/acc_front.json] [--out out]

The numbers are printed before the figures are drawn.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from quietloop import packaged_scenario

#: the points a user found by hand, tuning one limit at a time (peak |u|, settling s)
BY_HAND = ((56.0, 14.7), (23.0, 19.0), (15.0, 45.0))
TARGET_U, TARGET_T = 1.0, 15.0


def run(scenario, ks, law=None, t_final=0.6):
    """The run at stiffness ``ks`` (default the scenario's law), to ``t_final``."""
    law = scenario.law if law is None else law
    return scenario.with_(law=law, t_final=t_final).at({"ks": ks}).simulate()


def kink_response(law, h, t):
    """The law's output for y(t) = t (t >= 0; zero before, the zero history), filtered: the
    ramp that the impulse starts in x2 near t = 0, whatever ks.  The filtered ramp comes from
    scipy (the impulse response of 1 / (s^2 prod(tau_j s + 1))); each derivative estimate is
    its backward difference of order i over h, divided by h^i."""
    from scipy import signal

    den = np.array([1.0, 0.0, 0.0])
    for tau in law.filter.time_constants:
        den = np.polymul(den, [float(tau), 1.0])
    grid = np.linspace(0.0, float(np.max(t)), 8001)
    _, filtered = signal.impulse((np.array([1.0]), den), T=grid)

    def ramp(x):
        return np.interp(x, grid, filtered, left=0.0)

    d = np.asarray(law.d, dtype=float)
    u = np.zeros_like(t)
    for i, di in enumerate(d):
        diff = sum((-1) ** j * math.comb(i, j) * ramp(t - j * h) for j in range(i + 1))
        u -= law.alpha * di * diff / h**i
    return u


def mechanism(scenario):
    """The numbers of the first figure: the runs, the terms, the peak against h."""
    law = scenario.law
    alpha, d = law.alpha, np.asarray(law.d, dtype=float)  # d ascending: d0 .. d3
    runs = {ks: run(scenario, ks) for ks in (0.5, 1.0, 2.0)}
    hs = np.geomspace(0.02, 0.4, 9)
    peaks = []
    for h in hs:
        lw = replace(law, estimator=replace(law.estimator, h=float(h)))
        peaks.append(float(np.max(np.abs(run(scenario, 1.0, lw, t_final=max(0.6, 4 * h))["u"]))))
    return {"law": law, "alpha": alpha, "d": d, "h": law.estimator.h, "runs": runs, "hs": hs,
            "peaks": np.array(peaks), "estimate": alpha * d[-1] / hs**2,
            "kink": np.array([np.max(np.abs(kink_response(law, float(h), np.linspace(0, 4 * h, 801))))
                              for h in hs])}


def draw_mechanism(m, png):
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4.2))
    for ks, res in m["runs"].items():
        a.plot(res.time, res["u"], lw=1.2, label=f"ks = {ks:g}: peak |u| = "
               f"{np.max(np.abs(res['u'])):.4g}")
    t = np.linspace(0, 0.4, 801)
    a.plot(t, kink_response(m["law"], m["h"], t), "k--", lw=1,
           label="the law on the filtered kink alone")
    a.axhline(-m["alpha"] * m["d"][-1] / m["h"] ** 2, color="k", ls=":", lw=1,
              label=r"$-\alpha d_3/h^2$ = " f"{-m['alpha'] * m['d'][-1] / m['h'] ** 2:.4g}")
    a.set(xlabel="t (s)", ylabel="u (N)", title="u(t) after the impulse, the start law")
    a.legend(fontsize=8)
    res = m["runs"][1.0]
    for i in range(len(m["d"])):
        b.plot(res.time, -m["alpha"] * m["d"][i] * res[f"ybar{i}"], lw=1.2,
               label=rf"$-\alpha d_{i}\,\bar y_{i}$")
    b.plot(res.time, res["u"], "k--", lw=1, label="u")
    b.set(xlabel="t (s)", ylabel="N", title="the law's terms (ks = 1)")
    b.legend(fontsize=8)
    c.loglog(m["hs"], m["peaks"], "o-", label="peak |u| (simulated, ks = 1)")
    c.loglog(m["hs"], m["kink"], "s--", ms=4, label="the law on the filtered kink alone")
    c.loglog(m["hs"], m["estimate"], "k:", label=r"$\alpha d_3/h^2$ (no filter)")
    c.axvline(m["h"], color="C3", lw=0.8, label=f"the design's h = {m['h']:g} s")
    c.set(xlabel="h (s)", ylabel="peak |u| (N)", title="the spike against the step h")
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    c.xaxis.set_major_locator(FixedLocator([0.02, 0.05, 0.1, 0.2, 0.4]))
    c.xaxis.set_major_formatter(ScalarFormatter())
    c.xaxis.set_minor_formatter(NullFormatter())
    c.grid(True, which="both", alpha=0.3)
    c.legend(fontsize=8)
    for ax in (a, b):
        ax.set_xlim(0, 0.4)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def draw_front(data, png):
    pts = np.array([p["objectives"] for p in data["points"]], dtype=float).reshape(-1, 2)
    t_final = data["t_final"]
    fig, ax = plt.subplots(figsize=(6.8, 4.6))
    shown = pts.copy()
    shown[:, 1] = np.minimum(shown[:, 1], t_final)
    ax.plot(shown[:, 1], shown[:, 0], "o-", label="front (each point a tune; met)")
    late = pts[:, 1] > t_final
    if late.any():
        ax.plot(shown[late, 1], shown[late, 0], ">", ms=10, color="C1",
                label=f"unsettled by t_final = {t_final:g} s")
    if data["chosen"] is not None:
        v = shown[data["chosen"]]
        ax.plot([v[1]], [v[0]], "*", ms=16, color="C3", label="chosen (knee)")
    hand = np.array(BY_HAND)
    ax.plot(hand[:, 1], hand[:, 0], "x", ms=9, mew=2, color="k", label="found by hand")
    ax.plot([TARGET_T], [TARGET_U], "P", ms=12, color="C2", label="textbook target")
    ax.axhline(TARGET_U, color="C2", lw=0.8, ls="--")
    ax.axvline(TARGET_T, color="C2", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set(xlabel="settling of x2 into |x2| <= 0.1 (s), worst ks found (search)",
           ylabel="peak |u| (N), worst ks found (search)",
           title="ACC benchmark: peak |u| against settling over ks in [0.5, 2]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--front", default="out/acc_front.json",
                    help="the JSON of tune acc_benchmark --pareto peak:u settling")
    ap.add_argument("--out", default="out", help="folder for the figures")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = packaged_scenario("acc_benchmark")
    m = mechanism(scenario)
    for ks, res in m["runs"].items():
        u = np.asarray(res["u"])
        i = int(np.argmax(np.abs(u)))
        print(f"start law, ks = {ks:g}: peak |u| = {abs(u[i]):.4g} at t = {res.time[i]:.3f} s")
    print(f"alpha d3 / h^2 = {m['alpha'] * m['d'][-1] / m['h'] ** 2:.4g}")
    for h, p, k, e in zip(m["hs"], m["peaks"], m["kink"], m["estimate"], strict=True):
        print(f"h = {h:.4g} s: peak |u| = {p:.4g}; the law on the filtered kink alone {k:.4g}; "
              f"alpha d3/h^2 = {e:.4g}")
    draw_mechanism(m, out / "acc_mechanism.png")
    print(f"figure: {out / 'acc_mechanism.png'}")
    front = Path(args.front)
    if front.exists():
        data = json.loads(front.read_text())
        for p in data["points"]:
            print(f"front: peak |u| = {p['objectives'][0]:.4g}, settling = {p['objectives'][1]:.4g}"
                  f" s ({p['status']})")
        dominated = [h for h in BY_HAND if any(p["objectives"][0] <= h[0] and
                                               p["objectives"][1] <= h[1] for p in data["points"])]
        print(f"hand-found points dominated by the front: {len(dominated)} of {len(BY_HAND)}")
        draw_front(data, out / "acc_front.png")
        print(f"figure: {out / 'acc_front.png'}")
    else:
        print(f"no front at {front}: run quietloop tune acc_benchmark --pareto peak:u settling "
              f"--json {front}")


if __name__ == "__main__":
    main()
