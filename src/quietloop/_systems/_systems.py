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
and states carry names, and :func:`~quietloop._systems._interconnect.interconnect` joins
systems by matching an input name with an output name, as python-control's
``interconnect`` does (:mod:`quietloop._systems._interconnect`, with ``series`` and
``feedback``).  The checks of the matrices and names are in
:mod:`quietloop._systems._matrices`, the conversions to and from python-control in
:mod:`quietloop._systems._control_bridge`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .._errors import DelayStructureError, ParameterError, invalid
from ._control_bridge import control_statespace, control_transfer_function, lti_arguments
from ._matrices import checked_matrix, first_size, name_indices, raw_matrix, signal_names

__all__ = ["DelaySystem"]

_FREQ_CHUNK = 4096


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
        A_arr = raw_matrix(A, "A")
        n = 0 if A_arr is None or A_arr.size == 0 else A_arr.shape[0]
        B1_arr, C1_arr, D11_arr = (raw_matrix(B1, "B1"), raw_matrix(C1, "C1"),
                                   raw_matrix(D11, "D11"))
        if B1_arr is not None and B1_arr.ndim == 1 and n:
            B1_arr = B1_arr.reshape(n, -1)
        if C1_arr is not None and C1_arr.ndim == 1 and n:
            C1_arr = C1_arr.reshape(-1, n)
        D21_arr = raw_matrix(D21, "D21")
        m = first_size(
            [(B1_arr, 1) if n else (None, 1), (D11_arr, 1), (D21_arr, 1)], inputs
        )
        p = first_size([(C1_arr, 0) if n else (None, 0), (D11_arr, 0)], outputs)
        if n == 0:
            B1_arr = C1_arr = None
        tau_arr = raw_matrix(() if tau is None else tau, "tau").reshape(-1)
        q = tau_arr.size
        if q and (not np.all(np.isfinite(tau_arr)) or np.any(tau_arr <= 0)):
            raise ParameterError(
                invalid("tau", tau_arr.tolist(), "every delay must be finite and > 0",
                        "use positive delays (a zero delay is a direct feedthrough: put it in D)")
            )
        tau_arr.setflags(write=False)
        set_ = object.__setattr__
        set_(self, "A", checked_matrix(A_arr if n else None, n, n, "A"))
        set_(self, "B1", checked_matrix(B1_arr if n * m else None, n, m, "B1"))
        set_(self, "C1", checked_matrix(C1_arr if n * p else None, p, n, "C1"))
        set_(self, "D11", checked_matrix(D11_arr, p, m, "D11"))
        set_(self, "B2", checked_matrix(B2, n, q, "B2"))
        set_(self, "C2", checked_matrix(C2, q, n, "C2"))
        set_(self, "D12", checked_matrix(D12, p, q, "D12"))
        set_(self, "D21", checked_matrix(D21, q, m, "D21"))
        set_(self, "D22", checked_matrix(D22, q, q, "D22"))
        set_(self, "tau", tau_arr)
        set_(self, "inputs", signal_names(inputs, m, "u", "inputs"))
        set_(self, "outputs", signal_names(outputs, p, "y", "outputs"))
        set_(self, "states", signal_names(states, n, "x", "states"))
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
        ii = name_indices(self.inputs, inputs, "inputs")
        oo = name_indices(self.outputs, outputs, "outputs")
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
        return control_statespace(self.A, self.B1, self.C1, self.D11, tau=self.tau,
                                  inputs=self.inputs, outputs=self.outputs, states=self.states,
                                  name=self.name)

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
        return control_transfer_function(self.to_statespace())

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
        return cls(**lti_arguments(sys, name))


def _restore(values: tuple) -> DelaySystem:
    """A pickled system from its slot values (:meth:`DelaySystem.__reduce__`)."""
    obj = object.__new__(DelaySystem)
    for key, val in zip(DelaySystem.__slots__, values, strict=True):
        if isinstance(val, np.ndarray):
            val.setflags(write=False)
        object.__setattr__(obj, key, val)
    return obj
