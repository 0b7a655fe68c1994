"""The streaming controller: ``u = ctrl.step(y)``, O(1) work per sample.

Bad-sample policy
-----------------
A sample is *bad* when it is NaN or ±inf, or finite but outside the sensor
range ``[y_min, y_max]`` of the :class:`SamplePolicy`.  The filter (or
observer) input for a bad sample is, by ``on_bad``:

* ``"estimate"`` (default): the controller's own current estimate of ``y``,
  ``E x_k`` — the filter output ``yhat`` (the filter then coasts on its own
  output instead of jumping to a noisy held sample; with the paper's
  delayed differences a held raw sample would be a step amplified by
  ``1/h^3``), or the observer's ``ybar0`` (it then extrapolates with its
  model).  A design without state (differences without filter) holds instead;
* ``"hold"``: the last valid sample (0 before the first one).

With ``out_of_range="clip"`` a finite out-of-range sample is clipped to the
range instead (and becomes the last valid one).  Flags: ``FLAG_NONFINITE``,
``FLAG_OUT_OF_RANGE``.  Every bad sample increments ``bad_count``;
``consecutive_bad`` counts the current run, and reaching
``max_consecutive_bad`` (if set) raises ``FLAG_SENSOR_FAULT`` (the controller
keeps running on the substitute; what to do about a lost sensor is the
application's decision).

The output is clamped to ``[u_min, u_max]`` (``FLAG_CLAMPED``), and the
clamped value is what the injected observer sees.  A non-finite ``u`` (only
possible once the state has overflowed) is replaced by 0 clipped to the
limits (``FLAG_OUTPUT_INVALID``): ``step`` never returns NaN.

Start
-----
``start="zero"`` (default): the states and the ring buffer start at 0, so a
plant that starts away from 0 looks to the delayed differences like a step at
the first sample.  ``start="hold"``: the first :meth:`DiscreteController.step`
first sets every state to its rest value for a constant input equal to that
sample's filter input ``v`` (the sanitised sample) and every ring-buffer entry
to the buffered signal's value there
(:func:`quietloop._model._control.controller_hold_state`: the filter at ``xi = v``,
every delayed difference 0; an observer's estimate of ``y`` at ``v`` with its
derivatives 0), then computes ``u`` as usual.  A bad first sample starts from
its substitute, 0 (the zero start).  :meth:`~DiscreteController.reset` returns
to "not started".

The exported C code (:mod:`quietloop.deploy._codegen`) implements exactly the
same steps in the same floating-point order, so with ``double`` it reproduces
this class bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import ParameterError, ShapeError, invalid
from .._lib import positive_int, real_number, reject_bool
from .._model import OutputFeedback, check_start, controller_hold_state
from ._law import HOLD_CONVENTION, ControllerCoefficients, discretize_law

__all__ = [
    "FLAG_CLAMPED",
    "FLAG_NONFINITE",
    "FLAG_OUTPUT_INVALID",
    "FLAG_OUT_OF_RANGE",
    "FLAG_SENSOR_FAULT",
    "STATE_FORMAT",
    "DiscreteController",
    "SamplePolicy",
]

#: the sample was NaN or infinite (the held sample was used)
FLAG_NONFINITE = 1
#: the sample was outside [y_min, y_max] (held or clipped)
FLAG_OUT_OF_RANGE = 2
#: u was clamped to [u_min, u_max]
FLAG_CLAMPED = 4
#: u was not finite and was replaced
FLAG_OUTPUT_INVALID = 8
#: at least max_consecutive_bad bad samples in a row
FLAG_SENSOR_FAULT = 16

STATE_FORMAT = "quietloop.deploy.state/1"


def _limit(name: str, value: Any, default: float) -> float:
    if value is None:
        return default
    out = real_number(name, value, "give a float, or None for no limit", allow_inf=True)
    if math.isnan(out):
        raise ParameterError(invalid(name, value, "is NaN", "give a number, or None for no limit"))
    return out


@dataclass(frozen=True)
class SamplePolicy:
    """What the controller does with bad samples, and the output clamp.

    Parameters
    ----------
    y_min, y_max : float, optional
        Sensor range; finite samples outside it are bad (default: none).
    on_bad : {"estimate", "hold"}, optional
        Feed the filter the controller's own estimate of ``y`` (default) or
        the last valid sample in place of a bad one.
    out_of_range : {"bad", "clip"}, optional
        Treat out-of-range samples as bad (default) or clip them to the range.
    u_min, u_max : float, optional
        Output clamp (default: none).
    max_consecutive_bad : int, optional
        Raise ``FLAG_SENSOR_FAULT`` after this many bad samples in a row
        (default: never).

    Raises
    ------
    ParameterError
        For ``y_min >= y_max``, ``u_min >= u_max``, an unknown mode or a
        ``max_consecutive_bad < 1``.
    """

    y_min: float = -math.inf
    y_max: float = math.inf
    on_bad: str = "estimate"
    out_of_range: str = "bad"
    u_min: float = -math.inf
    u_max: float = math.inf
    max_consecutive_bad: int | None = None

    def __post_init__(self) -> None:
        for lo, hi, deflo, defhi in (("y_min", "y_max", -math.inf, math.inf),
                                     ("u_min", "u_max", -math.inf, math.inf)):
            a = _limit(lo, getattr(self, lo), deflo)
            b = _limit(hi, getattr(self, hi), defhi)
            if not a < b:
                raise ParameterError(invalid(f"{lo}, {hi}", (a, b), f"needs {lo} < {hi}",
                                             "give the lower limit first"))
            object.__setattr__(self, lo, a)
            object.__setattr__(self, hi, b)
        if self.on_bad not in ("estimate", "hold"):
            raise ParameterError(invalid("on_bad", self.on_bad, "is not a known policy",
                                         'use "estimate" or "hold"'))
        if self.out_of_range not in ("bad", "clip"):
            raise ParameterError(invalid("out_of_range", self.out_of_range, "is not a known mode",
                                         'use "bad" or "clip"'))
        m = self.max_consecutive_bad
        if m is not None:
            m = positive_int("max_consecutive_bad", m, "give e.g. 100, or None")
        object.__setattr__(self, "max_consecutive_bad", m)

    @property
    def has_range(self) -> bool:
        """True when a sensor range is set."""
        return math.isfinite(self.y_min) or math.isfinite(self.y_max)

    @property
    def has_clamp(self) -> bool:
        """True when an output clamp is set."""
        return math.isfinite(self.u_min) or math.isfinite(self.u_max)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (infinite limits as None)."""
        def f(v: float) -> float | None:
            return v if math.isfinite(v) else None
        return {"y_min": f(self.y_min), "y_max": f(self.y_max), "on_bad": self.on_bad,
                "out_of_range": self.out_of_range,
                "u_min": f(self.u_min), "u_max": f(self.u_max),
                "max_consecutive_bad": self.max_consecutive_bad}


def _nonzero_rows(M: np.ndarray) -> tuple[tuple[tuple[int, float], ...], ...]:
    return tuple(tuple((j, float(c)) for j, c in enumerate(row) if c != 0.0) for row in M)


class DiscreteController:
    """A design sampled at ``Ts``, run one sample at a time.

    Parameters
    ----------
    law : OutputFeedback
        Any design (filter + delayed differences, or the observers (43)/(44)).
    ts : float
        Sample time in seconds; must divide the difference step ``h``.
    policy : SamplePolicy, optional
        Bad-sample handling and output clamp (default: NaN/inf held, no range,
        no clamp).
    warn : bool, optional
        Warn when the sampled controller alone is unstable (see
        :func:`~quietloop.deploy._law.discretize_law`).
    start : {"zero", "hold"}, optional
        The initial history: zero (default), or initialised from the first sample (see
        the module docstring).

    Attributes
    ----------
    coefficients : ControllerCoefficients
        Every number used (shared with the C export).
    policy : SamplePolicy
    flags : int
        Flags of the last step (``FLAG_*`` bits).
    bad_count : int
        Bad samples since the last reset.
    consecutive_bad : int
        Length of the current run of bad samples.
    steps : int
        Samples processed since the last reset.
    start : str
        ``"zero"`` or ``"hold"``.
    hold_x, hold_s : ndarray or None
        For the hold start: the states and the buffered signals per unit first sample
        (None for the zero start).

    Notes
    -----
    The coefficients are immutable; the run-time state (filter/observer
    states, ring buffer, held sample, counters) is what :meth:`step` changes,
    :meth:`reset` clears and :meth:`export_state` / :meth:`import_state` move.
    Timing convention: see :data:`~quietloop.deploy._law.HOLD_CONVENTION`.
    """

    hold = HOLD_CONVENTION

    def __init__(self, law: OutputFeedback, ts: float, policy: SamplePolicy | None = None,
                 warn: bool = True, start: str = "zero") -> None:
        if policy is None:
            policy = SamplePolicy()
        if not isinstance(policy, SamplePolicy):
            raise ParameterError(invalid("policy", type(policy).__name__, "is not a SamplePolicy",
                                         "pass quietloop.deploy.SamplePolicy(...)"))
        self.law = law
        self.policy = policy
        self.coefficients: ControllerCoefficients = discretize_law(law, ts, warn=warn)
        c = self.coefficients
        self._phi = _nonzero_rows(c.Phi)
        self._gy = tuple(float(v) for v in c.Gy)
        self._gu = tuple(float(v) for v in c.Gu)
        self._c1 = _nonzero_rows(c.C1[None, :])[0]
        self._c2 = _nonzero_rows(c.C2)
        self._d21 = tuple(float(v) for v in c.D21)
        self._e = _nonzero_rows(c.E[None, :])[0] if self.uses_estimate else ()
        self._delays = tuple((int(m), int(g), float(w))
                             for m, g, w in zip(c.lags, c.signal, c.D12, strict=True))
        self.start = check_start(start)
        self.hold_x: np.ndarray | None = None
        self.hold_s: np.ndarray | None = None
        if self.start == "hold":
            rest = controller_hold_state(law)
            hx = np.array([rest[name] for name in c.states], dtype=float)
            hs = c.C2 @ hx + c.D21 if c.n_signals else np.zeros(0)
            hx.setflags(write=False)
            hs.setflags(write=False)
            self.hold_x, self.hold_s = hx, hs
        self.reset()


    # ------------------------------------------------------------------ sizes
    @property
    def ts(self) -> float:
        """Sample time in seconds."""
        return self.coefficients.ts

    @property
    def state_size(self) -> int:
        """Number of real numbers in the run-time state (states, buffer, held sample)."""
        c = self.coefficients
        return c.n_states + c.buffer_len * c.n_signals + 1

    @property
    def state_bytes(self) -> int:
        """Bytes of run-time state in double precision (reals + 8-byte counters/head/flag)."""
        return 8 * self.state_size + (4 if self.start == "hold" else 3) * 8

    def __repr__(self) -> str:
        c = self.coefficients
        return (f"DiscreteController(ts={c.ts:g}, states={c.n_states}, buffer={c.buffer_len}x"
                f"{c.n_signals}, estimator={c.description['estimator']['type']!r}, "
                f"start={self.start!r})")

    # ---------------------------------------------------------------- running
    def reset(self) -> None:
        """Return to the initial state: zero states, zero history, counters cleared, not started.

        With ``start="hold"`` the next :meth:`step` initialises from its sample again.
        """
        c = self.coefficients
        self._x = [0.0] * c.n_states
        self._buf = [0.0] * (c.buffer_len * c.n_signals)
        self._head = 0
        self._last = 0.0
        self.flags = 0
        self.bad_count = 0
        self.consecutive_bad = 0
        self.steps = 0
        self._started = False

    @property
    def uses_estimate(self) -> bool:
        """True when bad samples are replaced by the state's estimate of ``y``."""
        return self.policy.on_bad == "estimate" and self.coefficients.has_estimate

    def _substitute(self) -> float:
        if not self._e:
            return self._last
        x, v = self._x, 0.0
        for j, w in self._e:
            v += w * x[j]
        return v

    def _sanitise(self, y: float) -> tuple[float, int]:
        p = self.policy
        if not math.isfinite(y):
            return self._substitute(), FLAG_NONFINITE
        if y < p.y_min or y > p.y_max:
            if p.out_of_range == "bad":
                return self._substitute(), FLAG_OUT_OF_RANGE
            y = p.y_min if y < p.y_min else p.y_max
            self._last = y
            return y, FLAG_OUT_OF_RANGE
        self._last = y
        return y, 0

    def step(self, y: float) -> float:
        """Process one sample ``y_k`` and return ``u_k`` (to apply on ``[t_k, t_k + Ts)``).

        Parameters
        ----------
        y : float
            The measurement; NaN, ±inf and out-of-range values follow the policy.

        Returns
        -------
        float
            Always finite.
        """
        if type(y) is not float:  # the per-sample fast path: a float needs no check
            if isinstance(y, bool | np.bool_ | str | bytes):
                raise ParameterError(invalid("y", y, "is not a number (a bool or a string)",
                                             "pass a float sample"))
            try:
                y = float(y)
            except (TypeError, ValueError) as exc:
                raise ParameterError(invalid("y", y, "is not a number",
                                             "pass a float sample")) from exc
        v, flags = self._sanitise(y)
        p = self.policy
        if flags:
            self.bad_count += 1
            self.consecutive_bad += 1
            if p.max_consecutive_bad is not None and self.consecutive_bad >= p.max_consecutive_bad:
                flags |= FLAG_SENSOR_FAULT
        else:
            self.consecutive_bad = 0
        if not self._started:
            self._begin(v)
        x, buf, ns = self._x, self._buf, self.coefficients.n_signals
        u = self.coefficients.D11 * v
        for j, w in self._c1:
            u += w * x[j]
        if buf:
            head, L = self._head, len(buf) // ns
            for lag, g, w in self._delays:
                idx = head - lag
                if idx < 0:
                    idx += L
                u += w * buf[idx * ns + g]
        if not math.isfinite(u):
            u = min(max(0.0, p.u_min), p.u_max)
            flags |= FLAG_OUTPUT_INVALID
        elif u < p.u_min:
            u, flags = p.u_min, flags | FLAG_CLAMPED
        elif u > p.u_max:
            u, flags = p.u_max, flags | FLAG_CLAMPED
        if buf:
            for g, row in enumerate(self._c2):
                s = self._d21[g] * v
                for j, w in row:
                    s += w * x[j]
                buf[head * ns + g] = s
            head += 1
            self._head = 0 if head == L else head
        if x:
            gy, gu, inject = self._gy, self._gu, self.coefficients.injects_u
            new = []
            for i, row in enumerate(self._phi):
                acc = gy[i] * v
                if inject:
                    acc += gu[i] * u
                for j, w in row:
                    acc += w * x[j]
                new.append(acc)
            self._x = new
        self.flags = flags
        self.steps += 1
        return u

    @property
    def started(self) -> bool:
        """True once a sample has been processed since construction or :meth:`reset`."""
        return self._started

    def _begin(self, v: float) -> None:
        """The first sample: for the hold start, the states and history at rest on ``v``."""
        self._started = True
        if self.hold_x is None or self.hold_s is None:
            return
        self._x = [float(w) * v for w in self.hold_x]
        self._buf = [float(w) * v for _ in range(self.coefficients.buffer_len) for w in self.hold_s]

    def run(self, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Step through a sequence of samples.

        Parameters
        ----------
        y : array_like, shape (N,)

        Returns
        -------
        u : ndarray (N,)
        flags : ndarray of int (N,)
        """
        reject_bool("y", y, "pass float samples")
        try:
            ys = np.asarray(y, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ParameterError(invalid("y", y, "is not a sequence of numbers",
                                         "pass float samples")) from exc
        u = np.empty(ys.size)
        fl = np.empty(ys.size, dtype=np.int64)
        step = self.step
        for k, yk in enumerate(ys.tolist()):
            u[k] = step(yk)
            fl[k] = self.flags
        return u, fl

    # ------------------------------------------------------------ state I/O
    def export_state(self) -> dict[str, Any]:
        """The run-time state as a plain JSON-able dict.

        Returns
        -------
        dict
            ``format``, ``fingerprint`` (of the coefficients and policy),
            ``ts``, ``x`` (states), ``history`` (``history[l-1][g]`` =
            ``s_g(k - l)``, l = 1..buffer_len), ``last_valid``, ``bad_count``,
            ``consecutive_bad``, ``steps``, ``start`` and ``started`` (whether the first
            sample has been processed).  Floats survive ``json`` exactly.
        """
        c = self.coefficients
        ns, L = c.n_signals, c.buffer_len
        hist = []
        for lag in range(1, L + 1):
            idx = (self._head - lag) % L
            hist.append(self._buf[idx * ns: (idx + 1) * ns])
        return {"format": STATE_FORMAT, "fingerprint": self.fingerprint(), "ts": c.ts,
                "x": list(self._x), "history": hist, "last_valid": self._last,
                "bad_count": self.bad_count, "consecutive_bad": self.consecutive_bad,
                "steps": self.steps, "start": self.start, "started": self._started}

    def fingerprint(self) -> str:
        """Fingerprint of the coefficients, the policy and the start.

        ``"<coefficients>:<policy>"``, with ``":hold"`` appended for the hold start (the zero
        start's fingerprint is the one it always had).
        """
        pol = json.dumps(self.policy.describe(), sort_keys=True).encode()
        out = f"{self.coefficients.fingerprint()}:{hashlib.sha256(pol).hexdigest()[:8]}"
        return out + (":hold" if self.start == "hold" else "")

    def import_state(self, state: dict[str, Any] | str) -> None:
        """Continue from an exported state (a dict, or its JSON text).

        Parameters
        ----------
        state : dict or str
            What :meth:`export_state` returned (possibly through JSON).

        Raises
        ------
        ParameterError
            If the state comes from another controller (fingerprint), has the
            wrong sizes (``ShapeError``) or non-finite values.
        """
        if isinstance(state, str):
            try:
                state = json.loads(state)
            except json.JSONDecodeError as exc:
                raise ParameterError(invalid("state", state[:40], f"is not valid JSON ({exc})",
                                             "pass export_state() or its json.dumps text")) from exc
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ParameterError(invalid("state.format", getattr(state, "get", lambda k: None)(
                "format"), "is not a quietloop controller state", f'pass a dict with format '
                f'"{STATE_FORMAT}" from export_state()'))
        if state.get("fingerprint") != self.fingerprint():
            raise ParameterError(invalid(
                "state.fingerprint", state.get("fingerprint"), "belongs to another controller "
                f"(this one is {self.fingerprint()!r}: other coefficients, Ts, policy or start)",
                "import into a controller built from the same design, Ts, policy and start"))
        c = self.coefficients
        x = np.asarray(state.get("x", []), dtype=float).reshape(-1)
        hist = np.asarray(state.get("history", []), dtype=float).reshape(-1, c.n_signals or 1)
        if x.size != c.n_states or hist.shape[0] != c.buffer_len:
            raise ShapeError(
                f"state has {x.size} state(s) and {hist.shape[0]} history row(s); this controller "
                f"has {c.n_states} and {c.buffer_len}. Fix: pass an unmodified export_state().")
        last = float(state.get("last_valid", 0.0))
        started = state.get("started", int(state.get("steps", 0)) > 0)
        if not isinstance(started, bool):
            raise ParameterError(invalid("state.started", started, "is not a bool",
                                         "pass an unmodified export_state()"))
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(hist)) and math.isfinite(last)):
            raise ParameterError(invalid("state", "non-finite values", "must be finite",
                                         "pass a state exported from a healthy controller"))
        self._x = x.tolist()
        # logical order (lag 1 first) -> ring with head 0, where lag l sits at index (-l) mod L
        L = c.buffer_len
        ring = hist[(-np.arange(L) - 1) % L] if L else hist
        self._buf = ring[:, : c.n_signals].reshape(-1).tolist()
        self._head = 0
        self._last = last
        self.bad_count = int(state.get("bad_count", 0))
        self.consecutive_bad = int(state.get("consecutive_bad", 0))
        self.steps = int(state.get("steps", 0))
        self._started = started
        self.flags = 0

