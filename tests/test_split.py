"""The split path: forced response out of the step, against the direct path and independent solvers."""

from __future__ import annotations

import numpy as np
import pytest
import symengine
from scipy.integrate import quad_vec
from scipy.linalg import expm

from quietloop import DelaySystem, ParameterError, paper
from quietloop._model._signal_sampled import FunctionSignal
from quietloop._model._signal_tones import BandLimitedNoise, Sinusoids
from quietloop.simulation import simulate
from quietloop.simulation._loop_stack import ForcedStack, LoopStack, history_forcing_stack
from quietloop.simulation._reference import simulate_reference
from quietloop.simulation._split import plan_split
from quietloop.simulation._weights import loop_steps
from reference import jitcdde_solve


def _random_loop(seed: int, unstable: bool) -> DelaySystem:
    """n = 3, delays 0.3 and 0.5 s (grid 0.1 s), one input; stable or unstable on purpose."""
    rng = np.random.default_rng(seed)
    n = 3
    A = rng.normal(size=(n, n)) - 3.0 * np.eye(n)
    B2 = rng.normal(size=(n, 2)) * 0.8
    C2 = rng.normal(size=(2, n))
    if unstable:
        A = A + 4.0 * np.eye(n)
    return DelaySystem(A, rng.normal(size=(n, 1)), np.eye(n), B2=B2, C2=C2, tau=[0.3, 0.5],
                       inputs=["u"], outputs=["x0", "x1", "x2"], name=f"random{seed}")


def test_paper_loop_split_matches_direct_and_jitcdde():
    scn = paper.table1_scenario("proposed_r5").with_(t_final=3.0)
    loop = scn.loop()
    split = scn.simulate(dt=1e-3)
    direct = scn.simulate(dt=1e-3, path="direct")
    assert split.path == "split" and direct.path == "direct"
    assert split.meta["coarse_step"] > 1e-3  # the coarse step was taken after the transient
    t = np.round(np.arange(0, 61) * 0.05, 12)  # multiples of h: on every grid, landed by JiTCDDE
    ref = jitcdde_solve(loop, scn.initial_state(loop), t,
                        inputs={"w": lambda s: symengine.sin(500 * s)}, rtol=1e-10, atol=1e-12,
                        max_step=2 * np.pi / 500 / 4)[:, 0]
    k = np.rint(t / 1e-3).astype(int)
    # the direct path at dt = 1e-3 is 2.4e-7 from z_ref over 20 s (README); the split path is
    # no worse: its only interpolated signal carries the noise for the first 0.75 s alone
    err_split = np.max(np.abs(split["z0"][k] - ref))
    err_direct = np.max(np.abs(direct["z0"][k] - ref))
    assert err_split < 1e-7 and err_direct < 1e-6, (err_split, err_direct)
    # every output, not only z0: the sums agree to the direct path's own error
    for name in ("e0", "e3", "u"):
        np.testing.assert_allclose(split[name], direct[name], atol=5e-5 * np.max(np.abs(direct[name])))


def test_fig1_split_matches_fine_direct():
    scn = paper.fig1_scenario().with_(t_final=2.0)
    split = scn.simulate(dt=5e-4)
    fine = scn.simulate(dt=2.5e-4, path="direct", save_every=2)
    assert split.path == "split"
    # the fine direct run is 9e-10 from JiTCDDE on Fig. 1 (README); the split path after its
    # switch to the coarse step keeps every state within 1e-7 of that state's own scale (z0 to
    # ~1e-8), 10x below the bench's accuracy target of 1e-6 on z
    scale = np.max(np.abs(fine.states), axis=0)
    assert np.all(np.max(np.abs(split.states - fine.states), axis=0) < 1e-7 * scale)
    assert np.max(np.abs(split["z0"] - fine["z0"])) < 1e-7


@pytest.mark.parametrize(("seed", "unstable"), [(1, False), (2, False), (3, True), (4, True)])
def test_random_systems_against_method_of_steps(seed, unstable):
    loop = _random_loop(seed, unstable)
    rng = np.random.default_rng(100 + seed)
    w = float(rng.uniform(3.0, 40.0))
    u = Sinusoids([1.0, 0.5], [w, 2.3 * w], [0.3, 1.1])
    x0 = rng.normal(size=3)
    t = np.round(np.arange(0, 41) * 0.1, 12)
    ref = simulate_reference(loop, 4.0, t, inputs={"u": u}, x0=x0, history=0.4)
    res = simulate(loop, 4.0, inputs={"u": u}, x0=x0, history=0.4, dt=0.1 / 40)
    assert res.path == "split"
    k = np.rint(t / res.dt).astype(int)
    growth = np.max(np.abs(ref[-10:])) / np.max(np.abs(ref[:10]))
    assert (growth > 5) == unstable  # the set really holds both kinds
    scale = np.max(np.abs(ref))
    # DOP853 at rtol 1e-11 is exact here to ~1e-10 of the scale; the stencils at dt = 2.5e-3
    # with tones up to 92 rad/s: 1e-7 relative
    assert np.max(np.abs(res.states[k] - ref)) < 1e-7 * scale


def test_initial_function_is_exact_before_zero_and_at_breakpoints():
    loop = _random_loop(5, False)
    u = Sinusoids([1.0], [7.0], [0.4])
    forced, hist, reason = plan_split(loop, [u], 0.4)
    assert reason == "split"
    # the forced response, computed here independently, and phi_h = phi - s_p before 0
    w = 7.0
    E = np.diag(np.exp(-1j * w * loop.tau))
    Xw = np.linalg.solve(1j * w * np.eye(3) - loop.A - loop.B2 @ E @ loop.C2,
                         loop.B1[:, 0] * np.exp(1j * (0.4 - np.pi / 2)))
    def sp(t):
        return np.real(np.outer(np.exp(1j * w * np.atleast_1d(t)), loop.C2 @ Xw))
    t_neg = np.linspace(-0.5, 0.0, 11)
    phi_h = forced.remainder_history(t_neg, hist)
    np.testing.assert_allclose(phi_h, 0.4 - sp(t_neg), atol=1e-13)
    np.testing.assert_allclose(phi_h + forced.channels(t_neg), 0.4, atol=1e-13)  # phi exactly
    # the exact step integrals of the initial function (rows k < m_c) against quadrature
    dt = 0.02
    m = np.rint(loop.tau / dt).astype(int)
    stack = LoopStack.of([loop])
    F = history_forcing_stack(stack, ForcedStack(forced.omegas, forced.X[None], forced.S[None],
                                                 forced.U, np.ones(1)), hist, dt, m, 40,
                              loop_steps(stack.A, stack.B2, dt, 6, keep=False))[0]
    for k in (0, 7, 14, 20, 24):
        def integrand(s, k=k):
            act = (k * dt + s - loop.tau) < 0
            phi = np.where(act, 0.4 - sp(k * dt + s - loop.tau).diagonal(), 0.0)
            return expm(loop.A * (dt - s)) @ (loop.B2 @ phi)
        exact, _ = quad_vec(integrand, 0.0, dt, epsabs=1e-15, epsrel=1e-13)
        np.testing.assert_allclose(F[k], exact, atol=1e-13)
    assert np.all(F[25:] == 0)  # past both delays no row is touched
    # at the breakpoints (sums of delays), against the method of steps that cuts there
    bps = np.array([0.3, 0.5, 0.6, 0.8, 0.9, 1.0, 1.1, 1.3, 1.5])
    ref = simulate_reference(loop, 1.5, bps, inputs={"u": u}, x0=[1.0, 0.0, -1.0], history=0.4)
    res = simulate(loop, 1.5, inputs={"u": u}, x0=[1.0, 0.0, -1.0], history=0.4, dt=0.1 / 40)
    k = np.rint(bps / res.dt).astype(int)
    # quintic stencils at dt = 2.5e-3 against a 7 rad/s tone: ~1e-11; DOP853 at 1e-11
    np.testing.assert_allclose(res.states[k], ref, atol=1e-9)


def test_resonant_input_falls_back_and_says_so():
    # x' = -(pi/2) x(t - 1) + u has the characteristic roots +-j pi/2 on the axis
    loop = DelaySystem([[0.0]], [[1.0]], [[1.0]], B2=[[-np.pi / 2]], C2=[[1.0]], tau=[1.0],
                       inputs=["u"], outputs=["x"])
    res = simulate(loop, 3.0, inputs={"u": Sinusoids([1.0], [np.pi / 2])}, dt=0.01)
    assert res.path == "direct" and "near a characteristic root" in res.meta["path_reason"]
    with pytest.raises(ParameterError, match="path"):
        simulate(loop, 3.0, inputs={"u": Sinusoids([1.0], [np.pi / 2])}, dt=0.01, path="split")
    off = simulate(loop, 3.0, inputs={"u": Sinusoids([1.0], [3.0])}, dt=0.01)
    assert off.path == "split"


def test_inputs_without_tones_and_function_histories_fall_back():
    loop = _random_loop(1, False)
    fn = simulate(loop, 1.0, inputs={"u": FunctionSignal(lambda t: np.cos(np.asarray(t)))}, dt=0.01)
    assert fn.path == "direct" and "not a sum of tones" in fn.meta["path_reason"]
    hist = simulate(loop, 1.0, inputs={"u": Sinusoids([1.0], [2.0])},
                    history=lambda t: np.zeros((np.size(t), 2)), dt=0.01)
    assert hist.path == "direct" and "function" in hist.meta["path_reason"]
    few = BandLimitedNoise(400.0, 600.0, 0.1, seed=3, components=8)  # 8 tones: split
    assert simulate(loop, 1.0, inputs={"u": few}, dt=0.01).path == "split"
    many = BandLimitedNoise(400.0, 600.0, 0.1, seed=3, components=100)
    res = simulate(loop, 1.0, inputs={"u": many}, dt=0.01)
    assert res.path == "direct" and "100 input frequencies" in res.meta["path_reason"]
    free = DelaySystem([[-1.0]], [[1.0]], [[1.0]], inputs=["u"], outputs=["x"])
    res = simulate(free, 1.0, inputs={"u": Sinusoids([1.0], [2.0])}, dt=0.01)
    assert res.path == "direct" and "no delays" in res.meta["path_reason"]


def test_a_run_that_diverges_in_the_last_coarse_step_ends_at_t_final():
    """The coarse phase steps M fine steps at a time and its last step may pass t_final (N - K1
    need not be a multiple of M); a run diverging there used to index past the grid.  Swept
    over t_final around the divergence: every run returns, ends by t_final, and one that runs
    past the divergence ends where the long run does."""
    from dataclasses import replace

    from quietloop._scenario._scenario_file import packaged_scenario
    from quietloop.simulation import Status
    from quietloop.tuning._timedomain import run_at

    scn = packaged_scenario("acc_benchmark")  # two masses; h = 0.4 makes the loop unstable
    law = replace(scn.law, alpha=5.0, estimator=replace(scn.law.estimator, h=0.4))
    long = run_at(scn, law)
    assert long.status is Status.DIVERGED
    for t_final in np.arange(long.t_end - 0.1, long.t_end + 0.15, 0.0037):  # 21 of these failed
        res = run_at(scn.with_(t_final=float(t_final)), law)
        dt = res.time[1] - res.time[0]  # the grid ends at the first step at or past t_final
        assert res.time[-1] <= res.t_end + 1e-12 and res.t_end < t_final + dt
        if res.status is Status.DIVERGED and t_final > long.t_end + 0.01:
            assert res.t_end == pytest.approx(long.t_end, abs=0.01)
