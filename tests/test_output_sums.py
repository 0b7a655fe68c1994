"""The outputs' compiled sums against the matrix products they replace."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop.simulation._output_sums import output_sups, output_values


@pytest.mark.parametrize("shared_u", [True, False])
def test_output_sups_are_the_maxima_of_output_values_and_match_the_matrix_products(shared_u):
    rng = np.random.default_rng(5 + shared_u)
    R, T, n, nu, q, no, P = 4, 37, 9, 2, 3, 5, 6
    X, V = rng.standard_normal((R, T, n)), rng.standard_normal((R, T, q))
    U = rng.standard_normal((1 if shared_u else R, T, nu))
    C1, D11, D12 = (rng.standard_normal((P, no, k)) for k in (n, nu, q))
    rows, plants = np.array([3, 0, 2]), np.array([5, 1, 4])
    start, stop = 6, 30
    sup = np.empty((rows.size, no))
    output_sups(X, U, V, C1, D11, D12, rows, plants, start, stop, sup)
    for g, (r, p) in enumerate(zip(rows, plants, strict=True)):
        u = U[0 if shared_u else r]
        Y = np.empty((1, T, no))
        output_values(X[r: r + 1], u[None], V[r: r + 1], C1[p: p + 1], D11[p: p + 1],
                      D12[p: p + 1], Y)
        # bit for bit the maxima of the values a run's kept outputs hold
        assert np.array_equal(sup[g], np.max(np.abs(Y[0, start:stop]), axis=0))
        # and those are the matrix products, to rounding (sums of 14 terms of size ~1)
        ref = X[r] @ C1[p].T + u @ D11[p].T + V[r] @ D12[p].T
        assert np.allclose(Y[0], ref, rtol=0, atol=1e-13)


def test_output_sups_propagate_nan():
    X = np.ones((1, 10, 2))
    X[0, 4, 1] = np.nan
    U, V = np.zeros((1, 10, 1)), np.zeros((1, 10, 1))
    C1 = np.array([[[1.0, 0.0], [0.0, 1.0]]])
    D11, D12 = np.zeros((1, 2, 1)), np.zeros((1, 2, 1))
    sup = np.empty((1, 2))
    output_sups(X, U, V, C1, D11, D12, np.array([0]), np.array([0]), 0, 10, sup)
    # 1 * nan = nan in output 0 too (0 * nan): both maxima NaN, as np.max of the values
    assert np.isnan(sup).all()
    output_sups(X, U, V, C1, D11, D12, np.array([0]), np.array([0]), 5, 10, sup)
    assert np.array_equal(sup[0], [1.0, 1.0])
