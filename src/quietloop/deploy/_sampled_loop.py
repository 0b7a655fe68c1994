"""The sampled-data loop: continuous plant, ZOH on ``u``, sampled controller.

Two views of the same loop:

* :func:`simulate_sampled` runs any controller object (``.step(y) -> u``:
  :class:`~quietloop.deploy.DiscreteController` or the compiled C one) against
  the plant **exactly**: between samples the plant with ``u_k`` held is LTI and
  advances by ``expm``; a disturbance ``f`` with a generator (sinusoid sums,
  constants: :meth:`~quietloop._model._signal_base.Signal.exosystem`) enters exactly
  through the generator state, as :mod:`quietloop.simulation._engine` does; other
  ``f`` by cubic interpolation of its samples (O(Ts^4), far below the O(Ts)
  effect of the holds; ``f`` is evaluated from ``t = -Ts``).  ``y_k = z(t_k) + w(t_k)``.
* :func:`sampled_loop` builds the loop as one discrete LTI system (plant
  discretized with ZOH, controller states and ring buffer as states) whose
  eigenvalues decide stability; :func:`largest_stable_ts` scans ``Ts = h / N``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._model import OutputFeedback, Plant, as_signal
from .._scenario import Scenario
from .._systems import polynomial_input_integrals
from ..simulation import input_forcing, plan_inputs
from ._controller import DiscreteController, SamplePolicy
from ._law import (
    ControllerCoefficients,
    check_discrete_poles,
    controller_with_estimate,
    discretize_law,
    rightmost_pole,
)

__all__ = ["SampledLoop", "SampledResult", "StableTs", "controller_from_scenario", "largest_stable_ts",
           "sampled_loop",
           "simulate_sampled"]


@dataclass(frozen=True)
class SampledResult:
    """Signals of a sampled-data run at the sampling instants ``t_k = k Ts``.

    Attributes
    ----------
    time : ndarray (N,)
        Sampling instants in seconds.
    outputs : dict of str to ndarray
        ``z0..z{g-1}`` (plant output and derivatives at ``t_k``), ``y`` (the
        sample given to the controller, bad ones included), ``u`` (held on
        ``[t_k, t_k + Ts)``).
    flags : ndarray of int (N,)
        Controller flags per sample (zeros for a controller without flags).
    states : ndarray (N, n)
        Plant states.
    ts : float
        Sample time in seconds.
    bad_count : int
        Bad samples the controller reported.
    meta : dict
        How ``f`` was integrated, the controller.
    """

    time: np.ndarray
    outputs: dict[str, np.ndarray]
    flags: np.ndarray
    states: np.ndarray
    ts: float
    bad_count: int
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.outputs:
            raise ParameterError(invalid("name", name, "is not an output",
                                         f"use one of {sorted(self.outputs)}"))
        return self.outputs[name]

    def sup(self, name: str, t_start: float = 0.0) -> float:
        """``max |signal|`` over ``t >= t_start``.

        Parameters
        ----------
        name : str
            Signal name.
        t_start : float, optional
            Start of the window, s.
        """
        return float(np.max(np.abs(self[name][self.time >= t_start - 1e-12])))


def _plant_step(plant: Plant, f: Any, ts: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                          np.ndarray, str]:
    """``x_{k+1} = Phi x_k + Gam u_k + F[k]`` for the plant with ZOH on ``u``.

    ``F`` is the disturbance's share: exact through its generator (the plant
    augmented with ``e' = A_e e``, the generator state evaluated in closed
    form at each ``t_k``, so nothing drifts), else cubic interpolation of the
    samples ``f(t_{k-1}) .. f(t_{k+2})``.
    """
    real = plant.realization("plant")
    with_f = real.select(inputs=["f"])
    plan = plan_inputs(with_f, [as_signal(f)], t, None)
    Phi, F = input_forcing(with_f, plan, ts)  # the simulator's exact/cubic handling of f
    Phi_u, (Gam,) = polynomial_input_integrals(real.A, real.B1[:, :1], ts, 0)
    return (Phi_u if Phi is None else Phi), Gam[:, 0], F, plan.how["f"]


def simulate_sampled(
    scenario: Scenario,
    ts: float,
    t_final: float | None = None,
    controller: Any = None,
    policy: SamplePolicy | None = None,
    corrupt: Callable[[int, float], float] | None = None,
) -> SampledResult:
    """Run the continuous plant of a scenario against a sampled controller, exactly.

    Parameters
    ----------
    scenario : Scenario
        Plant, ``z0``, noise ``w`` and disturbance ``f`` (and the design, when
        ``controller`` is omitted).
    ts : float
        Sample time in seconds.
    t_final : float, optional
        Horizon in seconds (default: the scenario's).
    controller : object, optional
        Anything with ``step(y) -> u``, ``reset()`` and ``ts`` (default: a
        fresh :class:`DiscreteController` of ``scenario.law`` with the scenario's
        ``start``).  It is reset first.
    policy : SamplePolicy, optional
        Policy of the default controller.
    corrupt : callable, optional
        ``corrupt(k, y_k) -> y_k'``, applied to each sample before the
        controller sees it (to inject bad samples).

    Returns
    -------
    SampledResult

    Raises
    ------
    ParameterError
        If the controller's sample time differs from ``ts``, or a bad horizon.
    """
    ctrl = (DiscreteController(scenario.law, ts, policy, start=scenario.start)
            if controller is None else controller)
    if not abs(float(ctrl.ts) - float(ts)) <= 1e-12 * abs(float(ts)):
        raise ParameterError(invalid("controller.ts", ctrl.ts, f"differs from ts={ts!r}",
                                     "build the controller for the same sample time"))
    horizon = scenario.t_final if t_final is None else float(t_final)
    if not np.isfinite(horizon) or horizon <= 0:
        raise ParameterError(invalid("t_final", t_final, "must be > 0", "give seconds"))
    ts = float(ctrl.ts)
    steps = int(np.ceil(horizon / ts - 1e-9))
    t = ts * np.arange(steps + 1)
    plant = scenario.plant
    Phi, Gam, F, how = _plant_step(plant, scenario.f, ts, t)
    w = np.asarray(scenario.w(t), dtype=float)
    c0 = plant.realization().C1[0]
    x = plant.initial_state(list(scenario.z0_values()))
    X = np.empty((steps + 1, plant.n))
    Y, U = np.empty(steps + 1), np.empty(steps + 1)
    flags = np.zeros(steps + 1, dtype=np.int64)
    ctrl.reset()
    step = ctrl.step
    for k in range(steps + 1):
        X[k] = x
        y = float(c0 @ x) + w[k]
        if corrupt is not None:
            y = corrupt(k, y)
        u = step(y)
        Y[k], U[k] = y, u
        flags[k] = getattr(ctrl, "flags", 0)
        if k < steps:
            x = Phi @ x + Gam * u + F[k]
    Z = X @ plant.realization().C1.T
    outputs = {f"z{i}": Z[:, i] for i in range(plant.gamma)}
    outputs.update(y=Y, u=U)
    return SampledResult(time=t, outputs=outputs, flags=flags, states=X, ts=ts,
                         bad_count=int(getattr(ctrl, "bad_count", 0)),
                         meta={"f": how, "controller": repr(ctrl)})


@dataclass(frozen=True)
class SampledLoop:
    """The sampled-data loop as one discrete LTI system (no clamp, no bad samples).

    ``X_{k+1} = A X_k + B [w_k, f_k]``, ``[z0..z{g-1}, u, y]_k = C X_k + D [w_k, f_k]``
    with ``X = [plant states; controller states; ring buffer]`` and ``f`` held
    (ZOH) over each sample for this linear model.

    Attributes
    ----------
    A, B, C, D : ndarray
    ts : float
        Sample time in seconds.
    states, inputs, outputs : tuple of str
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    ts: float
    states: tuple[str, ...]
    inputs: tuple[str, ...] = ("w", "f")
    outputs: tuple[str, ...] = ()

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` (discrete poles)."""
        return np.linalg.eigvals(self.A)

    @property
    def rightmost_pole(self) -> complex:
        """The pole of largest modulus."""
        return rightmost_pole(self.A)

    @property
    def spectral_radius(self) -> float:
        """``max |z|``; the loop is stable when < 1."""
        return abs(self.rightmost_pole)

    @property
    def equivalent_abscissa(self) -> float:
        """``ln(spectral radius) / Ts`` in 1/s, comparable with a continuous spectral abscissa."""
        rho = self.spectral_radius
        return float(np.log(rho) / self.ts) if rho > 0 else -np.inf

    @property
    def stable(self) -> bool:
        """True when every pole is inside the unit circle."""
        return self.spectral_radius < 1.0

    def check(self) -> complex:
        """Warn (:class:`~quietloop.deploy.DiscretizationWarning`) when unstable; return the
        rightmost pole."""
        return check_discrete_poles(self.A, self.ts, "the sampled closed loop")

    def to_statespace(self) -> Any:
        """The loop as a discrete-time python-control ``StateSpace`` (``dt = ts``)."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, dt=self.ts, inputs=list(self.inputs),
                          outputs=list(self.outputs), states=list(self.states))


def sampled_loop(plant: Plant, law: OutputFeedback, ts: float, warn: bool = False,
                 coefficients: ControllerCoefficients | None = None) -> SampledLoop:
    """Build the sampled-data loop of a plant and a design as a discrete LTI system.

    Parameters
    ----------
    plant : Plant
    law : OutputFeedback
    ts : float
        Sample time in seconds (must divide ``h``).
    warn : bool, optional
        Warn when the controller or the loop is unstable.
    coefficients : ControllerCoefficients, optional
        The controller's numbers (default: ``discretize_law(law, ts)``); e.g. those rounded to
        single precision as a ``float`` C file holds them.

    Returns
    -------
    SampledLoop
    """
    coeffs = discretize_law(law, ts, warn=warn) if coefficients is None else coefficients
    Ak, Bk, Ck, Dk = coeffs.matrices()
    real = plant.realization("plant")
    Phi, (Gam,) = polynomial_input_integrals(real.A, real.B1, ts, 0)
    n, nc = plant.n, Ak.shape[0]
    cp = real.C1[0]
    A = np.zeros((n + nc, n + nc))
    # u = Dk cp xp + Ck Xc + Dk w
    ku = np.concatenate([Dk * cp, Ck])
    A[:n, :n] = Phi
    A[:n] += np.outer(Gam[:, 0], ku)
    A[n:, :n] = np.outer(Bk, cp)
    A[n:, n:] = Ak
    B = np.zeros((n + nc, 2))
    B[:n, 0] = Gam[:, 0] * Dk
    B[:n, 1] = Gam[:, 1]
    B[n:, 0] = Bk
    g = plant.gamma
    C = np.zeros((g + 2, n + nc))
    C[:g, :n] = real.C1
    C[g] = ku
    C[g + 1, :n] = cp
    D = np.zeros((g + 2, 2))
    D[g, 0] = Dk
    D[g + 1, 0] = 1.0
    names = tuple(f"plant.{s}" for s in real.states) + tuple(coeffs.states) + tuple(
        f"buffer{lag}.{s}" for lag in range(1, coeffs.buffer_len + 1) for s in range(coeffs.n_signals))
    for arr in (A, B, C, D):
        arr.setflags(write=False)
    loop = SampledLoop(A, B, C, D, coeffs.ts, names,
                       outputs=(*(f"z{i}" for i in range(g)), "u", "y"))
    if warn:
        loop.check()
    return loop


@dataclass(frozen=True)
class StableTs:
    """Largest stable sample time among ``Ts = base / N``.

    Attributes
    ----------
    ts : float or None
        ``base / n``: the largest Ts from which every tried smaller ``base / N``
        (up to ``n_max``) is stable too; None if ``base / n_max`` is unstable.
        For a design without delays (any Ts is valid) it is refined by
        bisection inside ``bracket``.
    n : int or None
        The divisor.
    base : float
        ``h`` (or the given base) in seconds.
    bracket : tuple of float
        (stable, unstable) sample times around the limit; the upper end is
        ``inf`` when even ``base`` is stable.
    curve : tuple of (int, float, float)
        ``(N, Ts, spectral radius)`` for every N tried.
    """

    ts: float | None
    n: int | None
    base: float
    bracket: tuple[float, float]
    curve: tuple[tuple[int, float, float], ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"ts": self.ts, "n": self.n, "base": self.base, "bracket": list(self.bracket),
                "curve": [list(c) for c in self.curve]}


def largest_stable_ts(scenario: Scenario, n_max: int = 64, base: float | None = None) -> StableTs:
    """Largest sample time ``Ts = base / N`` (N = 1..n_max) with a stable sampled loop.

    Parameters
    ----------
    scenario : Scenario
        Plant (the nominal point) and design.
    n_max : int, optional
        Largest divisor tried (the loop matrix has ``n + n_c + 3 n_max`` states
        for the paper's design at ``N = n_max``).
    base : float, optional
        Default: the difference step ``h`` of the design (every valid Ts is
        ``h / N``); for a design without delays, 0.05 s (the paper's ``h``).

    Returns
    -------
    StableTs
    """
    if isinstance(n_max, bool) or int(n_max) != n_max or n_max < 1:
        raise ParameterError(invalid("n_max", n_max, "must be an integer >= 1", "give e.g. 64"))
    tau = controller_with_estimate(scenario.law).tau
    if base is None:
        base = float(tau.min()) if tau.size else 0.05

    def radius(ts: float) -> float:
        return sampled_loop(scenario.plant, scenario.law, ts).spectral_radius

    curve = tuple((N, base / N, radius(base / N)) for N in range(1, int(n_max) + 1))
    stable = [rho < 1.0 for _, _, rho in curve]
    if not stable[-1]:
        return StableTs(None, None, base, (0.0, base / n_max), curve)
    first = len(stable)
    while first > 1 and stable[first - 2]:
        first -= 1
    lo, hi = base / first, (base / (first - 1) if first > 1 else np.inf)
    if not tau.size and np.isfinite(hi):
        while hi - lo > 1e-3 * lo:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if radius(mid) < 1.0 else (lo, mid)
    return StableTs(lo, first, base, (lo, hi), curve)


def controller_from_scenario(scenario: Scenario, ts: float, policy: SamplePolicy | None = None,
                             warn: bool = True, check_loop: bool = True) -> DiscreteController:
    """The streaming controller of a scenario's law, with its sampled loop checked.

    Parameters
    ----------
    scenario : Scenario
        Plant and law; the law is discretized.
    ts : float
        Sample time in seconds.
    policy : SamplePolicy, optional
        Bad-sample policy.
    warn : bool, optional
        Warn when the sampled controller alone is unstable.
    check_loop : bool, optional
        Also build the sampled loop with the scenario's plant and warn
        (:class:`~quietloop.deploy.DiscretizationWarning`, naming the
        rightmost discrete pole) when it is unstable.  Costs one dense
        eigenvalue problem of the plant + controller + buffer size (about
        1 s for the paper's design at Ts = 1e-4 s, 1500 buffered samples).

    Returns
    -------
    DiscreteController
        With the scenario's ``start``.
    """
    ctrl = DiscreteController(scenario.law, ts, policy, warn, start=scenario.start)
    if check_loop:
        sampled_loop(scenario.plant, scenario.law, ctrl.ts).check()
    return ctrl
