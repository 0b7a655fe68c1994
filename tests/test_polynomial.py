"""Robust Hurwitz verdicts for F = Q + alpha k R D (analysis.polynomial), against independent references.

References: ``numpy.roots`` / batched companion eigenvalues (LAPACK, no Routh array), the
closed-form quartic criterion (a_i > 0, a3 a2 a1 > a1^2 + a3^2 a0), hand-written
Kharitonov polynomials, and dense sampling of the box.  Root real parts from LAPACK
are accurate to ~1e-12 for these well-conditioned polynomials of degree <= 8 with
O(1..100) coefficients, so a 1e-6 exclusion band around the imaginary axis and
strict sign tests on clearly (un)stable points are safe.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from quietloop import ParameterError, paper
from quietloop._model._control import OutputFeedback
from quietloop._model._plant import Plant
from quietloop._model._uncertainty import ParameterBox
from quietloop.analysis._certificate._polynomial import (
    IdealLoopResult,
    ideal_loop_robustness,
    kharitonov_polynomials,
    routh_hurwitz,
)
from quietloop.estimators import DelayedDifferences

LAW = OutputFeedback(paper.ALPHA, paper.D, DelayedDifferences(0.05, 4))


def max_real_root(coefficients_desc: np.ndarray) -> np.ndarray:
    """Largest real part of the roots of each (monic) row, via companion eigenvalues."""
    c = np.atleast_2d(np.asarray(coefficients_desc, dtype=float))
    c = c / c[:, :1]
    n = c.shape[1] - 1
    comp = np.zeros((c.shape[0], n, n))
    comp[:, 0, :] = -c[:, 1:]
    comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(comp).real.max(axis=1)


def f_rows(box: ParameterBox, law: OutputFeedback, points: np.ndarray) -> np.ndarray:
    """F (descending) at box points, built here from the definition F = Q + alpha k R D."""
    rows = []
    for x in np.atleast_2d(points):
        c = dict(box.plant.coefficients)
        c.update(zip(box.names, x.tolist(), strict=True))
        Q = [1.0, *(c[f"q{i}"] for i in reversed(range(box.plant.n)))]
        R = [1.0, *(c[f"r{i}"] for i in reversed(range(box.plant.m)))]
        rows.append(np.polyadd(Q, law.alpha * c["k"] * np.polymul(R, list(law.d)[::-1])))
    return np.array(rows)


def witness_point(box: ParameterBox, verdict: IdealLoopResult) -> np.ndarray:
    assert verdict.witness is not None
    assert set(verdict.witness) == set(box.names)
    assert box.contains(verdict.witness, tol=1e-12)
    return np.array([verdict.witness[name] for name in box.names])


def quartic_hurwitz(a_desc) -> bool:
    """Hurwitz criterion of a monic quartic, written out (Liénard-Chipart)."""
    _, a3, a2, a1, a0 = a_desc
    return min(a3, a2, a1, a0) > 0 and a3 * a2 * a1 > a1**2 + a3**2 * a0


# ------------------------------------------------------------------ routh_hurwitz
def test_routh_hurwitz_matches_numpy_roots_on_random_polynomials():
    rng = np.random.default_rng(20240611)
    checked, stable = 0, 0
    while checked < 200:
        degree = int(rng.integers(1, 9))
        if rng.random() < 0.5:  # from roots, mostly in the left half-plane
            re = rng.uniform(-3.0, 0.7, degree)
            im = rng.uniform(0.0, 3.0, degree) * (rng.random(degree) < 0.5)
            roots = np.concatenate([re[: degree // 2] + 1j * im[: degree // 2],
                                    re[: degree // 2] - 1j * im[: degree // 2], re[2 * (degree // 2):]])
            coeffs = np.real(np.poly(roots)) * rng.uniform(0.5, 3.0) * rng.choice([-1, 1])
        else:  # raw coefficients, positive-leaning
            coeffs = rng.uniform(-0.5, 3.0, degree + 1)
            coeffs[0] = rng.uniform(0.5, 2.0)
        worst = float(np.max(np.roots(coeffs).real))
        if abs(worst) < 1e-6:
            continue  # too close to the imaginary axis for a floating-point reference
        assert routh_hurwitz(coeffs) == (worst < 0), (coeffs, worst)
        checked += 1
        stable += worst < 0
    assert 30 < stable < 170  # both answers were exercised


@pytest.mark.parametrize(("coeffs", "expected"), [
    ([1.0, 3.0, 3.0, 1.0], True),             # (s + 1)^3
    ([-1.0, -3.0, -3.0, -1.0], True),         # sign of the whole polynomial is irrelevant
    ([2.5], True),                            # nonzero constant: no roots
    ([1.0, 1.0], True),
    ([1.0, 0.0], False),                      # root at 0
    ([1.0, 0.0, 1.0], False),                 # roots +-j: zero coefficient
    ([1.0, 1.0, 1.0, 1.0], False),            # (s + 1)(s^2 + 1): zero row in the Routh array
    ([1.0, 1.0, 2.0, 2.0, 3.0], False),       # premature zero in the first column
    ([1.0, 1.0, 2.0, 8.0], False),            # positive coefficients, RHP pair
    ([0.0, 1.0, 1.0], False),                 # zero leading coefficient: degree not attained
])
def test_routh_hurwitz_special_cases(coeffs, expected):
    assert routh_hurwitz(coeffs) is expected
    worst = float(np.max(np.roots(coeffs).real)) if len(coeffs) > 1 and coeffs[0] != 0 else np.nan
    if abs(worst) > 1e-6:  # roots on the imaginary axis are left to the exact test
        assert (worst < 0) == expected


@pytest.mark.parametrize("bad", [[], [1.0, np.nan], [[1.0, 2.0]], "abc"])
def test_routh_hurwitz_rejects_bad_input(bad):
    with pytest.raises(ParameterError):
        routh_hurwitz(bad)


# ------------------------------------------------------------------ Kharitonov
def test_kharitonov_polynomials_of_a_textbook_quartic():
    # a0 in [1, 2], a1 in [3, 4], a2 in [5, 6], a3 in [7, 8], a4 in [9, 10]; by hand, ascending:
    # K1 = a0- a1- a2+ a3+ a4- = 1, 3, 6, 8, 9     K2 = a0+ a1+ a2- a3- a4+ = 2, 4, 5, 7, 10
    # K3 = a0- a1+ a2+ a3- a4- = 1, 4, 6, 7, 9     K4 = a0+ a1- a2- a3+ a4+ = 2, 3, 5, 8, 10
    lower, upper = [9, 7, 5, 3, 1], [10, 8, 6, 4, 2]
    expected = [[9, 8, 6, 3, 1], [10, 7, 5, 4, 2], [9, 7, 6, 4, 1], [10, 8, 5, 3, 2]]
    got = kharitonov_polynomials(lower, upper)
    assert len(got) == 4
    for k, e in zip(got, expected, strict=True):
        np.testing.assert_array_equal(k, e)


def test_kharitonov_polynomials_reject_bad_bounds():
    with pytest.raises(ParameterError, match="exceeds upper"):
        kharitonov_polynomials([1, 2, 3], [1, 1, 4])
    with pytest.raises(ParameterError):
        kharitonov_polynomials([1, 2, 3], [1, 2])


def test_paper_box_is_robustly_hurwitz_by_kharitonov():
    v = ideal_loop_robustness(paper.box(), LAW)
    assert v.method == "kharitonov" and v.hurwitz and v.witness is None
    assert v.details["failing"] == []
    # a3 = q3 + 3.5 in [2.5, 3.6], a2 = q2 + 14 in [12, 16], a1 = q1 + 10.5 in [7.5, 13.5],
    # a0 = q0 + 6.3 in [5.3, 7.3]; the four Kharitonov polynomials by hand:
    expected = {"K1": [1, 3.6, 16, 7.5, 5.3], "K2": [1, 2.5, 12, 13.5, 7.3],
                "K3": [1, 2.5, 16, 13.5, 5.3], "K4": [1, 3.6, 12, 7.5, 7.3]}
    for entry in v.details["polynomials"]:
        np.testing.assert_allclose(entry["coefficients"], expected[entry["name"]], rtol=1e-14)
        assert entry["hurwitz"] and quartic_hurwitz(entry["coefficients"])
        # each is F at the box corner it names
        corner = np.array([entry["corner"][n] for n in paper.box().names])
        np.testing.assert_allclose(f_rows(paper.box(), LAW, corner)[0], entry["coefficients"], rtol=1e-14)


def test_paper_box_verdict_agrees_with_vertices_and_dense_sampling():
    box = paper.box()
    v = ideal_loop_robustness(box, LAW)
    vertices_stable = bool(np.all(max_real_root(f_rows(box, LAW, box.vertices())) < 0))
    assert vertices_stable == v.hurwitz  # necessary condition, both ways here
    worst = max_real_root(f_rows(box, LAW, box.sample(2000, seed=3)))
    assert np.all(worst < 0)
    assert worst.max() < -0.05  # clearly stable: not a numerical coincidence


def test_widened_q0_fails_with_a_witness():
    box = ParameterBox(paper.box().plant, {**paper.BOX_INTERVALS, "q0": (-10.0, 1.0)})
    v = ideal_loop_robustness(box, LAW)
    assert v.method == "kharitonov" and not v.hurwitz
    assert v.details["failing"] == ["K1", "K3"]  # the two that take a0 at its lower end -3.7
    x = witness_point(box, v)
    assert x[box.names.index("q0")] == -10.0
    assert max_real_root(f_rows(box, LAW, x))[0] > 0  # F(0) = -3.7 < 0: a positive real root
    assert not np.all(max_real_root(f_rows(box, LAW, box.vertices())) < 0)


def test_degenerate_k_interval_keeps_the_kharitonov_path():
    box = ParameterBox(paper.box().plant, {**paper.BOX_INTERVALS, "k": (1.0, 1.0)})
    v = ideal_loop_robustness(box, LAW)
    assert v.method == "kharitonov" and v.hurwitz
    assert v.details["polynomials"][0]["corner"]["k"] == 1.0
    # a zero-width k interval away from the nominal k is the plant with that k
    shifted = ideal_loop_robustness(ParameterBox(paper.box().plant, {**paper.BOX_INTERVALS,
                                                                     "k": (0.5, 0.5)}), LAW)
    reference = ideal_loop_robustness(paper.box(Plant(Q=paper.box().plant.Q, k=0.5)), LAW)
    assert shifted.details["polynomials"] == [{**e, "corner": {**e["corner"], "k": 0.5}}
                                              for e in reference.details["polynomials"]]
    assert shifted.hurwitz is reference.hurwitz is False


# ------------------------------------------------------------------ zero exclusion
def slices_stable(k_values, plant=None) -> np.ndarray:
    """Reference for the paper box with k uncertain: at fixed k the q_i enter independently,
    so Kharitonov's theorem decides each slice; each polynomial checked with companion eigenvalues."""
    plant = plant or paper.box().plant
    out = []
    for k in k_values:
        box = ParameterBox(plant, paper.BOX_INTERVALS)
        lo = f_rows(box, LAW, box.lower)[0] + (k - 1) * np.r_[0, LAW.alpha * np.array(LAW.d)[::-1]]
        hi = f_rows(box, LAW, box.upper)[0] + (k - 1) * np.r_[0, LAW.alpha * np.array(LAW.d)[::-1]]
        out.append(bool(np.all(max_real_root(np.array(kharitonov_polynomials(lo, hi))) < 0)))
    return np.array(out)


def test_uncertain_k_is_exact_near_the_threshold():
    # the smallest k whose whole q-slice is Hurwitz, by bisection on the slice reference
    a, b = 0.5, 0.9
    assert not slices_stable([a])[0] and slices_stable([b])[0]
    for _ in range(30):
        mid = 0.5 * (a + b)
        a, b = (a, mid) if slices_stable([mid])[0] else (mid, b)
    assert np.all(slices_stable(np.linspace(b, 2.0, 201)))
    plant = paper.box().plant
    ok = ideal_loop_robustness(ParameterBox(plant, {**paper.BOX_INTERVALS, "k": (b + 0.01, 2.0)}), LAW)
    bad = ideal_loop_robustness(ParameterBox(plant, {**paper.BOX_INTERVALS, "k": (b - 0.01, 2.0)}), LAW)
    assert ok.method == bad.method == "zero-exclusion"
    assert ok.details["dependence"] == "affine" and ok.hurwitz and ok.details["margin"] > 0
    assert 0 <= ok.details["worst_omega"] <= ok.details["omega_max"]
    assert not bad.hurwitz and bad.details["conclusive"]


@pytest.mark.parametrize(("k_range", "expected"), [((0.9, 2.0), True), ((0.5, 2.0), False)])
def test_uncertain_k_agrees_with_dense_sampling(k_range, expected):
    box = ParameterBox(paper.box().plant, {**paper.BOX_INTERVALS, "k": k_range})
    v = ideal_loop_robustness(box, LAW)
    assert v.method == "zero-exclusion" and v.hurwitz is expected
    assert bool(np.all(slices_stable(np.linspace(*k_range, 101)))) is expected
    worst = max_real_root(f_rows(box, LAW, box.sample(2000, seed=7)))
    if expected:
        assert np.all(worst < 0) and v.witness is None
    else:
        assert np.any(worst > 0)
        assert max_real_root(f_rows(box, LAW, witness_point(box, v)))[0] > 0


def test_constant_term_crossing_zero_gives_a_witness():
    # F(0) = q0 + alpha k d0 = q0 + 6.3 k < 0 at q0 = -1, k = 0.05
    box = ParameterBox(paper.box().plant, {**paper.BOX_INTERVALS, "k": (0.05, 2.0)})
    v = ideal_loop_robustness(box, LAW)
    assert not v.hurwitz and v.details["conclusive"]
    assert max_real_root(f_rows(box, LAW, witness_point(box, v)))[0] > 0


def test_instability_inside_the_k_interval_is_found():
    # F = s^4 + (3 + k) s^3 + (2 + k) s^2 + 4k s + 2k: Delta_3 = 2k (k - 1)(k - 3), so F is
    # Hurwitz for k in (0, 1) and (3, inf) only; the corners k = 0.9, 8 and the centre are stable
    plant = Plant.from_coefficients([0.0, 0.0, 2.0, 3.0])
    law = OutputFeedback(1.0, (2.0, 4.0, 1.0, 1.0), DelayedDifferences(0.05, 4))
    box = ParameterBox(plant, {"k": (0.9, 8.0)})
    assert np.all(max_real_root(f_rows(box, law, np.array([[0.9], [4.45], [8.0]]))) < 0)
    v = ideal_loop_robustness(box, law)
    assert not v.hurwitz and v.details["conclusive"]
    assert v.details["failure_omega"] == pytest.approx(1.0, abs=1e-6)  # F(j) = (k-1)(1 + 3j)
    x = witness_point(box, v)
    assert 1.0 < x[0] < 3.0 and max_real_root(f_rows(box, law, x))[0] > 0
    for k_range in ((3.2, 8.0), (0.2, 0.95)):
        assert ideal_loop_robustness(ParameterBox(plant, {"k": k_range}), law).hurwitz


MULTI_PLANT = Plant(Q=(1.0, 1.0, 1.0, 1.0, 0.0), R=(1.0, 2.0))


@pytest.mark.parametrize(("alpha", "intervals", "expected"), [
    (2.0, {"q1": (-0.5, 0.5), "r0": (1.0, 3.0), "k": (0.2, 2.0)}, True),
    (5.0, {"q0": (-0.5, 0.5), "r0": (0.5, 2.0), "k": (0.5, 2.0)}, True),
    (1.0, {"q0": (-0.5, 0.5), "r0": (0.5, 2.0), "k": (0.5, 2.0)}, False),
])
def test_multilinear_k_and_r_agree_with_dense_sampling(alpha, intervals, expected):
    law = OutputFeedback(alpha, (1.0, 2.0, 1.0), DelayedDifferences(0.05, 3))
    box = ParameterBox(MULTI_PLANT, intervals)
    v = ideal_loop_robustness(box, law)
    assert v.method == "zero-exclusion" and v.details["dependence"] == "multilinear"
    assert v.hurwitz is expected and v.details["conclusive"]
    worst = max_real_root(f_rows(box, law, box.sample(2000, seed=11)))
    if expected:
        assert np.all(worst < 0)
    else:
        assert max_real_root(f_rows(box, law, witness_point(box, v)))[0] >= 0


def test_multilinear_case_needs_and_reports_subdivision():
    law = OutputFeedback(2.0, (1.0, 2.0, 1.0), DelayedDifferences(0.05, 3))
    v = ideal_loop_robustness(ParameterBox(MULTI_PLANT, {"q1": (-0.5, 0.5), "r0": (1.0, 3.0),
                                                         "k": (0.2, 2.0)}), law)
    assert v.hurwitz and v.details["subdivided"] and v.details["pieces"] > 1


# ------------------------------------------------------------------ output and errors
def test_verdicts_are_json_serialisable():
    boxes = [paper.box(), ParameterBox(paper.box().plant, {**paper.BOX_INTERVALS, "k": (0.5, 2.0)}),
             ParameterBox(paper.box().plant, {**paper.BOX_INTERVALS, "k": (0.9, 2.0)})]
    for box in boxes:
        d = ideal_loop_robustness(box, LAW).to_dict()
        assert json.loads(json.dumps(d)) == d
        assert set(d) == {"hurwitz", "method", "details", "witness"}


@pytest.mark.parametrize("intervals", [{}, {"q0": (0.5, 0.5)}, {"q0": (0.0, 0.0), "k": (1.0, 1.0)}])
def test_point_box_is_rejected(intervals):
    with pytest.raises(ParameterError, match="single point, not a box"):
        ideal_loop_robustness(ParameterBox(paper.box().plant, intervals), LAW)


def test_bad_arguments_are_rejected():
    with pytest.raises(ParameterError, match="relative degree"):
        ideal_loop_robustness(paper.box(), OutputFeedback(7.0, (1.0, 2.0, 1.0), DelayedDifferences(0.05, 3)))
    with pytest.raises(ParameterError, match="ParameterBox"):
        ideal_loop_robustness(paper.BOX_INTERVALS, LAW)
    with pytest.raises(ParameterError, match="OutputFeedback"):
        ideal_loop_robustness(paper.box(), (7.0, paper.D))


def test_physical_parameters_ideal_loop_by_zero_exclusion():
    # F = s^4 + 2 ks s^2 + 7 ks (0.5 s^3 + 2 s^2 + 1.5 s + 0.9): affine in ks (exact test); its
    # Hurwitz range, by the Routh array on a sweep (an independent test), starts near ks = 0.216
    from quietloop._model._plant_model import PlantModel

    model = PlantModel(Q=[1, 0, "2*ks", 0, 0], k="ks", parameters=["ks"])
    law = OutputFeedback(paper.ALPHA, paper.D, DelayedDifferences(0.05, 4))

    def hurwitz_at(ks: float) -> bool:
        return routh_hurwitz(np.polyadd([1, 0, 2 * ks, 0, 0], 7 * ks * np.array([0.5, 2, 1.5, 0.9])))

    good = ParameterBox.from_model(model, {"ks": (1.0, 0.5, 2.0)})
    res = ideal_loop_robustness(good, law)
    assert res.hurwitz and res.details["method"] == "zero exclusion (exact)"
    assert all(hurwitz_at(k) for k in np.linspace(0.5, 2.0, 61))
    wide = ParameterBox.from_model(model, {"ks": (1.0, 0.05, 2.0)})
    res = ideal_loop_robustness(wide, law)
    assert not res.hurwitz and res.details["conclusive"]
    ks = res.witness["ks"]
    assert 0.05 <= ks <= 2.0 and not hurwitz_at(ks)
    assert hurwitz_at(ks + 1e-3) and not hurwitz_at(ks - 1e-3)  # the witness is the boundary
