"""Matrix-exponential discretization: ZOH/FOH/cubic invariants against independent references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from quietloop._systems._exponentials import lagrange_step_weights, polynomial_input_integrals

A = np.array([[0.0, 1.0], [-4.0, -0.7]])
B = np.array([[0.0], [1.0]])
DT = 0.3


def ivp_step(x0, g):
    """One step by an adaptive Runge-Kutta at tight tolerance (an independent method)."""
    sol = solve_ivp(lambda t, x: A @ x + B[:, 0] * g(t), (0.0, DT), x0, method="DOP853",
                    rtol=1e-13, atol=1e-15)
    return sol.y[:, -1]


def test_zoh_matches_scipy_cont2discrete():
    Phi, Psi = polynomial_input_integrals(A, B, DT, 0)
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), DT, method="zoh")
    np.testing.assert_allclose(Phi, Ad, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Psi[0], Bd, rtol=1e-13, atol=1e-15)


def test_foh_is_exact_for_a_ramp():
    # linear interpolation between the two end values reproduces a ramp input exactly
    x0 = np.array([0.3, -1.2])
    g = lambda t: 2.0 - 5.0 * t  # noqa: E731
    Phi, _ = polynomial_input_integrals(A, B, DT, 0)
    W = lagrange_step_weights(A, B, DT, np.array([0.0, 1.0]))
    ours = Phi @ x0 + W[0][:, 0] * g(0.0) + W[1][:, 0] * g(DT)
    # tolerance: the reference RK at rtol 1e-13 is the limit
    np.testing.assert_allclose(ours, ivp_step(x0, g), rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("first", [-2, -1, 0])
def test_cubic_stencils_are_exact_for_cubics(first):
    x0 = np.array([1.0, 0.5])
    g = lambda t: 1.0 - 2.0 * t + 3.0 * t**2 - 7.0 * t**3  # noqa: E731
    nodes = np.arange(first, first + 4)
    Phi, _ = polynomial_input_integrals(A, B, DT, 0)
    W = lagrange_step_weights(A, B, DT, nodes)
    ours = Phi @ x0 + sum(W[j][:, 0] * g(nodes[j] * DT) for j in range(4))
    np.testing.assert_allclose(ours, ivp_step(x0, g), rtol=1e-11, atol=1e-13)


def test_stiff_matrix_stays_exact():
    # eigenvalue -1.5e8: the exponential is exact where an explicit method would explode
    a = np.array([[-1.5e8]])
    b = np.array([[1.5e8]])
    Phi, Psi = polynomial_input_integrals(a, b, 1e-3, 1)
    assert Phi[0, 0] == pytest.approx(0.0, abs=1e-300)
    # constant input 1: x -> 1 exactly (steady state of x' = -k x + k)
    assert Psi[0][0, 0] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("k", [1, 2, 5, 8, 25])
def test_multiple_step_equals_the_exponential_of_the_longer_step(k):
    """D expm(M(dt))^k D^-1 against scipy's expm of M(k dt), for a stiff stable and an unstable
    stack: to a few units of rounding of the entries' size (k products of unit-size matrices)."""
    from scipy.linalg import expm

    from quietloop._systems._exponentials import augmented_exponential, multiple_step

    rng = np.random.default_rng(k)
    A = np.stack([rng.normal(size=(5, 5)) * 40 - 60 * np.eye(5), rng.normal(size=(5, 5)) + np.eye(5)])
    B = rng.normal(size=(2, 5, 2))
    dt, deg = 2e-3, 5
    E = augmented_exponential(A, B, dt, deg)
    got = multiple_step(E, 5, 2, deg, k)
    ref = augmented_exponential(A, B, dt * k, deg)
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g, r, rtol=0, atol=1e-13 * k * np.max(np.abs(r)))
    np.testing.assert_allclose(ref[0][:5, :5], expm(A[0] * dt * k), rtol=1e-12, atol=1e-15)


def _tone_reference(A, B, dt, w):
    """Van Loan's exponential for one loop and one tone (the construction the resolvent replaces)."""
    from scipy.linalg import expm

    n, m = B.shape
    big = np.zeros((n + m, n + m), dtype=complex)
    big[:n, :n], big[:n, n:], big[n:, n:] = A * dt, B * dt, 1j * w * dt * np.eye(m)
    return expm(big)[:n, n:]


def test_tone_integrals_equal_the_exponential_also_at_a_resonance():
    """Random loops (stable, unstable, stiff) and one whose A has the eigenvalues 0 and +-2j,
    so the tones at 0 and 2 rad/s are exactly singular for the resolvent: those take the
    exponential, the others the resolvent, and all agree with Van Loan's exponential."""
    from scipy.linalg import expm

    from quietloop._systems._exponentials import tone_integrals

    rng = np.random.default_rng(11)
    n, m, P = 5, 2, 12
    A = rng.normal(size=(P, n, n)) * rng.choice([1.0, 30.0, 300.0], size=(P, 1, 1))
    A[3] = np.diag([0.0, -1.0, -3.0, 0.0, 0.0])
    A[3, 3:, 3:] = [[0.0, 2.0], [-2.0, 0.0]]  # eigenvalues 0, -1, -3, +-2j
    B = rng.normal(size=(P, n, m))
    dt = 2e-3
    omegas = np.array([0.0, 2.0, 40.0, 1e4])
    Phi = expm(A * dt)
    W = tone_integrals(A, B, Phi, dt, omegas)
    for p in range(P):
        for i, w in enumerate(omegas):
            ref = _tone_reference(A[p], B[p], dt, w)
            # both are accurate to a few ulps of the integral's size (TONE_RTOL bounds the
            # resolvent's rounding, expm's is of the same order)
            assert np.max(np.abs(W[p, i] - ref)) <= 1e-11 * np.max(np.abs(ref)), (p, w)
    # a loop's numbers do not depend on the others of its stack
    for p in (0, 3, 7):
        alone = tone_integrals(A[p: p + 1], B[p: p + 1], Phi[p: p + 1], dt, omegas)
        np.testing.assert_array_equal(alone[0], W[p])
