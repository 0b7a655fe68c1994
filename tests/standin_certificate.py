"""A float value-set sweep with the interface of ``quietloop.analysis._certificate._certificate``, for tests.

It is a second, independent and deliberately simple implementation (dense float grid, no
rounding control, no adaptive bisection): the tuner's tests inject it as ``certifier`` so
that they run on tiny problems without the rigorous machinery, and it cross-checks the
real certificate.  It proves nothing and must never certify a design reported to a user.

For a SISO loop ``u = K_y(s) y + K_u(s) u`` around ``Q z = k R u``, the characteristic
function divided by the controller's denominator is ``c(s; q) = Q(s; q) - k R(s) K(s)``
with ``K = K_y / (1 - K_u)``.  With the box's coefficients of Q scaled by ``m`` about the
nominal point, the value set at ``s = -beta + j omega`` is the zonotope
``c_nom + m sum_i [l_i, u_i] s^i``; zero lies in it iff ``-n.c <= m sum_i max(l_i n.g_i,
u_i n.g_i)`` for every direction ``n``, and the largest ratio sits on an edge normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from quietloop._model._control import OutputFeedback
from quietloop._model._uncertainty import ParameterBox
from quietloop._systems._interconnect import interconnect
from quietloop._systems._systems import DelaySystem
from quietloop.analysis import Witness


@lru_cache(maxsize=256)
def controller_y_to_u(law: OutputFeedback) -> DelaySystem:
    """Filter + estimator + law with inputs ``y`` (and ``u`` when the estimator reads it)."""
    est = law.estimator.system("estimator")
    blocks = [law.gain_block().with_names(outputs={"u": "ucmd"})]
    if law.filter is not None:
        blocks.append(law.filter.system("filter"))
    else:
        est = est.with_names(inputs={"yhat": "y"})
    blocks.append(est)
    inputs = ["y", "u"] if law.estimator.uses_input else ["y"]
    return interconnect(blocks, inputs=inputs, outputs=["ucmd"], name="controller")


def evaluate(system: DelaySystem, s: np.ndarray) -> np.ndarray:
    """``H(s)`` at complex ``s`` (shape (N, p, m)), delays exact."""
    n = system.n_states
    D = np.block([[system.D11, system.D12], [system.D21, system.D22]])
    if n:
        B = np.hstack([system.B1, system.B2])
        C = np.vstack([system.C1, system.C2])
        M = s[:, None, None] * np.eye(n) - system.A
        P = C @ np.linalg.solve(M, np.broadcast_to(B, (s.size, *B.shape))) + D
    else:
        P = np.broadcast_to(D.astype(complex), (s.size, *D.shape)).copy()
    p, m = system.n_outputs, system.n_inputs
    if not system.n_delays:
        return P[:, :p, :m]
    Dl = np.exp(-s[:, None] * np.asarray(system.tau)[None, :])
    P11, P12, P21, P22 = P[:, :p, :m], P[:, :p, m:], P[:, p:, :m], P[:, p:, m:]
    Id = np.eye(system.n_delays)
    X = np.linalg.solve(Id - P22 * Dl[:, None, :], P21)
    return P11 + (P12 * Dl[:, None, :]) @ X


def _c_nominal(box: ParameterBox, law: OutputFeedback, s: np.ndarray) -> np.ndarray:
    plant = box.plant
    ctrl = controller_y_to_u(law)
    H = evaluate(ctrl, s)
    K = H[:, 0, 0] if H.shape[2] == 1 else H[:, 0, 0] / (1.0 - H[:, 0, 1])
    return np.polyval(plant.Q, s) - plant.k * np.polyval(plant.R, s) * K


def _cutoff(box: ParameterBox, law: OutputFeedback, beta: float) -> float:
    """A generous frequency past which |Q| dominates: 20 x the largest root modulus bound."""
    q = np.abs(np.asarray(box.plant.Q, dtype=float))
    for name, (lo, hi) in box.intervals.items():
        i = int(name[1:])
        q[len(q) - 1 - i] = max(abs(lo), abs(hi))
    return 50.0 * (1.0 + float(np.max(q[1:]))) + 10.0 * abs(beta)


def margin_curve(box: ParameterBox, law: OutputFeedback, beta: float, omega: np.ndarray):
    """``m(omega)`` on the shifted axis and the nominal ``c``."""
    s = -beta + 1j * omega
    c = _c_nominal(box, law, s)
    nom = box.plant.coefficients
    l = np.array([lo - nom[n] for n, (lo, hi) in box.intervals.items()])  # noqa: E741
    u = np.array([hi - nom[n] for n, (lo, hi) in box.intervals.items()])
    powers = np.array([int(n[1:]) for n in box.names])
    g = s[:, None] ** powers[None, :]  # (N, p)
    normals = [np.ones_like(s), 1j * np.ones_like(s)]
    for k in range(len(powers)):
        normals.append(1j * g[:, k] / np.maximum(np.abs(g[:, k]), 1e-300))
    best = np.zeros(s.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        for nv in normals:
            for sign in (1.0, -1.0):
                n = sign * nv
                num = -(n.conj() * c).real
                ng = (n.conj()[:, None] * g).real
                den = np.maximum(l[None, :] * ng, u[None, :] * ng).sum(axis=1)
                ratio = np.where(den > 0, num / den, np.where(num > 0, np.inf, -np.inf))
                best = np.maximum(best, ratio)
    return best, c


@dataclass
class StandInCertificate:
    verdict: str
    margin: tuple[float, float]
    critical_omega: float
    decay_rate: Any = None
    witness: Any = None
    method: str = "stand-in float sweep"

    @property
    def robust(self) -> bool:
        return self.verdict == "robustly stable"


def nominal_stable(box: ParameterBox, law: OutputFeedback, beta: float, omega_max: float) -> bool:
    """Argument principle on the shifted axis: the phase of c turns by n pi / 2 on [0, inf)."""
    w = np.concatenate([np.linspace(0.0, omega_max, 20001),
                        np.geomspace(omega_max, 1e3 * omega_max, 4001)[1:]])
    c = _c_nominal(box, law, -beta + 1j * w)
    if np.min(np.abs(c)) == 0:
        return False
    turn = np.unwrap(np.angle(c))
    n = len(box.plant.Q) - 1
    return abs((turn[-1] - turn[0]) - n * math.pi / 2) < math.pi / 4


def robust_stability_margin(box, law, beta=0.0, scaling="nominal", rigorous=False, points=6000):
    """Stand-in: ``m*`` on a dense grid of [0, Omega] on the axis Re s = -beta."""
    om = _cutoff(box, law, beta)
    w = np.linspace(0.0, om, points)
    m, _ = margin_curve(box, law, beta, w)
    if not nominal_stable(box, law, beta, om):  # the nominal point itself is the witness
        return StandInCertificate("unstable", (0.0, 0.0), float(w[int(np.argmin(m))]),
                                  witness=_witness(box, 0.0))
    # the dips are narrow: refine the lowest local minima by bounded Brent
    loc = np.flatnonzero((m[1:-1] <= m[:-2]) & (m[1:-1] <= m[2:])) + 1
    loc = np.union1d(loc, [0, int(np.argmin(m))])
    best_w, best_m = float(w[int(np.argmin(m))]), float(np.min(m))
    for k in loc[np.argsort(m[loc])[:6]]:
        a, b = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
        res = minimize_scalar(lambda x: float(margin_curve(box, law, beta, np.array([x]))[0][0]),
                              bounds=(a, b), method="bounded", options={"xatol": 1e-9})
        if res.fun < best_m:
            best_w, best_m = float(res.x), float(res.fun)
    if best_m > 1:
        return StandInCertificate("robustly stable", (best_m, best_m), best_w)
    return StandInCertificate("unstable", (best_m, best_m), best_w, witness=_witness(box, best_m))


def _witness(box: ParameterBox, scale: float) -> Witness:
    """The certificate's witness: the point is named only at the nominal one (scale 0);
    elsewhere the sweep knows the scale at which the value set reaches 0, not the point (no
    params)."""
    params = {n: float(box.plant.coefficients[n]) for n in box.names} if scale == 0.0 else {}
    return Witness(params=params, scale=scale, proved=False)


@dataclass
class StandInDecay:
    lower: float
    upper: float


def robust_decay_rate(box, law, rigorous=False, hi=None):
    """Stand-in: bisection on beta of the stand-in margin verdict."""
    lo_b = -5.0
    if robust_stability_margin(box, law, beta=lo_b).robust is False:
        return StandInDecay(-math.inf, lo_b)
    hi_b = 0.9 / max(law.filter.time_constants) if law.filter is not None else 50.0
    if hi is not None:
        hi_b = hi
    if robust_stability_margin(box, law, beta=hi_b).robust:
        return StandInDecay(hi_b, math.inf)
    for _ in range(30):
        mid = 0.5 * (lo_b + hi_b)
        if robust_stability_margin(box, law, beta=mid).robust:
            lo_b = mid
        else:
            hi_b = mid
    return StandInDecay(lo_b, hi_b)
