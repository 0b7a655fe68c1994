"""Linear systems with constant discrete delays, in internal-delay (LFT) form.

A :class:`DelaySystem` is

.. math::

    \\dot x(t) &= A x(t) + B_1 u(t) + B_2 v(t) \\\\
    y(t)       &= C_1 x(t) + D_{11} u(t) + D_{12} v(t) \\\\
    s(t)       &= C_2 x(t) + D_{21} u(t) + D_{22} v(t), \\qquad
    v_i(t) = s_i(t - \\tau_i),

the form used by MATLAB's ``delayss`` and ControlSystems.jl's
``DelayLtiSystem``.  It is closed under series, parallel and feedback
interconnection: joining two such systems gives another one, with the delay
channels of both.  An ordinary LTI system is the case with no delay channel.

Objects are immutable: every operation returns a new system.  Inputs, outputs
and states carry names, and :func:`interconnect` joins systems by matching an
input name with an output name, as python-control's ``interconnect`` does.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .._errors import DelayStructureError, ParameterError, ShapeError, invalid
from .._lib import reject_bool

__all__ = ["DelaySystem", "feedback", "interconnect", "series"]

_FREQ_CHUNK = 4096


def _matrix(value: Any, rows: int, cols: int, label: str) -> np.ndarray:
    """Return ``value`` as a read-only float (rows, cols) array, or zeros if None."""
    if value is None:
        out = np.zeros((rows, cols))
    else:
        out = _raw(value, label)
        if out.size == 0 and rows * cols == 0:
            out = out.reshape(rows, cols)
        if out.ndim == 1 and (rows == 1 or cols == 1) and out.size == rows * cols:
            out = out.reshape(rows, cols)
        if out.ndim == 0 and rows == 1 and cols == 1:
            out = out.reshape(1, 1)
        if out.shape != (rows, cols):
            raise ShapeError(
                f"{label} has shape {out.shape}, expected ({rows}, {cols}) from the other "
                f"matrices. Fix: give {label} {rows} row(s) and {cols} column(s)."
            )
        if not np.all(np.isfinite(out)):
            raise ParameterError(
                invalid(label, out, "contains NaN or infinity", "use finite coefficients")
            )
    out.setflags(write=False)
    return out


def _raw(value: Any, label: str) -> np.ndarray | None:
    if value is None:
        return None
    reject_bool(label, value, "pass real numbers")
    if isinstance(value, str | bytes):
        raise ShapeError(invalid(label, value, "is not a real numeric matrix", "pass numbers only"))
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(
            invalid(label, value, "is not a real numeric matrix", "pass numbers only")
        ) from exc
    return arr.reshape(1, 1) if arr.ndim == 0 else arr


def _first_size(
    candidates: Sequence[tuple[np.ndarray | None, int]], names: Sequence[str] | None
) -> int:
    """Size of a dimension from the first matrix that defines it, else from the names."""
    for arr, axis in candidates:
        if arr is not None and arr.ndim == 2:
            return arr.shape[axis]
    if names is None:
        return 0
    return 1 if isinstance(names, str) else len(names)


def _names(names: Sequence[str] | None, count: int, default: str, label: str) -> tuple[str, ...]:
    if names is None:
        return tuple(f"{default}{i}" for i in range(count))
    if isinstance(names, str):
        names = [names]
    names = tuple(str(n) for n in names)
    if len(names) != count:
        raise ShapeError(
            f"{label} has {len(names)} name(s) {names!r}, but the matrices define {count}. "
            f"Fix: give exactly {count} name(s)."
        )
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ParameterError(
            invalid(label, names, f"repeats the name(s) {dup}", "give each signal a unique name")
        )
    return names


class DelaySystem:
    """Immutable linear system with constant delays in internal-delay form.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B1 : array_like, shape (n, m)
        Input matrix of the external inputs ``u``.
    C1 : array_like, shape (p, n)
        Output matrix.
    D11 : array_like, shape (p, m), optional
        Direct feedthrough from ``u`` to ``y``; zeros when omitted.
    B2, C2, D12, D21, D22 : array_like, optional
        Matrices of the delay channels (``q`` channels): ``B2`` (n, q),
        ``C2`` (q, n), ``D12`` (p, q), ``D21`` (q, m), ``D22`` (q, q).
        Zeros when omitted.
    tau : sequence of float, optional
        Delays of the channels, in seconds, each > 0.  Its length sets ``q``.
    inputs, outputs, states : sequence of str, optional
        Signal names; defaults ``u0, u1, ...``, ``y0, ...``, ``x0, ...``.
    name : str, optional
        Name of the system, used to prefix state names in interconnections.

    Raises
    ------
    ShapeError
        If the matrices do not fit together or a name list has the wrong length.
    ParameterError
        If a delay is not a positive finite number or a matrix is not finite.

    Notes
    -----
    With ``n = 0`` the system is static (a gain, possibly with delays).
    """

    __slots__ = (
        "A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22",
        "inputs", "name", "outputs", "states", "tau",
    )

    def __init__(
        self,
        A: Any,
        B1: Any,
        C1: Any,
        D11: Any = None,
        *,
        B2: Any = None,
        C2: Any = None,
        D12: Any = None,
        D21: Any = None,
        D22: Any = None,
        tau: Sequence[float] = (),
        inputs: Sequence[str] | None = None,
        outputs: Sequence[str] | None = None,
        states: Sequence[str] | None = None,
        name: str = "sys",
    ) -> None:
        A_arr = _raw(A, "A")
        n = 0 if A_arr is None or A_arr.size == 0 else A_arr.shape[0]
        B1_arr, C1_arr, D11_arr = _raw(B1, "B1"), _raw(C1, "C1"), _raw(D11, "D11")
        if B1_arr is not None and B1_arr.ndim == 1 and n:
            B1_arr = B1_arr.reshape(n, -1)
        if C1_arr is not None and C1_arr.ndim == 1 and n:
            C1_arr = C1_arr.reshape(-1, n)
        D21_arr = _raw(D21, "D21")
        m = _first_size(
            [(B1_arr, 1) if n else (None, 1), (D11_arr, 1), (D21_arr, 1)], inputs
        )
        p = _first_size([(C1_arr, 0) if n else (None, 0), (D11_arr, 0)], outputs)
        if n == 0:
            B1_arr = C1_arr = None
        tau_arr = _raw(() if tau is None else tau, "tau").reshape(-1)
        q = tau_arr.size
        if q and (not np.all(np.isfinite(tau_arr)) or np.any(tau_arr <= 0)):
            raise ParameterError(
                invalid("tau", tau_arr.tolist(), "every delay must be finite and > 0",
                        "use positive delays (a zero delay is a direct feedthrough: put it in D)")
            )
        tau_arr.setflags(write=False)
        set_ = object.__setattr__
        set_(self, "A", _matrix(A_arr if n else None, n, n, "A"))
        set_(self, "B1", _matrix(B1_arr if n * m else None, n, m, "B1"))
        set_(self, "C1", _matrix(C1_arr if n * p else None, p, n, "C1"))
        set_(self, "D11", _matrix(D11_arr, p, m, "D11"))
        set_(self, "B2", _matrix(B2, n, q, "B2"))
        set_(self, "C2", _matrix(C2, q, n, "C2"))
        set_(self, "D12", _matrix(D12, p, q, "D12"))
        set_(self, "D21", _matrix(D21, q, m, "D21"))
        set_(self, "D22", _matrix(D22, q, q, "D22"))
        set_(self, "tau", tau_arr)
        set_(self, "inputs", _names(inputs, m, "u", "inputs"))
        set_(self, "outputs", _names(outputs, p, "y", "outputs"))
        set_(self, "states", _names(states, n, "x", "states"))
        set_(self, "name", str(name))

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError(f"DelaySystem is immutable; cannot set {key!r}. Build a new system.")

    def __reduce__(self) -> tuple:
        """Pickle by value (the immutable ``__setattr__`` would refuse the default restore)."""
        return (_restore, (tuple(getattr(self, k) for k in self.__slots__),))

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of external inputs ``m``."""
        return len(self.inputs)

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p``."""
        return len(self.outputs)

    @property
    def n_delays(self) -> int:
        """Number of delay channels ``q``."""
        return self.tau.size

    @property
    def is_delay_free(self) -> bool:
        """True when the system has no delay channel."""
        return self.n_delays == 0

    @property
    def is_retarded(self) -> bool:
        """True when ``D22 = 0``: the delay loop is a retarded delay equation."""
        return not np.any(self.D22)

    def __repr__(self) -> str:
        return (
            f"DelaySystem(name={self.name!r}, states={self.n_states}, inputs={list(self.inputs)}, "
            f"outputs={list(self.outputs)}, delays={self.tau.tolist()})"
        )

    # ------------------------------------------------------------- constructors
    @classmethod
    def gain(
        cls,
        D: Any,
        inputs: Sequence[str],
        outputs: Sequence[str],
        name: str = "gain",
    ) -> DelaySystem:
        """Static gain ``y = D u``.

        Parameters
        ----------
        D : array_like, shape (p, m)
            Gain matrix.
        inputs, outputs : sequence of str
            Names of the m inputs and p outputs.
        name : str, optional
            System name.

        Returns
        -------
        DelaySystem
            A system with no state and no delay.
        """
        inputs = [inputs] if isinstance(inputs, str) else list(inputs)
        outputs = [outputs] if isinstance(outputs, str) else list(outputs)
        D = np.asarray(D, dtype=float).reshape(len(outputs), len(inputs))
        return cls(np.zeros((0, 0)), None, None, D, inputs=inputs, outputs=outputs, name=name)

    @classmethod
    def delay(cls, tau: float, input: str, output: str, name: str = "delay") -> DelaySystem:
        """Pure delay ``y(t) = u(t - tau)``.

        Parameters
        ----------
        tau : float
            Delay in seconds, > 0.
        input, output : str
            Signal names.
        name : str, optional
            System name.

        Returns
        -------
        DelaySystem
        """
        return cls(
            np.zeros((0, 0)), None, None, np.zeros((1, 1)),
            D12=[[1.0]], D21=[[1.0]], tau=[tau], inputs=[input], outputs=[output], name=name,
        )

    # -------------------------------------------------------------- renaming
    def with_names(
        self,
        inputs: Mapping[str, str] | None = None,
        outputs: Mapping[str, str] | None = None,
        states: Mapping[str, str] | None = None,
        name: str | None = None,
    ) -> DelaySystem:
        """Return a copy with some signals renamed.

        Parameters
        ----------
        inputs, outputs, states : mapping of str to str, optional
            ``{old: new}`` for the names to change.
        name : str, optional
            New system name.

        Returns
        -------
        DelaySystem

        Raises
        ------
        ParameterError
            If an old name does not exist.
        """
        def ren(current: tuple[str, ...], mapping: Mapping[str, str] | None, label: str):
            if not mapping:
                return current
            unknown = [k for k in mapping if k not in current]
            if unknown:
                raise ParameterError(
                    invalid(label, unknown, f"not among {list(current)}", "rename existing names")
                )
            return tuple(mapping.get(c, c) for c in current)

        return self._replace(
            inputs=ren(self.inputs, inputs, "inputs"),
            outputs=ren(self.outputs, outputs, "outputs"),
            states=ren(self.states, states, "states"),
            name=self.name if name is None else name,
        )

    def _replace(self, **changes: Any) -> DelaySystem:
        kw = dict(
            B2=self.B2, C2=self.C2, D12=self.D12, D21=self.D21, D22=self.D22, tau=self.tau,
            inputs=self.inputs, outputs=self.outputs, states=self.states, name=self.name,
        )
        mats = dict(A=self.A, B1=self.B1, C1=self.C1, D11=self.D11)
        for key, val in changes.items():
            (mats if key in mats else kw)[key] = val
        return DelaySystem(mats["A"], mats["B1"], mats["C1"], mats["D11"], **kw)

    def select(
        self, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None
    ) -> DelaySystem:
        """Keep only some inputs and outputs, in the given order.

        Parameters
        ----------
        inputs, outputs : sequence of str, optional
            Names to keep (all when omitted).

        Returns
        -------
        DelaySystem
        """
        ii = _indices(self.inputs, inputs, "inputs")
        oo = _indices(self.outputs, outputs, "outputs")
        return self._replace(
            B1=self.B1[:, ii], C1=self.C1[oo, :], D11=self.D11[np.ix_(oo, ii)],
            D12=self.D12[oo, :], D21=self.D21[:, ii],
            inputs=[self.inputs[i] for i in ii], outputs=[self.outputs[o] for o in oo],
        )

    # ------------------------------------------------------ delay structure
    def require_retarded(self, purpose: str = "this engine") -> None:
        """Raise unless ``D22 = 0`` (the delay loop is retarded).

        Parameters
        ----------
        purpose : str
            What needs it, for the message.

        Raises
        ------
        DelayStructureError
            If ``D22`` has a nonzero entry.
        """
        if not self.is_retarded:
            i, j = np.argwhere(self.D22)[0]
            raise DelayStructureError(
                f"{purpose} needs a retarded delay loop (D22 = 0), but system {self.name!r} "
                f"has D22[{i},{j}] = {self.D22[i, j]:g}: a delayed signal feeds another delay "
                "without passing through a state. Fix: realise chained delays as parallel "
                "channels with summed delays (v = s(t - tau1 - tau2)), or put a state between them."
            )

    def merged_delays(self) -> DelaySystem:
        """Return an equivalent system in which channels with equal delay and equal
        ``C2``/``D21`` rows are merged (their ``B2``/``D12`` columns added).

        Returns
        -------
        DelaySystem
        """
        if not self.is_retarded or self.n_delays < 2:
            return self
        keys: dict[tuple, int] = {}
        groups: list[list[int]] = []
        for c in range(self.n_delays):
            key = (self.tau[c], *np.round(self.C2[c], 15), *np.round(self.D21[c], 15))
            if key in keys:
                groups[keys[key]].append(c)
            else:
                keys[key] = len(groups)
                groups.append([c])
        if len(groups) == self.n_delays:
            return self
        first = [g[0] for g in groups]
        B2 = np.column_stack([self.B2[:, g].sum(axis=1) for g in groups]) if self.n_states else (
            np.zeros((0, len(groups))))
        D12 = np.column_stack([self.D12[:, g].sum(axis=1) for g in groups])
        return self._replace(
            B2=B2, C2=self.C2[first], D12=D12, D21=self.D21[first],
            D22=np.zeros((len(groups), len(groups))), tau=self.tau[first],
        )

    # ------------------------------------------------------------ frequency
    def transfer_matrix(self, omega: Any) -> np.ndarray:
        """Complex frequency response ``H(j omega)`` with exact delays ``e^{-j omega tau}``.

        Evaluated for all frequencies at once (stacked linear solves, in chunks
        of 4096): ``P(jw) = [C1; C2] (jwI - A)^{-1} [B1 B2] + D`` and then the
        delay loop is closed, ``H = P11 + P12 Delta (I - P22 Delta)^{-1} P21``
        with ``Delta = diag(e^{-j w tau})``.

        Parameters
        ----------
        omega : array_like
            Angular frequencies in rad/s.

        Returns
        -------
        numpy.ndarray, shape (len(omega), p, m)
            ``H(j omega)`` from every input to every output.

        Raises
        ------
        ParameterError
            If some ``omega`` is a pole on the imaginary axis.
        """
        w = np.atleast_1d(np.asarray(omega, dtype=float)).reshape(-1)
        chunks = [self._response_block(w[k: k + _FREQ_CHUNK]) for k in range(0, w.size, _FREQ_CHUNK)]
        if not chunks:
            return np.zeros((0, self.n_outputs, self.n_inputs), dtype=complex)
        return np.concatenate(chunks)

    def _response_block(self, w: np.ndarray) -> np.ndarray:
        n, m, p, q = self.n_states, self.n_inputs, self.n_outputs, self.n_delays
        D = np.block([[self.D11, self.D12], [self.D21, self.D22]])
        if n:
            B = np.hstack([self.B1, self.B2])
            M = (1j * w)[:, None, None] * np.eye(n) - self.A
            try:
                R = np.linalg.solve(M, np.broadcast_to(B, (w.size, *B.shape)))
            except np.linalg.LinAlgError as exc:
                eig = np.linalg.eigvals(self.A)
                near = w[np.argmin(np.abs(1j * w[:, None] - eig[None, :]).min(axis=1))]
                raise ParameterError(invalid("omega", float(near), f"is a pole of {self.name!r} on "
                                             "the imaginary axis", "avoid that frequency")) from exc
            P = np.vstack([self.C1, self.C2]) @ R + D
        else:
            P = np.broadcast_to(D.astype(complex), (w.size, *D.shape))
        P11, P12, P21, P22 = P[:, :p, :m], P[:, :p, m:], P[:, p:, :m], P[:, p:, m:]
        if not q:
            return np.array(P11)
        delta = np.exp(-1j * w[:, None] * self.tau[None, :])[:, None, :]  # (N, 1, q)
        return P11 + (P12 * delta) @ np.linalg.solve(np.eye(q) - P22 * delta, P21)

    # ----------------------------------------------------- python-control
    def to_statespace(self) -> Any:
        """Convert a delay-free system to a python-control ``StateSpace``.

        Returns
        -------
        control.StateSpace

        Raises
        ------
        DelayStructureError
            If the system has delay channels (they would be dropped).
        """
        import control

        if not self.is_delay_free:
            raise DelayStructureError(
                f"system {self.name!r} has {self.n_delays} delay channel(s) {self.tau.tolist()} "
                "s; converting it to a StateSpace would drop them. Fix: keep it as a "
                "DelaySystem, or approximate the delays explicitly (e.g. control.pade) first."
            )
        return control.ss(
            np.array(self.A), np.array(self.B1), np.array(self.C1), np.array(self.D11),
            inputs=list(self.inputs), outputs=list(self.outputs), states=list(self.states),
            name=self.name,
        )

    def to_transfer_function(self) -> Any:
        """Convert a delay-free system to a python-control ``TransferFunction``.

        Returns
        -------
        control.TransferFunction

        Raises
        ------
        DelayStructureError
            If the system has delay channels.
        """
        import control

        return control.ss2tf(self.to_statespace())

    @classmethod
    def from_control(cls, sys: Any, name: str | None = None) -> DelaySystem:
        """Build from a python-control ``StateSpace`` or ``TransferFunction``.

        Parameters
        ----------
        sys : control.StateSpace or control.TransferFunction
            A continuous-time LTI system.
        name : str, optional
            Name of the result (default: the system's own name).

        Returns
        -------
        DelaySystem

        Raises
        ------
        ParameterError
            If ``sys`` is discrete-time or not a python-control LTI system.
        """
        import control

        if isinstance(sys, control.TransferFunction):
            ss = control.tf2ss(sys)
            ss_names = dict(inputs=list(sys.input_labels), outputs=list(sys.output_labels))
        elif isinstance(sys, control.StateSpace):
            ss = sys
            ss_names = dict(inputs=list(sys.input_labels), outputs=list(sys.output_labels),
                            states=list(sys.state_labels))
        else:
            raise ParameterError(
                invalid("sys", type(sys).__name__, "is not a python-control StateSpace or "
                        "TransferFunction", "pass control.ss(...) or control.tf(...)")
            )
        if ss.dt not in (0, None):
            raise ParameterError(
                invalid("sys.dt", ss.dt, "is a discrete-time system", "pass a continuous one")
            )
        return cls(
            ss.A, ss.B, ss.C, ss.D, name=name or sys.name,
            states=ss_names.get("states", [f"x{i}" for i in range(ss.nstates)]),
            inputs=ss_names["inputs"], outputs=ss_names["outputs"],
        )


def _restore(values: tuple) -> DelaySystem:
    obj = object.__new__(DelaySystem)
    for key, val in zip(DelaySystem.__slots__, values, strict=True):
        if isinstance(val, np.ndarray):
            val.setflags(write=False)
        object.__setattr__(obj, key, val)
    return obj


def _indices(names: tuple[str, ...], wanted: Sequence[str] | None, label: str) -> list[int]:
    if wanted is None:
        return list(range(len(names)))
    if isinstance(wanted, str):
        wanted = [wanted]
    missing = [w for w in wanted if w not in names]
    if missing:
        raise ParameterError(
            invalid(label, missing, f"not among the available names {list(names)}",
                    "use one of the available names")
        )
    return [names.index(w) for w in wanted]


def _block_diag(mats: Iterable[np.ndarray]) -> np.ndarray:
    mats = list(mats)
    rows = sum(m.shape[0] for m in mats)
    cols = sum(m.shape[1] for m in mats)
    out = np.zeros((rows, cols))
    r = c = 0
    for m in mats:
        out[r: r + m.shape[0], c: c + m.shape[1]] = m
        r += m.shape[0]
        c += m.shape[1]
    return out


def _loop_solve(N: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``(I - N)^{-1} rhs``.

    Without an algebraic loop ``N`` is nilpotent and the Neumann series
    ``I + N + N^2 + ...`` ends after at most ``len(N)`` terms: computed with
    products only, structural zeros stay exactly zero (an LU solve would leave
    round-off there, and a ~1e-16 in ``D22`` would make a retarded loop look
    neutral).  A genuine algebraic loop falls back to a linear solve.
    """
    if not N.size:
        return np.zeros((0, rhs.shape[1]))
    total = rhs.copy()
    term = rhs
    for _ in range(N.shape[0]):
        term = N @ term
        if not np.any(term):
            return total
        total = total + term
    return np.linalg.solve(np.eye(N.shape[0]) - N, rhs)


def _chop(value: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Zero the entries that are round-off of their own computation (|v| <= 1e-12 scale).

    Solving the algebraic loop leaves ~1e-16 residues where a product is
    structurally zero; for ``D22`` that would turn a retarded loop into a
    neutral one.
    """
    out = np.array(value, dtype=float)
    out[np.abs(out) <= 1e-12 * scale] = 0.0
    return out


def _equilibrated_condition(M: np.ndarray) -> float:
    """Condition number after scaling rows and columns to unit max-norm.

    Large feedthrough gains (e.g. h^-3 of a delayed difference) make a
    perfectly solvable, triangular loop look ill-conditioned; scaling first
    leaves only genuine near-singularity.
    """
    if not M.size:
        return 1.0
    r = np.max(np.abs(M), axis=1)
    if np.any(r == 0):
        return np.inf
    Ms = M / r[:, None]
    c = np.max(np.abs(Ms), axis=0)
    if np.any(c == 0):
        return np.inf
    return float(np.linalg.cond(Ms / c[None, :]))


def interconnect(
    systems: Sequence[DelaySystem],
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    name: str = "sys",
) -> DelaySystem:
    """Join systems by signal name.

    Every input of a system whose name equals an output name of some system
    (itself included) is driven by that output.  Inputs with no matching
    output are external inputs of the result; inputs of several systems that
    share a name are driven by the same external signal.

    Parameters
    ----------
    systems : sequence of DelaySystem
        The blocks.  Output names must be unique across the blocks.
    inputs : sequence of str, optional
        External inputs of the result, in this order.  Default: every
        unconnected input, in order of appearance.  Each must be unconnected.
    outputs : sequence of str, optional
        Outputs of the result, chosen among the blocks' outputs (default: all).
    name : str, optional
        Name of the result.  State names are prefixed ``"<block name>."``.

    Returns
    -------
    DelaySystem

    Raises
    ------
    ParameterError
        If output names collide, a requested name does not exist, an unconnected
        input is missing from ``inputs``, or the algebraic loop is singular.
    """
    systems = list(systems)
    if not systems:
        raise ParameterError(invalid("systems", systems, "is empty", "pass at least one system"))
    all_out = [o for s in systems for o in s.outputs]
    if len(set(all_out)) != len(all_out):
        dup = sorted({o for o in all_out if all_out.count(o) > 1})
        raise ParameterError(
            invalid("outputs", dup, "are produced by more than one block",
                    "rename outputs with DelaySystem.with_names so each name is produced once")
        )
    all_in = [i for s in systems for i in s.inputs]
    unconnected = list(dict.fromkeys(i for i in all_in if i not in all_out))
    if inputs is None:
        ext = unconnected
    else:
        ext = [inputs] if isinstance(inputs, str) else list(inputs)
        bad = [e for e in ext if e not in unconnected]
        if bad:
            raise ParameterError(
                invalid("inputs", bad, f"are not unconnected inputs (those are {unconnected})",
                        "list only inputs that no block output drives")
            )
        missing = [u for u in unconnected if u not in ext]
        if missing:
            raise ParameterError(
                invalid("inputs", ext, f"leaves the unconnected input(s) {missing} undriven",
                        "add them to inputs, or add a block whose output has that name")
            )
    A = _block_diag(s.A for s in systems)
    B1 = _block_diag(s.B1 for s in systems)
    B2 = _block_diag(s.B2 for s in systems)
    C1 = _block_diag(s.C1 for s in systems)
    C2 = _block_diag(s.C2 for s in systems)
    D11 = _block_diag(s.D11 for s in systems)
    D12 = _block_diag(s.D12 for s in systems)
    D21 = _block_diag(s.D21 for s in systems)
    D22 = _block_diag(s.D22 for s in systems)
    tau = np.concatenate([s.tau for s in systems]) if systems else np.zeros(0)
    # u_stack = E y_stack + P r
    E = np.zeros((len(all_in), len(all_out)))
    P = np.zeros((len(all_in), len(ext)))
    for row, nm in enumerate(all_in):
        if nm in all_out:
            E[row, all_out.index(nm)] = 1.0
        else:
            P[row, ext.index(nm)] = 1.0
    loop = np.eye(len(all_out)) - D11 @ E
    cond = _equilibrated_condition(loop)
    if not np.isfinite(cond) or cond > 1e12:
        raise ParameterError(
            f"interconnection {name!r} has a singular algebraic loop (I - D11 E, condition "
            f"{cond:.3g}) through direct feedthroughs. Fix: break the loop with a state or a delay."
        )
    rhs = np.hstack([C1, D11 @ P, D12])
    M = _loop_solve(D11 @ E, rhs)
    n, r = A.shape[0], P.shape[1]
    My_x, My_r, My_v = M[:, :n], M[:, n: n + r], M[:, n + r:]
    Mu_x, Mu_r, Mu_v = E @ My_x, E @ My_r + P, E @ My_v
    out_idx = _indices(tuple(all_out), outputs, "outputs")
    states = [f"{s.name}.{st}" for s in systems for st in s.states]
    return DelaySystem(
        A + B1 @ Mu_x, B1 @ Mu_r, My_x[out_idx], My_r[out_idx],
        B2=B2 + B1 @ Mu_v, C2=C2 + D21 @ Mu_x, D12=My_v[out_idx], D21=D21 @ Mu_r,
        D22=_chop(D22 + D21 @ Mu_v, np.abs(D22) + np.abs(D21) @ np.abs(Mu_v)),
        tau=tau, inputs=ext, outputs=[all_out[i] for i in out_idx],
        states=states, name=name,
    )


def series(first: DelaySystem, second: DelaySystem, name: str | None = None) -> DelaySystem:
    """Cascade: every output of ``first`` drives the input of ``second`` at the same position.

    Parameters
    ----------
    first, second : DelaySystem
        ``first.n_outputs`` must equal ``second.n_inputs``.
    name : str, optional
        Name of the result.

    Returns
    -------
    DelaySystem
        Inputs of ``first``, outputs of ``second``.
    """
    if first.n_outputs != second.n_inputs:
        raise ShapeError(
            f"series: {first.name!r} has {first.n_outputs} output(s) but {second.name!r} has "
            f"{second.n_inputs} input(s). Fix: select matching signals first."
        )
    links = [f"_series_{i}" for i in range(first.n_outputs)]
    a = first.with_names(outputs=dict(zip(first.outputs, links, strict=True)))
    b = second.with_names(inputs=dict(zip(second.inputs, links, strict=True)))
    if b.name == a.name:
        b = b.with_names(name=b.name + "_2")
    return interconnect([a, b], inputs=list(first.inputs), outputs=list(second.outputs),
                        name=name or f"{first.name}*{second.name}")


def feedback(
    plant: DelaySystem, controller: DelaySystem, sign: float = -1.0, name: str | None = None
) -> DelaySystem:
    """Feedback loop ``u = r + sign * controller(y)``, ``y = plant(u)``.

    Parameters
    ----------
    plant : DelaySystem
        Forward path; its outputs feed ``controller``.
    controller : DelaySystem
        Feedback path; ``controller.n_inputs == plant.n_outputs`` and
        ``controller.n_outputs == plant.n_inputs``.
    sign : float, optional
        -1 (default) for negative feedback, +1 for positive.
    name : str, optional
        Name of the result.

    Returns
    -------
    DelaySystem
        Inputs ``r`` named as the plant's inputs, outputs the plant's outputs.
    """
    if controller.n_inputs != plant.n_outputs or controller.n_outputs != plant.n_inputs:
        raise ShapeError(
            f"feedback: plant {plant.name!r} is {plant.n_outputs}x{plant.n_inputs} but controller "
            f"{controller.name!r} is {controller.n_outputs}x{controller.n_inputs}. Fix: the "
            "controller must map the plant outputs to the plant inputs."
        )
    m = plant.n_inputs
    u_int = [f"_fb_u{i}" for i in range(m)]
    c_out = [f"_fb_c{i}" for i in range(m)]
    y_int = [f"_fb_y{i}" for i in range(plant.n_outputs)]
    p = plant.with_names(inputs=dict(zip(plant.inputs, u_int, strict=True)),
                         outputs=dict(zip(plant.outputs, y_int, strict=True)))
    c = controller.with_names(inputs=dict(zip(controller.inputs, y_int, strict=True)),
                              outputs=dict(zip(controller.outputs, c_out, strict=True)))
    if c.name == p.name:
        c = c.with_names(name=c.name + "_2")
    summer = DelaySystem.gain(np.hstack([np.eye(m), sign * np.eye(m)]),
                              inputs=list(plant.inputs) + c_out, outputs=u_int, name="_sum")
    loop = interconnect([p, c, summer], inputs=list(plant.inputs), outputs=y_int,
                        name=name or f"feedback({plant.name},{controller.name})")
    return loop.with_names(outputs=dict(zip(y_int, plant.outputs, strict=True)))
