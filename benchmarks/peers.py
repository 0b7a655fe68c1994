"""The peers of the simulator benchmark, each in its best configuration, and the references.

* **JiTCDDE, lean model** (:class:`LeanJitcdde`): only the loop's own states
  (plant and filter for the delayed-difference designs), the coefficients as
  literals in the generated C code, only the states that feed a delay channel
  read in the past (``y(i, t - tau)``, for the paper loops the last filter
  state at h, 2h, 3h), the noise as SymEngine ``sin``, ``constant_past`` at
  x0 followed by ``adjust_diff()`` (or ``step_on_discontinuities()``),
  atol = rtol, no ``max_step`` unless a sweep setting asks for it, compiled
  once (compile time excluded from the timings).  Comparison points are
  landed on exactly (the step before each is clipped to it and the
  controller's proposed step restored), so no Hermite interpolation error
  enters the comparison.
* **scipy method of steps** (:func:`scipy_method_of_steps`): one
  ``solve_ivp`` per piece between consecutive multiples of the shortest
  delay (and sums of delays), delayed values from the dense outputs of the
  pieces already solved; the comparison points are piece ends.
* **References.**  ``reference_lft``: JiTCDDE on the full LFT model with every
  propagated breakpoint landed on, rtol 1e-11 (``tests/reference.py``);
  ``reference_dop853``: the method of steps with DOP853 at rtol 1e-12.  Each
  peer is judged against the reference of the *other* family, ours against
  both; their mutual distance is printed.
"""

from __future__ import annotations

import bisect
import contextlib
import tempfile
import warnings
from itertools import pairwise

import numpy as np
import symengine
from scipy.integrate import solve_ivp

from quietloop import Constant, Sinusoids, Zero
from quietloop.simulation._reference import _cut_points


def _terms(signal):
    """(amplitude, omega, phase) triples and a constant of a sinusoid/constant signal."""
    if isinstance(signal, Zero):
        return [], 0.0
    if isinstance(signal, Constant):
        return [], float(signal.value)
    if isinstance(signal, Sinusoids):
        return list(zip(signal.amplitudes, signal.frequencies, signal.phases, strict=True)), 0.0
    raise TypeError(f"peers take sinusoids and constants only, not {type(signal).__name__}")


def _sym(signal, t):
    tri, c = _terms(signal)
    return sum((a * symengine.sin(w * t + p) for a, w, p in tri), symengine.RealDouble(c))


def _num(signals):
    """u(t) as one vectorised numpy function (rows = inputs)."""
    parts = [_terms(s) for s in signals]

    def u(t):
        return np.array([c + sum(a * np.sin(w * t + p) for a, w, p in tri) for tri, c in parts])
    return u


def _propagated(delays):
    level, out = {0.0}, set()
    for _ in range(2):
        level = {a + b for a in level for b in delays}
        out |= level
    return sorted(out)


class LeanJitcdde:
    """The lean JiTCDDE model of a retarded loop with delay channels reading states only."""

    def __init__(self, loop, signals):
        import jitcdde

        if np.any(loop.D21[np.any(loop.B2 != 0, axis=0)] != 0):
            raise ValueError("the lean model needs delay channels that read states only (D21 = 0)")
        t, y = jitcdde.t, jitcdde.y
        n = loop.n_states
        u = [_sym(s, t) for s in signals]
        lit = symengine.RealDouble
        f = []
        for i in range(n):
            e = symengine.Integer(0)
            for j in np.flatnonzero(loop.A[i]):
                e += lit(loop.A[i, j]) * y(int(j))
            for k in np.flatnonzero(loop.B1[i]):
                e += lit(loop.B1[i, k]) * u[k]
            for c in np.flatnonzero(loop.B2[i]):
                tau = lit(loop.tau[c])
                for j in np.flatnonzero(loop.C2[c]):
                    e += lit(loop.B2[i, c] * loop.C2[c, j]) * y(int(j), t - tau)
            f.append(e)
        self.n = n
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.dde = jitcdde.jitcdde(f, verbose=False, delays=loop.tau.tolist() or [0.0],
                                       max_delay=float(loop.tau.max()) if loop.n_delays else 0.0)
            # setuptools parses the pyproject.toml of the current directory: build elsewhere
            with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
                self.dde.compile_C(simplify=False, verbose=False)
        self.delays = loop.tau.tolist()

    def run(self, x0, times, rtol, max_step=None, start="adjust_diff"):
        """States at ``times`` (landed on exactly)."""
        dde = self.dde
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dde.purge_past()
            dde.constant_past(np.asarray(x0, dtype=float), time=0.0)
            kw = {} if max_step is None else {"max_step": max_step}
            dde.set_integration_parameters(atol=rtol, rtol=rtol, **kw)
            out = np.empty((len(times), self.n))
            if start == "adjust_diff" or not self.delays:
                dde.adjust_diff()
            else:
                # JiTCDDE's step_on_discontinuities() lands steps on the propagated delays
                # (sums of h, 2h, 3h up to 2 tau_max) and then forgets the anchors before the
                # comparison points there can be read; the comparison points (multiples of h)
                # contain every such point, so the landing loop below does the same stepping
                if not set(np.round(_propagated(self.delays), 9)) <= set(np.round(times, 9)):
                    raise ValueError("comparison points must contain the propagated delays")
                dde.initial_discontinuities_handled = True
                _ = dde.t  # starts the integrator
        core = dde.DDE
        for k, tk in enumerate(times):
            if core.get_t() >= tk - 1e-12:
                if tk == 0.0:
                    out[k] = x0
                continue
            while core.get_t() < tk - 1e-12:
                gap = tk - core.get_t()
                if dde.dt >= gap:  # clipped: keep the controller's proposal for the next step
                    keep = dde.dt
                    if dde.try_single_step(gap):
                        core.accept_step()
                        dde.dt = min(keep, dde.dt)
                elif dde.try_single_step(dde.dt):
                    core.accept_step()
            out[k] = core.get_current_state()[: self.n]
            core.forget(dde.max_delay)
        return out


def scipy_method_of_steps(loop, signals, x0, t_final, times, method="DOP853", rtol=1e-8,
                          atol=None):
    """States at ``times`` (piece ends) by one ``solve_ivp`` per delay piece."""
    atol = rtol * 1e-2 if atol is None else atol
    u = _num(signals)
    A, B1 = loop.A, loop.B1
    q = loop.n_delays
    read = np.flatnonzero(np.any(loop.C2 != 0, axis=0))  # states read by the delays
    C2r = loop.C2[:, read]
    starts, pieces = [], []
    x_start = np.asarray(x0, dtype=float).copy()

    def past(td):
        i = max(bisect.bisect_right(starts, td) - 1, 0)
        return pieces[i](td)

    def rhs(t, x):
        dx = A @ x + B1 @ u(t)
        if q:
            v = np.zeros(q)
            for c in range(q):
                td = t - loop.tau[c]
                if td >= 0.0 and pieces:
                    v[c] = C2r[c] @ past(td)[read]
            dx = dx + loop.B2 @ v
        return dx

    # implicit methods get the exact Jacobian (the delayed terms are explicit within a piece)
    kw = {"jac": lambda t, x: A} if method in ("Radau", "BDF", "LSODA") else {}
    # pieces end at the delay cuts and at the comparison points (for the paper loops these
    # coincide: multiples of h), so every comparison point is a step end of the solver
    cuts = sorted({round(c, 12) for c in _cut_points(loop.tau, t_final)}
                  | {round(float(c), 12) for c in times})
    want = {round(float(tt), 9): i for i, tt in enumerate(times)}
    out = np.full((len(times), loop.n_states), np.nan)
    if 0.0 in want:
        out[want[0.0]] = x_start
    for t0, t1 in pairwise(cuts):
        sol = solve_ivp(rhs, (t0, t1), x_start, method=method, rtol=rtol, atol=atol,
                        dense_output=bool(q), **kw)
        if not sol.success:
            raise RuntimeError(sol.message)
        if q:
            starts.append(t0)
            pieces.append(sol.sol)
        x_start = sol.y[:, -1]
        key = round(t1, 9)
        if key in want:
            out[want[key]] = x_start
    return out


def reference_dop853(loop, signals, x0, t_final, times):
    """Method of steps with DOP853 at rtol 1e-12 (atol 1e-14)."""
    return scipy_method_of_steps(loop, signals, x0, t_final, times, "DOP853", 1e-12, 1e-14)


def reference_lft(loop, signals, x0, times):
    """JiTCDDE on the full LFT model, every propagated breakpoint landed on, rtol 1e-11."""
    from reference import jitcdde_solve

    inputs = {name: (lambda t, s=s: _sym(s, t)) for name, s in zip(loop.inputs, signals, strict=True)
              if not isinstance(s, Zero)}
    wmax = max([w for s in signals for _, w, _ in _terms(s)[0]] + [1.0])
    return jitcdde_solve(loop, x0, times, inputs=inputs, rtol=1e-11, atol=1e-13,
                         max_step=2 * np.pi / wmax / 4)


def reference_direct_fine(scn, times):
    """quietloop's direct path at dt = h/400 (quintic: ~1e-12 here), independent of JiTCDDE."""
    res = scn.simulate(dt=scn.law.estimator.h / 400, path="direct")
    k = np.rint(np.asarray(times) / res.dt).astype(int)
    return res.states[k]


def cached_references(name, scn, times, cache_dir, second="dop853"):
    """Both references of a scenario's plant states at ``times``, cached by scenario hash.

    ``second`` is the reference independent of JiTCDDE: "dop853" (the method of steps at rtol
    1e-12; for Fig. 1, whose 10^4 rad/s tone makes it take over an hour in Python, the
    bench uses) "direct_fine" (our direct path at h/400) instead.
    """
    import hashlib
    import json
    import time

    loop = scn.loop()
    x0 = scn.initial_state(loop)
    signals = [scn.w if n == "w" else scn.f for n in loop.inputs]
    key = hashlib.sha256(json.dumps([scn.describe(), np.asarray(times).tolist()],
                                    sort_keys=True).encode()).hexdigest()[:16]
    out = {}
    for kind in ("lft", second):
        path = cache_dir / f"ref_{kind}_{name}_{key}.npy"
        if path.exists():
            out[kind] = np.load(path)
            print(f"[{name}] reference {kind}: cached in {path.name}", flush=True)
            continue
        print(f"[{name}] reference {kind} ...", flush=True)
        tic = time.perf_counter()
        if kind == "lft":
            X = reference_lft(loop, signals, x0, times)
        elif kind == "direct_fine":
            X = reference_direct_fine(scn, times)
        else:
            X = reference_dop853(loop, signals, x0, float(times[-1]), times)
        print(f"[{name}]   took {time.perf_counter() - tic:.1f} s", flush=True)
        path.parent.mkdir(exist_ok=True)
        np.save(path, X)
        out[kind] = X
    out["second"] = out.pop(second)
    out["second_kind"] = second
    return out
