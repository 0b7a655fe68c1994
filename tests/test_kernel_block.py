"""The block kernel advances plants side by side: each plant's numbers are bit for bit those of
:func:`run_kernel` on that plant alone, whether its run finishes, diverges or overflows."""

from __future__ import annotations

import numpy as np

from quietloop.simulation._grid import breakpoint_mask, piece_bounds
from quietloop.simulation._kernel import BLOCK, run_kernel, run_kernel_stack
from quietloop.simulation._weights import delay_weights


def _stack(P, rng, n=4, q=2, dt=0.01):
    shifts = rng.choice([0.0, 3.0, 60.0], size=P, p=[0.6, 0.25, 0.15])  # decaying, growing, blowing up
    A = rng.normal(size=(P, n, n)) - 2.0 * np.eye(n) + shifts[:, None, None] * np.eye(n)
    B2 = rng.normal(size=(P, n, q)) * 0.7
    C2 = rng.normal(size=(P, q, n))
    Phi, Gam, widths, bases = delay_weights(A, B2, dt, 6)
    return Phi, Gam, widths, bases, C2


def _run_both(P, N, shared, threshold, stride, seed):
    rng = np.random.default_rng(seed)
    n, q = 4, 2
    Phi, Gam, widths, bases, C2 = _stack(P, rng, n, q)
    m = np.array([7, 12], dtype=np.int64)
    L = int(m.max()) + 3
    F = rng.normal(size=(1 if shared else P, N, n)) * 0.1
    hist = rng.normal(size=(1 if shared else P, L + 1, q))
    S_in = rng.normal(size=(N + 1, q)) * 0.1
    lb, rb = piece_bounds(breakpoint_mask(m, N + 1, 5), N + 10)
    x0 = rng.normal(size=(P, n))
    X = np.zeros((P, N // stride + 1, n))
    S = np.zeros((P, N + 1, q))
    status, k_end = np.zeros(P, np.int64), np.zeros(P, np.int64)
    run_kernel_stack(Phi, F, Gam, widths, bases, m, C2, S_in, hist, lb, rb, x0, threshold, stride,
                     0, X, S, status, k_end)
    for p in range(P):
        Xp, Sp = np.zeros_like(X[p]), np.zeros_like(S[p])
        st, ke = run_kernel(Phi[p], F[0 if shared else p], Gam[p], widths, bases, m, C2[p], S_in,
                            hist[0 if shared else p], lb, rb, x0[p], threshold, stride, 0, Xp, Sp)
        assert (status[p], k_end[p]) == (st, ke), p
        # bit for bit (NaN where both overflowed to it)
        np.testing.assert_array_equal(X[p], Xp)
        np.testing.assert_array_equal(S[p], Sp)
    return status


def test_blocks_match_single_runs_bit_for_bit():
    # 2 full blocks and a partial one; the growing members pass the threshold and stop
    status = _run_both(2 * BLOCK + 5, 400, shared=False, threshold=1e6, stride=3, seed=1)
    assert {0, 1} <= set(status.tolist())


def test_overflow_and_shared_rows_match_single_runs():
    # no threshold: the fast-growing members overflow to inf (status 2) mid-block
    status = _run_both(BLOCK + 3, 2000, shared=True, threshold=np.inf, stride=1, seed=2)
    assert 2 in status.tolist() and 0 in status.tolist()


def test_saving_from_a_later_index_keeps_those_rows_of_the_full_run():
    # rows from index 37 every 4th: the full run's rows there, bit for bit, in blocks and alone
    rng = np.random.default_rng(4)
    P, N, n, q, stride, start = BLOCK + 3, 300, 4, 2, 4, 37
    Phi, Gam, widths, bases, C2 = _stack(P, rng, n, q)
    m = np.array([7, 12], dtype=np.int64)
    F = rng.normal(size=(P, N, n)) * 0.1
    hist = rng.normal(size=(P, int(m.max()) + 4, q))
    S_in = rng.normal(size=(N + 1, q)) * 0.1
    lb, rb = piece_bounds(breakpoint_mask(m, N + 1, 5), N + 10)
    x0 = rng.normal(size=(P, n))

    def run(stride, start, P):
        X = np.full((P, (N - start) // stride + 1, n), np.nan)
        S = np.zeros((P, N + 1, q))
        status, k_end = np.zeros(P, np.int64), np.zeros(P, np.int64)
        run_kernel_stack(Phi[:P], F[:P], Gam[:P], widths, bases, m, C2[:P], S_in, hist[:P], lb,
                         rb, x0[:P], 1e6, stride, start, X, S, status, k_end)
        return X, S, status, k_end

    full, S, status, k_end = run(1, 0, P)
    for count in (P, 1):  # the block kernel and run_kernel
        part, S2, status2, k_end2 = run(stride, start, count)
        np.testing.assert_array_equal(k_end2, k_end[:count])
        np.testing.assert_array_equal(status2, status[:count])
        np.testing.assert_array_equal(S2, S[:count])
        for p in range(count):
            rows = start + stride * np.arange(part.shape[1])
            reached = rows <= k_end[p]
            np.testing.assert_array_equal(part[p, reached], full[p, rows[reached]])
            assert np.isnan(part[p, ~reached]).all()  # past the stop: never written
    assert 1 in status.tolist() and 0 in status.tolist()
