"""The controller's start: zero history against the hold start, on two plants.

A maglev-type plant ``z'' = z + u`` (one unstable pole) started from ``z(0) = 0.1`` with
filter r = 2, mu = 0.002 and delayed differences h = 0.01 s, and the packaged two-mass
spring (its unit impulse on mass 2 at t = 0, and the same plant at rest away from 0, both
masses at 0.1), each simulated in continuous time with ``start = "zero"`` and
``start = "hold"``; the maglev hold start also runs sampled at Ts = 1e-4 s with the
``DiscreteController``.  The peaks are printed and the figure goes to
``out/start_hold.png``.

    python examples/start_hold.py [--out out/start_hold.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from quietloop._scenario._scenario_file import packaged_scenario, scenario_from_dict
from quietloop.deploy import simulate_sampled

MAGLEV = {"name": "maglev", "t_final": 1.0,
          "plant": {"Q": [1.0, 0.0, -1.0], "R": [1.0], "k": 1.0, "z0": [0.1]},
          "controller": {"alpha": 10.0, "D": [1.0, 2.0],
                         "estimator": {"type": "delayed_differences", "h": 0.01},
                         "filter": {"r": 2, "mu": 0.002, "sigma": 1.0}}}


def _panel(ax_u, ax_z, runs, title):
    for (label, res), style in zip(runs.items(), ("C3-", "C0--"), strict=False):
        peak = float(np.max(np.abs(res["u"])))
        ax_u.plot(res.time, res["u"], style, lw=1.2, label=f"{label}: peak |u| = {peak:.3g}")
        ax_z.plot(res.time, res["z0"], style, lw=1.2, label=label)
        print(f"{title:44s} {label:14s} peak |u| = {peak:9.4g}")
    ax_u.set_title(title, fontsize=10)
    ax_u.set_ylabel("u")
    ax_z.set_ylabel("z = y - w")
    ax_z.set_xlabel("t (s)")
    ax_u.legend(fontsize=8)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/start_hold.png", help="figure file")
    args = parser.parse_args(argv)

    fig, axes = plt.subplots(2, 3, figsize=(15, 7), sharex="col")
    maglev = {s: scenario_from_dict({**MAGLEV, "controller": {**MAGLEV["controller"], "start": s}})
              for s in ("zero", "hold")}
    runs = {f'start="{s}"': scn.simulate(dt=1e-5) for s, scn in maglev.items()}
    _panel(axes[0, 0], axes[1, 0], runs, "maglev-type z'' = z + u from z(0) = 0.1")
    sampled = simulate_sampled(maglev["hold"], 1e-4)
    axes[0, 0].plot(sampled.time[::200], sampled["u"][::200], "k.", ms=4,
                    label="hold, sampled Ts = 1e-4 s")
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_ylim(-100, 30)

    two_mass = packaged_scenario("two_mass_spring").with_(t_final=8.0)
    runs = {f'start="{s}"': two_mass.with_(start=s).simulate() for s in ("zero", "hold")}
    _panel(axes[0, 1], axes[1, 1], runs, "two-mass spring, unit impulse on mass 2 (y(0) = 0)")

    offset = two_mass.with_(z0=(0.1, 0.0, 0.0, 0.0))
    runs = {f'start="{s}"': offset.with_(start=s).simulate() for s in ("zero", "hold")}
    _panel(axes[0, 2], axes[1, 2], runs, "two-mass spring at rest at x1 = x2 = 0.1")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"figure: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
