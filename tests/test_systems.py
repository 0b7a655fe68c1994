"""DelaySystem: construction, interconnection, python-control interop, frequency response."""

from __future__ import annotations

import control
import numpy as np
import pytest

from quietloop import DelayStructureError, DelaySystem, ParameterError, ShapeError
from quietloop._systems._interconnect import feedback, interconnect, series

OMEGA = np.array([0.1, 1.0, 3.0, 20.0])


def random_ss(rng, n, m, p, name, inputs=None, outputs=None):
    A = rng.normal(size=(n, n)) - 3 * np.eye(n)
    return DelaySystem(A, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
                       rng.normal(size=(p, m)), inputs=inputs, outputs=outputs, name=name)


def freq(sys_ctrl, omega):
    """python-control frequency response as (len(omega), p, m)."""
    resp = sys_ctrl.frequency_response(omega)
    fr = np.asarray(resp.frdata if hasattr(resp, "frdata") else resp.fresp)
    if fr.ndim == 1:
        fr = fr.reshape(1, 1, -1)
    return np.moveaxis(fr, -1, 0)


def test_statespace_round_trip():
    rng = np.random.default_rng(0)
    g = random_ss(rng, 3, 2, 2, "g", inputs=["a", "b"], outputs=["c", "d"])
    back = DelaySystem.from_control(g.to_statespace())
    assert back.inputs == ("a", "b") and back.outputs == ("c", "d")
    np.testing.assert_allclose(back.A, g.A)
    np.testing.assert_allclose(back.D11, g.D11)
    siso = g.select(inputs=["a"], outputs=["d"])  # MIMO ss2tf would need slycot
    tf = siso.to_transfer_function()
    np.testing.assert_allclose(DelaySystem.from_control(tf).transfer_matrix(OMEGA),
                               siso.transfer_matrix(OMEGA), rtol=1e-9)


def test_series_and_feedback_match_python_control():
    rng = np.random.default_rng(1)
    g1 = random_ss(rng, 3, 1, 1, "g1")
    g2 = random_ss(rng, 2, 1, 1, "g2")
    ser = series(g1, g2)
    np.testing.assert_allclose(ser.transfer_matrix(OMEGA),
                               freq(control.series(g1.to_statespace(), g2.to_statespace()), OMEGA),
                               rtol=1e-9)
    fb = feedback(g1, g2)
    ref = control.feedback(g1.to_statespace(), g2.to_statespace(), sign=-1)
    np.testing.assert_allclose(fb.transfer_matrix(OMEGA), freq(ref, OMEGA), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(fb.A)),
                               np.sort_complex(np.linalg.eigvals(ref.A)), rtol=1e-9)


def test_interconnect_by_names_matches_python_control():
    rng = np.random.default_rng(2)
    P = random_ss(rng, 3, 2, 1, "P", inputs=["u", "d"], outputs=["y"])
    P = P._replace(D11=np.zeros((1, 2)))  # python-control refuses algebraic loops
    K = random_ss(rng, 2, 1, 1, "K", inputs=["e"], outputs=["v"])
    err = DelaySystem.gain([[1.0, -1.0]], inputs=["r", "y"], outputs=["e"], name="err")
    act = DelaySystem.gain([[0.5]], inputs=["v"], outputs=["u"], name="act")
    ours = interconnect([P, K, err, act], inputs=["r", "d"], outputs=["y", "u"])
    Pc = P.to_statespace()
    Kc = K.to_statespace()
    errc = control.summing_junction(inputs=["r", "-y"], output="e")
    actc = control.ss([], [], [], [[0.5]], inputs=["v"], outputs=["u"])
    ref = control.interconnect([Pc, Kc, errc, actc], inplist=["r", "d"], outlist=["y", "u"])
    np.testing.assert_allclose(ours.transfer_matrix(OMEGA), freq(ref, OMEGA), rtol=1e-9)
    assert ours.inputs == ("r", "d") and ours.outputs == ("y", "u")
    assert "P.x0" in ours.states


def test_frequency_response_with_delay_closed_forms():
    g = DelaySystem([[-2.0]], [[1.0]], [[3.0]], inputs=["u"], outputs=["y"], name="g")
    tau = 0.4
    d = DelaySystem.delay(tau, "y", "yd")
    s = 1j * OMEGA
    G = 3.0 / (s + 2.0)
    np.testing.assert_allclose(series(g, d).transfer_matrix(OMEGA)[:, 0, 0],
                               G * np.exp(-s * tau), rtol=1e-12)
    # negative feedback through the delay: G / (1 + G e^{-s tau})
    loop = feedback(g, DelaySystem.delay(tau, "a", "b"))
    assert loop.is_retarded
    np.testing.assert_allclose(loop.transfer_matrix(OMEGA)[:, 0, 0],
                               G / (1 + G * np.exp(-s * tau)), rtol=1e-12)


def test_chained_delays_are_not_retarded_and_engines_refuse():
    from quietloop.simulation import simulate

    chain = series(DelaySystem.delay(0.1, "a", "b"), DelaySystem.delay(0.2, "b", "c"))
    assert not chain.is_retarded
    s = 1j * OMEGA
    np.testing.assert_allclose(chain.transfer_matrix(OMEGA)[:, 0, 0], np.exp(-0.3 * s),
                               rtol=1e-12)
    with pytest.raises(DelayStructureError, match="D22"):
        simulate(chain, 1.0)


def test_delays_refused_by_conversion():
    sys = series(DelaySystem([[-1.0]], [[1.0]], [[1.0]], name="g"), DelaySystem.delay(0.5, "a", "b"))
    with pytest.raises(DelayStructureError, match="drop"):
        sys.to_statespace()


def test_immutable_and_read_only():
    g = DelaySystem([[-1.0]], [[1.0]], [[1.0]])
    with pytest.raises(AttributeError):
        g.A = np.eye(1)
    with pytest.raises(ValueError):
        g.A[0, 0] = 5.0


def test_merged_delays_preserves_response():
    # two channels reading the same signal with the same delay collapse into one
    g = DelaySystem([[-1.0]], [[1.0]], [[1.0]], B2=[[1.0, 2.0]], C2=[[1.0], [1.0]],
                    tau=[0.3, 0.3], inputs=["u"], outputs=["y"])
    m = g.merged_delays()
    assert m.n_delays == 1
    np.testing.assert_allclose(m.transfer_matrix(OMEGA), g.transfer_matrix(OMEGA),
                               rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(A=[[0.0, 1.0]], B1=[[1.0]], C1=[[1.0]]), "A"),
        (dict(A=[[-1.0]], B1=[[1.0, 2.0]], C1=[[1.0]], D11=[[0.0]]), "D11"),
        (dict(A=[[-1.0]], B1=[[1.0]], C1=[[1.0]], tau=[0.0]), "tau"),
        (dict(A=[[-1.0]], B1=[[1.0]], C1=[[1.0]], inputs=["a", "b"]), "inputs"),
    ],
)
def test_bad_construction(kwargs, match):
    with pytest.raises((ShapeError, ParameterError), match=match):
        DelaySystem(**kwargs)


def test_interconnect_rejects_duplicate_outputs_and_unknown_names():
    a = DelaySystem.gain([[1.0]], "u", "y", name="a")
    b = DelaySystem.gain([[2.0]], "v", "y", name="b")
    with pytest.raises(ParameterError, match="more than one block"):
        interconnect([a, b])
    with pytest.raises(ParameterError, match="outputs"):
        interconnect([a], outputs=["nope"])
    with pytest.raises(ParameterError, match="undriven"):
        interconnect([a, DelaySystem.gain([[1.0]], "x", "z", name="c")], inputs=["u"])


def test_singular_algebraic_loop_refused():
    a = DelaySystem.gain([[1.0]], "y", "y2", name="a")
    b = DelaySystem.gain([[1.0]], "y2", "y", name="b")
    with pytest.raises(ParameterError, match="algebraic loop"):
        interconnect([a, b])


def test_large_feedthrough_gains_are_not_mistaken_for_a_singular_loop():
    # h = 0.01 puts 1/h^3 = 1e6 into D11; the loop is triangular and perfectly solvable
    from quietloop._model._control import OutputFeedback, closed_loop
    from quietloop._model._filters import LowPassCascade
    from quietloop._model._plant import Plant
    from quietloop.estimators import DelayedDifferences

    alpha, d, h, mu = 7.0, (0.9, 1.5, 2.0, 0.5), 0.001, 0.01
    Q = (1.0, 0.0, 1.0, 1.0, 0.0)
    law = OutputFeedback(alpha, d, DelayedDifferences(h, 4), LowPassCascade(5, mu))
    loop = closed_loop(Plant(Q=Q), law)
    assert loop.n_states == 9
    # the loop is right, not merely built: H_{f -> z0} = 1 / (Q + alpha S Fh), assembled by
    # hand with S = sum_i d_i ((1 - e^{-lambda h}) / h)^i and Fh = (mu lambda + 1)^-5 (k R = 1)
    w = np.array([0.3, 2.0, 40.0, 700.0])
    lam = 1j * w
    S = sum(di * (-np.expm1(-lam * h) / h) ** i for i, di in enumerate(d))
    expected = 1 / (np.polyval(Q, lam) + alpha * S / (mu * lam + 1) ** 5)
    got = loop.transfer_matrix(w)[:, loop.outputs.index("z0"), loop.inputs.index("f")]
    # inside the loop the weights reach 8/h^3 = 8e9 and cancel to O(1): rounding 1e-16 x 8e9
    # leaves ~1e-6 (measured 1.2e-6 at 0.3 rad/s); a wrong interconnection is off by O(1)
    np.testing.assert_allclose(got, expected, rtol=1e-5)


def test_pickle_round_trip_keeps_everything_and_immutability():
    import pickle

    from quietloop import paper

    scn = paper.fig1_scenario()
    loop = scn.loop()
    back = pickle.loads(pickle.dumps(scn))
    np.testing.assert_array_equal(back.loop().A, loop.A)
    sys2 = pickle.loads(pickle.dumps(loop))
    assert sys2.states == loop.states and np.array_equal(sys2.tau, loop.tau)
    with pytest.raises(AttributeError):
        sys2.name = "x"
    assert not sys2.A.flags.writeable
