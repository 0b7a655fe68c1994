"""Tests of the derivative estimators: delayed differences (22)-(23), the high-gain
observer (43) and the low-power high-gain observer (44).

References are independent of ``quietloop.estimators``: the recursion (22) applied
to shift operators, closed-form backward-difference truncation terms, the comb
response ``((1 - e^{-j omega h}) / h)^i``, eigenvalues known from chosen roots,
the matrices of (43)-(44) typed in entry by entry from the printed equations,
and exact derivatives of polynomials and sinusoids.
"""

from __future__ import annotations

import math
import re
from math import comb, factorial

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.linalg import expm

from quietloop import ParameterError, ShapeError
from quietloop._model._signal_sampled import FunctionSignal
from quietloop._model._signal_tones import Sinusoids
from quietloop.estimators import (
    PAPER_HGO_COEFFICIENTS,
    PAPER_HGO_ELL,
    PAPER_LPHGO_ELL,
    PAPER_LPHGO_GAINS,
    DelayedDifferences,
    HighGainObserver,
    LowPowerHighGainObserver,
)
from quietloop.simulation import simulate

EPS = np.finfo(float).eps


def _assert_message(exc: pytest.ExceptionInfo, *parts: str) -> None:
    msg = str(exc.value)
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"


# ===================================================================== delayed differences
def _dd_by_recursion(h: float, order: int) -> np.ndarray:
    """Rows: ybar^(i) as combinations of yhat(t - j h), built by (22) on shift vectors."""
    rows = [np.eye(1, order)[0]]  # ybar^(0) = yhat(t)
    for _ in range(1, order):
        prev = rows[-1]
        shifted = np.concatenate([[0.0], prev[:-1]])  # prev evaluated at t - h
        rows.append((prev - shifted) / h)
    return np.array(rows)


@pytest.mark.parametrize(("h", "order"), [(0.05, 4), (0.3, 6), (1.0, 1), (2.0, 3)])
def test_dd_weights_are_binomial(h, order):
    W = DelayedDifferences(h, order).weights()
    closed = np.array([[(-1) ** j * comb(i, j) / h**i if j <= i else 0.0 for j in range(order)]
                       for i in range(order)])
    # (23) and the chained (22) give the same numbers up to the rounding of a few divisions by h
    np.testing.assert_allclose(W, closed, rtol=1e-14, atol=0)
    np.testing.assert_allclose(W, _dd_by_recursion(h, order), rtol=1e-13, atol=0)


def test_dd_paper_weights():
    # (42) with h = 1/20: ybar^(3) = 8000 [yhat(t) - 3 yhat(t - h) + 3 yhat(t - 2h) - yhat(t - 3h)]
    W = DelayedDifferences(0.05, 4).weights()
    np.testing.assert_allclose(W[3], [8000.0, -24000.0, 24000.0, -8000.0], rtol=1e-13)
    np.testing.assert_allclose(W[1], [20.0, -20.0, 0.0, 0.0], rtol=1e-14)


def _simulate_dd(dd: DelayedDifferences, p, t_final: float, dt: float, with_history: bool = True):
    q = dd.order - 1

    def history(t):
        return np.column_stack([p(t)] * q)

    return simulate(dd.system(), t_final, inputs={"yhat": FunctionSignal(p)},
                    history=history if with_history else None, dt=dt)


# round-off: ybar_i sums terms up to (2/h)^i max|p| with alternating signs
def _dd_tol(h: float, i: int, scale: float) -> float:
    return max(1e-9, 100 * EPS * (2 / h) ** i * scale)


@pytest.mark.parametrize("i", [1, 2, 3])
def test_dd_exact_on_polynomial_of_degree_i(i):
    h, order = 0.25, 4
    dd = DelayedDifferences(h, order)
    coef = [0.7, -1.1, 0.4, 0.9][: i + 1]
    p = Polynomial(coef)
    res = _simulate_dd(dd, p, 2.0, dt=0.01)
    t = res.time
    scale = np.max(np.abs(p(t))) + 1
    # p^(i) = i! a_i, constant; with the true history the formula is exact at every t
    np.testing.assert_allclose(res[f"ybar{i}"], factorial(i) * coef[i], rtol=0, atol=_dd_tol(h, i, scale))
    for k in range(order):
        if k >= i:  # deg p <= k: ybar_k = p^(k) exactly (0 above the degree)
            np.testing.assert_allclose(res[f"ybar{k}"], p.deriv(k)(t), rtol=0,
                                       atol=_dd_tol(h, k, scale))
    np.testing.assert_allclose(res["ybar0"], p(t), rtol=0, atol=1e-12)  # a pass-through


def test_dd_linear_and_quadratic():
    h = 0.25
    dd = DelayedDifferences(h, 3)
    lin = Polynomial([1.5, -2.0])
    res = _simulate_dd(dd, lin, 1.5, dt=0.01)
    np.testing.assert_allclose(res["ybar1"], -2.0, rtol=0, atol=1e-12)  # 1/h = 4: a few ulps
    np.testing.assert_allclose(res["ybar2"], 0.0, rtol=0, atol=1e-11)  # 4/h^2 = 64: a few ulps
    quad = Polynomial([0.5, 1.0, -3.0])
    res = _simulate_dd(dd, quad, 1.5, dt=0.01)
    np.testing.assert_allclose(res["ybar2"], -6.0, rtol=0, atol=1e-10)  # round-off * 4/h^2
    # ybar1 on a quadratic: the backward difference is p'(t) - (h/2) p'' = 1 - 6 t + 3 h
    np.testing.assert_allclose(res["ybar1"], 1 - 6 * res.time + 3 * h, rtol=0, atol=1e-11)


@pytest.mark.parametrize("i", [1, 2, 3])
def test_dd_not_exact_on_degree_i_plus_one(i):
    # nabla^i / h^i = D^i - (i h / 2) D^{i+1} + O(h^2 D^{i+2}): exact term for deg p = i + 1
    h = 0.25
    dd = DelayedDifferences(h, 4)
    p = Polynomial([0.3, -0.2, 0.5, -0.4, 0.8][: i + 2])
    res = _simulate_dd(dd, p, 2.0, dt=0.01)
    t = res.time
    expected = p.deriv(i)(t) - i * h / 2 * p.deriv(i + 1)(t)
    scale = np.max(np.abs(p(t))) + 1
    np.testing.assert_allclose(res[f"ybar{i}"], expected, rtol=0, atol=_dd_tol(h, i, scale))
    # and the error is really there (not round-off): i h/2 |p^(i+1)| >= 0.1 here
    err = np.abs(res[f"ybar{i}"] - p.deriv(i)(t))
    assert np.min(err) > 0.05


def test_dd_t_squared_gives_2t_minus_h():
    h = 0.5
    res = _simulate_dd(DelayedDifferences(h, 2), lambda t: t**2, 3.0, dt=0.05)
    np.testing.assert_allclose(res["ybar1"], 2 * res.time - h, rtol=0, atol=1e-12)  # 1/h = 2: ulps


def test_dd_zero_history_before_first_lags():
    h = 0.5
    dd = DelayedDifferences(h, 3)
    res = _simulate_dd(dd, lambda t: 1.0 + t, 2.0, dt=0.05, with_history=False)
    t = res.time

    def at(name, time):
        k = int(np.flatnonzero(np.isclose(t, time))[0])
        return res[name][k]

    # by hand, yhat = 1 + t and yhat = 0 before t = 0:
    # t = 0.25: ybar1 = (1.25 - 0)/0.5, ybar2 = (1.25 - 2*0 + 0)/0.25
    assert at("ybar1", 0.25) == pytest.approx(2.5, abs=1e-12)  # a few ulps of 1.25/0.5
    assert at("ybar2", 0.25) == pytest.approx(5.0, abs=1e-12)
    # t = 0.75: ybar1 = (1.75 - 1.25)/0.5 = 1, ybar2 = (1.75 - 2*1.25 + 0)/0.25 = -3
    assert at("ybar1", 0.75) == pytest.approx(1.0, abs=1e-12)
    assert at("ybar2", 0.75) == pytest.approx(-3.0, abs=1e-12)
    # from t = 2h on, every lag sees the true signal: derivative of a line is exact
    late = t >= 2 * h + 1e-9
    np.testing.assert_allclose(res["ybar1"][late], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["ybar2"][late], 0.0, rtol=0, atol=1e-11)


def test_dd_frequency_response_is_comb():
    h, order = 0.05, 4
    sys = DelayedDifferences(h, order).system()
    omega = np.concatenate([np.logspace(-1, 4, 157), [1.0, 17.0, 333.3]])
    H = sys.transfer_matrix(omega)
    assert H.shape == (omega.size, order, 1)
    for i in range(order):
        ref = ((1 - np.exp(-1j * omega * h)) / h) ** i
        # rtol 1e-12, plus the rounding of the expanded sum (23): terms up to (2/h)^i in size
        # with phases omega*j*h known to eps*omega*j*h (cancellation where |H| is small)
        atol = 10 * EPS * (2 / h) ** i * (1 + omega * i * h)
        assert np.all(np.abs(H[:, i, 0] - ref) <= 1e-12 * np.abs(ref) + atol), i
    # notches at omega = 2 pi k / h for every derivative estimate
    notches = 2 * np.pi * np.arange(1, 4) / h
    Hn = sys.transfer_matrix(notches)[:, :, 0]
    np.testing.assert_allclose(np.abs(Hn[:, 0]), 1.0, rtol=1e-15)  # ybar0 = yhat
    for i in range(1, order):
        # zero up to the same cancellation error as above
        assert np.all(np.abs(Hn[:, i]) <= 10 * EPS * (2 / h) ** i * (1 + notches * i * h)), i
    # and at the comb's peaks omega = pi (2k+1)/h the gain is (2/h)^i
    peaks = np.pi * np.array([1, 3, 5]) / h
    Hp = np.abs(sys.transfer_matrix(peaks)[:, :, 0])
    np.testing.assert_allclose(Hp, np.tile((2 / h) ** np.arange(order), (3, 1)), rtol=1e-12)


def test_dd_system_structure():
    dd = DelayedDifferences(0.05, 4)
    sys = dd.system()
    assert sys.n_states == 0
    np.testing.assert_allclose(sys.tau, [0.05, 0.1, 0.15], rtol=1e-15)
    assert sys.inputs == ("yhat",)
    assert sys.outputs == ("ybar0", "ybar1", "ybar2", "ybar3")
    assert sys.is_retarded


# ===================================================================== high-gain observer
def _match_sorted(computed: np.ndarray, reference: np.ndarray) -> None:
    # roots are well separated, so sorting by (real, imag) pairs them up
    np.testing.assert_allclose(np.sort_complex(computed), np.sort_complex(reference), rtol=1e-8)


def test_hgo_paper_gains():
    hgo = HighGainObserver()
    assert hgo.ell == PAPER_HGO_ELL == 110.0
    assert PAPER_HGO_COEFFICIENTS == (1.0, 0.35, 0.05, 0.0024)
    # (43) as printed
    printed = np.array([110.0, 110.0**2 * 0.35, 110.0**3 * 0.05, 110.0**4 * 0.0024])
    np.testing.assert_allclose(hgo.gains, printed, rtol=1e-15)  # the same products, rounding only
    sys = hgo.system()
    chain = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]], dtype=float)
    # xi' = chain xi + g (y - [1 0 0 0] xi)
    A43 = chain - np.outer(printed, [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(sys.A, A43, rtol=1e-15)
    np.testing.assert_allclose(sys.B1[:, 0], printed, rtol=1e-15)
    np.testing.assert_array_equal(sys.C1, np.eye(4))  # ybar^(i) = [0..1..0] xi
    assert sys.outputs == ("ybar0", "ybar1", "ybar2", "ybar3")


def test_hgo_paper_eigenvalues_closed_form():
    # lambda^4 + lambda^3 + 0.35 lambda^2 + 0.05 lambda + 0.0024 = (l+0.1)(l+0.2)(l+0.3)(l+0.4)
    eig = np.linalg.eigvals(HighGainObserver().system().A)
    _match_sorted(eig, -110.0 * np.array([0.1, 0.2, 0.3, 0.4]))


@pytest.mark.parametrize("roots", [
    (-1.0, -3.0),
    (-0.5, -1.0 + 1.5j, -1.0 - 1.5j),
    (-0.4, -1.1, -2.0 + 0.5j, -2.0 - 0.5j),
    (-0.5, -1.0, -1.5, -2.0, -3.0),
])
def test_hgo_error_eigenvalues_are_ell_times_roots(roots):
    roots = np.array(roots)
    n = roots.size
    a = np.real(np.poly(roots))[1:]  # lambda^n + a_1 lambda^{n-1} + ... + a_n
    ell = 37.0
    hgo = HighGainObserver(ell, tuple(a))
    assert hgo.order == n
    np.testing.assert_allclose(hgo.gains, ell ** np.arange(1, n + 1) * a, rtol=1e-15)
    _match_sorted(np.linalg.eigvals(hgo.system().A), ell * roots)
    _match_sorted(np.linalg.eigvals(hgo.error_matrix()), ell * roots)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 6])
def test_hgo_default_coefficients_are_binomial(n):
    hgo = HighGainObserver(10.0, order=n)
    assert hgo.coefficients == tuple(float(comb(n, i)) for i in range(1, n + 1))
    assert hgo.order == n


def test_hgo_default_order4_is_paper():
    assert HighGainObserver(50.0, order=4).coefficients == (1.0, 0.35, 0.05, 0.0024)


def _observer_polynomial_errors(system, p: Polynomial, n: int, t_final: float, dt: float):
    """Errors ybar_i - p^(i) at the last grid point (cubic interpolation is exact for deg <= 3)."""
    res = simulate(system, t_final, inputs={"yhat": FunctionSignal(p)}, dt=dt)
    assert res.ok
    t_end = res.time[-1]
    return np.array([res[f"ybar{i}"][-1] - p.deriv(i)(t_end) for i in range(n)]), t_end


def _transient_bound(A: np.ndarray, p: Polynomial, n: int, t_end: float) -> float:
    """|e(t)| <= ||expm(A t)||_2 |e(0)|, with e(0) = -[p(0), p'(0), ...] (zero initial state)."""
    e0 = np.array([p.deriv(i)(0.0) for i in range(n)])
    return float(np.linalg.norm(expm(A * t_end), 2) * np.linalg.norm(e0))


@pytest.mark.parametrize(("n", "ell", "t_final"), [(2, 50.0, 1.5), (3, 50.0, 1.5), (4, 110.0, 4.0)])
def test_hgo_converges_on_polynomials(n, ell, t_final):
    hgo = HighGainObserver(ell, order=n)  # binomial for 2, 3 (eigenvalues -ell), paper for 4 (-11 slowest)
    p = Polynomial([0.7, -1.2, 0.5, 0.3][:n])  # degree n - 1: y^(n) = 0, the error obeys e' = A_e e
    err, t_end = _observer_polynomial_errors(hgo.system(), p, n, t_final, dt=1e-3)
    for i in range(n):
        # transient (expm bound, slowest eigenvalue -ell or -11) + round-off amplified by ell^i
        tol = _transient_bound(hgo.error_matrix(), p, n, t_end) + 1e-12 * ell**i
        assert abs(err[i]) <= tol, (i, err[i], tol)


# ============================================================ low-power high-gain observer
def test_lphgo_matrices_are_eq44_literally():
    lp = LowPowerHighGainObserver()
    assert lp.ell == PAPER_LPHGO_ELL == 110.0
    assert lp.gains == PAPER_LPHGO_GAINS == ((0.5, 0.16), (0.5, 0.0525), (0.5, 0.0171))
    assert lp.order == 4
    L = 110.0
    # states [eta11, eta12, eta21, eta22, eta31, eta32], from the printed (44):
    # eta11' = eta12 + 110*0.5 (y - eta11)
    # eta12' = eta22 + 110^2*0.16 (y - eta11)
    # eta21' = eta22 + 110*0.5 (eta12 - eta21)
    # eta22' = eta32 + 110^2*0.0525 (eta12 - eta21)
    # eta31' = eta32 + 110*0.5 (eta22 - eta31)
    # eta32' =         110^2*0.0171 (eta22 - eta31)
    A44 = np.array([
        [-L * 0.5, 1.0, 0.0, 0.0, 0.0, 0.0],
        [-L**2 * 0.16, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, L * 0.5, -L * 0.5, 1.0, 0.0, 0.0],
        [0.0, L**2 * 0.0525, -L**2 * 0.0525, 0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0, L * 0.5, -L * 0.5, 1.0],
        [0.0, 0.0, 0.0, L**2 * 0.0171, -L**2 * 0.0171, 0.0],
    ])
    B44 = np.array([[L * 0.5], [L**2 * 0.16], [0.0], [0.0], [0.0], [0.0]])
    # outputs: ybar = eta11, ybar1 = eta21, ybar2 = eta31, ybar3 = eta32
    C44 = np.array([
        [1.0, 0, 0, 0, 0, 0],
        [0, 0, 1.0, 0, 0, 0],
        [0, 0, 0, 0, 1.0, 0],
        [0, 0, 0, 0, 0, 1.0],
    ])
    sys = lp.system()
    np.testing.assert_allclose(sys.A, A44, rtol=1e-15, atol=0)  # same products: rounding only
    np.testing.assert_allclose(sys.B1, B44, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(sys.C1, C44)
    np.testing.assert_array_equal(sys.D11, np.zeros((4, 1)))
    assert sys.inputs == ("yhat",)
    assert sys.outputs == ("ybar0", "ybar1", "ybar2", "ybar3")
    assert sys.states == ("eta1_1", "eta1_2", "eta2_1", "eta2_2", "eta3_1", "eta3_2")


def _lphgo_by_hand(ell: float, gains) -> np.ndarray:
    """State matrix of the chain of blocks of (44), written from the equations for any order."""
    nb = len(gains)
    A = np.zeros((2 * nb, 2 * nb))
    for i, (k1, k2) in enumerate(gains):
        a, b = 2 * i, 2 * i + 1  # eta_i1, eta_i2
        A[a, b] += 1.0
        if i + 1 < nb:
            A[b, 2 * (i + 1) + 1] += 1.0  # N eta_{i+1}: second component of the next block
        # innovation e_i - eta_i1 with e_1 = y (input) and e_i = eta_{i-1,2}
        A[a, a] -= ell * k1
        A[b, a] -= ell**2 * k2
        if i > 0:
            A[a, 2 * (i - 1) + 1] += ell * k1
            A[b, 2 * (i - 1) + 1] += ell**2 * k2
    return A


@pytest.mark.parametrize(("ell", "gains"), [
    (20.0, ((2.0, 1.0),)),
    (20.0, ((2.0, 2.0), (2.0, 0.5))),
    (110.0, PAPER_LPHGO_GAINS),
])
def test_lphgo_matches_hand_built_chain(ell, gains):
    lp = LowPowerHighGainObserver(ell, gains)
    assert lp.order == len(gains) + 1
    np.testing.assert_allclose(lp.system().A, _lphgo_by_hand(ell, gains), rtol=1e-15, atol=0)


@pytest.mark.parametrize(("ell", "gains", "t_final"), [
    (20.0, ((2.0, 1.0),), 2.0),             # (lambda + 20)^2
    (20.0, ((2.0, 2.0), (2.0, 0.5)), 2.5),  # slowest eigenvalue ~ -20 (near-double)
    (110.0, None, 4.0),                     # paper: slowest ~ -10.7
])
def test_lphgo_converges_on_polynomials(ell, gains, t_final):
    lp = LowPowerHighGainObserver(ell, gains)
    n = lp.order
    A = lp.system().A
    assert np.max(np.linalg.eigvals(A).real) < -10  # the gains chosen here are accepted and fast
    p = Polynomial([0.7, -1.2, 0.5, 0.3][:n])  # degree n - 1
    res = simulate(lp.system(), t_final, inputs={"yhat": FunctionSignal(p)}, dt=1e-3)
    t_end = res.time[-1]
    # consistency: eta_i = [p^(i-1), p^(i)] solves (44) exactly when p^(n) = 0, so the state
    # error obeys e' = A e from e(0) = -[p, p', p', p'', p'', ...](0)
    truth0 = np.array([p.deriv(i + c)(0.0) for i in range(n - 1) for c in (0, 1)])
    transient = float(np.linalg.norm(expm(A * t_end), 2) * np.linalg.norm(truth0))
    for i in range(n):
        err = res[f"ybar{i}"][-1] - p.deriv(i)(t_end)
        # transient bound from expm + round-off amplified by ell^i
        assert abs(err) <= transient + 1e-12 * ell**i, (i, err)


def test_lphgo_inject_input_structure():
    plain = LowPowerHighGainObserver()
    inj = LowPowerHighGainObserver(inject_input=True, k=2.5)
    assert inj.uses_input and not plain.uses_input
    s0, s1 = plain.system(), inj.system()
    assert s1.inputs == ("yhat", "u")
    np.testing.assert_array_equal(s1.A, s0.A)
    np.testing.assert_array_equal(s1.B1[:, 0], s0.B1[:, 0])
    np.testing.assert_array_equal(s1.B1[:, 1], [0, 0, 0, 0, 0, 2.5])  # only eta32, gain k
    np.testing.assert_array_equal(s1.D11, np.zeros((4, 2)))


def test_lphgo_inject_input_tracks_a_driven_chain():
    # z = sin(t + 0.3) with z'''' = k u, u = sin(t + 0.3)/k: with the model input injected,
    # eta_i = [z^(i-1), z^(i)] solves the observer exactly, so the error is a pure transient
    k = 2.5
    z = Sinusoids((1.0,), (1.0,), (0.3,))
    u = Sinusoids((1.0 / k,), (1.0,), (0.3,))
    lp = LowPowerHighGainObserver(inject_input=True, k=k)
    res = simulate(lp.system(), 5.0, inputs={"yhat": z, "u": u}, dt=1e-3)
    late = res.window(4.0)
    t = res.time[late]
    truth = [np.sin(t + 0.3), np.cos(t + 0.3), -np.sin(t + 0.3), -np.cos(t + 0.3)]
    # slowest eigenvalue -10.7: transient ~ 110^3 e^{-42.8} ~ 1e-12; generators integrated exactly
    for i in range(4):
        np.testing.assert_allclose(res[f"ybar{i}"][late], truth[i], rtol=0, atol=1e-8)
    # without the input the last estimate lags by far more (the model z'''' = 0 is wrong)
    plain = simulate(LowPowerHighGainObserver().system(), 5.0, inputs={"yhat": z}, dt=1e-3)
    assert np.max(np.abs(plain["ybar3"][late] - truth[3])) > 1e-2


# ===================================================================== bad input
@pytest.mark.parametrize(("h", "shown"), [(0, "h=0"), (-0.05, "h=-0.05"), (0.0, "h=0.0")])
def test_dd_nonpositive_h(h, shown):
    with pytest.raises(ParameterError) as exc:
        DelayedDifferences(h, 3)
    _assert_message(exc, shown)


@pytest.mark.parametrize(("order", "shown"), [(0, "order=0"), (-2, "order=-2"), (1.5, "order=1.5")])
def test_dd_bad_order(order, shown):
    with pytest.raises(ParameterError) as exc:
        DelayedDifferences(0.05, order)
    _assert_message(exc, shown)


def test_hgo_order_zero():
    with pytest.raises(ParameterError) as exc:
        HighGainObserver(110.0, order=0)
    _assert_message(exc, "order=0")


@pytest.mark.parametrize(("coefficients", "order"), [
    ((1, 0.35), 4),                    # once became an order-2 observer without a word
    ((3.0, 3.0, 1.0), 2),
    ((1.0, 0.35, 0.05, 0.0024), 3),
])
def test_hgo_coefficients_that_disagree_with_order_are_refused(coefficients, order):
    with pytest.raises(ParameterError) as exc:
        HighGainObserver(110.0, coefficients, order=order)
    msg = str(exc.value)
    # the name and the value first (as the scenario reader maps them to a key path), then
    # both orders and the fix
    shown = ", ".join(f"{float(c)!r}" for c in coefficients)
    assert msg.startswith(f"coefficients=[{shown}]"), msg
    _assert_message(exc, f"order {len(coefficients)}", f"order={order}",
                    f"Fix: give {order} coefficients", "omit order")


def test_hgo_order_follows_the_coefficients_when_omitted():
    assert HighGainObserver(110.0, (1, 0.35)).order == 2
    assert HighGainObserver(110.0, (1, 0.35), order=2).coefficients == (1.0, 0.35)
    assert HighGainObserver().order == 4 and HighGainObserver().coefficients == PAPER_HGO_COEFFICIENTS


@pytest.mark.parametrize("coefficients", [(1.0, -1.0), (2.0, -3.0), (-1.0, 1.0)])
def test_hgo_non_hurwitz_coefficients(coefficients):
    # the roots are checked independently here first: each polynomial has a root in Re >= 0
    assert np.max(np.roots([1.0, *coefficients]).real) >= 0
    with pytest.raises(ParameterError) as exc:
        HighGainObserver(110.0, coefficients)
    msg = str(exc.value)
    assert "Hurwitz" in msg
    # "<name>=<value>": the value shown must be what the caller passed (a_1..a_n), not the
    # monic polynomial [1, a_1, ..., a_n] built from it
    a1, a2 = coefficients
    pattern = rf"coefficients=[\[(]{a1:g}(\.0)?, {a2:g}(\.0)?[\])]"
    assert re.search(pattern, msg), msg


def test_lphgo_order3_without_gains():
    with pytest.raises(ParameterError) as exc:
        LowPowerHighGainObserver(order=3)
    _assert_message(exc, "gains=None", "order=3")


@pytest.mark.parametrize("gains", [(0.5, 0.16, 0.5), (0.5,), (0.5, 0.16, 0.5, 0.0525, 0.5)])
def test_lphgo_odd_number_of_gains(gains):
    with pytest.raises(ShapeError) as exc:
        LowPowerHighGainObserver(gains=gains)
    _assert_message(exc, "gains=" + repr([float(g) for g in gains]))


def test_lphgo_gains_order_mismatch():
    with pytest.raises(ShapeError) as exc:
        LowPowerHighGainObserver(gains=((2.0, 1.0),), order=3)
    _assert_message(exc, "order=3", "gains")


@pytest.mark.parametrize(("ell", "gains"), [
    (10.0, ((-1.0, 1.0),)),                               # a block that is not Hurwitz
    (110.0, ((0.5, 0.0171), (0.5, 0.0525), (0.5, 0.16))),  # each block Hurwitz, chain unstable
])
def test_lphgo_unstable_gains(ell, gains):
    # independently: the hand-built chain has an eigenvalue in the closed right half-plane
    assert np.max(np.linalg.eigvals(_lphgo_by_hand(ell, gains)).real) >= 0
    with pytest.raises(ParameterError) as exc:
        LowPowerHighGainObserver(ell, gains)
    _assert_message(exc, "gains=" + repr([list(map(float, g)) for g in gains]), f"ell={ell:g}")


def test_lphgo_reversed_paper_blocks_are_each_hurwitz():
    # the second unstable case above is not caught by a per-block test: each block is Hurwitz
    for k1, k2 in ((0.5, 0.0171), (0.5, 0.0525), (0.5, 0.16)):
        assert np.max(np.roots([1.0, 110.0 * k1, 110.0**2 * k2]).real) < 0


@pytest.mark.parametrize("cls", [HighGainObserver, LowPowerHighGainObserver])
@pytest.mark.parametrize(("ell", "shown"), [(0, "ell=0"), (-5.0, "ell=-5.0")])
def test_nonpositive_ell(cls, ell, shown):
    with pytest.raises(ParameterError) as exc:
        cls(ell)
    _assert_message(exc, shown)


def test_lphgo_nonpositive_k():
    with pytest.raises(ParameterError) as exc:
        LowPowerHighGainObserver(inject_input=True, k=0.0)
    _assert_message(exc, "k=0.0")


# ======================================= figures of docs/guide/reproduction.md
def test_readme_comb_gain_at_500_rad_s():
    """docs/guide/reproduction.md: |(1 - e^{-j w h}) / h| at w = 500 rad/s, h = 0.05 is
    2 |sin(12.5)| / 0.05 = 2.653, and the i-th difference has that gain to the i-th power."""
    comb_gain = 2 * abs(math.sin(12.5)) / 0.05
    assert round(comb_gain, 3) == 2.653
    H = DelayedDifferences(0.05, 4).system().transfer_matrix([500.0])[0, :, 0]
    # exact delays e^{-j w k h}; the weights (up to 3/h^3 = 2.4e4) cancel to 18.7, so rounding
    # leaves ~eps x 2.4e4 x 8 / 18.7 ~ 1e-12 relative (measured 6e-12)
    np.testing.assert_allclose(np.abs(H), comb_gain ** np.arange(4), rtol=1e-10)


def test_readme_lphgo_error_eigenvalues_range():
    """docs/guide/reproduction.md: the paper's (44) observer has error eigenvalues between -10.7 and -44.3.

    Independent of the observer's own matrix assembly: the eigenvalues of the hand-built
    error matrix of the chain of integrators (_lphgo_by_hand), quoted to the guide's 3 digits.
    """
    lp = LowPowerHighGainObserver()
    ev = np.linalg.eigvals(_lphgo_by_hand(lp.ell, lp.gains))
    assert np.all(ev.real < 0)
    assert round(float(ev.real.max()), 1) == -10.7 and round(float(ev.real.min()), 1) == -44.3
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(lp.system().A).real), np.sort(ev.real),
                               rtol=1e-10)  # a non-normal 6x6: eigenvalues to ~1e-12


# ------------------------------------------------------------------ file form and registry
def test_every_registered_estimator_round_trips_through_its_dict():
    from quietloop.estimators import estimator_from_dict, estimator_types

    examples = {
        "delayed_differences": DelayedDifferences(h=0.05, order=4),
        "high_gain": HighGainObserver(ell=50.0, order=3, coefficients=(3.0, 3.0, 1.0)),
        "low_power_high_gain": LowPowerHighGainObserver(ell=20.0, order=3, inject_input=True, k=2.0,
                                                        gains=((2.0, 1.0), (2.0, 1.0))),
    }
    assert set(estimator_types()) == set(examples)  # a new type must get an example here
    for name, est in examples.items():
        d = est.to_dict(plant_k=1.0)
        assert d["type"] == name
        assert estimator_from_dict(d, order=est.order, k=1.0) == est
    # k equal to the plant's is left out and comes back from the plant
    lp = LowPowerHighGainObserver(ell=20.0, order=3, k=2.0, gains=((2.0, 1.0), (2.0, 1.0)))
    assert "k" not in lp.to_dict(plant_k=2.0)
    assert estimator_from_dict(lp.to_dict(plant_k=2.0), order=3, k=2.0) == lp


def test_low_power_observer_never_changes_its_order_quietly():
    # before: gains for order 2 with order=4 quietly built an order-2 observer
    with pytest.raises(ShapeError, match="order=4"):
        LowPowerHighGainObserver(gains=((2.0, 1.0),), order=4)
    assert LowPowerHighGainObserver(gains=((2.0, 1.0),)).order == 2
    assert LowPowerHighGainObserver().order == 4  # the paper's gains
    with pytest.raises(ParameterError, match="no default for order=3"):
        LowPowerHighGainObserver(order=3)
