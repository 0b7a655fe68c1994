"""The static control law (20)/(23) and the closed loop it makes with a plant.

``u = -alpha sum_i d_i ybar^(i)`` with ``D(lambda) = sum_i d_i lambda^i``
Hurwitz.  With the delayed differences (22) the loop becomes the linear delay
system (32); with an observer it is an ordinary LTI system.  Either way
:func:`closed_loop` returns one :class:`~quietloop._systems._systems.DelaySystem` with
inputs ``w`` (measurement noise) and ``f`` (disturbance) and outputs

* ``z0 .. z{g-1}``: the plant output and its derivatives (g = relative degree),
* ``ybar0 .. ybar{g-1}``: their estimates,
* ``e0 .. e{g-1}``: the errors ``e_i = z_i - ybar_i`` of Table 1,
* ``u``, ``y`` (measured) and, with a filter, ``yhat``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._errors import ParameterError, invalid
from .._lib import positive, real_vector, require_hurwitz
from .._systems import DelaySystem, interconnect
from ..estimators import Estimator, estimate_names
from ._filters import LowPassCascade
from ._plant import Plant

__all__ = [
    "START_MODES",
    "OutputFeedback",
    "check_start",
    "closed_loop",
    "closed_loop_hold",
    "closed_loop_state",
    "controller_hold_state",
    "ideal_polynomial",
    "summary_outputs",
]

#: the controller's initial history: ``"zero"`` (states and delayed samples 0, the paper's)
#: or ``"hold"`` (everything at its steady state for the first measurement, held constant)
START_MODES = ("zero", "hold")


def summary_outputs(order: int) -> list[str]:
    """The loop outputs every summary reports: ``z0..``, ``e0..`` (``order`` each), then ``u``.

    Parameters
    ----------
    order : int
        The relative degree gamma (the law's order).

    Returns
    -------
    list of str
        ``["z0", ..., "e0", ..., "u"]``, names of :func:`closed_loop`'s outputs.
    """
    return [f"z{i}" for i in range(order)] + [f"e{i}" for i in range(order)] + ["u"]


@dataclass(frozen=True)
class OutputFeedback:
    """Control law (20): ``u = -alpha sum_{i<g} d_i ybar^(i)``.

    Parameters
    ----------
    alpha : float
        Gain, > 0.
    d : sequence of float
        ``d_0 .. d_{g-1}`` (ascending powers of ``D(lambda)``), ``D`` Hurwitz.
    estimator : Estimator
        Source of ``ybar^(i)``; its ``order`` must equal ``len(d)``.
    filter : LowPassCascade, optional
        Filter (3) between the measurement and the estimator; ``None`` feeds
        ``y`` to the estimator directly (as (43) and (44) do in the paper).

    Raises
    ------
    ParameterError
        If ``alpha <= 0``, ``D`` is not Hurwitz, or the estimator order differs
        from ``len(d)``.
    """

    alpha: float
    d: tuple[float, ...]
    estimator: Estimator
    filter: LowPassCascade | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", positive("alpha", self.alpha, "use a gain > 0, e.g. 7"))
        d = real_vector("d", self.d)
        if d.size < 1:
            raise ParameterError(invalid("d", list(self.d), "is empty",
                                         "give d_0..d_{gamma-1}, one per derivative"))
        require_hurwitz("d", d[::-1].tolist(), "D(lambda) = d_{g-1} lambda^{g-1} + ... + d_0",
                        shown=self.d)
        object.__setattr__(self, "d", tuple(float(x) for x in d))
        if not isinstance(self.estimator, Estimator):
            raise ParameterError(invalid("estimator", type(self.estimator).__name__,
                                         "is not an Estimator",
                                         "pass DelayedDifferences, HighGainObserver, ..."))
        if self.estimator.order != d.size:
            raise ParameterError(
                f"estimator order {self.estimator.order} does not match len(d) = {d.size}: the "
                "law needs one estimate per coefficient of D. Fix: build the estimator with "
                f"order={d.size} (the plant's relative degree)."
            )
        est = self.estimator.system()
        weight = max([1.0, *(float(np.max(np.abs(M))) for M in (est.D11, est.D12, est.B1, est.C1)
                             if M.size)])
        if not np.isfinite(self.alpha * float(np.max(np.abs(d))) * weight * 2.0**d.size):
            raise ParameterError(invalid(
                "d", self.d, f"with alpha={self.alpha:g} gives loop gains alpha d_i (times the "
                f"estimator's weights, up to {weight:.3g}) that overflow double precision",
                "scale alpha and d down (only alpha d matters; the paper uses alpha = 7 with "
                "d = (0.9, 1.5, 2, 0.5))"))
        if self.filter is not None and not isinstance(self.filter, LowPassCascade):
            raise ParameterError(invalid("filter", type(self.filter).__name__,
                                         "is not a LowPassCascade", "pass LowPassCascade or None"))

    @property
    def order(self) -> int:
        """Number of derivatives used, the relative degree it is designed for."""
        return len(self.d)

    def blocks(self) -> list[DelaySystem]:
        """The controller's blocks: the law's gain, the filter (if any) and the estimator.

        Joined by signal name they map the measurement ``y`` to ``u``; without a
        filter the estimator reads ``y`` directly.

        Returns
        -------
        list of DelaySystem
        """
        out = [self.gain_block()]
        est = self.estimator.system("estimator")
        if self.filter is not None:
            out.append(self.filter.system("filter"))
        else:
            est = est.with_names(inputs={"yhat": "y"})
        return [*out, est]

    def gain_block(self) -> DelaySystem:
        """The static map ``ybar -> u``."""
        return DelaySystem.gain(-self.alpha * np.asarray(self.d)[None, :],
                                inputs=estimate_names(self.order), outputs=["u"], name="law")


def check_start(value: object, name: str = "start") -> str:
    """Return ``value`` if it is one of :data:`START_MODES`, else raise.

    Parameters
    ----------
    value : str
        The start mode.
    name : str, optional
        The key to name in the message.

    Raises
    ------
    ParameterError
        For anything but ``"zero"`` or ``"hold"``.
    """
    if not isinstance(value, str) or value not in START_MODES:
        raise ParameterError(invalid(name, value, "is not a known start of the controller",
                                     'use "zero" (states and history 0, the default) or "hold" '
                                     "(initialised from the first measurement)"))
    return value


def controller_hold_state(law: OutputFeedback) -> dict[str, float]:
    """The controller's states at rest for a constant measurement ``y = 1``: the hold start.

    The controller (filter (3), then the estimator) is a retarded system
    ``x' = A x + B1 v + B2 s(t - tau)``, ``s = C2 x + D21 v``.  For a constant input that
    has always been there, every delayed signal equals its present value, so the rest
    point solves ``(A + B2 C2) x = -(B1 + B2 D21) v``.  For the filter this is
    ``xi = -G^{-1} B y0`` (every ``xi_j = y0``: unit DC gain), the delayed differences then
    read a constant ``yhat = y0`` (every difference 0).  For the observers (43)/(44) it is
    the estimate ``ybar0 = y0`` with every derivative 0, the injected input of (44) taken
    as 0 (the consistent choice: the rest point of the observer on its own; the applied
    ``u`` then moves it from the first sample on).  The start scales linearly: the states
    for a first measurement ``y0`` are ``y0`` times these.

    Parameters
    ----------
    law : OutputFeedback

    Returns
    -------
    dict of str to float
        State name (``filter.xi1``, ``estimator.xi1``, ..., as in :func:`closed_loop`) to
        its value per unit ``y0``; empty for a controller without state.

    Raises
    ------
    ParameterError
        If the controller has no unique rest point (a singular ``A + B2 C2``).
    """
    est = law.estimator.system("estimator")
    if law.filter is None:
        blocks = [est.with_names(inputs={"yhat": "y"})]
    else:
        blocks = [law.filter.system("filter"), est]
    inputs = ["y", "u"] if law.estimator.uses_input else ["y"]
    sys = interconnect(blocks, inputs=inputs, name="controller")
    if sys.n_states == 0:
        return {}
    A = sys.A + sys.B2 @ sys.C2 if sys.n_delays else sys.A
    b = sys.B1[:, 0] + (sys.B2 @ sys.D21[:, 0] if sys.n_delays else 0.0)
    try:
        x = np.linalg.solve(A, -b)
    except np.linalg.LinAlgError:
        x = np.full(sys.n_states, np.nan)
    if not np.all(np.isfinite(x)):
        raise ParameterError(invalid("start", "hold", "needs the controller's rest point for a "
                                     "constant measurement, and this controller has none (its "
                                     "state matrix is singular)", 'use start = "zero"'))
    return dict(zip(sys.states, x.tolist(), strict=True))


def ideal_polynomial(plant: Plant, law: OutputFeedback) -> np.ndarray:
    """Coefficients (descending) of ``F(lambda) = Q + alpha k R D``, the loop with exact derivatives.

    Parameters
    ----------
    plant : Plant
        Supplies Q, R and k.
    law : OutputFeedback
        Supplies alpha and d.
    """
    D = np.asarray(law.d)[::-1]
    return np.polyadd(np.asarray(plant.Q), law.alpha * plant.k * np.polymul(plant.R, D))


def closed_loop(plant: Plant, law: OutputFeedback, name: str = "loop") -> DelaySystem:
    """Join plant, sensor, filter, estimator and law into one delay system.

    Parameters
    ----------
    plant : Plant
    law : OutputFeedback
    name : str, optional

    Returns
    -------
    DelaySystem
        Inputs ``["w", "f"]``; outputs as listed in the module docstring;
        states prefixed ``plant.``, ``filter.``, ``estimator.``.

    Raises
    ------
    ParameterError
        If the law's order differs from the plant's relative degree.
    """
    g = plant.gamma
    if law.order != g:
        raise ParameterError(
            f"the control law uses {law.order} derivative(s) (estimator order {law.order}) but "
            f"the plant's relative degree is gamma = {g}. Fix: build d and the estimator with "
            f"{g} entries/order {g}."
        )
    z = [f"z{i}" for i in range(g)]
    ybar = estimate_names(g)
    blocks = [
        plant.realization("plant").select(outputs=z),
        DelaySystem.gain([[1.0, 1.0]], inputs=["z0", "w"], outputs=["y"], name="sensor"),
        DelaySystem.gain(np.hstack([np.eye(g), -np.eye(g)]), inputs=z + ybar,
                         outputs=[f"e{i}" for i in range(g)], name="error"),
        *law.blocks(),
    ]
    outputs = z + ybar + [f"e{i}" for i in range(g)] + ["u", "y"]
    if law.filter is not None:
        outputs.append("yhat")
    return interconnect(blocks, inputs=["w", "f"], outputs=outputs, name=name)


def closed_loop_state(loop: DelaySystem, plant: Plant, z_derivatives: list[float]) -> np.ndarray:
    """Initial state of :func:`closed_loop` with the plant at given ``z, z', ...`` and all
    filter/estimator states at zero.

    Parameters
    ----------
    loop : DelaySystem
        Result of :func:`closed_loop`.
    plant : Plant
    z_derivatives : list of float
        ``z(0), z'(0), ...`` (at most ``n`` values, the rest zero).

    Returns
    -------
    ndarray
    """
    x = np.zeros(loop.n_states)
    x_plant = plant.initial_state(z_derivatives)
    names = plant.realization("plant").states
    for i, st in enumerate(names):
        x[loop.states.index(f"plant.{st}")] = x_plant[i]
    return x


def closed_loop_hold(loop: DelaySystem, law: OutputFeedback, x0: np.ndarray,
                     inputs0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hold start of :func:`closed_loop`: the controller at rest on the first measurement.

    The measurement at t = 0 is ``y0 = z(0) + w(0)`` (the loop's output ``y`` at ``x0``);
    the filter and estimator states are ``y0`` times :func:`controller_hold_state`, and the
    delay channels' history for t < 0 is their value at t = 0 with that state, held
    constant: a controller that has seen ``y0`` for ever, so every delayed difference is 0
    at the start.

    Parameters
    ----------
    loop : DelaySystem
        Result of :func:`closed_loop` (inputs ``w``, ``f``).
    law : OutputFeedback
        Its controller.
    x0 : ndarray
        The plant's initial state in the loop's states (:func:`closed_loop_state`).
    inputs0 : ndarray (2,)
        ``w(0), f(0)``.

    Returns
    -------
    x : ndarray
        ``x0`` with the controller's states set.
    history : ndarray (q,)
        The constant history of each delay channel (empty without delays).
    """
    x = np.array(x0, dtype=float)
    inputs0 = np.asarray(inputs0, dtype=float)
    iy = loop.outputs.index("y")
    y0 = float(loop.C1[iy] @ x + loop.D11[iy] @ inputs0)
    for st, v in controller_hold_state(law).items():
        x[loop.states.index(st)] = v * y0
    history = loop.C2 @ x + loop.D21 @ inputs0 if loop.n_delays else np.zeros(0)
    return x, history
