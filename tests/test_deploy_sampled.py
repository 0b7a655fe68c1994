"""The sampled-data loop: convergence to the continuous loop, its discrete model, stability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quietloop import paper
from quietloop._model._signal_base import Zero
from quietloop._model._signal_sampled import FunctionSignal
from quietloop.deploy import (
    DiscreteController,
    DiscretizationWarning,
    SamplePolicy,
    controller_from_scenario,
    largest_stable_ts,
    sampled_loop,
    simulate_sampled,
)

H = paper.H


@pytest.fixture(scope="module")
def clean_fig1():
    """Fig. 1 without noise (f = sin t, w = 0), so that only the sampling differs."""
    return paper.fig1_scenario().with_(w=Zero())


def test_sampled_loop_converges_at_first_order(clean_fig1):
    T = 5.0
    ref = clean_fig1.simulate(t_final=T, dt=H / 800)
    errs_z, errs_u = [], []
    for N in (50, 100, 200, 400):
        ts = H / N
        res = simulate_sampled(clean_fig1, ts, t_final=T)
        stride = round(ts / ref.dt)
        idx = stride * np.arange(res.time.size)
        np.testing.assert_allclose(ref.time[idx], res.time, atol=1e-12)
        errs_z.append(np.max(np.abs(res["z0"] - ref["z0"][idx])))
        errs_u.append(np.max(np.abs(res["u"] - ref["u"][idx])))
    orders_z = np.log2(np.array(errs_z[:-1]) / np.array(errs_z[1:]))
    orders_u = np.log2(np.array(errs_u[:-1]) / np.array(errs_u[1:]))
    # ZOH on the sampled y and on u: each is a delay of about Ts/2, hence O(Ts)
    assert np.all(np.abs(orders_z - 1.0) < 0.05), (errs_z, orders_z)
    assert np.all(np.abs(orders_u - 1.0) < 0.05), (errs_u, orders_u)
    assert errs_z[-1] < 2e-3


def test_disturbance_without_generator_is_interpolated_accurately(clean_fig1):
    """f = sin t given as a plain function (no generator) matches the exact generator path."""
    ts = H / 20
    exact = simulate_sampled(clean_fig1, ts, t_final=3.0)
    func = clean_fig1.with_(f=FunctionSignal(np.sin))
    approx = simulate_sampled(func, ts, t_final=3.0)
    assert exact.meta["f"] == "exact (generator)"
    assert approx.meta["f"] == "cubic interpolation"
    assert np.max(np.abs(exact["z0"] - approx["z0"])) < 1e-9


def test_discrete_model_reproduces_the_stepped_loop():
    scn = paper.table1_scenario("proposed_r5")
    ts = H / 20
    res = simulate_sampled(scn, ts, t_final=3.0)
    loop = sampled_loop(scn.plant, scn.law, ts)
    X = np.zeros(loop.A.shape[0])
    X[: scn.plant.n] = scn.plant.initial_state(list(scn.z0))
    w = scn.w(res.time)
    out = np.empty((res.time.size, loop.C.shape[0]))
    for k in range(res.time.size):
        inp = np.array([w[k], 0.0])
        out[k] = loop.C @ X + loop.D @ inp
        X = loop.A @ X + loop.B @ inp
    for name in ("z0", "z1", "u", "y"):
        col = loop.outputs.index(name)
        np.testing.assert_allclose(out[:, col], res[name], rtol=1e-9, atol=1e-9 * np.max(
            np.abs(res[name])))
    assert loop.to_statespace().dt == ts


def test_equivalent_abscissa_tends_to_the_continuous_one():
    """Delay-free loop (43): ln(rho)/Ts of the sampled loop -> the continuous abscissa."""
    scn = paper.table1_scenario("hgo")
    cont = float(np.max(np.linalg.eigvals(scn.loop().A).real))
    gaps = [abs(sampled_loop(scn.plant, scn.law, ts).equivalent_abscissa - cont)
            for ts in (1e-3, 1e-4, 1e-5)]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 1e-3 * max(1.0, abs(cont))


def test_largest_stable_ts_proposed_loops():
    for row in ("proposed_r2", "proposed_r5"):
        rep = largest_stable_ts(paper.table1_scenario(row), n_max=8)
        radii = [rho for _, _, rho in rep.curve]
        assert all(rho < 1 for rho in radii), radii
        assert rep.n == 1 and rep.ts == pytest.approx(H)
        assert rep.bracket == (rep.ts, math.inf)
        assert rep.to_dict()["curve"][0][0] == 1


def test_largest_stable_ts_observer_is_bracketed():
    scn = paper.table1_scenario("hgo")
    rep = largest_stable_ts(scn, n_max=12)
    lo, hi = rep.bracket
    assert rep.ts == lo and lo < hi <= 1.001 * lo
    assert sampled_loop(scn.plant, scn.law, lo).stable
    assert not sampled_loop(scn.plant, scn.law, hi).stable
    assert H / rep.n == pytest.approx(rep.curve[rep.n - 1][1])


def test_unstable_sampled_loop_warns_with_the_rightmost_pole():
    scn = paper.table1_scenario("hgo")
    with pytest.warns(DiscretizationWarning, match=r"rightmost discrete pole is z = .*\|z\| = 1\.3"):
        controller_from_scenario(scn, 0.05)
    loop = sampled_loop(scn.plant, scn.law, 0.05)
    assert loop.spectral_radius > 1 and not loop.stable


def test_bursts_of_bad_samples_in_the_loop(fig1):
    """Bursts of NaN, +-inf and out-of-range samples at steady state (t = 10..11.6 s).

    u stays finite and within the clamp, every bad sample is counted and flagged, and the
    loop recovers.  The paper's 1/h^3 differences turn any substitute into a kick of u, so the
    deviation is not small; feeding the filter its own estimate kicks less than holding the
    last raw (noisy) sample.
    """
    ts, T = H / 50, 20.0
    limits = dict(y_min=-50.0, y_max=50.0, u_min=-1000.0, u_max=1000.0)
    clean = simulate_sampled(fig1, ts, t_final=T, policy=SamplePolicy(**limits))
    bursts = {range(10000, 10040): math.nan, range(10500, 10510): math.inf,
              range(11000, 11100): -math.inf, range(11500, 11550): 1e6}

    def corrupt(k: int, y: float) -> float:
        for r, value in bursts.items():
            if k in r:
                return value
        return y

    peaks = {}
    for on_bad in ("estimate", "hold"):
        res = simulate_sampled(fig1, ts, t_final=T, corrupt=corrupt,
                               policy=SamplePolicy(on_bad=on_bad, **limits))
        assert np.all(np.isfinite(res["u"])) and np.max(np.abs(res["u"])) <= 1000.0
        assert res.bad_count == sum(len(r) for r in bursts)
        assert np.all(res.flags[10000:10040] & 1) and np.all(res.flags[11500:11550] & 2)
        assert not np.any(res.flags[:10000] & 3)
        dev = np.abs(res["z0"] - clean["z0"])
        assert np.max(dev[res.time < 10.0]) == 0.0
        peaks[on_bad] = np.max(dev)
        assert np.max(dev[res.time >= 19.0]) < 0.2 * peaks[on_bad]
    assert peaks["estimate"] < peaks["hold"]


def test_controller_sample_time_must_match(fig1):
    from quietloop._errors import ParameterError

    ctrl = DiscreteController(fig1.law, H / 10)
    with pytest.raises(ParameterError, match=r"controller\.ts"):
        simulate_sampled(fig1, H / 20, controller=ctrl)
