"""The compiled float sweep of the certificate against the numpy formulas it replaces, and the
proved witness zero against closed forms, on the paper's designs and the plant zoo."""

from __future__ import annotations

import cmath
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import lambertw

from quietloop import paper
from quietloop.analysis._characteristic._exclusion import proved_root
from quietloop.analysis._characteristic._family import characteristic_family, quasi_polynomial_family
from quietloop.analysis._characteristic._float_margin import float_margin
from quietloop.analysis._characteristic._margin_kernel import (
    best_direction_at,
    margins_at,
    rows_at,
    sweep,
    sweep_candidates,
)
from quietloop.analysis._characteristic._valueset import _affine_margin, support_candidates, witness_offsets
from quietloop.tuning._file import load_design

ZOO = sorted((Path(__file__).parent / "zoo").glob("*.toml"))


def _families():
    out = {row: characteristic_family(paper.table1_scenario(row).box,
                                      paper.table1_scenario(row).law, "nominal")
           for row in ("proposed_r2", "proposed_r5", "hgo", "lphgo_injected")}
    for path in ZOO:
        scenario, _ = load_design(path)
        fam = characteristic_family(scenario.box, scenario.law, "nominal")
        if fam.affine:
            out[path.stem] = fam
    return out


FAMILIES = _families()


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_compiled_sweep_equals_the_numpy_formula(name):
    fam = FAMILIES[name]
    tau, P = fam.coefficients()
    for beta in (0.0, 0.07, -0.2):
        w = fam.frequency_grid(300.0, 400)
        rows = rows_at(P, tau, beta, w)
        # the rows: shared powers and real dot products (compiled) against a complex matrix
        # product of the powers (numpy); the same sums in another order, so they agree to the
        # rounding of the largest term
        ref = fam.rows(-beta + 1j * w)
        scale = np.abs(fam.rows(-beta + 1j * w)).max(axis=1, keepdims=True) + 1e-300
        assert np.max(np.abs(rows - ref) / scale) < 1e-11
        # the margin at every point: the same closed form on the same row values is the same
        # float computation (every direction, sum and division in the same order)
        vals = {"c": rows[:, 0], "g": rows[:, 1:]}
        m_ref = np.minimum(_affine_margin(vals, fam)[0], 100.0)
        m, rows2 = sweep(P, tau, fam.w_plus, fam.w_minus, beta, w, 100.0)
        assert np.array_equal(rows, rows2)
        assert np.array_equal(m, m_ref) or np.allclose(m, m_ref, rtol=1e-12, atol=0)
        assert np.array_equal(margins_at(P, tau, fam.w_plus, fam.w_minus, beta, w, 100.0), m)


def _candidates_numpy(m, rows, wp, wm, keep, per_generator):
    """The post-sweep scan in numpy: the estimate's former code, with ``Im(conj(g) c)`` and
    ``-Re(c / g)`` written in real arithmetic as the kernel forms them (numpy's complex
    product may fuse its multiply-adds, which moves the sign where c and g are nearly
    parallel and the product is rounding: there the sign flickers either way)."""
    interior = np.flatnonzero((m[1:-1] <= m[:-2]) & (m[1:-1] <= m[2:])) + 1
    pool = np.unique(np.concatenate([interior, [0, int(np.argmin(m)), len(m) - 1]]))
    cands = pool[np.argsort(m[pool], kind="stable")[:keep]]
    gens, idx = [], []
    cr, ci = rows[:, 0].real, rows[:, 0].imag
    for i in range(rows.shape[1] - 1):
        gr, gi = rows[:, 1 + i].real, rows[:, 1 + i].imag
        cross = gr * ci - gi * cr
        js = np.flatnonzero(np.sign(cross[:-1]) * np.sign(cross[1:]) < 0)
        if not js.size:
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            den = gr * gr + gi * gi
            along = -(cr * gr + ci * gi) / den
            need = np.where(along >= 0, along / wp[i], -along / wm[i])
        need = np.where(np.isnan(need) | (den == 0), np.inf, need)
        rank = np.minimum(need[js], need[js + 1])
        chosen = js[np.argsort(rank, kind="stable")[:per_generator]]
        gens += [i] * chosen.size
        idx += chosen.tolist()
    return cands, np.array(gens, dtype=np.int64), np.array(idx, dtype=np.int64)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_compiled_post_sweep_scan_equals_the_numpy_one(name):
    fam = FAMILIES[name]
    tau, P = fam.coefficients()
    for beta in (0.0, 0.07):
        w = fam.frequency_grid(300.0, 400)
        m, rows = sweep(P, tau, fam.w_plus, fam.w_minus, beta, w, 100.0)
        for keep, per in ((4, 64), (2, 3)):
            got = sweep_candidates(m, rows, fam.w_plus, fam.w_minus, keep, per)
            ref = _candidates_numpy(m, rows, fam.w_plus, fam.w_minus, keep, per)
            for a, b in zip(got, ref, strict=True):
                assert np.array_equal(a, b)


@pytest.mark.parametrize("name", ["proposed_r5", "two_mass_spring", "hgo"])
def test_the_best_direction_has_the_largest_slack(name):
    fam = FAMILIES[name]
    tau, P = fam.coefficients()
    for x in (0.5, 3.0, 40.0):
        for m in (0.5, 1.0):
            n = best_direction_at(P, tau, fam.w_plus, fam.w_minus, 0.0, x, m)
            vals = fam.evaluate(np.array([1j * x]))
            c, g = vals["c"][0], vals["g"][0]
            cands = support_candidates(vals["c"], vals["g"])[0]

            def slack(d, c=c, g=g, m=m):
                pr = (np.conj(d) * g).real
                return -(np.conj(d) * c).real - m * np.maximum(fam.w_plus * pr,
                                                                 -fam.w_minus * pr).sum()

            assert abs(abs(n) - 1) < 1e-12
            assert slack(n) >= max(slack(d) for d in cands) * (1 - 1e-12) - 1e-12 * abs(c)


def test_the_float_margin_matches_a_dense_scan_of_the_formula():
    # an independent reference: the numpy closed form on 200,000 frequencies
    fam = FAMILIES["proposed_r5"]
    est, w_c = float_margin(fam, 0.0, 700.0, 100.0)
    w = np.linspace(0.0, 700.0, 200_001)
    vals = fam.evaluate(1j * w)
    dense = _affine_margin(vals, fam)[0]
    assert est <= dense.min() * (1 + 1e-9)  # the refinement finds at least the scan's minimum
    assert w_c == pytest.approx(w[np.argmin(dense)], abs=0.01)
    # m*(omega) has a kink at its minimum (slope ~0.04 per rad/s here), so the scan's spacing
    # (3.5e-3 rad/s) leaves a gap of ~1e-4: scan again at 1e-6 rad/s about the critical point
    fine = np.linspace(w_c - 0.01, w_c + 0.01, 20_001)
    local = _affine_margin(fam.evaluate(1j * fine), fam)[0]
    assert est <= local.min() * (1 + 1e-12)
    assert est == pytest.approx(local.min(), rel=1e-7)


def _delay_family(a: float, tau: float = 1.0):
    """lambda + a e^{-lambda tau}, a uncertain in [a - 0.1, a + 0.1]."""
    return quasi_polynomial_family({0.0: [0.0, 1.0], tau: [a]},
                                   {"a": {"value": a, "interval": (a - 0.1, a + 0.1),
                                          "terms": {tau: [1.0]}}})


def test_a_proved_zero_is_where_lambert_w_puts_it():
    # lambda + a e^{-lambda} = 0 has the zeros W_k(-a)/1; for a > pi/2 the principal pair is
    # right of the axis
    a = 1.7
    fam = _delay_family(a)
    exact = complex(lambertw(-a, 0))
    root = exact + 1e-13
    r = proved_root(fam, {"a": a}, root, 0.0)
    assert r is not None and r < 1e-6 and abs(root - exact) <= r
    assert exact.real > 0 and proved_root(fam, {"a": a}, root, -(exact.real + 1e-9)) is None
    # on the line itself (beta None): proved, wherever the line is
    assert proved_root(fam, {"a": a}, root, None) is not None
    # no zero there: nothing is proved
    assert proved_root(fam, {"a": a}, root + 0.05j, 0.0) is None
    # and the zero left of the axis (a < pi/2) is not claimed right of it
    b = 1.2
    left = complex(lambertw(-b, 0))
    assert left.real < 0
    assert proved_root(_delay_family(b), {"a": b}, left, 0.0) is None


def test_the_closed_form_witness_offsets_put_zero_on_the_value_set():
    for name in ("proposed_r5", "proposed_r2", "two_mass_spring"):
        fam = FAMILIES[name]
        est, w_c = float_margin(fam, 0.0, 700.0, 100.0)
        wit = witness_offsets(fam, 0.0, w_c)
        assert wit["scale"] == pytest.approx(est, rel=1e-9)
        delta = np.array([wit["offsets"][n] for n in fam.names])
        assert np.all(delta <= est * fam.w_plus * (1 + 1e-9) + 1e-15)
        assert np.all(-delta <= est * fam.w_minus * (1 + 1e-9) + 1e-15)
        v = fam.member(delta, np.array([1j * w_c]))[0]
        size = abs(fam.evaluate(np.array([1j * w_c]))["c"][0])
        assert abs(v) <= 1e-8 * size


def test_rows_are_exact_on_lambda_plus_a_exp():
    fam = _delay_family(0.9, tau=0.5)
    tau, P = fam.coefficients()
    s = complex(-0.3, 2.0)
    rows = rows_at(P, tau, 0.3, np.array([2.0]))[0]
    assert rows[0] == pytest.approx(s + 0.9 * cmath.exp(-0.5 * s), rel=1e-15)
    assert rows[1] == pytest.approx(cmath.exp(-0.5 * s), rel=1e-15)
    assert math.isfinite(abs(rows[0]))


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_the_reference_abscissa_equals_the_rightmost_root(name):
    # the zoo and the paper's designs: the characteristic function's rightmost zero against
    # the loop's certified rightmost root (eigenvalues of the discretised generator)
    from quietloop.analysis._certificate._robust import loop_abscissa
    from quietloop.analysis._characteristic._zero_count import reference_abscissa

    if name in ("proposed_r2", "proposed_r5", "hgo", "lphgo_injected"):
        scn = paper.table1_scenario(name)
    else:
        scn, _ = load_design(Path(__file__).parent / "zoo" / f"{name}.toml")
    ref = loop_abscissa(scn.box, scn.law, scn.box.nominal_point)
    assert math.isfinite(ref)
    got = reference_abscissa(FAMILIES[name], ref - 0.5)
    assert got == pytest.approx(ref, abs=1e-9)  # both Newton-refined roots of the same loop
    assert math.isnan(reference_abscissa(FAMILIES[name], ref + 0.01))  # nothing right of it


def test_the_certificate_carries_its_margin_curve():
    import quietloop as ql

    scn = paper.table1_scenario("proposed_r5")
    cert = ql.robust_stability_margin(scn.box, scn.law, rigorous=False, decay_rate=False)
    w = np.linspace(cert.critical_omega - 0.01, cert.critical_omega + 0.01, 2001)
    curve = cert.margin_curve(w)
    assert curve.min() == pytest.approx(cert.margin[0], rel=1e-6)
    from dataclasses import replace

    from quietloop import ParameterError
    with pytest.raises(ParameterError, match="family"):
        replace(cert, family=None).margin_curve(w)
