"""Tests of quietloop._model._plant: Plant (Q, R, k), its realisation, and ParameterBox Ξ.

References are independent of the code under test: polynomial evaluation with
``numpy.polyval``, python-control transfer functions, the modal solution of
``Q(p) z = 0`` and the forced exponential response ``(λI - A)^{-1} B``.
"""

from __future__ import annotations

import dataclasses
import itertools

import control
import numpy as np
import pytest
from scipy.linalg import expm

from quietloop._errors import ParameterError, ShapeError
from quietloop._model._plant import Plant
from quietloop._model._uncertainty import ParameterBox

OMEGA = np.array([0.05, 0.7, 1.3, 4.0, 25.0])

# (Q descending, R descending, k): m = 0, 1, 2, and the two plants of Section 5.
PLANTS = [
    ((1.0, 0.0, 1.0, 1.0, 0.0), (1.0,), 1.0),        # (40), first example
    ((1.0, 0.1, 2.0, 3.0, 1.0), (1.0,), 1.0),        # (40), second example
    ((1.0, 0.1, 2.0, 3.0, 1.0), (1.0, 2.0), 1.5),    # m = 1, gamma = 3
    ((1.0, -0.5, 2.0, 3.0, 1.0), (1.0, 2.0, 3.0), 2.0),  # m = 2, gamma = 2
    ((1.0, 3.0), (1.0,), 0.5),                       # first order
    ((1.0, 1.0, 4.0), (1.0, 0.5), 3.0),              # gamma = 1
]


def paper_box() -> ParameterBox:
    return ParameterBox(Plant(Q=(1, 0, 1, 1, 0)),
                        {"q3": (-1, 0.1), "q2": (-2, 2), "q1": (-3, 3), "q0": (-1, 1)})


# --------------------------------------------------------------------- Plant
def test_paper_plant_coefficients_and_degrees():
    q3, q2, q1, q0 = 0.1, 2.0, 3.0, 1.0
    p = Plant(Q=(1, q3, q2, q1, q0))
    assert (p.n, p.m, p.gamma) == (4, 0, 4)
    assert p.coefficients == {"q0": q0, "q1": q1, "q2": q2, "q3": q3, "k": 1.0}
    assert p.R == (1.0,) and p.k == 1.0
    assert all(isinstance(c, float) for c in p.Q)


def test_coefficient_names_with_numerator():
    p = Plant(Q=(1, 4, 3, 2), R=(1, 6, 5), k=2)
    assert p.coefficients == {"q0": 2.0, "q1": 3.0, "q2": 4.0, "r0": 5.0, "r1": 6.0, "k": 2.0}
    assert p.gamma == 1


def test_from_coefficients_is_ascending():
    p = Plant.from_coefficients([1.0, 3.0, 2.0, 0.1], r=[5.0], k=2.0)
    assert p == Plant(Q=(1, 0.1, 2, 3, 1), R=(1, 5), k=2)


def test_plant_is_frozen_and_hashable():
    p = Plant(Q=[1, 2, 3])
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.k = 2.0  # type: ignore[misc]
    assert p.Q == (1.0, 2.0, 3.0)
    assert hash(p) == hash(Plant(Q=(1, 2, 3)))


def test_with_coefficients_changes_only_named_values():
    p = Plant(Q=(1, 0.1, 2, 3, 1), R=(1, 2), k=1.5)
    p2 = p.with_coefficients(q0=-1.0, r0=4.0, k=3.0)
    assert p2.coefficients == {**p.coefficients, "q0": -1.0, "r0": 4.0, "k": 3.0}
    assert p.coefficients["q0"] == 1.0  # original unchanged


def test_with_coefficients_unknown_name_lists_valid_names():
    p = Plant(Q=(1, 2, 3))
    with pytest.raises(ParameterError) as err:
        p.with_coefficients(q5=1.0)
    msg = str(err.value)
    assert "q5" in msg and "'q0'" in msg and "'q1'" in msg and "'k'" in msg


def test_from_transfer_function_normalises():
    tf = control.tf([4, 4, 8], [2, 1, 3, 5, 7])
    p = Plant.from_transfer_function(tf)
    assert p.Q == (1.0, 0.5, 1.5, 2.5, 3.5)
    assert p.R == (1.0, 1.0, 2.0)
    assert p.k == pytest.approx(2.0)


def test_from_transfer_function_negative_gain():
    with pytest.raises(ParameterError) as err:
        Plant.from_transfer_function(control.tf([-1], [1, 2, 3]))
    assert "k=-1.0" in str(err.value) and "> 0" in str(err.value)


def test_from_transfer_function_rejects_mimo_and_non_tf():
    with pytest.raises(ParameterError, match="not SISO"):
        Plant.from_transfer_function(control.tf([[[1], [1]]], [[[1, 1], [1, 2]]]))
    with pytest.raises(ParameterError, match="TransferFunction"):
        Plant.from_transfer_function(control.ss([[-1]], [[1]], [[1]], [[0]]))


@pytest.mark.parametrize("Q, R, k", PLANTS)
def test_transfer_function_matches_polyval(Q, R, k):
    p = Plant(Q=Q, R=R, k=k)
    s = 1j * OMEGA
    expected = k * np.polyval(R, s) / np.polyval(Q, s)
    got = np.array([p.transfer_function()(si) for si in s]).ravel()
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    assert Plant.from_transfer_function(p.transfer_function()) == p


# ---------------------------------------------------------- realisation
@pytest.mark.parametrize("Q, R, k", PLANTS)
def test_realization_frequency_response(Q, R, k):
    """u -> z^(i) is s^i k R/Q and f -> z^(i) is s^i / Q, for i < gamma."""
    p = Plant(Q=Q, R=R, k=k)
    sys = p.realization()
    assert sys.inputs == ("u", "f")
    assert sys.outputs == tuple(f"z{i}" for i in range(p.gamma))
    assert sys.states == tuple(f"z{i}" for i in range(p.n))
    assert sys.is_delay_free and not np.any(sys.D11)
    H = sys.transfer_matrix(OMEGA)
    s = 1j * OMEGA
    Gu = k * np.polyval(R, s) / np.polyval(Q, s)
    Gf = 1.0 / np.polyval(Q, s)
    for i in range(p.gamma):
        np.testing.assert_allclose(H[:, i, 0], s**i * Gu, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(H[:, i, 1], s**i * Gf, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("Q, R, k", PLANTS)
def test_realization_matches_python_control(Q, R, k):
    p = Plant(Q=Q, R=R, k=k)
    H = p.realization().transfer_matrix(OMEGA)
    s_tf = control.tf("s")
    refs_u = [p.transfer_function() * s_tf**i for i in range(p.gamma)]
    refs_f = [control.tf([1.0], list(Q)) * s_tf**i for i in range(p.gamma)]
    for i in range(p.gamma):
        ru = np.array([refs_u[i](1j * w) for w in OMEGA]).ravel()
        rf = np.array([refs_f[i](1j * w) for w in OMEGA]).ravel()
        np.testing.assert_allclose(H[:, i, 0], ru, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(H[:, i, 1], rf, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("Q, R, k", PLANTS)
def test_realization_is_minimal(Q, R, k):
    sys = Plant(Q=Q, R=R, k=k).realization()
    n = sys.n_states
    assert np.linalg.matrix_rank(control.obsv(sys.A, sys.C1[:1])) == n
    assert np.linalg.matrix_rank(control.ctrb(sys.A, sys.B1)) == n


def test_realization_m0_state_is_derivatives():
    q3, q2, q1, q0, k = 0.1, 2.0, 3.0, 1.0, 2.5
    sys = Plant(Q=(1, q3, q2, q1, q0), k=k).realization()
    expected_A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [-q0, -q1, -q2, -q3]])
    np.testing.assert_array_equal(sys.A, expected_A)
    np.testing.assert_array_equal(sys.B1, [[0, 0], [0, 0], [0, 0], [k, 1]])
    np.testing.assert_array_equal(sys.C1, np.eye(4))


@pytest.mark.parametrize("Q, R, k", PLANTS)
def test_outputs_are_C_A_powers(Q, R, k):
    sys = Plant(Q=Q, R=R, k=k).realization()
    c = sys.C1[0]
    for i in range(sys.n_outputs):
        np.testing.assert_allclose(sys.C1[i], c @ np.linalg.matrix_power(sys.A, i))


# -------------------------------------------------------------- initial state
@pytest.mark.parametrize("Q, R, k", PLANTS)
def test_initial_state_free_response(Q, R, k):
    """With u = f = 0, z(t) from the realisation equals the modal solution of Q(p) z = 0."""
    p = Plant(Q=Q, R=R, k=k)
    rng = np.random.default_rng(3)
    zd = rng.normal(size=p.n)
    lam = np.roots(Q)  # distinct for every plant in PLANTS
    V = np.vander(lam, p.n, increasing=True).T  # V[i, j] = lam_j^i
    c = np.linalg.solve(V.astype(complex), zd)
    sys = p.realization()
    x0 = p.initial_state(zd)
    for t in (0.0, 0.3, 1.1):
        z_ref = np.real(np.sum(c * np.exp(lam * t)))
        z = sys.C1[0] @ expm(sys.A * t) @ x0
        assert z == pytest.approx(z_ref, rel=1e-9, abs=1e-10)


def test_initial_state_pads_and_m0_is_identity():
    p = Plant(Q=(1, 0, 1, 1, 0))
    np.testing.assert_array_equal(p.initial_state([1, 0, 0, -1]), [1, 0, 0, -1])
    np.testing.assert_array_equal(p.initial_state([1]), [1, 0, 0, 0])
    np.testing.assert_array_equal(p.initial_state([1, 2], u_derivatives=[5, 6]), [1, 2, 0, 0])


@pytest.mark.parametrize("Q, R, k", PLANTS)
def test_initial_state_with_input_derivatives(Q, R, k):
    """u = e^{λt}: the forced solution has x(0) = (λI - A)^{-1} B_u and z^(i)(0) = λ^i G(λ)."""
    p = Plant(Q=Q, R=R, k=k)
    lam = -0.7
    G = k * np.polyval(R, lam) / np.polyval(Q, lam)
    sys = p.realization()
    x_ref = np.linalg.solve(lam * np.eye(p.n) - sys.A, sys.B1[:, 0])
    x0 = p.initial_state([lam**i * G for i in range(p.n)],
                         u_derivatives=[lam**i for i in range(p.n)])
    np.testing.assert_allclose(x0, x_ref, rtol=1e-12, atol=1e-12)


def test_initial_state_too_long():
    with pytest.raises(ShapeError) as err:
        Plant(Q=(1, 2, 3)).initial_state([1, 2, 3])
    assert "z_derivatives=[1.0, 2.0, 3.0]" in str(err.value) and "n = 2" in str(err.value)


# ------------------------------------------------------------ plant errors
@pytest.mark.parametrize(
    "kwargs, name, value",
    [
        (dict(Q=(2, 1, 1)), "Q=", "[2.0, 1.0, 1.0]"),
        (dict(Q=()), "Q=", "()"),
        (dict(Q=(1, np.nan)), "Q=", "nan"),
        (dict(Q=(1, 2), R=(1, np.inf)), "R=", "inf"),
        (dict(Q=(1,)), "Q=", "[1.0]"),
        (dict(Q=(1, 2, 3), R=(3, 1)), "R=", "[3.0, 1.0]"),
        (dict(Q=(1, 2, 3), k=0.0), "k=", "0.0"),
        (dict(Q=(1, 2, 3), k=-1.0), "k=", "-1.0"),
        (dict(Q=(1, 2, 3), k=np.inf), "k=", "inf"),
        (dict(Q=(1, 2, 3), R=(1, 2, 3)), "R=", "[1.0, 2.0, 3.0]"),
        (dict(Q=(1, 2, 3, 4), R=(1, 2, 3, 4)), "R=", "[1.0, 2.0, 3.0, 4.0]"),
    ],
    ids=["Q-not-monic", "Q-empty", "Q-nan", "R-inf", "n-zero", "R-not-monic", "k-zero",
         "k-negative", "k-inf", "relative-degree-0", "relative-degree-neg"],
)
def test_plant_validation(kwargs, name, value):
    with pytest.raises(ParameterError) as err:
        Plant(**kwargs)
    msg = str(err.value)
    assert msg.startswith(name) and value in msg and "Fix:" in msg


def test_R_not_hurwitz_states_roots_and_real_part():
    with pytest.raises(ParameterError) as err:
        Plant(Q=(1, 1, 1, 1), R=(1, -3, 2))  # roots 1, 2
    msg = str(err.value)
    assert msg.startswith("R=[1.0, -3.0, 2.0]")
    assert "not Hurwitz" in msg and "rightmost real part 2" in msg and "1." in msg


def test_R_on_imaginary_axis_is_not_hurwitz():
    with pytest.raises(ParameterError, match="rightmost real part 0"):
        Plant(Q=(1, 1, 1), R=(1, 0))


# ------------------------------------------------------------ ParameterBox
def test_box_basic_properties():
    box = paper_box()
    assert box.names == ("q3", "q2", "q1", "q0")
    assert box.dimension == 4
    np.testing.assert_array_equal(box.lower, [-1, -2, -3, -1])
    np.testing.assert_array_equal(box.upper, [0.1, 2, 3, 1])
    with pytest.raises(ValueError):
        box.lower[0] = 5.0
    assert box.centre() == {"q3": pytest.approx(-0.45), "q2": 0.0, "q1": 0.0, "q0": 0.0}
    with pytest.raises(TypeError):
        box.intervals["q0"] = (0, 1)  # type: ignore[index]
    assert box == paper_box() and hash(box) == hash(paper_box())


def test_box_vertices_all_corners():
    box = paper_box()
    v = box.vertices()
    assert v.shape == (16, 4)
    corners = set(itertools.product(*zip(box.lower, box.upper, strict=True)))
    assert {tuple(row) for row in v} == corners
    assert all(box.contains(row) for row in v)


def test_box_sample_bounds_and_seed():
    box = paper_box()
    a = box.sample(500, seed=1)
    assert a.shape == (500, 4)
    assert np.all(a >= box.lower) and np.all(a <= box.upper)
    np.testing.assert_array_equal(a, box.sample(500, seed=1))
    assert not np.allclose(a, box.sample(500, seed=2))
    # uniform: the sample mean is near the centre (std of the mean ~ width / sqrt(12 * 500))
    np.testing.assert_allclose(a.mean(axis=0), list(box.centre().values()), atol=0.2)


def test_box_contains_mapping_array_and_tol():
    box = paper_box()
    inside = {"q3": 0.0, "q2": 1.0, "q1": 1.0, "q0": 0.0}
    assert box.contains(inside)
    assert box.contains([0.0, 1.0, 1.0, 0.0])
    assert not box.contains([0.2, 1.0, 1.0, 0.0])
    assert box.contains([0.2, 1.0, 1.0, 0.0], tol=0.1 + 1e-12)


def test_box_plant_at():
    box = ParameterBox(Plant(Q=(1, 1, 2, 3), R=(1, 4), k=2.0), {"q0": (0, 5), "k": (1, 3)})
    p = box.plant_at({"q0": 4.0, "k": 1.5})
    assert p == Plant(Q=(1, 1, 2, 4), R=(1, 4), k=1.5)
    assert box.plant_at([4.0, 1.5]) == p
    corner_plants = [box.plant_at(v) for v in box.vertices()]
    assert {pl.coefficients["k"] for pl in corner_plants} == {1.0, 3.0}


def test_box_empty_is_a_point():
    box = ParameterBox(Plant(Q=(1, 1)), {})
    assert box.vertices().shape == (1, 0)
    assert box.plant_at([]) == Plant(Q=(1, 1))


def test_box_unknown_name():
    with pytest.raises(ParameterError) as err:
        ParameterBox(Plant(Q=(1, 2, 3)), {"q2": (0, 1)})
    msg = str(err.value)
    assert "['q2']" in msg and "'q0'" in msg and "'q1'" in msg and "'k'" in msg


def test_box_lower_above_upper():
    with pytest.raises(ParameterError) as err:
        ParameterBox(Plant(Q=(1, 2, 3)), {"q1": (2.0, -1.0)})
    msg = str(err.value)
    assert "intervals['q1']" in msg and "2" in msg and "-1" in msg and "swap them" in msg


def test_box_non_finite():
    with pytest.raises(ParameterError) as err:
        ParameterBox(Plant(Q=(1, 2, 3)), {"q1": (0.0, np.inf)})
    assert "intervals['q1']" in str(err.value) and "inf" in str(err.value)


def test_box_k_interval_not_positive():
    with pytest.raises(ParameterError) as err:
        ParameterBox(Plant(Q=(1, 2, 3)), {"k": (0.0, 2.0)})
    assert "intervals['k']=(0.0, 2.0)" in str(err.value) and "k <= 0" in str(err.value)


def test_box_interval_not_a_pair():
    with pytest.raises(ShapeError) as err:
        ParameterBox(Plant(Q=(1, 2, 3)), {"q0": (0.0, 1.0, 2.0)})
    assert "intervals['q0']" in str(err.value)


@pytest.mark.parametrize("n", [0, -3, 2.5, True])
def test_box_sample_bad_n(n):
    with pytest.raises(ParameterError) as err:
        paper_box().sample(n, seed=0)
    assert str(err.value).startswith(f"n={n!r}")


def test_box_values_wrong_length():
    with pytest.raises(ShapeError) as err:
        paper_box().plant_at([0.0, 1.0])
    assert "values=[0.0, 1.0]" in str(err.value) and "dimension 4" in str(err.value)


def test_box_values_wrong_names():
    with pytest.raises(ParameterError) as err:
        paper_box().contains({"q3": 0.0, "q9": 1.0})
    msg = str(err.value)
    assert "q9" in msg and "lacks" in msg and "'q2'" in msg


def test_box_contains_bad_tol_and_nan():
    with pytest.raises(ParameterError, match="tol=-1"):
        paper_box().contains([0, 0, 0, 0], tol=-1.0)
    with pytest.raises(ParameterError, match="nan"):
        paper_box().contains([np.nan, 0, 0, 0])


def test_box_plant_at_non_hurwitz_R():
    box = ParameterBox(Plant(Q=(1, 1, 2, 3), R=(1, 4)), {"r0": (-1.0, 5.0)})
    with pytest.raises(ParameterError) as err:
        box.plant_at([-1.0])
    assert "R=[1.0, -1.0]" in str(err.value) and "not Hurwitz" in str(err.value)


def test_box_requires_plant():
    with pytest.raises(ParameterError, match="plant"):
        ParameterBox("not a plant", {})  # type: ignore[arg-type]


def test_non_monic_and_leading_zero_messages_give_the_fix():
    # before: a leading zero was told to "divide every coefficient by 0"
    with pytest.raises(ParameterError) as info:
        Plant(Q=(0.0, 1.0, 2.0))
    assert "leading zero" in str(info.value) and "divide every coefficient by 0" not in str(info.value)
    assert "highest power first" in str(info.value)
    with pytest.raises(ParameterError) as info:
        Plant(Q=(2.0, 1.0, 4.0))
    text = str(info.value)
    assert "Q = [1.0, 0.5, 2.0]" in text and "highest power first" in text


@pytest.mark.parametrize("zoo", [None, "lead_zero", "two_mass_spring"])
def test_valid_points_agrees_with_plant_at(zoo):
    """The array test says where plant_at would raise, point for point: outside the box too,
    with k <= 0 and (where r is uncertain) a numerator that is no longer Hurwitz."""
    from pathlib import Path

    from quietloop import load_scenario
    from quietloop._errors import QuietloopError

    if zoo is None:
        box = ParameterBox(Plant(Q=(1, 0, 1, 1, 0), R=(1, 2), k=1.0),
                           {"q0": (-1.0, 1.0), "k": (0.5, 2.0)})
    else:
        box = load_scenario(Path(__file__).parent / "zoo" / f"{zoo}.toml").box
    rng = np.random.default_rng(4)
    lo, hi = box.lower, box.upper
    span = hi - lo
    pts = lo - 2.5 * span + 6.0 * span * rng.random((300, box.dimension))  # far outside as well
    pts[::7] = np.nan  # and some non-finite points
    expected = []
    for p in pts:
        try:
            box.plant_at(p)
        except QuietloopError:
            expected.append(False)
        else:
            expected.append(True)
    got = box.valid_points(pts)
    np.testing.assert_array_equal(got, np.array(expected))
    assert 0 < got.sum() < len(pts)  # both kinds occur
