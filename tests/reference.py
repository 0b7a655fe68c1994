"""Independent high-accuracy reference solver for :class:`~quietloop._systems._systems.DelaySystem`.

Used only by the tests, to check the fast matrix-exponential simulator with a
completely different method: JiTCDDE's adaptive Bogacki–Shampine (3rd order)
Runge–Kutta scheme with cubic Hermite interpolation of the past.

Integrated problem (the project's conventions)::

    x'(t)  = A x(t) + B1 u(t) + B2 v(t),        x(0) = x0
    v_c(t) = s_c(t - tau_c)
    s_c(t) = C2[c] x(t) + D21[c] u(t)            for t >= 0   (D22 must be 0)
    s_c(t) = history[c]                          for t <  0

How the jump of ``s`` at ``t = 0`` is handled exactly
-----------------------------------------------------
Every delay channel is written as ``v_c = (1 - w_c) * history_c + w_c * s_c(t - tau_c)``
with a 0/1 *switch* ``w_c`` that is a JiTCDDE control parameter (not a function
of ``t``, so no floating-point comparison of times decides the branch).  The
integrator is driven step by step, with steps clipped so that one lands on
every ``tau_c``; there the switch is flipped and the derivative stored in the
last anchor is re-evaluated with a zero-amplitude backwards ``jump`` of
negligible width (1e-10 s or less).  The Hermite spline therefore carries the
left derivative on the segment before ``tau_c`` and the right derivative after
it (the two anchors are ``width`` apart): the jump of
``x'`` at ``tau_c`` is represented exactly, and neither the RK stages nor the
interpolated past ever straddle it.  The same trick sets the derivative of the
initial anchor to ``f(0+)`` (JiTCDDE uses the anchor's derivative as the first
RK stage).  The propagated discontinuities (sums of up to
``_PROPAGATIONS`` delays: kinks of ``x'``, jumps of ``x''``, ...) are also
landed on, so every step sees a smooth right-hand side.

All numeric data (matrices, delays, history, switches) are JiTCDDE control
parameters, so they enter the C code as exact doubles (SymEngine's C printer
writes literals with only 15 significant digits), and one compiled module
serves every system of the same size and input expressions (cached below).
"""

from __future__ import annotations

import contextlib
import tempfile
import time as _time
import warnings
from collections.abc import Callable, Mapping

import numpy as np
import symengine

from quietloop._systems._systems import DelaySystem

__all__ = ["jitcdde_solve", "last_solve_info"]

#: How many delays are summed when listing propagated discontinuities to land on.
_PROPAGATIONS = 3
#: Maximum number of landing points (propagated discontinuities) kept.
_MAX_BREAKPOINTS = 20_000
#: Width of the zero-amplitude jumps that reset an anchor's derivative.
_JUMP_WIDTH = 1e-10

_CACHE: dict[tuple, tuple] = {}
_CACHE_SIZE = 8

#: Statistics of the most recent solve (steps, compile time, ...), for reports.
last_solve_info: dict[str, float] = {}


def _jitcdde():
    import jitcdde

    return jitcdde


def _input_expressions(
    system: DelaySystem, inputs: Mapping[str, Callable] | None
) -> list[symengine.Basic]:
    t = _jitcdde().t
    inputs = dict(inputs or {})
    unknown = [k for k in inputs if k not in system.inputs]
    if unknown:
        raise ValueError(
            f"inputs={unknown!r}: not among the system inputs {list(system.inputs)}. "
            "Fix: use the names in system.inputs."
        )
    exprs = []
    for name in system.inputs:
        if name not in inputs:
            exprs.append(symengine.Integer(0))
            continue
        fun = inputs[name]
        if not callable(fun):
            raise ValueError(
                f"inputs[{name!r}]={fun!r}: is not callable. Fix: pass a function of the "
                "time symbol returning a SymEngine expression, e.g. lambda t: symengine.sin(5*t)."
            )
        expr = symengine.sympify(fun(t))
        extra = [s for s in expr.free_symbols if s != t]
        if extra:
            raise ValueError(
                f"inputs[{name!r}] = {expr}: contains symbols {extra} other than the time "
                "symbol. Fix: build the expression from the argument passed to the callable."
            )
        exprs.append(expr)
    return exprs


def _compiled(n: int, m: int, q: int, u_exprs: list[symengine.Basic]):
    """Compiled JiTCDDE integrator for a given size and input set (cached)."""
    key = (n, m, q, *u_exprs)  # SymEngine compares (and hashes) exact doubles
    if key in _CACHE:
        return _CACHE[key]
    jd = _jitcdde()
    t, y = jd.t, jd.y
    P = symengine.Symbol
    A = [[P(f"A_{i}_{j}") for j in range(n)] for i in range(n)]
    B1 = [[P(f"B1_{i}_{k}") for k in range(m)] for i in range(n)]
    B2 = [[P(f"B2_{i}_{c}") for c in range(q)] for i in range(n)]
    C2 = [[P(f"C2_{c}_{j}") for j in range(n)] for c in range(q)]
    D21 = [[P(f"D21_{c}_{k}") for k in range(m)] for c in range(q)]
    tau = [P(f"tau_{c}") for c in range(q)]
    hist = [P(f"hist_{c}") for c in range(q)]
    switch = [P(f"switch_{c}") for c in range(q)]
    pars = [*(s for row in A for s in row), *(s for row in B1 for s in row),
            *(s for row in B2 for s in row), *(s for row in C2 for s in row),
            *(s for row in D21 for s in row), *tau, *hist, *switch]

    helpers = []
    u_now = []
    for k, e in enumerate(u_exprs):
        if e == 0:
            u_now.append(symengine.Integer(0))
        else:
            sym = P(f"u_{k}")
            helpers.append((sym, e))
            u_now.append(sym)
    v = []
    for c in range(q):
        anc = P(f"anchor_{c}")
        helpers.append((anc, jd.anchors(t - tau[c])))
        delayed = sum(
            (C2[c][j] * jd.past_y(t - tau[c], j, anc) for j in range(n)), symengine.Integer(0)
        )
        # The delayed input is evaluated at switch*(t - tau): at 0 while the history is
        # in use, so an input undefined for t < 0 (sqrt, log) cannot inject 0*NaN.
        back = switch[c] * (t - tau[c])
        delayed += sum(
            (D21[c][k] * e.subs({t: back}) for k, e in enumerate(u_exprs) if e != 0),
            symengine.Integer(0),
        )
        sym = P(f"v_{c}")
        helpers.append((sym, (1 - switch[c]) * hist[c] + switch[c] * delayed))
        v.append(sym)
    f = [
        sum((A[i][j] * y(j) for j in range(n)), symengine.Integer(0))
        + sum((B1[i][k] * u_now[k] for k in range(m)), symengine.Integer(0))
        + sum((B2[i][c] * v[c] for c in range(q)), symengine.Integer(0))
        for i in range(n)
    ]
    tic = _time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no delay term" for q = 0
        dde = jd.jitcdde(f, n=n, helpers=helpers, control_pars=pars, max_delay=1.0,
                         delays=[0.0], verbose=False)
        try:
            # setuptools.setup(), which JiTCDDE calls to build the module, parses the
            # pyproject.toml of the *current directory* (ours is rejected by the venv's
            # setuptools): build from a neutral empty directory.
            with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
                dde.compile_C(simplify=False, chunk_size=0)
            backend = "C"
        except Exception as exc:  # no compiler: JiTCDDE's Python backend needs SymPy
            try:
                import sympy  # noqa: F401
            except ImportError:
                raise RuntimeError(
                    "JiTCDDE could not compile its C code and its Python fallback needs "
                    f"SymPy, which is not installed ({exc}). Fix: install a C compiler, "
                    "or `pip install sympy` for the (slow) Python backend."
                ) from exc
            warnings.warn(f"jitcdde_solve: C compilation failed ({exc}); using the slow "
                          "Python backend", RuntimeWarning, stacklevel=3)
            dde.generate_lambdas(simplify=False)
            backend = "python"
    entry = (dde, backend, _time.perf_counter() - tic)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = entry
    return entry


def _breakpoints(tau: np.ndarray, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Landing points in (0, t_end]: sums of 1.._PROPAGATIONS delays; flags the single delays."""
    taus = np.unique(tau)
    level = taus.copy()
    points = [level]
    for _ in range(_PROPAGATIONS - 1):
        level = np.unique((level[:, None] + taus[None, :]).ravel())
        level = level[level <= t_end]
        if level.size == 0 or sum(p.size for p in points) > _MAX_BREAKPOINTS:
            break
        points.append(level)
    allp = np.concatenate(points)
    allp = allp[(allp > 0) & (allp <= t_end)]
    is_switch = np.isin(allp, taus)
    order = np.lexsort((~is_switch, allp))  # by time, switch points first among equals
    allp, is_switch = allp[order], is_switch[order]
    keep_t: list[float] = []
    keep_s: list[bool] = []
    for p, s in zip(allp, is_switch, strict=True):
        if keep_t and p - keep_t[-1] <= 1e-12 * max(1.0, p):
            if s and not keep_s[-1]:  # a delay wins over a (rounded) sum of delays
                keep_t[-1], keep_s[-1] = p, True
            continue
        keep_t.append(float(p))
        keep_s.append(bool(s))
    return np.array(keep_t), np.array(keep_s, dtype=bool)


def jitcdde_solve(
    system: DelaySystem,
    x0: np.ndarray,
    times: np.ndarray,
    inputs: Mapping[str, Callable] | None = None,
    history: np.ndarray | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_step: float | None = None,
) -> np.ndarray:
    """States of ``system`` at ``times``, computed with JiTCDDE (see the module docstring).

    Parameters
    ----------
    system : DelaySystem
        Must be retarded (``D22 = 0``).
    x0 : array_like, shape (n,)
        State at ``t = 0``.
    times : array_like, shape (N,)
        Nondecreasing output times, ``times[0] >= 0``.
    inputs : mapping of str to callable, optional
        ``{input name: f}`` where ``f(t)`` returns a SymEngine expression of the time
        symbol ``t`` it is given (e.g. ``lambda t: symengine.sin(500*t)``).  Absent
        inputs are zero.
    history : array_like, shape (q,), optional
        Constant value of the delay-channel signal ``s(t)`` for ``t < 0`` (default zeros).
    rtol, atol : float
        JiTCDDE's local error tolerances, per step: ``|err_i| <= atol + rtol |x_i|``.
    max_step : float, optional
        Step-size cap (default ``t_end/10``); never more than half the smallest delay,
        so that no delayed argument lies inside the current step.  Adaptivity resolves
        fast inputs by itself; a cap below the input period only guards against
        aliasing of the error estimate.

    Returns
    -------
    numpy.ndarray, shape (N, n)

    Raises
    ------
    ValueError
        On a non-retarded system, an unknown input name, or bad shapes/times.
    """
    system.require_retarded("jitcdde_solve")  # DelayStructureError is a ValueError
    n, m, q = system.n_states, system.n_inputs, system.n_delays
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    times = np.asarray(times, dtype=float).reshape(-1)
    hist = np.zeros(q) if history is None else np.asarray(history, dtype=float).reshape(-1)
    if x0.shape != (n,):
        raise ValueError(f"x0 has shape {x0.shape}, expected ({n},).")
    if hist.shape != (q,):
        raise ValueError(f"history has shape {hist.shape}, expected ({q},).")
    if times.size == 0 or times[0] < 0 or np.any(np.diff(times) < 0) or not np.all(
            np.isfinite(times)):
        raise ValueError("times must be a nonempty, nondecreasing array with times[0] >= 0.")
    u_exprs = _input_expressions(system, inputs)
    if n == 0:
        return np.zeros((times.size, 0))

    dde, backend, compile_s = _compiled(n, m, q, u_exprs)
    t_end = float(times[-1])
    tau = np.array(system.tau, dtype=float)
    if max_step is None:
        max_step = max(t_end, 1e-3) / 10
    if q:  # no delayed argument inside the current step: JiTCDDE's implicit
        # past-within-step iteration would step with its own length, past a breakpoint
        max_step = min(max_step, 0.5 * float(tau.min()))
    max_delay = float(tau.max()) if q else 0.0
    bps, bp_switch = _breakpoints(tau, t_end) if q else (np.zeros(0), np.zeros(0, bool))

    switch = np.zeros(q)
    base_pars = np.concatenate([system.A.ravel(), system.B1.ravel(), system.B2.ravel(),
                                system.C2.ravel(), system.D21.ravel(), tau, hist])
    dde.purge_past()
    dde.delays = [0.0, *tau.tolist()]
    dde.max_delay = max_delay
    dde.add_past_points([(-max_delay - 1.0, x0, np.zeros(n)), (0.0, x0, np.zeros(n))])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dde.set_integration_parameters(
            atol=atol, rtol=rtol, first_step=min(max_step, 1e-5), max_step=max_step,
            min_step=1e-13)
    dde.set_parameters(np.concatenate([base_pars, switch]))
    # f(0+) as the derivative of the initial anchor (the first RK stage uses it).
    dde.jump(0.0, 0.0, _JUMP_WIDTH, forward=False)
    core = dde.DDE

    out = np.empty((times.size, n))
    i_bp = 0
    t_prev = -_JUMP_WIDTH  # time of the anchor before the current one
    steps = rejected = 0
    tic = _time.perf_counter()
    for k, tk in enumerate(times):
        while core.get_t() < tk:
            t_now = core.get_t()
            if i_bp < bps.size and t_now >= bps[i_bp] - 1e-13 * max(1.0, bps[i_bp]):
                if bp_switch[i_bp]:
                    switch[tau <= bps[i_bp] + 1e-12 * max(1.0, bps[i_bp])] = 1.0
                    dde.set_parameters(np.concatenate([base_pars, switch]))
                    width = min(_JUMP_WIDTH * max(1.0, t_now), 0.01 * (t_now - t_prev))
                    dde.jump(0.0, t_now, width, forward=False)
                i_bp += 1
                continue
            limit = bps[i_bp] if i_bp < bps.size else np.inf
            if dde.try_single_step(min(dde.dt, limit - t_now)):
                core.accept_step()
                t_prev = t_now
                steps += 1
                if steps % 1000 == 0:
                    core.forget(max_delay)
            else:
                rejected += 1
        out[k] = core.get_recent_state(tk)
    core.forget(max_delay)
    last_solve_info.clear()
    last_solve_info.update(steps=steps, rejected=rejected, backend=backend,
                           compile_s=compile_s, integrate_s=_time.perf_counter() - tic)
    return out
