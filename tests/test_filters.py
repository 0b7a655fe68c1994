"""Tests of the low-pass cascade (3) and the bounds of Theorems 1 and 2, eqs. (4), (14)-(15).

Every reference is computed here independently of ``quietloop._model._filters``: the
closed-form gain of a chain of first-order lags, a linear solve of
``(j omega I - A) x = B``, the exact steady state of an LTI system driven by a
sinusoid, and the paper's matrices typed in by hand.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from quietloop import ParameterError, ShapeError
from quietloop._model._filters import LowPassCascade
from quietloop._model._signal_base import Constant
from quietloop._model._signal_sampled import FunctionSignal
from quietloop._model._signal_tones import Sinusoids
from quietloop.analysis._frequency._noise import condition4_lhs
from quietloop.simulation import simulate

EPS = np.finfo(float).eps

# (r, mu, sigma): one lag, unequal sigma, a small mu, and five lags with unequal sigma
CASES = [
    (1, 0.01, (1.0,)),
    (2, 0.01, (1.0, 3.0)),
    (3, 0.002, (0.5, 1.0, 2.0)),
    (5, 0.01, (1.0, 0.3, 2.0, 0.7, 1.5)),
]
OMEGA = np.logspace(0.0, 5.0, 41)  # 1 .. 1e5 rad/s


def _solve_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """C (j omega I - A)^{-1} B by a plain linear solve, for a SISO system."""
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(1j * w * np.eye(n) - A, B)).item() for w in omega])


def _steady_amplitude(t: np.ndarray, y: np.ndarray, omega: float) -> float:
    """Amplitude of the best fit y ~ a sin(omega t) + b cos(omega t) + c (least squares)."""
    M = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(M, y, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


# --------------------------------------------------------------- frequency response
@pytest.mark.parametrize(("r", "mu", "sigma"), CASES)
def test_magnitude_is_product_of_first_order_lags(r, mu, sigma):
    filt = LowPassCascade(r, mu, sigma)
    ref = np.ones_like(OMEGA)
    for s in sigma:
        ref *= 1.0 / np.sqrt(1.0 + OMEGA**2 * mu**2 * s**2)
    # both sides are a few flops per lag: agreement to a few ulps is expected
    np.testing.assert_allclose(filt.magnitude(OMEGA), ref, rtol=1e-12, atol=0)


@pytest.mark.parametrize(("r", "mu", "sigma"), CASES)
def test_magnitude_matches_state_space_frequency_response(r, mu, sigma):
    filt = LowPassCascade(r, mu, sigma)
    sys = filt.system()
    H_lib = sys.transfer_matrix(OMEGA)
    assert H_lib.shape == (OMEGA.size, 1, 1)
    H_solve = _solve_response(sys.A, sys.B1, sys.C1, OMEGA)
    # the product form of the complex gain, phase included: prod_j 1 / (1 + j omega mu sigma_j)
    H_closed = np.prod(1.0 / (1.0 + 1j * np.outer(OMEGA, mu * np.asarray(sigma))), axis=1)
    # (j omega I - A) is bidiagonal and well conditioned for omega >= 1: a backward-stable
    # solve is accurate to a few ulps even where |H| ~ 1e-15
    np.testing.assert_allclose(np.abs(H_lib[:, 0, 0]), filt.magnitude(OMEGA), rtol=1e-12, atol=0)
    np.testing.assert_allclose(np.abs(H_solve), filt.magnitude(OMEGA), rtol=1e-12, atol=0)
    np.testing.assert_allclose(H_solve, H_closed, rtol=1e-12, atol=0)


def test_magnitude_of_scalar_and_monotone_decay():
    filt = LowPassCascade(2, 0.01, (1.0, 3.0))
    # 1/sqrt(1 + 1^2) * 1/sqrt(1 + 3^2) at omega = 100 = 1/(mu sigma_1); float rounding only
    assert float(filt.magnitude(100.0)) == pytest.approx(1 / np.sqrt(2) / np.sqrt(10), rel=1e-14)
    assert np.all(np.diff(filt.magnitude(OMEGA)) < 0)


# ------------------------------------------------------------------------ DC gain
def test_dc_gain_is_one_in_simulation():
    filt = LowPassCascade(3, 0.01, (1.0, 2.0, 3.0))
    level = 2.5
    res = simulate(filt.system(), 2.0, inputs={"y": Constant(level)}, dt=1e-3)
    assert res.ok
    # slowest lag mu*sigma_3 = 0.03 s: after 2 s the transient is ~ t^2 e^{-66} < 1e-25, and a
    # constant input is integrated exactly (its generator), so only round-off remains
    np.testing.assert_allclose(res["yhat"][-1], level, rtol=1e-12)
    # every lag has unit DC gain, so every state has reached the level as well
    np.testing.assert_allclose(res.states[-1], level, rtol=1e-12)
    # and the closed-form DC gain C (-A)^{-1} B of the realisation is 1
    sys = filt.system()
    dc = (sys.C1 @ np.linalg.solve(-sys.A, sys.B1)).item()
    assert dc == pytest.approx(1.0, rel=1e-13)  # solve of a 3x3 triangular system


def test_dc_gain_for_a_sampled_constant_input():
    # a constant given as a plain function (no generator: cubic interpolation, exact on constants)
    filt = LowPassCascade(2, 0.05, (1.0, 0.5))
    res = simulate(filt.system(), 3.0, inputs={"y": FunctionSignal(lambda t: np.full_like(t, -1.25))},
                   dt=1e-3)
    # slowest lag 0.05 s: transient ~ e^{-60}; interpolation of a constant is exact
    np.testing.assert_allclose(res["yhat"][-1], -1.25, rtol=1e-12)


# ---------------------------------------------------------------------- Theorem 2
def test_theorem2_bound_is_attained_for_one_tone():
    mu, sigma = 0.01, (1.0, 2.0)
    filt = LowPassCascade(2, mu, sigma)
    amp, omega, phase = 0.7, 300.0, 0.4
    noise = Sinusoids((amp,), (omega,), (phase,))
    expected = amp / np.sqrt(1 + (omega * mu * sigma[0]) ** 2) / np.sqrt(1 + (omega * mu * sigma[1]) ** 2)
    bound = filt.theorem2_bound(noise)
    assert bound == pytest.approx(expected, rel=1e-13)  # same closed form, float rounding only

    dt = 1e-4
    res = simulate(filt.system(), 1.0, inputs={"y": noise}, dt=dt)
    late = res.window(0.5)
    # slowest lag 0.02 s: transient at t = 0.5 is ~ e^{-25} ~ 1e-11 of the input; the sinusoid
    # itself is integrated exactly, so the fitted amplitude equals |H(j omega)| A to ~1e-9
    fitted = _steady_amplitude(res.time[late], res["yhat"][late], omega)
    assert fitted == pytest.approx(bound, rel=1e-9)
    # the sampled sup sits within one half step of the crest: cos(omega dt / 2) >= 1 - (omega dt)^2 / 8
    sup = res.sup("yhat", 0.5)
    assert bound * (1 - (omega * dt) ** 2 / 8 - 1e-9) <= sup <= bound * (1 + 1e-9)


def test_theorem2_bound_for_several_tones_is_a_bound():
    mu, sigma = 0.01, (1.0, 1.0)
    filt = LowPassCascade(2, mu, sigma)
    amps, freqs, phases = (1.0, -0.5, 2.0), (500.0, 1000.0, 1e4), (0.1, 0.2, 0.3)
    noise = Sinusoids(amps, freqs, phases)
    # (15) with delta4 = 0: sum |A_i| prod_j (1 + omega_i^2 mu^2 sigma_j^2)^{-1/2}
    terms = [abs(a) * np.prod([1 / np.sqrt(1 + (w * mu * s) ** 2) for s in sigma])
             for a, w in zip(amps, freqs, strict=True)]
    bound = filt.theorem2_bound(noise)
    assert bound == pytest.approx(sum(terms), rel=1e-13)  # same closed form, float rounding only
    assert filt.theorem2_bound(noise, delta4=0.125) == pytest.approx(sum(terms) + 0.125, rel=1e-13)

    res = simulate(filt.system(), 0.5, inputs={"y": noise}, dt=1e-5)
    late = res.window(0.4)
    t = res.time[late]
    # exact steady state: sum_i A_i |H_i| sin(omega_i t + phi_i + arg H_i), H_i the closed-form gain
    steady = np.zeros_like(t)
    for a, w, p in zip(amps, freqs, phases, strict=True):
        H = np.prod([1 / (1 + 1j * w * mu * s) for s in sigma])
        steady += a * abs(H) * np.sin(w * t + p + np.angle(H))
    # double pole at 1/(mu) = 100 rad/s: transient ~ 40 e^{-40} ~ 2e-16 at t = 0.4 s, generators exact
    np.testing.assert_allclose(res["yhat"][late], steady, rtol=0, atol=1e-12)
    sup = res.sup("yhat", 0.4)
    # triangle inequality: |sum| <= sum of |terms| = the bound (round-off margin only)
    assert sup <= bound * (1 + 1e-12)
    # and not vacuous: the sup of an almost-periodic sum is >= (pi/4) of each term's amplitude
    assert sup >= np.pi / 4 * max(terms)


def test_condition4_lhs_equals_exact_steady_state_norm():
    mu, sigma = 0.01, (1.0, 2.0, 0.5)
    filt = LowPassCascade(3, mu, sigma)
    amp, omega = 1.3, 200.0
    noise = Sinusoids((amp,), (omega,), (0.3,))
    sys = filt.system()
    Z = np.linalg.solve(1j * omega * np.eye(3) - sys.A, sys.B1[:, 0]) * amp
    V = np.column_stack([Z.real, Z.imag])
    exact = np.sqrt(np.linalg.eigvalsh(V.T @ V).max())
    dt = 1e-4
    lhs = condition4_lhs(filt, noise, t_final=1.0, dt=dt)
    # |zeta(theta)|^2 >= lambda_max cos^2(theta - theta*): a grid of step omega*dt misses the crest
    # by <= omega*dt/2, i.e. a relative (omega dt)^2 / 8 = 5e-5; transient (lag 0.02 s) ~ e^{-37}
    assert exact * (1 - (omega * dt) ** 2 / 8 - 1e-9) <= lhs <= exact * (1 + 1e-9)


def test_condition4_lhs_default_step_for_a_fast_tone():
    mu, sigma = 0.01, (1.0, 1.0)
    filt = LowPassCascade(2, mu, sigma)
    amp, omega = 2.0, 5000.0
    noise = Sinusoids((amp,), (omega,))
    sys = filt.system()
    Z = np.linalg.solve(1j * omega * np.eye(2) - sys.A, sys.B1[:, 0]) * amp
    V = np.column_stack([Z.real, Z.imag])
    exact = np.sqrt(np.linalg.eigvalsh(V.T @ V).max())
    lhs = condition4_lhs(filt, noise, t_final=0.5, window=0.1)
    # documented default dt = T/20 here, so the crest is missed by <= pi/20: relative (pi/20)^2/2
    assert exact * (1 - (np.pi / 20) ** 2 / 2 - 1e-9) <= lhs <= exact * (1 + 1e-9)


def test_condition4_lhs_for_one_lag_is_the_filter_gain():
    # r = 1: zeta is yhat itself, so (4) and (15) coincide for one tone
    filt = LowPassCascade(1, 0.02, (1.5,))
    noise = Sinusoids((0.8,), (400.0,), (1.0,))
    lhs = condition4_lhs(filt, noise, t_final=1.0, dt=2e-5)
    bound = filt.theorem2_bound(noise)
    # omega dt = 8e-3: sampling misses the crest by a relative <= 8e-6; transient (0.03 s) ~ e^{-25}
    assert bound * (1 - 1e-5) <= lhs <= bound * (1 + 1e-9)


# --------------------------------------------------------------------- eq. (3)
def test_G_and_B_are_eq3_literally():
    filt = LowPassCascade(3, 0.01, (1.0, 2.0, 3.0))
    G = np.array([
        [-1.0, 0.0, 0.0],
        [1 / 2, -1 / 2, 0.0],
        [0.0, 1 / 3, -1 / 3],
    ])
    B = np.array([[1.0], [0.0], [0.0]])
    # exact: the same reciprocals are formed in both places
    np.testing.assert_array_equal(filt.G, G)
    np.testing.assert_array_equal(filt.B, B)
    sys = filt.system()
    # mu xi' = G xi + B y  =>  A = G / mu, B1 = B / mu; yhat = L xi, L = [0, 0, 1]
    np.testing.assert_allclose(sys.A, G / 0.01, rtol=1e-15)
    np.testing.assert_allclose(sys.B1, B / 0.01, rtol=1e-15)
    np.testing.assert_array_equal(sys.C1, [[0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(sys.D11, [[0.0]])
    assert sys.inputs == ("y",) and sys.outputs == ("yhat",)
    np.testing.assert_allclose(filt.time_constants, [0.01, 0.02, 0.03], rtol=1e-15)


def test_scalar_sigma_is_broadcast():
    filt = LowPassCascade(4, 0.01, 2.0)
    assert filt.sigma == (2.0, 2.0, 2.0, 2.0)
    assert LowPassCascade(3, 0.01).sigma == (1.0, 1.0, 1.0)


# --------------------------------------------------------------------- bad input
def _assert_message(exc: pytest.ExceptionInfo, *parts: str) -> None:
    msg = str(exc.value)
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"


@pytest.mark.parametrize(("mu", "shown"), [(0, "mu=0"), (-1, "mu=-1"), (0.0, "mu=0.0")])
def test_nonpositive_mu(mu, shown):
    with pytest.raises(ParameterError) as exc:
        LowPassCascade(2, mu)
    _assert_message(exc, shown)


@pytest.mark.parametrize(("sigma", "shown"), [
    ((1.0, -2.0, 3.0), "sigma[1]=-2.0"),
    ((1.0, 2.0, 0.0), "sigma[2]=0.0"),
    ((-1.0, 2.0, 3.0), "sigma[0]=-1.0"),
])
def test_nonpositive_sigma_names_the_index(sigma, shown):
    with pytest.raises(ParameterError) as exc:
        LowPassCascade(3, 0.01, sigma)
    _assert_message(exc, shown)


def test_sigma_of_wrong_length():
    with pytest.raises(ShapeError) as exc:
        LowPassCascade(3, 0.01, (1.0, 2.0))
    _assert_message(exc, "sigma=", "[1.0, 2.0]", "3")


@pytest.mark.parametrize(("r", "shown"), [(0, "r=0"), (2.5, "r=2.5"), (-1, "r=-1")])
def test_bad_r(r, shown):
    with pytest.raises(ParameterError) as exc:
        LowPassCascade(r, 0.01)
    _assert_message(exc, shown)


@pytest.mark.parametrize("r", [None, "abc"])
def test_non_numeric_r_raises_parameter_error(r):
    # errors.py: every error raised at a boundary (constructors) is a QuietloopError
    with pytest.raises(ParameterError) as exc:
        LowPassCascade(r, 0.01)
    assert re.search(r"\br=", str(exc.value))


def test_theorem2_bound_rejects_non_sinusoids():
    filt = LowPassCascade(2, 0.01)
    with pytest.raises(ParameterError) as exc:
        filt.theorem2_bound(Constant(1.0))
    _assert_message(exc, "noise=", "Constant")
