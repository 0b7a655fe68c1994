"""Cost of one controller step, in Python and in the exported C, and the state it needs.

Run ``python benchmarks/bench_deploy.py`` (``--quick`` for a short run).  For every
design of Table 1 sampled at Ts = 1e-4 s it times

* ``DiscreteController.step`` (pure Python, one call per sample),
* the exported C ``NAME_step`` in double and float, compiled with
  ``cc -std=c99 -Wall -Wextra -Werror -pedantic -O2`` and timed in C over
  repeated passes (``clock()``), so no call overhead from Python is included,

reports the median over the runs in ns per sample, the bytes of state
(``sizeof(NAME_state)`` for C; for Python the same numbers held as doubles) and
writes everything to ``benchmarks/deploy_results.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from quietloop import paper
from quietloop.deploy import DiscreteController, SamplePolicy, export_c
from quietloop.deploy._native import bench_driver, compile_driver, find_cc

ROWS = ("proposed_r5", "proposed_r2", "hgo", "lphgo_injected")
TS = 1e-4


def machine() -> dict:
    """Where the numbers were measured."""
    cc = find_cc()
    cc_version = (subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
                  .splitlines()[0] if cc else None)
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "python": sys.version.split()[0], "numpy": np.__version__, "cc": cc_version}


def samples(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    t = TS * np.arange(n)
    y = np.sin(500 * t) + 0.5 * np.sin(3 * t) + 0.2 * rng.standard_normal(n)
    y[::1000] = np.nan  # the bad-sample path is exercised too
    return y


def time_python(ctrl: DiscreteController, y: np.ndarray, runs: int) -> float:
    values = y.tolist()
    per = []
    for _ in range(runs):
        ctrl.reset()
        step = ctrl.step
        t0 = time.perf_counter()
        for v in values:
            step(v)
        per.append((time.perf_counter() - t0) / len(values) * 1e9)
    return statistics.median(per)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples and runs")
    parser.add_argument("--out", default=str(Path(__file__).with_name("deploy_results.json")))
    args = parser.parse_args(argv)
    runs = 3 if args.quick else 5
    y_py = samples(5_000 if args.quick else 50_000)
    y_c = samples(100_000)
    repeat = 5 if args.quick else 50
    info = machine()
    print("machine:", json.dumps(info, indent=2))
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for row in ROWS:
            ctrl = DiscreteController(paper.table1_scenario(row).law, TS,
                                      SamplePolicy(y_min=-10, y_max=10, u_min=-1e4, u_max=1e4))
            entry = {"design": row, "ts": TS, "states": ctrl.coefficients.n_states,
                     "buffer": ctrl.coefficients.buffer_len,
                     "python_ns_per_sample": time_python(ctrl, y_py, runs),
                     "python_state_bytes": ctrl.state_bytes}
            if info["cc"]:
                for prec in ("double", "float"):
                    exp = export_c(ctrl, Path(tmp) / f"{row}_{prec}", name="ql", precision=prec)
                    drv = compile_driver(exp, Path(tmp) / f"{row}_{prec}_build")
                    timings = [bench_driver(drv, y_c, repeat, tmp) for _ in range(runs)]
                    entry[f"c_{prec}_ns_per_sample"] = statistics.median(
                        t["ns_per_sample"] for t in timings)
                    entry[f"c_{prec}_state_bytes"] = int(timings[0]["state_size"])
            results.append(entry)
            print(f"{row:15s} Python {entry['python_ns_per_sample']:8.0f} ns  "
                  + (f"C double {entry['c_double_ns_per_sample']:6.1f} ns  C float "
                     f"{entry['c_float_ns_per_sample']:6.1f} ns  " if info["cc"] else "")
                  + f"state {entry.get('c_double_state_bytes', entry['python_state_bytes'])} B "
                  f"(double)" + (f", {entry['c_float_state_bytes']} B (float)" if info["cc"]
                                 else ""))
    out = {"machine": info, "median_of": runs, "python_samples": y_py.size,
           "c_samples": y_c.size, "c_repeat": repeat, "results": results}
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
