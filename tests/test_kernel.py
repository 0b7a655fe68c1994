"""The simulator's small compiled helpers against the numpy expressions they replace."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop.simulation._kernel import abs_max_halves, tone_sum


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
