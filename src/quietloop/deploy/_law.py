"""Exact discretization of a control law for a sample time ``Ts``.

The controller part of a design (filter (3) -> estimator -> law (20)) is one
:class:`~quietloop._systems._systems.DelaySystem` from ``y`` (and, for the injected
observer (44), from the applied input ``u``) to ``u``.  Its delay channels only
feed the output (``B2 = 0``, ``D22 = 0``), so with ``Ts`` dividing every delay
the sampled controller is

.. math::

    u_k     &= C_1 x_k + D_{11} y_k + \\sum_c D_{12,c}\\, s_{g_c, k - m_c} \\\\
    s_{g,k} &= C_{2,g} x_k + D_{21,g} y_k \\qquad \\text{(stored in a ring buffer)} \\\\
    x_{k+1} &= \\Phi x_k + \\Gamma_y y_k + \\Gamma_u u_k,

with ``Phi = expm(A Ts)`` and ``Gamma = int_0^Ts expm(A s) B ds`` from
:func:`quietloop._systems._exponentials.polynomial_input_integrals` (degree 0).

Hold and timing conventions
---------------------------
* The sample ``y_k = y(t_k)`` is treated as **piecewise constant** (zero-order
  hold) on ``[t_k, t_{k+1})`` at the filter/observer input; under that
  assumption ``Phi, Gamma`` are exact, not an approximation of the ODE.
* ``u_k`` is computed from ``y_k`` and applied on ``[t_k, t_{k+1})`` (ZOH on
  ``u``, no extra computational delay; the computation time is assumed small
  against ``Ts``).  The injected observer integrates that same held ``u_k``.
* The delayed differences read ``yhat(t_k - j h)`` as the buffered sample
  ``k - j h / Ts``: exact, which is why ``Ts`` must divide ``h``.

Both holds cost a delay of about ``Ts / 2`` each, so the sampled loop departs
from the continuous one by O(Ts) (``tests/test_deploy_sampled.py`` measures it).
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._lib import real_number
from .._model import OutputFeedback
from .._systems import DelaySystem, interconnect, polynomial_input_integrals
from ..estimators import estimate_names

__all__ = [
    "HOLD_CONVENTION",
    "ControllerCoefficients",
    "DiscretizationWarning",
    "check_discrete_poles",
    "controller_with_estimate",
    "discretize_law",
    "rightmost_pole",
    "validate_ts",
]

#: the hold and timing assumptions every sampled controller here is exact under
HOLD_CONVENTION = (
    "zero-order hold on y: y_k = y(t_k) is held on [t_k, t_k+Ts) at the filter/observer input; "
    "u_k is computed from y_k and applied (zero-order hold) on [t_k, t_k+Ts), no extra "
    "computational delay"
)

#: largest ring buffer accepted (entries), to catch a Ts far too small for the delays
MAX_BUFFER = 1 << 22

_REL_TOL = 1e-9


class DiscretizationWarning(UserWarning):
    """The sampled controller (or the sampled loop) is not stable at the chosen Ts."""


def controller_with_estimate(law: OutputFeedback) -> DelaySystem:
    """The controller part of a design as one delay system.

    Parameters
    ----------
    law : OutputFeedback

    Returns
    -------
    DelaySystem
        Inputs ``["y"]`` (plus ``"u_applied"`` for an observer that reads the
        input), outputs ``["u", "y_estimate"]``: the control and the
        controller's own estimate of ``y`` (the filter output ``yhat``, or the
        estimate ``ybar0`` without filter); states prefixed ``filter.`` /
        ``estimator.``.
    """
    if not isinstance(law, OutputFeedback):
        raise ParameterError(invalid("law", type(law).__name__, "is not an OutputFeedback",
                                     "pass scenario.law or quietloop._model._control.OutputFeedback(...)"))
    est = law.estimator.system("estimator")
    if law.estimator.uses_input:
        est = est.with_names(inputs={"u": "u_applied"})
    ybar = estimate_names(law.order)
    if law.filter is None:
        blocks, estimate = [est.with_names(inputs={"yhat": "y"})], "ybar0"
    else:
        blocks, estimate = [law.filter.system("filter"), est], "yhat"
    inputs = ["y", "u_applied"] if law.estimator.uses_input else ["y"]
    outputs = ybar if estimate in ybar else [*ybar, estimate]
    ests = interconnect(blocks, inputs=inputs, outputs=outputs, name="controller")
    # the law's gain is applied here rather than as a block: joining it inside interconnect's
    # algebraic-loop solve leaves roundoff (~1e-16) in D22, which must be exactly zero
    K = np.zeros((2, len(outputs)))
    K[0, : law.order] = -law.alpha * np.asarray(law.d)
    K[1, outputs.index(estimate)] = 1.0
    return DelaySystem(ests.A, ests.B1, K @ ests.C1, K @ ests.D11, B2=ests.B2, C2=ests.C2,
                       D12=K @ ests.D12, D21=ests.D21, D22=ests.D22, tau=ests.tau, inputs=inputs,
                       outputs=["u", "y_estimate"], states=ests.states, name="controller")


def _nearest_valid(ts: float, base: float) -> tuple[float, float]:
    """The valid sample times ``base / N`` just below and just above ``ts``."""
    n = int(np.floor(base / ts))
    if n < 1:  # ts > base: base itself is the largest valid sample time
        return base, base
    return base / (n + 1), base / n


def validate_ts(ts: Any, tau: np.ndarray) -> tuple[float, np.ndarray]:
    """Check a sample time against the delays and return it with the delays in samples.

    Parameters
    ----------
    ts : float
        Sample time in seconds, finite and > 0.
    tau : ndarray
        Delays of the controller in seconds (may be empty).

    Returns
    -------
    ts : float
    lags : ndarray of int
        ``tau / ts``.

    Raises
    ------
    ParameterError
        If ``ts <= 0``, is not finite, or does not divide every delay (the
        message gives the nearest valid sample times), or the buffer would
        exceed :data:`MAX_BUFFER` entries.
    """
    value = real_number("ts", ts, "give the sample time in s, e.g. 1e-4", allow_inf=True)
    if not np.isfinite(value) or value <= 0:
        raise ParameterError(invalid("ts", ts, "must be a finite sample time > 0 s",
                                     "give e.g. ts=1e-4"))
    tau = np.asarray(tau, dtype=float)
    if tau.size == 0:
        return value, np.zeros(0, dtype=np.int64)
    ratio = tau / value
    lags = np.rint(ratio).astype(np.int64)
    bad = (lags < 1) | (np.abs(ratio - lags) > _REL_TOL * np.maximum(ratio, 1.0))
    if np.any(bad):
        base = float(tau.min())
        lo, hi = _nearest_valid(value, base)
        nearest = lo if abs(lo - value) <= abs(hi - value) else hi
        raise ParameterError(invalid(
            "ts", value, f"does not divide the delay h = {base:g} s (h/ts = {base / value:.6g}, "
            "not an integer), so the delayed samples would fall between sampling instants",
            f"use ts = h/N; the nearest valid sample time is {nearest:.6g} s (neighbours "
            f"{lo:.6g} s = h/{round(base / lo)} and {hi:.6g} s = h/{round(base / hi)})"))
    if int(lags.max()) > MAX_BUFFER:
        raise ParameterError(invalid("ts", value, f"needs a ring buffer of {int(lags.max())} "
                                     f"samples (more than {MAX_BUFFER})",
                                     "use a larger sample time"))
    return value, lags


def _frozen(arr: Any) -> np.ndarray:
    out = np.array(arr, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class ControllerCoefficients:
    """Every number of a sampled controller: the one source for Python and C.

    Attributes
    ----------
    ts : float
        Sample time in seconds.
    states : tuple of str
        Names of the continuous controller states ``x``.
    Phi : ndarray (n, n)
        ``expm(A Ts)``.
    Gy, Gu : ndarray (n,)
        ZOH input columns for ``y`` and the applied ``u`` (``Gu = 0`` unless
        the observer reads ``u``).
    C1 : ndarray (n,)
    D11 : float
        Output ``u = C1 x + D11 y + sum_c D12[c] s[signal[c]](k - lags[c])``.
    D12 : ndarray (q,)
        Weights of the delayed samples.
    lags : ndarray of int (q,)
        Delay of each channel in samples (``tau_c / Ts``).
    signal : ndarray of int (q,)
        Which buffered signal each channel reads.
    C2 : ndarray (ns, n)
    D21 : ndarray (ns,)
        Buffered signals ``s_g = C2[g] x + D21[g] y``.
    E : ndarray (n,)
        The controller's estimate of ``y`` from its state, ``E x_k`` (all
        zeros when it has none: the delayed differences without filter).
    injects_u : bool
        True when the observer reads the applied input.
    description : dict
        The design (``law.describe``-like) this was made from.
    """

    ts: float
    states: tuple[str, ...]
    Phi: np.ndarray
    Gy: np.ndarray
    Gu: np.ndarray
    C1: np.ndarray
    D11: float
    D12: np.ndarray
    lags: np.ndarray
    signal: np.ndarray
    C2: np.ndarray
    D21: np.ndarray
    E: np.ndarray
    injects_u: bool
    description: dict

    @property
    def n_states(self) -> int:
        """Number of filter/observer states."""
        return self.Phi.shape[0]

    @property
    def n_signals(self) -> int:
        """Number of distinct buffered signals (1 for the delayed differences, else 0)."""
        return self.C2.shape[0]

    @property
    def has_estimate(self) -> bool:
        """True when the state carries an estimate of ``y`` (``E != 0``)."""
        return bool(np.any(self.E))

    @property
    def buffer_len(self) -> int:
        """Ring buffer length in samples (the largest lag; 0 without delays)."""
        return int(self.lags.max()) if self.lags.size else 0

    def fingerprint(self) -> str:
        """Hash of every coefficient (hex, 16 characters), to match exported states."""
        h = hashlib.sha256()
        for arr in (self.Phi, self.Gy, self.Gu, self.C1, [self.D11, self.ts], self.D12,
                    self.lags, self.signal, self.C2, self.D21, self.E):
            h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
        return h.hexdigest()[:16]

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The controller as one discrete LTI system on ``X = [x; buffer]``.

        The buffer is ordered by lag: ``X[n + (l - 1) ns + g] = s_g(k - l)``.
        The injected input is closed through the law (no output clamp).

        Returns
        -------
        A : ndarray (N, N)
            ``X_{k+1} = A X_k + B y_k``.
        B : ndarray (N,)
        C : ndarray (N,)
            ``u_k = C X_k + D y_k``.
        D : float
        """
        n, ns, L = self.n_states, self.n_signals, self.buffer_len
        N = n + L * ns
        C = np.zeros(N)
        C[:n] = self.C1
        for lag, g, w in zip(self.lags, self.signal, self.D12, strict=True):
            C[n + (lag - 1) * ns + g] += w
        D = float(self.D11)
        A = np.zeros((N, N))
        B = np.zeros(N)
        A[:n, :n] = self.Phi
        B[:n] = self.Gy
        A[:n] += np.outer(self.Gu, C)
        B[:n] += self.Gu * D
        if L:
            A[n: n + ns, :n] = self.C2
            B[n: n + ns] = self.D21
            A[n + ns:, n: N - ns] = np.eye((L - 1) * ns)
        return A, B, C, D


def discretize_law(law: OutputFeedback, ts: float, warn: bool = True) -> ControllerCoefficients:
    """Sample a design exactly (ZOH, see :data:`HOLD_CONVENTION`).

    Parameters
    ----------
    law : OutputFeedback
        Any design: filter + delayed differences (the paper's), or the
        observers (43)/(44), with or without filter and input injection.
    ts : float
        Sample time in seconds; must divide every delay of the design.
    warn : bool, optional
        Issue a :class:`DiscretizationWarning` when the sampled controller on
        its own (its state and the injected ``u``) has a pole with
        ``|z| >= 1``, naming the rightmost (largest-modulus) pole.

    Returns
    -------
    ControllerCoefficients

    Raises
    ------
    ParameterError
        For a bad ``ts`` (see :func:`validate_ts`) or a controller whose delays
        feed a state or whose observer has a direct feedthrough of ``u``.
    """
    sys = controller_with_estimate(law)
    ts, lags = validate_ts(ts, sys.tau)
    if np.any(sys.B2) or np.any(sys.D22):
        raise ParameterError(invalid("law", law.estimator.describe(), "has delayed signals that "
                                     "feed a state, which the ring-buffer form cannot sample",
                                     "use an estimator whose delays only feed the output"))
    if sys.n_inputs > 1 and (sys.D11[0, 1] or np.any(sys.D21[:, 1])):
        raise ParameterError(invalid("law", law.estimator.describe(), "feeds the applied input "
                                     "straight back to u (an algebraic loop)",
                                     "use an observer whose outputs depend on u only through "
                                     "its state"))
    n = sys.n_states
    if n:
        Phi, (Gam,) = polynomial_input_integrals(sys.A, sys.B1, ts, 0)
    else:
        Phi, Gam = np.zeros((0, 0)), np.zeros((0, sys.n_inputs))
    Gu = Gam[:, 1] if sys.n_inputs > 1 else np.zeros(n)
    keys: list[tuple[float, ...]] = []
    signal = []
    for c in range(sys.n_delays):
        key = (*sys.C2[c].tolist(), float(sys.D21[c, 0]))
        if key not in keys:
            keys.append(key)
        signal.append(keys.index(key))
    C2 = np.array([k[:n] for k in keys], dtype=float).reshape(len(keys), n)
    D21 = np.array([k[n] for k in keys], dtype=float)
    desc = {"alpha": law.alpha, "d": list(law.d), "estimator": law.estimator.describe(),
            "filter": None if law.filter is None else {
                "r": law.filter.r, "mu": law.filter.mu, "sigma": list(law.filter.sigma)}}
    direct = sys.D11[1, 0] or np.any(sys.D12[1])
    E = np.zeros(n) if direct else sys.C1[1]
    coeffs = ControllerCoefficients(
        ts=ts, states=sys.states, Phi=_frozen(Phi), Gy=_frozen(Gam[:, 0]), Gu=_frozen(Gu),
        C1=_frozen(sys.C1[0]), D11=float(sys.D11[0, 0]), D12=_frozen(sys.D12[0]),
        lags=np.array(lags, dtype=np.int64), signal=np.array(signal, dtype=np.int64),
        C2=_frozen(C2), D21=_frozen(D21), E=_frozen(E), injects_u=law.estimator.uses_input,
        description=desc,
    )
    coeffs.lags.setflags(write=False)
    coeffs.signal.setflags(write=False)
    if warn and n:
        if coeffs.injects_u and coeffs.buffer_len:
            A, *_ = coeffs.matrices()
        else:  # the ring buffer is a delay line fed by x: its poles are all 0
            A = coeffs.Phi + np.outer(coeffs.Gu, coeffs.C1)
        check_discrete_poles(A, ts, "the sampled controller on its own", stacklevel=4)
    return coeffs


def rightmost_pole(A: np.ndarray) -> complex:
    """The eigenvalue of largest modulus of a discrete system matrix."""
    eig = np.linalg.eigvals(A)
    return complex(eig[np.argmax(np.abs(eig))])


def check_discrete_poles(A: np.ndarray, ts: float, what: str, stacklevel: int = 3) -> complex:
    """Warn (:class:`DiscretizationWarning`) when ``A`` has a pole with ``|z| >= 1``.

    Parameters
    ----------
    A : ndarray
        Discrete system matrix.
    ts : float
        Sample time (s), to quote the equivalent continuous pole ``ln(z) / Ts``.
    what : str
        What ``A`` describes, for the message.
    stacklevel : int, optional

    Returns
    -------
    complex
        The rightmost (largest-modulus) pole.
    """
    z = rightmost_pole(A)
    if abs(z) >= 1.0:
        s = np.log(z) / ts if z != 0 else -np.inf
        warnings.warn(
            f"{what} is unstable at ts={ts:g} s: its rightmost discrete pole is z = {z:.6g} "
            f"(|z| = {abs(z):.6g} >= 1, equivalent continuous pole {s:.4g} 1/s). Fix: use a "
            "smaller ts, or check the design with quietloop.deploy.largest_stable_ts.",
            DiscretizationWarning, stacklevel=stacklevel,
        )
    return z

