"""The simulator's small compiled helpers against the numpy expressions they replace."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop.simulation._kernel import (
    _ROUGH_WINDOW,
    abs_max_halves,
    last_rough,
    tone_sum,
)


@pytest.mark.parametrize("shape", [(7, 40, 5, 3), (1, 1, 1, 1), (3, 17, 9, 2)])
def test_tone_sum_is_the_real_part_of_the_product_summed_tone_by_tone(shape):
    P, T, k, c = shape
    rng = np.random.default_rng(sum(shape))
    E = rng.standard_normal((T, k)) + 1j * rng.standard_normal((T, k))
    Z = rng.standard_normal((P, k, c)) + 1j * rng.standard_normal((P, k, c))
    out = rng.standard_normal((P, T, c))
    base, ref = out.copy(), out.copy()
    # the same order per element: the tones summed from 0, then added to what was there
    for p in range(P):
        for t in range(T):
            for j in range(c):
                acc = 0.0
                for i in range(k):
                    acc += E[t, i].real * Z[p, i, j].real - E[t, i].imag * Z[p, i, j].imag
                ref[p, t, j] += acc
    tone_sum(E.real.copy(), E.imag.copy(), Z.real.copy(), Z.imag.copy(), out)
    assert np.array_equal(out, ref)
    # and what it adds is the product's real part, to rounding (k terms of size ~1: 1e-13)
    assert np.allclose(out - base, np.real(E @ Z), rtol=0, atol=1e-13 * max(1, k))


def test_abs_max_halves_equals_numpy_with_nan_inf_and_zeros():
    rng = np.random.default_rng(3)
    a = rng.standard_normal((9, 31, 4))
    a[1, 3, 2] = np.nan      # first half
    a[2, 29, 0] = np.nan     # second half
    a[3] = 0.0
    a[4] = -0.0
    a[5, 20, 1] = -np.inf
    for half in (1, 16, 30):
        lo, hi = abs_max_halves(a, half)
        mag = np.max(np.abs(a), axis=2)
        assert np.array_equal(lo, np.max(mag[:, :half], axis=1), equal_nan=True)
        assert np.array_equal(hi, np.max(mag[:, half:], axis=1), equal_nan=True)


def _last_rough_reference(S, r, tol):
    """One difference after another from the end, each summed from j = 0 (the definition)."""
    from math import comb

    coef = [comb(r, j) * (-1) ** (r - j) for j in range(r + 1)]
    out = []
    for p in range(S.shape[0]):
        hit = -1
        for k in range(S.shape[1] - r - 1, -1, -1):
            if any(abs(sum_in_order(coef, S[p, k: k + r + 1, c])) > tol[p] for c in range(S.shape[2])):
                hit = k
                break
        out.append(hit)
    return np.array(out)


def sum_in_order(coef, values):
    acc = 0.0
    for cj, v in zip(coef, values, strict=True):
        acc += cj * v
    return acc


@pytest.mark.parametrize("K", [3, 7, 8, _ROUGH_WINDOW + 6, 3 * _ROUGH_WINDOW + 11])
def test_last_rough_finds_the_last_rough_difference(K):
    rng = np.random.default_rng(K)
    r, P, q = 6, 7, 3
    t = np.linspace(0, 1, K)
    S = np.sin(3 * t)[None, :, None] * rng.uniform(0.5, 2, (P, 1, q))  # smooth: tiny differences
    for p, k in zip(range(1, P), (0, K // 3, K // 2, K - 1, K - 2, K // 5), strict=False):
        S[p, k, p % q] += 1e-3 * (p + 1)  # a kink: rough differences around k
    S[6, K // 4, 1] = np.nan  # NaN is not rough (its differences never exceed)
    tol = np.full(P, 1e-6)
    last = np.empty(P, np.int64)
    last_rough(S, r, tol, last)
    assert np.array_equal(last, _last_rough_reference(S, r, tol))
    if K > _ROUGH_WINDOW:  # smooth enough on this grid: only the kinks are rough
        assert (last[1:6] >= 0).all() and last[0] == -1
    elif K < r + 1:
        assert (last == -1).all()  # no difference fits
