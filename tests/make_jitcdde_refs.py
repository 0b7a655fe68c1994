"""Regenerate ``tests/data/jitcdde_refs.npz``: JiTCDDE references for the guide's accuracy claims.

Run from the repository root (takes several minutes, most of it Fig. 1 at rtol 1e-11)::

    python tests/make_jitcdde_refs.py

For the Fig. 1 loop and the Table 1 r = 2 loop, on [0, 20] s, the file holds the plant state
z0 of the JiTCDDE solution (``tests/reference.py``) at every 20th point of the simulator's
default grid, at two tolerances:

* ``rtol 1e-9``: the reference the guide's figures are quoted against;
* ``rtol 1e-11``: a tighter one, so that the tests can measure the rtol-1e-9 reference's own
  error instead of assuming it.

Regenerate it whenever a scenario in ``quietloop.app._paper`` changes
(``tests/test_simulate_accuracy.py`` refuses a stale file and says so).
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path

import numpy as np
import symengine

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from quietloop import paper  # noqa: E402
from quietloop._model._signal_tones import Sinusoids  # noqa: E402
from reference import jitcdde_solve  # noqa: E402

OUT = HERE / "data" / "jitcdde_refs.npz"
T_FINAL = 20.0
EVERY = 20
RTOLS = (1e-9, 1e-11)


#: the step of each reference's grid: the delay h = 0.05 s in 236 and 201 steps (the library's
#: default step before the accuracy target, kept fixed so that the file does not depend on it)
STEPS = {"fig1": 0.05 / 236, "table1_r2": 0.05 / 201}


def cases():
    """Name and scenario of each accuracy claim of the guide."""
    return {"fig1": paper.fig1_scenario(),
            "table1_r2": paper.table1_scenario("proposed_r2").with_(t_final=T_FINAL)}


def symbolic(signal):
    """SymEngine expression of a Sinusoids signal (the reference solver's input form)."""
    def expr(t):
        return sum(a * symengine.sin(w * t + p) for a, w, p in
                   zip(signal.amplitudes, signal.frequencies, signal.phases, strict=True))
    return expr


def fingerprint(name: str, scn) -> str:
    """Hash of what the reference solved: a changed scenario makes the stored file stale.

    The numbers, not a description: the loop's matrices and delays, the initial state, the
    default step and the inputs sampled at fixed times (a new file format leaves it unchanged).
    """
    loop = scn.loop()
    h = hashlib.sha256()
    for m in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22", "tau"):
        h.update(np.ascontiguousarray(getattr(loop, m), dtype=float).tobytes())
    h.update(np.ascontiguousarray(scn.initial_state(loop), dtype=float).tobytes())
    h.update(np.float64(STEPS[name]).tobytes())
    t = np.linspace(0.0, T_FINAL, 64)
    for k in ("w", "f"):
        h.update(np.ascontiguousarray(getattr(scn, k)(t), dtype=float).tobytes())
    return h.hexdigest()[:16]


def reference_times(name: str) -> tuple[float, np.ndarray]:
    """The case's step on [0, T_FINAL] and every EVERY-th point of its grid."""
    dt = STEPS[name]
    n = int(np.ceil(T_FINAL / dt - 1e-9))
    return dt, dt * np.arange(0, n + 1, EVERY)


def main() -> None:
    data = {}
    for name, scn in cases().items():
        loop = scn.loop()
        x0 = scn.initial_state(loop)
        iz = loop.states.index("plant.z0")
        dt, times = reference_times(name)
        inputs = {k: symbolic(getattr(scn, k)) for k in ("w", "f")
                  if isinstance(getattr(scn, k), Sinusoids)}
        data[f"{name}_dt"] = np.array(dt)
        data[f"{name}_scenario"] = np.array(fingerprint(name, scn))
        data[f"{name}_times"] = times
        for rtol in RTOLS:
            tic = time.perf_counter()
            ref = jitcdde_solve(loop, x0, times, inputs=inputs, rtol=rtol, atol=rtol / 100,
                                max_step=2 * np.pi / 1e4 / 4)
            data[f"{name}_z0_rtol{rtol:.0e}"] = ref[:, iz]
            print(f"{name}: rtol {rtol:.0e} took {time.perf_counter() - tic:.1f} s", flush=True)
    OUT.parent.mkdir(exist_ok=True)
    np.savez_compressed(OUT, **data)
    print(f"written {OUT}")


if __name__ == "__main__":
    main()
