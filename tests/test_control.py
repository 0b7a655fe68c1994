"""Control law (20) and closed_loop(): analytic transfer functions and hand-built matrices."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import ParameterError
from quietloop._model._control import OutputFeedback, closed_loop, closed_loop_state, ideal_polynomial
from quietloop._model._filters import LowPassCascade
from quietloop._model._plant import Plant
from quietloop.estimators import DelayedDifferences, HighGainObserver

D = (0.9, 1.5, 2.0, 0.5)
PLANT = Plant(Q=(1.0, 0.1, 2.0, 3.0, 1.0))
OMEGA = np.array([0.3, 1.0, 7.0, 60.0, 500.0, 3000.0])


def test_proposed_loop_matches_analytic_transfer_functions():
    """z (Q + a k R Dt Fl) = f - a k R Dt Fl w with Dt = sum d_i ((1 - e^{-sh})/h)^i."""
    h, mu, r, alpha = 0.05, 0.01, 3, 7.0
    law = OutputFeedback(alpha, D, DelayedDifferences(h, 4), LowPassCascade(r, mu, (1.0, 0.5, 2.0)))
    loop = closed_loop(PLANT, law)
    s = 1j * OMEGA
    delta = (1 - np.exp(-s * h)) / h
    Fl = 1.0 / ((mu * s + 1) * (0.5 * mu * s + 1) * (2 * mu * s + 1))
    Dt = sum(d * delta**i for i, d in enumerate(D))
    char = np.polyval(PLANT.Q, s) + alpha * PLANT.k * np.polyval(PLANT.R, s) * Dt * Fl
    H = loop.transfer_matrix(OMEGA)
    z, e2 = loop.outputs.index("z0"), loop.outputs.index("e2")
    w, f = loop.inputs.index("w"), loop.inputs.index("f")
    Hzf = 1.0 / char
    Hzw = -alpha * Dt * Fl / char
    np.testing.assert_allclose(H[:, z, f], Hzf, rtol=1e-9)
    np.testing.assert_allclose(H[:, z, w], Hzw, rtol=1e-9)
    # e2 = z'' - ybar2 = s^2 z - delta^2 Fl (z + w)
    np.testing.assert_allclose(H[:, e2, w], s**2 * Hzw - delta**2 * Fl * (Hzw + 1), rtol=1e-9)


def test_hgo_loop_matches_hand_built_matrix():
    obs = HighGainObserver()
    loop = closed_loop(PLANT, OutputFeedback(7.0, D, obs))
    q = np.array(PLANT.Q[::-1][:-1])  # q0..q3
    Ap = np.eye(4, k=1)
    Ap[3] = -q
    Bp = np.array([0, 0, 0, 1.0])
    L = 110.0 ** np.arange(1, 5) * np.array([1, 0.35, 0.05, 0.0024])
    Ao = np.eye(4, k=1)
    Ao[:, 0] -= L
    A = np.block([[Ap, -7.0 * np.outer(Bp, D)], [np.outer(L, [1, 0, 0, 0]), Ao]])
    ev_ours = np.sort_complex(np.linalg.eigvals(loop.A))
    ev_hand = np.sort_complex(np.linalg.eigvals(A))
    np.testing.assert_allclose(ev_ours, ev_hand, rtol=1e-9)


def test_ideal_polynomial():
    law = OutputFeedback(7.0, D, DelayedDifferences(0.05, 4))
    # F = Q + 7 D for k = 1, R = 1
    np.testing.assert_allclose(ideal_polynomial(PLANT, law),
                               [1, 0.1 + 3.5, 2 + 14, 3 + 10.5, 1 + 6.3])


def test_closed_loop_outputs_and_initial_state():
    law = OutputFeedback(7.0, D, DelayedDifferences(0.05, 4), LowPassCascade(2, 0.01))
    loop = closed_loop(PLANT, law)
    assert loop.inputs == ("w", "f")
    for name in ("z0", "z3", "ybar3", "e0", "e3", "u", "y", "yhat"):
        assert name in loop.outputs
    x0 = closed_loop_state(loop, PLANT, [1.0, 0.0, 0.0, -1.0])
    assert x0[loop.states.index("plant.z0")] == 1.0
    assert x0[loop.states.index("plant.z3")] == -1.0
    assert np.count_nonzero(x0) == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=-7.0), "alpha"),
        (dict(d=(0.9, -1.5, 2.0, 0.5)), "not Hurwitz"),
        (dict(d=(0.9, 1.5, 2.0)), "order"),
    ],
)
def test_bad_law(kwargs, match):
    args = dict(alpha=7.0, d=D, estimator=DelayedDifferences(0.05, 4))
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        OutputFeedback(**args)


def test_law_order_must_match_relative_degree():
    law = OutputFeedback(7.0, D, DelayedDifferences(0.05, 4))
    with pytest.raises(ParameterError, match="relative degree"):
        closed_loop(Plant(Q=(1.0, 1.0, 1.0, 1.0)), law)
