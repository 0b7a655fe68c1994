"""The uncertain plant (1) of the paper and its parameter box Ξ.

The plant is

.. math::

    Q(p) z(t) = k R(p) u(t) + f(t), \\qquad y(t) = z(t) + w(t), \\qquad p = d/dt,

with monic ``Q`` (degree ``n``), monic Hurwitz ``R`` (degree ``m < n``) and
``k > 0``.  :class:`Plant` is one such plant; the known compact set Ξ of its
uncertain coefficients is a :class:`~quietloop._model._uncertainty.ParameterBox`.

Coefficient names: in ``Q(λ) = λ^n + q_{n-1} λ^{n-1} + … + q_0`` the
coefficient of ``λ^i`` is ``q<i>``; likewise ``r<i>`` for ``R``; and ``k``.
The tuples :attr:`Plant.Q`, :attr:`Plant.R` are in *descending* powers (as
``numpy.polyval`` and python-control), so ``Q[0] == 1`` and ``Q[n - i] == q_i``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import ShapeError, bad_value
from .._lib import real_number, reject_bool
from .._systems import DelaySystem

__all__ = ["Plant"]

_MONIC_TOL = 1e-12


def _coefficients(value: Any, label: str) -> tuple[float, ...]:
    """Return ``value`` as a non-empty tuple of finite floats."""
    reject_bool(label, value, "give the coefficients as floats, highest power first")
    if value is None or isinstance(value, str | bytes):
        raise bad_value(label, value, "is not a sequence of real numbers",
                        "give the coefficients as floats, highest power first")
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise bad_value(label, value, "is not a sequence of real numbers",
                        "give the coefficients as floats, highest power first") from exc
    if arr.ndim != 1:
        raise bad_value(label, value, f"has shape {arr.shape}, not a flat sequence",
                        "give a 1-D list of coefficients, highest power first", ShapeError)
    if arr.size == 0:
        raise bad_value(label, value, "is empty", "give at least the leading coefficient 1.0")
    if not np.all(np.isfinite(arr)):
        raise bad_value(label, value, "contains NaN or infinity", "use finite coefficients")
    if arr[0] == 0:
        raise bad_value(label, arr.tolist(), "has a leading zero (coefficients are written highest "
                        "power first, so the first one must be the nonzero leading coefficient)",
                        "remove the leading zeros")
    if abs(arr[0] - 1.0) > _MONIC_TOL:
        scaled = (arr / arr[0]).tolist()
        raise bad_value(label, arr.tolist(), f"is not monic (leading coefficient {arr[0]:g}; "
                        "coefficients are written highest power first)",
                        f"divide every coefficient by {arr[0]:g}, {label} = {scaled}, and divide the "
                        f"gain k by the same {arr[0]:g} for Q (multiply it for R); "
                        "Plant.from_transfer_function does this for a transfer function")
    return (1.0, *(float(x) for x in arr[1:]))


def _markov(num_desc: np.ndarray, den_desc: np.ndarray) -> np.ndarray:
    """First ``n`` Markov parameters ``h_1..h_n`` of ``num/den`` (den monic, degree n).

    ``num/den = Σ_j h_j s^{-j}``; equating powers of ``s`` in
    ``den(s) Σ_j h_j s^{-j} = num(s)`` gives
    ``h_j = b_{n-j} - Σ_{i=1}^{j-1} a_{n-i} h_{j-i}`` with ``den = Σ a_i s^i``
    and ``num = Σ b_i s^i`` (numerator padded to degree ``n - 1``).
    """
    n = den_desc.size - 1
    b = np.zeros(n)
    b[n - num_desc.size:] = num_desc
    h = np.zeros(n)
    for j in range(1, n + 1):
        h[j - 1] = b[j - 1] - sum(den_desc[i] * h[j - 1 - i] for i in range(1, j))
    return h


@dataclass(frozen=True)
class Plant:
    """Linear plant ``Q(p) z = k R(p) u + f``, ``y = z + w`` (eq. (1) of the paper).

    Parameters
    ----------
    Q : sequence of float
        Coefficients of ``Q`` in descending powers, monic (``Q[0] == 1``),
        length ``n + 1`` with ``n >= 1``.
    R : sequence of float, optional
        Coefficients of ``R`` in descending powers, monic, length ``m + 1``
        with ``m < n``, Hurwitz (every root with real part < 0).  Default
        ``(1.0,)``, i.e. ``m = 0``.
    k : float, optional
        High-frequency gain, > 0.  Default 1.

    Raises
    ------
    ParameterError
        If ``Q`` or ``R`` is empty, not finite or not monic, if ``R`` is not
        Hurwitz, if ``k`` is not a finite positive number, or if the relative
        degree ``n - m`` is < 1.

    Examples
    --------
    The plant (40) of the paper with ``q3 = 0, q2 = 1, q1 = 1, q0 = 0``:

    >>> Plant(Q=(1, 0, 1, 1, 0)).coefficients
    {'q0': 0.0, 'q1': 1.0, 'q2': 1.0, 'q3': 0.0, 'k': 1.0}
    """

    Q: tuple[float, ...]
    R: tuple[float, ...] = (1.0,)
    k: float = 1.0

    def __post_init__(self) -> None:
        Q, R = _coefficients(self.Q, "Q"), _coefficients(self.R, "R")
        if len(Q) < 2:
            raise bad_value("Q", list(Q), "has degree 0 (n = 0): there is no dynamics",
                            "give n + 1 >= 2 coefficients, e.g. Q=(1, q0) for a first-order plant")
        k = real_number("k", self.k, "give a positive float", allow_inf=True)
        if not math.isfinite(k) or k <= 0:
            raise bad_value("k", self.k, "must be finite and > 0 (the paper assumes k > 0)",
                            "give a positive gain; for a negative gain, control -u instead")
        n, m = len(Q) - 1, len(R) - 1
        if m >= n:
            raise bad_value("R", list(R), f"has degree m = {m} >= n = {n} (degree of Q), so the "
                            f"relative degree n - m = {n - m} is < 1",
                            "give R of degree at most n - 1 (a strictly proper plant)")
        if m:
            roots = np.roots(R)
            rightmost = float(np.max(roots.real))
            if not rightmost < 0:
                raise bad_value("R", list(R), f"is not Hurwitz: its roots are {np.round(roots, 6)} "
                                f"with rightmost real part {rightmost:.6g} >= 0",
                                "give R with every root in the open left half-plane (the method "
                                "needs a minimum-phase plant)")
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "k", k)

    # ----------------------------------------------------------------- sizes
    @property
    def n(self) -> int:
        """Degree of ``Q`` (order of the plant)."""
        return len(self.Q) - 1

    @property
    def m(self) -> int:
        """Degree of ``R``."""
        return len(self.R) - 1

    @property
    def gamma(self) -> int:
        """Relative degree ``γ = n - m`` (>= 1)."""
        return self.n - self.m

    @property
    def coefficients(self) -> dict[str, float]:
        """Named coefficients ``{'q0': …, 'q{n-1}': …, 'r0': …, 'r{m-1}': …, 'k': …}``.

        ``q_i`` is the coefficient of ``λ^i`` in ``Q(λ)`` (``q_i == Q[n - i]``),
        likewise ``r_i`` for ``R``.
        """
        out = {f"q{i}": self.Q[self.n - i] for i in range(self.n)}
        out.update({f"r{i}": self.R[self.m - i] for i in range(self.m)})
        out["k"] = self.k
        return out

    # --------------------------------------------------------- constructors
    @classmethod
    def from_coefficients(
        cls, q: Sequence[float], r: Sequence[float] = (), k: float = 1.0
    ) -> Plant:
        """Build from the non-leading coefficients in *ascending* powers.

        Parameters
        ----------
        q : sequence of float
            ``q0, q1, …, q{n-1}`` (length ``n >= 1``).
        r : sequence of float, optional
            ``r0, …, r{m-1}`` (length ``m``, default empty: ``R = 1``).
        k : float, optional
            Gain, > 0.

        Returns
        -------
        Plant
            Raises as the constructor.
        """
        q_t = tuple(np.atleast_1d(np.asarray(q, dtype=float)).tolist())
        r_t = tuple(np.atleast_1d(np.asarray(r, dtype=float)).tolist()) if len(r) else ()
        return cls(Q=(1.0, *reversed(q_t)), R=(1.0, *reversed(r_t)), k=k)

    def with_coefficients(self, **values: float) -> Plant:
        """Return a copy with some named coefficients changed.

        Parameters
        ----------
        **values : float
            New values by name (``q0``, …, ``r0``, …, ``k``).

        Returns
        -------
        Plant

        Raises
        ------
        ParameterError
            If a name is not a coefficient of this plant, or the new plant is invalid.
        """
        current = self.coefficients
        unknown = [name for name in values if name not in current]
        if unknown:
            raise bad_value("coefficient names", unknown, "are not coefficients of this plant "
                            f"(n = {self.n}, m = {self.m})", f"use names among {list(current)}")
        current.update({name: float(v) for name, v in values.items()})
        return Plant.from_coefficients([current[f"q{i}"] for i in range(self.n)],
                                       [current[f"r{i}"] for i in range(self.m)], current["k"])

    @classmethod
    def from_transfer_function(cls, tf: Any) -> Plant:
        """Build from a SISO python-control ``TransferFunction`` ``u → z``.

        ``Q`` and ``R`` are the monic denominator and numerator, ``k`` the ratio of
        their leading coefficients.  Common factors are *not* cancelled.

        Parameters
        ----------
        tf : control.TransferFunction
            A continuous-time, strictly proper SISO transfer function.

        Returns
        -------
        Plant

        Raises
        ------
        ParameterError
            If ``tf`` is not a continuous-time SISO ``TransferFunction``, is zero,
            has ``k <= 0``, or the plant is otherwise invalid.
        """
        import control

        if not isinstance(tf, control.TransferFunction):
            raise bad_value("tf", type(tf).__name__, "is not a python-control TransferFunction",
                            "pass control.tf(num, den)")
        if tf.ninputs != 1 or tf.noutputs != 1:
            raise bad_value("tf", f"{tf.noutputs}x{tf.ninputs} system", "is not SISO",
                            "pass the single transfer function u -> z")
        if tf.dt not in (0, None):
            raise bad_value("tf.dt", tf.dt, "is a discrete-time system", "pass a continuous one")
        num = np.trim_zeros(np.asarray(tf.num[0][0], dtype=float), "f")
        den = np.trim_zeros(np.asarray(tf.den[0][0], dtype=float), "f")
        if num.size == 0:
            raise bad_value("tf.num", tf.num[0][0].tolist(), "is zero", "give a nonzero k R(s)")
        k = num[0] / den[0]
        if not k > 0:
            raise bad_value("k", float(k), "= num_lead / den_lead is not > 0 (num = "
                            f"{num.tolist()}, den = {den.tolist()})", "flip the sign of the "
                            "numerator (and control -u): the method assumes k > 0")
        return cls(Q=tuple(den / den[0]), R=tuple(num / num[0]), k=float(k))

    # ---------------------------------------------------------- conversions
    def transfer_function(self) -> Any:
        """Transfer function ``k R(s) / Q(s)`` from ``u`` to ``z``.

        Returns
        -------
        control.TransferFunction
            With input ``"u"`` and output ``"z"``.
        """
        import control

        return control.tf([self.k * r for r in self.R], list(self.Q), inputs="u", outputs="z")

    def markov_parameters(self) -> np.ndarray:
        """First ``n`` Markov parameters of ``k R(s)/Q(s)``.

        Returns
        -------
        numpy.ndarray, shape (n,)
            ``h_j``, ``j = 1..n``, with ``k R(s)/Q(s) = Σ_j h_j s^{-j}``;
            ``h_j = 0`` for ``j < γ`` and ``h_γ = k``.
        """
        return _markov(self.k * np.asarray(self.R), np.asarray(self.Q))

    def _matrices(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        A = np.zeros((n, n))
        A[:-1, 1:] = np.eye(n - 1)
        A[-1, :] = -np.asarray(self.Q[:0:-1])  # -q0, -q1, ..., -q_{n-1}
        B = np.zeros((n, 2))
        B[:, 0] = self.markov_parameters()
        B[-1, 1] = 1.0  # f -> z is 1/Q(s): Markov parameters 0, …, 0, 1
        return A, B

    def realization(self, name: str = "plant") -> DelaySystem:
        """State-space realisation with inputs ``u, f`` and outputs ``z0..z{γ-1}``.

        The state coordinates are those of the observability matrix, in which
        ``A`` is the companion matrix of ``Q`` (``x_i' = x_{i+1}``,
        ``x_n' = -Σ q_i x_{i+1} + …``) and the input columns are the Markov
        parameters of ``u → z`` and ``f → z``.  Hence the first ``γ`` states are
        exactly ``z, z', …, z^(γ-1)``; for ``m = 0`` *every* state is a
        derivative, ``x = [z, z', …, z^(n-1)]``, and the input matrix is
        ``[k e_n, e_n]``.  For ``m > 0`` the state ``x_{i+1}``, ``i >= γ``, is
        the zero-input part of ``z^(i)``:
        ``z^(i) = x_{i+1} + Σ_{j=γ}^{i} h_j u^(i-j)``.  The realisation is
        minimal (observable from ``z``, controllable from ``f``).

        Parameters
        ----------
        name : str, optional
            Name of the system.

        Returns
        -------
        DelaySystem
            ``n`` states ``z0..z{n-1}``, inputs ``["u", "f"]``, outputs
            ``z0..z{γ-1}`` (``z_i`` is the ``i``-th derivative of ``z``,
            ``C_i = C A^i``, no feedthrough), no delay.
        """
        A, B = self._matrices()
        return DelaySystem(A, B, np.eye(self.n)[: self.gamma], None, inputs=["u", "f"],
                           outputs=[f"z{i}" for i in range(self.gamma)],
                           states=[f"z{i}" for i in range(self.n)], name=name)

    def initial_state(
        self, z_derivatives: Sequence[float], *, u_derivatives: Sequence[float] = ()
    ) -> np.ndarray:
        """State of :meth:`realization` for given initial derivatives of ``z``.

        Parameters
        ----------
        z_derivatives : sequence of float
            ``z(0), z'(0), …``, at most ``n`` values; missing ones are 0.
        u_derivatives : sequence of float, optional
            ``u(0), u'(0), …`` (missing ones 0).  Only ``u, …, u^(m-1)``
            matter, and only when ``m > 0``: by default the input and its
            derivatives vanish at ``t = 0``, and then the state is
            ``z_derivatives`` padded with zeros.  ``f`` never matters.

        Returns
        -------
        numpy.ndarray, shape (n,)

        Raises
        ------
        ParameterError
            If a value is not finite, or (``ShapeError``) more than ``n`` are given.
        """
        zd = np.atleast_1d(np.asarray(z_derivatives, dtype=float)).ravel()
        ud = np.atleast_1d(np.asarray(u_derivatives, dtype=float)).ravel()
        if zd.size > self.n:
            raise bad_value("z_derivatives", zd.tolist(), f"has {zd.size} values but the plant has "
                            f"order n = {self.n}", f"give at most {self.n} values z(0), …, "
                            f"z^({self.n - 1})(0)", ShapeError)
        for label, arr in (("z_derivatives", zd), ("u_derivatives", ud)):
            if not np.all(np.isfinite(arr)):
                raise bad_value(label, arr.tolist(), "contains NaN or infinity", "use finite values")
        x, u, h = np.zeros(self.n), np.zeros(self.n), self.markov_parameters()
        x[: zd.size] = zd
        u[: min(ud.size, self.n)] = ud[: self.n]
        for i in range(self.gamma, self.n):
            # z^(i) = x_{i+1} + Σ_{j=γ}^{i} h_j u^(i-j)
            x[i] -= sum(h[j - 1] * u[i - j] for j in range(self.gamma, i + 1))
        return x
