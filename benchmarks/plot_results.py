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
        ours = sorted(s["curve_ours"], key=lambda c: c["seconds"])
        peer = sorted(s["curve_jitcdde"], key=lambda c: c["seconds"])
        ax.loglog([c["seconds"] for c in ours], [max(c["err"], 1e-16) for c in ours], "o-",
                  label="quietloop (dt = h/10 ... h/200)")
        ax.loglog([c["seconds"] for c in peer], [max(c["err"], 1e-16) for c in peer], "s-",
                  label="JiTCDDE (rtol 1e-4 ... 1e-8)")
        ax.axhline(1e-6, color="k", ls=":", lw=1, label="target 1e-6")
        ratio = s.get("ratio")
        ax.set_title(f"{name}: JiTCDDE/ours at 1e-6 = {ratio:.0f}x" if ratio else name)
        ax.set_xlabel("wall time per run [s] (median of 3)")
        ax.set_ylabel("max |z - z_ref| on [0, 20] s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    out = HERE / "error_vs_time.png"
    fig.savefig(out, dpi=110)
    print(f"written {out}")


if __name__ == "__main__":
    main()
