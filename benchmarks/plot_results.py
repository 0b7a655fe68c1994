"""Error against time for ours and JiTCDDE, from ``benchmarks/results.json`` (written by
``bench_simulate.py``); saves ``benchmarks/error_vs_time.png``."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).resolve().parent


def main() -> None:
    data = json.loads((HERE / "results.json").read_text())
    runs = data["single"]
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 4), constrained_layout=True,
                             squeeze=False)
    for ax, (name, s) in zip(axes[0], runs.items(), strict=True):
        # ours in the order of the step (each point one dt), JiTCDDE one line per setting family
        ours = sorted(s["curve_ours"], key=lambda c: -c["dt"])
        steps = sorted({c["dt"] for c in ours})
        ax.loglog([c["seconds"] for c in ours], [max(c["err"], 1e-16) for c in ours], "o-",
                  label=f"quietloop, dt = {steps[-1]:.3g} ... {steps[0]:.3g} s")
        families: dict[tuple, list] = {}
        for c in s["curve_jitcdde"]:
            families.setdefault((c["start"], c["max_step"] is not None), []).append(c)
        for (start, capped), curve in families.items():
            curve = sorted(curve, key=lambda c: -c["rtol"])
            rt = [c["rtol"] for c in curve]
            ax.loglog([c["seconds"] for c in curve], [max(c["err"], 1e-16) for c in curve], "s-",
                      ms=4, alpha=0.8, label=f"JiTCDDE {start}{', max_step' if capped else ''}, "
                      f"rtol {rt[0]:.0e} ... {rt[-1]:.0e}")
        ax.axhline(1e-6, color="k", ls=":", lw=1, label="target 1e-6")
        ratio = s.get("ratio")
        ax.set_title(f"{name}: JiTCDDE/ours at 1e-6 = {ratio:.0f}x" if ratio else name)
        ax.set_xlabel("wall time per run [s] (median of >= 3 runs and >= 0.3 s)")
        ax.set_ylabel("max |z - z_ref| on [0, 20] s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    out = HERE / "error_vs_time.png"
    fig.savefig(out, dpi=110)
    print(f"written {out}")


if __name__ == "__main__":
    main()
