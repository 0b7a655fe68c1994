"""Rightmost characteristic roots: checks against references computed independently.

References: the Lambert W function (x' = -x(t - 1)), the exact stability
boundary a tau = pi/2 of x' = -a x(t - tau), the argument principle on
det Delta along a contour (no discretization involved), eig(A) for delay-free
systems, and sigma_min(Delta) built here from the raw channel matrices.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from scipy.special import lambertw

from quietloop import DelayStructureError, DelaySystem, ParameterError, QuietloopError, paper
from quietloop.analysis import RootSearchError, RootsResult, rightmost_roots, spectral_abscissa
from quietloop.analysis._characteristic._roots import _refine_all, delay_matrices, generator_matrix
from quietloop.simulation import simulate


def scalar_dde(a: float, tau: float) -> DelaySystem:
    """x' = -a x(t - tau), no inputs or outputs."""
    return DelaySystem([[0.0]], np.zeros((1, 0)), np.zeros((0, 1)), B2=[[-a]], C2=[[1.0]], tau=[tau])


def char_matrix(system: DelaySystem, lam: complex) -> np.ndarray:
    """Delta(lam) from the raw channels, one exponential per channel (no grouping)."""
    n = system.n_states
    out = lam * np.eye(n) - system.A
    for c, t in enumerate(system.tau):
        out = out - np.exp(-lam * t) * np.outer(system.B2[:, c], system.C2[c, :])
    return out


def relative_sigma_min(system: DelaySystem, lam: complex) -> float:
    s = np.linalg.svd(char_matrix(system, lam), compute_uv=False)
    return float(s[-1] / s[0])


# ------------------------------------------------------------------ Lambert W
def test_lambert_w_roots():
    # lambda e^lambda = -1: lambda = W_j(-1); branches 0/-1, 1/-2, 2/-3 are the three rightmost pairs
    ref = np.array([lambertw(-1.0, j) for j in (0, -1, 1, -2, 2, -3)])
    spec = rightmost_roots(scalar_dde(1.0, 1.0), k=6)
    assert spec.certified and spec.complete and np.all(spec.converged)
    assert len(spec) == 6
    # Newton converges quadratically to simple roots, so agreement is at rounding level;
    # 1e-10 is the brief's tolerance (and the default tol), far above eps * |lambda| ~ 3e-15
    for z in ref:
        assert np.min(np.abs(spec.roots - z)) < 1e-10
    assert np.all(spec.residuals < 1e-14)  # backward errors of converged roots are at eps level
    np.testing.assert_allclose(np.sort_complex(spec.roots), np.sort_complex(ref), atol=1e-10)


def test_conjugate_pair_is_kept_together():
    spec = rightmost_roots(scalar_dde(1.0, 1.0), k=1)
    assert len(spec) == 2 and spec.roots[0] == np.conj(spec.roots[1])
    assert spec.roots[0].imag > 0


# ------------------------------------------------------- stability boundary
@pytest.mark.parametrize("tau", [1.0, 0.05])
def test_stability_boundary_a_tau_pi_over_2(tau):
    below = spectral_abscissa(scalar_dde((np.pi / 2 - 1e-3) / tau, tau))
    above = spectral_abscissa(scalar_dde((np.pi / 2 + 1e-3) / tau, tau))
    # the rightmost pair crosses with speed ~ O(1/tau) per unit of a tau, so |abscissa| ~ 1e-3/tau,
    # ten orders above the root accuracy
    assert below < 0 < above
    assert rightmost_roots(scalar_dde((np.pi / 2 - 1e-3) / tau, tau), k=2).stable
    assert not rightmost_roots(scalar_dde((np.pi / 2 + 1e-3) / tau, tau), k=2).stable
    spec = rightmost_roots(scalar_dde(np.pi / 2 / tau, tau), k=2)
    omega = np.pi / (2 * tau)
    # exact crossing: lambda = +-j pi/(2 tau); 1e-9 absolute covers omega up to ~31 rad/s with
    # rounding in a = (pi/2)/tau itself (relative 1e-16)
    np.testing.assert_allclose(spec.roots, [1j * omega, -1j * omega], atol=1e-9)
    assert abs(spec.abscissa) < 1e-9


# ------------------------------------------------------- argument principle
A0 = np.array([[-0.5, 0.3, -0.27, -0.89], [-0.45, -1.49, 0.06, 1.34],
               [-0.49, -0.62, -0.01, 0.36], [0.11, -0.93, -0.03, 0.2]])
A1 = np.array([[-1.08, -0.37, -1.52, -1.03], [-1.47, -0.19, -1.01, 0.22],
               [0.13, -0.15, -2.01, -0.43], [-0.04, 0.09, -1.22, -0.38]])
A2 = np.array([[-0.59, -0.49, 0.64, -0.48], [-0.02, 0.53, -0.35, -0.07],
               [0.07, 0.04, -0.74, 0.05], [0.82, -0.93, 0.52, 0.07]])
TAUS = (0.4, 1.0)


def two_delay_system() -> DelaySystem:
    """x' = A0 x + A1 x(t - 0.4) + A2 x(t - 1), as 8 channels (4 per delay, grouped by the code)."""
    n = 4
    return DelaySystem(A0, np.zeros((n, 0)), np.zeros((0, n)), B2=np.hstack([A1, A2]),
                       C2=np.vstack([np.eye(n), np.eye(n)]), tau=[TAUS[0]] * n + [TAUS[1]] * n)


def _det(lam: np.ndarray) -> np.ndarray:
    lam = np.asarray(lam)[:, None, None]
    M = (lam * np.eye(4) - A0 - A1 * np.exp(-lam * TAUS[0]) - A2 * np.exp(-lam * TAUS[1]))
    return np.linalg.det(M)


def argument_principle_count(sigma0: float, rho: float, omega: float) -> float:
    """Zeros of det Delta in the rectangle (sigma0, rho) x (-omega, omega), by the winding number."""
    corners = [sigma0 - 1j * omega, rho - 1j * omega, rho + 1j * omega, sigma0 + 1j * omega]
    total = 0.0
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        t = np.linspace(0.0, 1.0, 400)
        for _ in range(40):  # refine where the phase steps by more than pi/4
            f = _det(a + (b - a) * t)
            step = np.angle(f[1:] / f[:-1])
            big = np.abs(step) > np.pi / 4
            if not big.any():
                break
            t = np.sort(np.concatenate([t, 0.5 * (t[:-1] + t[1:])[big]]))
        else:
            raise AssertionError("phase along the contour did not resolve")
        total += step.sum()
    return total / (2 * np.pi)


@pytest.mark.parametrize("sigma0", [0.1, -0.5, -1.3])
def test_count_right_of_line_matches_argument_principle(sigma0):
    sys = two_delay_system()
    spec = rightmost_roots(sys, k=12)
    assert spec.complete and spec.roots.real.min() < sigma0  # the set reaches past the line
    assert np.min(np.abs(spec.roots.real - sigma0)) > 0.1  # no root near the contour
    # every root with Re >= sigma0 has |lambda| <= ||A0|| + sum ||A_k|| e^{-sigma0 tau_k}
    bound = np.linalg.norm(A0, 2) + sum(np.linalg.norm(M, 2) * np.exp(-sigma0 * t)
                                        for M, t in zip((A1, A2), TAUS, strict=True))
    count = argument_principle_count(sigma0, bound + 1.0, bound + 1.0)
    # the winding number is an integer up to the quadrature of the phase (exact sum of steps
    # smaller than pi/4), so 1e-6 only absorbs rounding
    assert abs(count - round(count)) < 1e-6
    assert round(count) == int(np.sum(spec.roots.real > sigma0))
    assert round(count) >= (2 if sigma0 > 0 else 4)  # the example has an unstable pair


def test_two_delay_roots_are_roots():
    sys = two_delay_system()
    spec = rightmost_roots(sys, k=12)
    assert spec.abscissa > 0 and not spec.stable
    for z in spec.roots:
        assert relative_sigma_min(sys, z) < 1e-13  # eps-level: Newton-converged simple roots


# ------------------------------------------------------------- delay-free
def test_delay_free_roots_are_the_known_spectrum():
    """A = V T V^T with V orthogonal and T block diagonal: its eigenvalues are known exactly
    (a +- jb for each 2x2 block [[a, b], [-b, a]], c for each 1x1), not recomputed by eigvals."""
    rng = np.random.default_rng(3)
    known = [complex(0.7, 2.5), complex(0.7, -2.5), complex(-1.2, 0.4), complex(-1.2, -0.4),
             -3.0, 0.25]
    T = np.zeros((6, 6))
    T[:2, :2] = [[0.7, 2.5], [-2.5, 0.7]]
    T[2:4, 2:4] = [[-1.2, 0.4], [-0.4, -1.2]]
    T[4, 4], T[5, 5] = -3.0, 0.25
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    A = V @ T @ V.T
    sys = DelaySystem(A, np.zeros((6, 1)), np.zeros((1, 6)))
    spec = rightmost_roots(sys, k=6)
    # A is normal, so each eigenvalue moves by at most |rounding of A| ~ 6 eps |A| < 1e-14
    np.testing.assert_allclose(np.sort_complex(spec.roots), np.sort_complex(known), atol=1e-13)
    assert spec.degree == 0 and spec.complete
    assert spectral_abscissa(sys) == pytest.approx(0.7, abs=1e-13)


def test_no_states_gives_empty_spectrum():
    spec = rightmost_roots(DelaySystem.gain([[2.0]], inputs=["u"], outputs=["y"]))
    assert len(spec) == 0 and spec.abscissa == -np.inf and spec.stable and spec.to_list() == []


# ------------------------------------------------------------- paper loops
def test_paper_proposed_loop_is_stable():
    loop = paper.table1_scenario("proposed_r5").loop()
    start = time.perf_counter()
    spec = rightmost_roots(loop, k=5)
    elapsed = time.perf_counter() - start
    print(f"\nrightmost_roots(proposed_r5 loop, k=5): {elapsed:.3f} s, N = {spec.degree}, "
          f"roots {np.round(spec.roots, 6).tolist()}")
    assert spec.complete and spec.stable
    for z in spec.roots:
        # the brief's criterion; observed values are ~1e-17 (the loop's scales span 1 to 1e4)
        assert relative_sigma_min(loop, z) <= 1e-10
    # pinned: -0.4123379 at the time of writing; 1e-6 covers a change of collocation degree
    # (the Newton-refined roots do not depend on it beyond ~1e-12)
    assert spec.abscissa == pytest.approx(-0.4123379, rel=1e-6)
    assert np.isclose(spectral_abscissa(loop), spec.abscissa, rtol=1e-9, atol=0.0)
    # independent: the unforced loop's envelope decays at the abscissa. Fitted over [20, 60] s
    # (4 periods of the rightmost pair, the next pair at -0.84 faded by e^-8.6); the fit's bias
    # from the oscillation is 0.25 %, so 1 % separates it from the next root by far
    scn = paper.table1_scenario("proposed_r5")
    res = simulate(loop, 60.0, x0=scn.initial_state(loop))
    assert res.growth_rate(t_start=20.0) == pytest.approx(spec.abscissa, rel=1e-2)


def test_paper_lphgo_loop_is_unstable():
    loop = paper.table1_scenario("lphgo").loop()
    assert loop.is_delay_free
    a = spectral_abscissa(loop)
    assert np.isclose(a, np.linalg.eigvals(loop.A).real.max(), rtol=1e-12)
    assert abs(a - 0.8886) < 1e-4  # the value quoted in the brief, to its 4 digits
    # README: "the loop has eigenvalues 0.889 ± 5.51j", to its 3 digits
    pair = rightmost_roots(loop, k=2).roots
    np.testing.assert_allclose(np.sort_complex(pair), [0.889 - 5.51j, 0.889 + 5.51j], atol=5e-3)


def test_ten_roots_of_paper_loop_cannot_be_certified():
    # the 10th root is near Re = -67; excluding roots outside the trusted disk that far left needs
    # a degree far beyond a 2000x2000 matrix, so the search must refuse, saying why
    loop = paper.table1_scenario("proposed_r5").loop()
    with pytest.raises(RootSearchError, match=r"needs degree N = .* > max_degree") as info:
        rightmost_roots(loop, k=10)
    assert "largest backward error" in str(info.value)
    partial = info.value.spectrum
    assert isinstance(partial, RootsResult) and partial.certified and not partial.complete
    assert np.all(partial.converged)  # the roots found are roots; only completeness is missing


# ----------------------------------------------------------- failure paths
def test_max_degree_too_small_raises_with_residual():
    sys = scalar_dde(1.0, 1.0)
    with pytest.raises(RootSearchError, match=r"largest backward error [0-9.e+-]+") as info:
        rightmost_roots(sys, k=20, max_degree=12)
    assert isinstance(info.value, QuietloopError) and isinstance(info.value, RuntimeError)
    assert "of 20 wanted" in str(info.value)
    spec = rightmost_roots(sys, k=20, max_degree=12, strict=False)
    assert len(spec) < 20  # the trusted disk |lambda| <= 12 holds only the first roots


def test_single_degree_is_never_certified():
    spec = rightmost_roots(scalar_dde(1.0, 1.0), k=2, start_degree=10, max_degree=10, strict=False)
    assert not spec.certified and spec.movement == np.inf
    with pytest.raises(RootSearchError, match="one degree only"):
        rightmost_roots(scalar_dde(1.0, 1.0), k=2, start_degree=10, max_degree=10)


def test_unmet_residual_tolerance_is_reported_not_hidden():
    # residual_tol=1e-30 is below what double precision reaches: no refinement may count as a root
    spec = rightmost_roots(scalar_dde(1.0, 1.0), k=4, residual_tol=1e-30, max_degree=40,
                           strict=False)
    assert not spec.certified and not np.any(spec.converged & (spec.residuals > 1e-30))
    with pytest.raises(RootSearchError, match=r"Newton refinement\(s\) failed, largest backward"):
        rightmost_roots(scalar_dde(1.0, 1.0), k=4, residual_tol=1e-30, max_degree=40)


def test_spurious_eigenvalues_are_not_returned_as_roots():
    # without the trusted disk, the discretization's spurious chain near |lambda| tau_max/2 = N
    # enters the candidates; Newton from there jumps to other roots, which must be flagged
    loop = paper.table1_scenario("proposed_r5").loop()
    A, tau, mats = delay_matrices(loop)
    ev = np.linalg.eigvals(generator_matrix(A, tau, mats, 40))
    norms = (np.linalg.norm(A, 2), np.array([np.linalg.norm(m, 2) for m in mats]))
    with np.errstate(all="ignore"):
        roots, _, conv, _ = _refine_all(ev, np.inf, 12, A, tau, mats, 1e-10, 1e-12, norms)
    assert not conv.all() and conv.any()
    for z, ok in zip(roots, conv, strict=True):
        if ok:
            assert relative_sigma_min(loop, z) < 1e-12
        else:
            assert np.min(np.abs(ev - z)) == 0.0  # reported at its unrefined approximation
            assert relative_sigma_min(loop, z) > 1e-8  # ... which is not a root


def test_double_root_is_flagged_as_ill_conditioned():
    # a tau = 1/e: lambda = W(-1/e) = -1 is a double root, accurate only to ~sqrt(eps) = 1.5e-8,
    # so tol=1e-10 cannot be met and the search must say so instead of running to max_degree
    sys = scalar_dde(np.exp(-1.0), 1.0)
    with pytest.raises(RootSearchError, match="ill-conditioned"):
        rightmost_roots(sys, k=3)
    # whether a looser tolerance then certifies it depends on the LAPACK build: with numpy 2.4
    # the movement drops to 1.8e-7 and Newton converges at both copies of the root; with numpy
    # 1.26 one copy's Newton does not converge and the search runs to max_degree.  What holds on
    # both is the root itself, to about sqrt(eps) times the conditioning
    spec = rightmost_roots(sys, k=3, tol=1e-6, strict=False)
    assert abs(spec.roots[0] + 1.0) < 1e-6 and spec.roots[0].imag == 0.0


def test_neutral_loop_is_refused():
    sys = DelaySystem([[-1.0]], np.zeros((1, 0)), np.zeros((0, 1)), B2=[[1.0]], C2=[[1.0]],
                      D22=[[0.5]], tau=[1.0])
    with pytest.raises(DelayStructureError, match="rightmost_roots"):
        rightmost_roots(sys)
    with pytest.raises(DelayStructureError):
        spectral_abscissa(sys)


@pytest.mark.parametrize("kw", [dict(k=0), dict(k=2.5), dict(tol=-1.0), dict(max_degree=1),
                                dict(start_degree=1)])
def test_bad_arguments(kw):
    with pytest.raises(ParameterError):
        rightmost_roots(scalar_dde(1.0, 1.0), **kw)


def test_not_a_system():
    with pytest.raises(ParameterError, match="DelaySystem"):
        rightmost_roots(np.eye(2))


# ----------------------------------------------------------------- output
def test_to_list_and_plot():
    spec = rightmost_roots(scalar_dde(1.0, 1.0), k=4)
    data = json.loads(json.dumps(spec.to_list()))
    assert len(data) == 4 and data[0] == [spec.roots[0].real, spec.roots[0].imag]
    assert spec.abscissa == pytest.approx(lambertw(-1.0, 0).real, abs=1e-12)
    with pytest.raises(ValueError):
        spec.roots[0] = 0.0  # read-only
    ax = spec.plot()
    assert "Re" in ax.get_xlabel() and "Im" in ax.get_ylabel()
    assert any(np.allclose(line.get_xdata(), 0.0) for line in ax.get_lines())  # imaginary axis
    import matplotlib.pyplot as plt

    plt.close(ax.figure)
