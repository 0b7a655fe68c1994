"""Design -> C code -> compiled controller -> closed loop with the simulated plant.

The paper's Fig. 1 design (filter r = 5, delayed differences h = 0.05 s, law (41))
is sampled at Ts = 1e-4 s, exported as C99, compiled with the system ``cc``
(``-std=c99 -Wall -Wextra -Werror -pedantic -O2``) into a shared library and
run, sample by sample, against the continuous plant of Fig. 1 (ZOH on u,
exact between samples).  The same loop is run with the Python
``DiscreteController`` and compared with the continuous-time simulation;
the figure goes to ``out/deploy_controller.png``.

    python examples/deploy_controller.py [--ts 1e-4] [--t-final 20] [--float]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from quietloop import paper
from quietloop.deploy import (
    HOLD_CONVENTION,
    NativeController,
    SamplePolicy,
    controller_from_scenario,
    export_c,
    largest_stable_ts,
    simulate_sampled,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ts", type=float, default=1e-4, help="sample time [s] (divides h)")
    parser.add_argument("--t-final", type=float, default=20.0, help="horizon [s]")
    parser.add_argument("--float", dest="use_float", action="store_true", help="float C code")
    parser.add_argument("--out", default="out", help="folder for the figure")
    args = parser.parse_args(argv)

    scn = paper.fig1_scenario(t_final=args.t_final)
    # sensor range only: no output clamp, because the design's transient needs |u| up to ~4e4
    # (1/h^3 differences) and clamping it there destabilises the loop
    policy = SamplePolicy(y_min=-50.0, y_max=50.0)
    ctrl = controller_from_scenario(scn, args.ts, policy)
    print(f"design: {scn.description}\nsampled at Ts = {ctrl.ts:g} s: {HOLD_CONVENTION}")
    stable = largest_stable_ts(scn, n_max=16)
    print(f"sampled loop stable for every Ts = h/N tried (N <= 16) up to Ts = {stable.ts:g} s")

    with tempfile.TemporaryDirectory() as tmp:
        exp = export_c(ctrl, Path(tmp) / "c", name="fig1_ctrl",
                       precision="float" if args.use_float else "double",
                       note="Example examples/deploy_controller.py.")
        print(f"exported {exp.header.name}, {exp.source.name} ({exp.precision}); compiling ...")
        native = NativeController(exp, Path(tmp) / "build")
        t0 = time.perf_counter()
        run_c = simulate_sampled(scn, args.ts, controller=native)
        print(f"C controller in the loop: {run_c.time.size} samples in "
              f"{time.perf_counter() - t0:.1f} s, state {native.state_bytes} bytes")
    run_py = simulate_sampled(scn, args.ts, controller=ctrl)
    cont = scn.simulate()

    du = np.max(np.abs(run_c["u"] - run_py["u"]))
    z_cont = np.interp(run_c.time, cont.time, cont["z0"])
    dz = np.abs(run_c["z0"] - z_cont)
    late = run_c.time >= 10.0
    print(f"max |u_C - u_Python| over the run: {du:.3g}")
    print(f"max |z_sampled - z_continuous|: {dz.max():.3g} (after 10 s: {dz[late].max():.3g})")
    print(f"sup |z| after 10 s: sampled {np.max(np.abs(run_c['z0'][late])):.3g}, continuous "
          f"{cont.sup('z0', 10.0):.3g} (paper: <= {paper.FIG1_SIGNAL_BOUND})")

    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    axes[0].plot(run_c.time, run_c["y"], color="0.6", lw=0.3)
    axes[0].plot(run_c.time, run_c["z0"], color="C1", lw=1.0, label="z(t_k)")
    axes[0].set_ylabel("y_k = z + w")
    axes[0].legend(fontsize="small", loc="upper right")
    axes[0].set_title(f"Fig. 1 design as compiled C ({exp.precision}, Ts = {args.ts:g} s) in "
                      "closed loop with the continuous plant", fontsize="medium")
    axes[1].plot(cont.time, cont["z0"], color="k", lw=2.2, label="continuous-time simulation")
    axes[1].plot(run_c.time, run_c["z0"], color="C1", lw=1.0, ls="--", label="sampled, C controller")
    axes[1].set_ylabel("z")
    axes[1].legend(fontsize="small")
    axes[2].plot(cont.time, cont["u"], color="k", lw=2.2, label="continuous u(t)")
    axes[2].plot(run_c.time, run_c["u"], color="C1", lw=1.0, ls="--", label="u_k (C, held)")
    axes[2].set_yscale("symlog", linthresh=1.0)
    axes[2].set_ylabel("u (symlog)")
    axes[2].legend(fontsize="small")
    axes[3].semilogy(run_c.time, np.maximum(dz, 1e-16), color="C3", lw=0.8,
                     label="|z sampled - z continuous|")
    axes[3].semilogy(run_c.time, np.maximum(np.abs(run_c["u"] - run_py["u"]), 1e-16), color="C0",
                     lw=0.8, label="|u_C - u_Python| (drawn at 1e-16 where exactly 0)")
    axes[3].set_ylabel("difference")
    axes[3].set_xlabel("t [s]")
    axes[3].legend(fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    png = out / "deploy_controller.png"
    fig.savefig(png, dpi=120)
    print(f"figure: {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
