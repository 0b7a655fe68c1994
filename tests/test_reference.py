"""Checks of the JiTCDDE reference solver (tests/reference.py) against closed forms and an
independent method-of-steps solution.

Tolerances: the solver runs at rtol=1e-10, atol=1e-12 (JiTCDDE's *local* error per step,
measured with the embedded 2nd-order estimate while the 3rd-order solution is kept, so it
is conservative).  Over the few hundred to few thousand steps of these problems the global
error stays far below 1e-8; the bounds below leave that margin so that they test the
handling of the discontinuities (a mishandled jump of s at t = 0 gives errors of order
1e-3 to 1e-1) rather than the last digits.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

pytest.importorskip("jitcdde")
symengine = pytest.importorskip("symengine")

from quietloop._systems._systems import DelaySystem  # noqa: E402
from reference import jitcdde_solve, last_solve_info  # noqa: E402


def _scalar_delay() -> DelaySystem:
    """x' = -x(t - 1), as x' = B2 v, v = s(t - 1), s = x."""
    return DelaySystem([[0.0]], None, [[1.0]], B2=[[-1.0]], C2=[[1.0]], tau=[1.0])


def test_method_of_steps_consistent_history():
    t = np.linspace(0.0, 3.0, 301)
    x = jitcdde_solve(_scalar_delay(), [1.0], t, history=[1.0])[:, 0]
    exact = np.select(
        [t <= 1, t <= 2],
        [1 - t, 1 - t + (t - 1) ** 2 / 2],
        1 - t + (t - 1) ** 2 / 2 - (t - 2) ** 3 / 6,
    )
    print(f"consistent history: max error {np.abs(x - exact).max():.2e}, {last_solve_info}")
    assert np.abs(x - exact).max() <= 1e-8


def test_method_of_steps_jumping_history():
    # s = 0 for t < 0 but s(0+) = x(0) = 1:  x' = 0 on [0, 1], x' = -1 on [1, 2],
    # x' = -(2 - (t - 1)) = t - 3 on [2, 3]  =>  x = t^2/2 - 3 t + 4 there.
    t = np.linspace(0.0, 3.0, 301)
    x = jitcdde_solve(_scalar_delay(), [1.0], t, history=[0.0])[:, 0]
    exact = np.select([t <= 1, t <= 2], [np.ones_like(t), 2 - t], t**2 / 2 - 3 * t + 4)
    print(f"jumping history: max error {np.abs(x - exact).max():.2e}, {last_solve_info}")
    assert np.abs(x - exact).max() <= 1e-8


def test_delay_free_sine_response():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0], [1.0]])
    omega = 5.0
    x0 = np.array([1.0, -0.5])
    sys = DelaySystem(A, B, np.eye(2), inputs=["u"])
    t = np.linspace(0.0, 5.0, 251)
    x = jitcdde_solve(sys, x0, t, inputs={"u": lambda s: symengine.sin(omega * s)})
    phasor = np.linalg.solve(1j * omega * np.eye(2) - A, B[:, 0])
    xp = np.imag(phasor[None, :] * np.exp(1j * omega * t)[:, None])
    exact = np.array([expm(A * tk) @ (x0 - xp[0]) for tk in t]) + xp
    print(f"delay-free: max error {np.abs(x - exact).max():.2e}, {last_solve_info}")
    assert np.abs(x - exact).max() <= 1e-8


def _method_of_steps(sys: DelaySystem, x0, history, u, t_end: float, t_out):
    """Independent solution: DOP853 piece by piece, delayed values from stored dense output.

    The piece boundaries are all sums i*tau_1 + j*tau_2 <= t_end, a set closed under
    adding a delay: on each piece every delayed argument t - tau_c lies inside a single
    earlier piece (or in t < 0), where x is smooth, so each piece has a smooth
    right-hand side.  Which earlier piece (or the history) serves channel c is fixed per
    piece from its midpoint, so the end points never pick the wrong side of a jump.
    """
    tau = sys.tau
    grid = [0.0]
    for i in range(int(t_end / tau[0]) + 1):
        for j in range(int(t_end / tau[1]) + 1):
            grid.append(i * tau[0] + j * tau[1])
    grid = np.array(sorted(grid))
    grid = grid[grid <= t_end]
    grid = np.concatenate([grid[:1], grid[1:][np.diff(grid) > 1e-9], [t_end]])
    grid = np.unique(grid)
    assert np.diff(grid).max() <= tau.min() + 1e-12
    pieces = []

    def s_delayed(c, idx, t):
        if idx < 0:
            return history[c]
        back = t - tau[c]
        return sys.C2[c] @ pieces[idx].sol(back) + sys.D21[c] @ u(back)

    for a, b in itertools.pairwise(grid):
        mid = 0.5 * (a + b)
        src = [
            int(np.searchsorted(grid, mid - tau[c]) - 1) if mid - tau[c] > 0 else -1
            for c in range(sys.n_delays)
        ]

        def rhs(t, x, src=src):
            v = np.array([s_delayed(c, src[c], t) for c in range(sys.n_delays)])
            return sys.A @ x + sys.B1 @ u(t) + sys.B2 @ v

        start = x0 if not pieces else pieces[-1].sol(a)
        res = solve_ivp(rhs, (a, b), start, method="DOP853", rtol=1e-12, atol=1e-14,
                        dense_output=True)
        assert res.success
        pieces.append(res)
    idx = np.clip(np.searchsorted(grid, t_out, side="right") - 1, 0, len(pieces) - 1)
    return np.array([pieces[i].sol(tk) for i, tk in zip(idx, t_out, strict=True)])


def test_two_delays_against_method_of_steps():
    sys = DelaySystem(
        [[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]], np.eye(2),
        B2=[[0.3, 0.0], [-0.8, 0.6]], C2=[[1.0, 0.0], [0.5, 1.0]], D21=[[0.4], [-0.7]],
        tau=[0.3, 0.7], inputs=["u"],
    )
    x0 = np.array([1.0, -0.5])
    history = np.array([0.5, -1.0])  # both channels jump at t = 0
    assert not np.allclose(history, sys.C2 @ x0)
    t_end = 4.0
    t = np.linspace(0.0, t_end, 401)
    x = jitcdde_solve(sys, x0, t, inputs={"u": lambda s: symengine.sin(3 * s)}, history=history)
    info = dict(last_solve_info)
    ref = _method_of_steps(sys, x0, history, lambda s: np.array([np.sin(3 * s)]), t_end, t)
    print(f"two delays: max difference {np.abs(x - ref).max():.2e}, {info}")
    assert np.abs(x - ref).max() <= 1e-7


def test_rejects_neutral_system_and_unknown_input():
    neutral = DelaySystem([[-1.0]], [[1.0]], [[1.0]], B2=[[1.0]], C2=[[1.0]], D22=[[0.5]],
                          tau=[1.0], inputs=["u"])
    with pytest.raises(ValueError, match="D22"):
        jitcdde_solve(neutral, [0.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="not among"):
        jitcdde_solve(_scalar_delay(), [1.0], [0.0, 1.0], inputs={"w": lambda s: s})

