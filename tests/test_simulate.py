"""simulate(): closed forms, convergence order, an independent solver, failure modes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import make_jitcdde_refs as REFS
from quietloop import DelayStructureError, DelaySystem, ParameterError
from quietloop._model._signal_sampled import FunctionSignal
from quietloop._model._signal_tones import Sinusoids
from quietloop.simulation import default_step, simulate


def delayed_decay(history=1.0):
    """x' = -x(t - 1) as a DelaySystem (B2 = -1, C2 = 1, tau = 1)."""
    return DelaySystem([[0.0]], np.zeros((1, 0)), [[1.0]], B2=[[-1.0]], C2=[[1.0]], tau=[1.0],
                       outputs=["x"], name="dde")


def test_method_of_steps_closed_form_constant_history():
    res = simulate(delayed_decay(), 3.0, x0=[1.0], history=1.0, dt=0.01)
    t, x = res.time, res["x"]
    exact = np.where(t <= 1, 1 - t, np.where(t <= 2, 1 - t + (t - 1) ** 2 / 2,
                                             1 - t + (t - 1) ** 2 / 2 - (t - 2) ** 3 / 6))
    # the solution is a polynomial of degree <= 3 on each unit piece and the stencils never
    # straddle the breakpoints t = 1, 2, so only round-off remains
    np.testing.assert_allclose(x, exact, atol=1e-12)


def test_history_jump_at_zero():
    # x(0) = 1 but s = 0 before 0: x = 1 on [0,1], 2 - t on [1,2], t^2/2 - 3t + 4 on [2,3]
    res = simulate(delayed_decay(), 3.0, x0=[1.0], history=0.0, dt=0.02)
    t, x = res.time, res["x"]
    exact = np.where(t <= 1, 1.0, np.where(t <= 2, 2 - t, t**2 / 2 - 3 * t + 4))
    np.testing.assert_allclose(x, exact, atol=1e-12)


def test_delay_free_sinusoid_input_is_exact():
    A = np.array([[0.0, 1.0], [-9.0, -0.4]])
    sys = DelaySystem(A, [[0.0], [1.0]], np.eye(2), inputs=["u"], outputs=["p", "v"])
    w = 5.0
    x0 = np.array([1.0, 0.0])
    res = simulate(sys, 4.0, inputs={"u": Sinusoids([1.0], [w])}, x0=x0, dt=0.05)
    # analytic: x = e^{At}(x0 - xp(0)) + xp(t), xp = Im((jwI - A)^{-1} B e^{jwt})
    X = np.linalg.solve(1j * w * np.eye(2) - A, np.array([0.0, 1.0]))
    xp = lambda t: np.imag(np.outer(np.exp(1j * w * t), X))  # noqa: E731
    from scipy.linalg import expm

    exact = np.array([expm(A * tk) @ (x0 - xp(np.array([0.0]))[0]) for tk in res.time])
    exact += xp(res.time)
    np.testing.assert_allclose(res.states, exact, atol=1e-12)


def test_sampled_input_converges_at_fourth_order():
    sys = DelaySystem([[-1.0]], [[1.0]], [[1.0]], inputs=["u"], outputs=["y"])
    u = FunctionSignal(lambda t: np.cos(3 * np.asarray(t)))
    exact = lambda t: (np.exp(-t) * (-0.1) + 0.1 * np.cos(3 * t) + 0.3 * np.sin(3 * t))  # noqa: E731
    errs = []
    for dt in (0.04, 0.02, 0.01):
        r = simulate(sys, 2.0, inputs={"u": u}, dt=dt)
        errs.append(np.max(np.abs(r["y"] - exact(r.time))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.5), (errs, orders)


@pytest.mark.parametrize(("interpolation", "order", "ks"),
                         [("cubic", 4, (5, 10, 20)), ("quintic", 6, (2, 4, 8))])
def test_delay_loop_converges_at_the_stencil_order(interpolation, order, ks):
    # x' = -2 x(t - 0.5) + 3 x(t - 0.8) - x + sin t from a constant history (jump at 0):
    # compare against a very fine run; the observed order must be the stencil's
    sys = DelaySystem([[-1.0]], [[1.0]], [[1.0]], B2=[[-2.0, 3.0]], C2=[[1.0], [1.0]],
                      tau=[0.5, 0.8], inputs=["u"], outputs=["x"])
    # the direct path: the split one takes the input out and steps coarser after the transient
    args = dict(inputs={"u": Sinusoids([1.0], [1.0])}, x0=[0.5], history=0.2,
                interpolation=interpolation, path="direct")
    fine = simulate(sys, 5.0, dt=0.1 / 320, **args)
    errs = []
    for k in ks:  # coarse enough to stay above round-off (~1e-13)
        r = simulate(sys, 5.0, dt=0.1 / k, **args)
        errs.append(np.max(np.abs(r["x"] - np.interp(r.time, fine.time, fine["x"]))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > order - 0.5), (errs, orders)


#: README figures (section "How the simulator works"): max |z - z_ref| over [0, 20] s at the
#: step the README quotes, against JiTCDDE at rtol 1e-11.
README_ERROR = {"fig1": 4.2e-10, "table1_r2": 1.7e-9}


@pytest.fixture(scope="module")
def stored_references():
    """JiTCDDE solutions at rtol 1e-9 and 1e-11 on [0, 20] s, from tests/data/jitcdde_refs.npz.

    Computing them takes about 13 minutes (Fig. 1 at rtol 1e-11 alone 10), so they are
    shipped; regenerate with ``python tests/make_jitcdde_refs.py``.
    """
    return dict(np.load(REFS.OUT))


@pytest.mark.parametrize("name", list(README_ERROR))
def test_readme_accuracy_at_the_step_it_quotes(name, stored_references):
    """Our max |z - z_ref| over [0, 20] s at the README's step, as the README states it.

    The README's figures and the stored references are on the grid of the default step
    before the accuracy target (2.1e-4 s on Fig. 1, 2.5e-4 s on r = 2; the step model at
    rtol ~2.4e-10), pinned in ``make_jitcdde_refs.STEPS``: the run takes that step explicitly
    (``dt``), and the file's fingerprint hashes it.

    The tolerance is the README figure plus the error of the reference itself. That is
    estimated from the file: the rtol-1e-9 solution is off the rtol-1e-11 one by E9 (8.7e-10 on
    Fig. 1, 1.4e-8 on r = 2); the global error of the adaptive solver scales about like its
    tolerance, so the rtol-1e-11 reference is off by about E9 / 100, counted 10x for safety.
    That gives 5.1e-10 (Fig. 1) and 3.2e-9 (r = 2): a regression by 1.2x (Fig. 1) or 1.8x (r = 2)
    fails, and a 10x one fails by far.
    """
    scn = REFS.cases()[name]
    ref = {k.removeprefix(f"{name}_"): v for k, v in stored_references.items()
           if k.startswith(f"{name}_")}
    dt = float(ref["dt"])
    assert dt == REFS.STEPS[name]
    assert str(ref["scenario"]) == REFS.fingerprint(name, scn), (
        "the scenario changed since tests/data/jitcdde_refs.npz was made: regenerate it with "
        "`python tests/make_jitcdde_refs.py`")
    loop = scn.loop()
    res = scn.simulate(t_final=20.0, dt=dt)
    assert res.ok and res.dt == dt
    z = res.states[::REFS.EVERY, loop.states.index("plant.z0")]
    np.testing.assert_allclose(res.time[::REFS.EVERY], ref["times"], rtol=0, atol=1e-12)
    assert res.time[-1] >= 20.0  # the claimed interval, all of it
    r9, r11 = ref["z0_rtol1e-09"], ref["z0_rtol1e-11"]
    e9 = float(np.max(np.abs(r9 - r11)))  # the rtol-1e-9 reference's own error
    ref_err = 10 * e9 * (1e-11 / 1e-9)
    err = float(np.max(np.abs(z - r11)))
    print(f"{name}: dt = {res.dt:.4g} s, max |z - z_ref(1e-11)| = {err:.3g}, "
          f"max |z - z_ref(1e-9)| = {np.max(np.abs(z - r9)):.3g}, rtol-1e-9 reference off by "
          f"{e9:.3g}; bound {README_ERROR[name] + ref_err:.3g}")
    assert err <= README_ERROR[name] + ref_err, (err, README_ERROR[name], ref_err)


def test_divergence_is_reported_not_nan():
    sys = DelaySystem([[1.0]], np.zeros((1, 0)), [[1.0]], outputs=["x"])
    res = simulate(sys, 100.0, x0=[1.0], threshold=1e6, dt=0.01)
    assert res.status == "diverged" and not res.ok
    assert res.t_end == pytest.approx(np.log(1e6), abs=0.02)
    assert np.all(np.isfinite(res.states))
    assert res.growth_rate() == pytest.approx(1.0, rel=1e-3)
    assert "exceeded" in res.message


def test_unaligned_step_is_adjusted_with_warning():
    with pytest.warns(UserWarning, match="does not divide"):
        res = simulate(delayed_decay(), 1.0, x0=[1.0], dt=0.003)
    assert (1.0 / res.dt) == pytest.approx(round(1.0 / res.dt))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(t_final=-1.0), "t_final"),
        (dict(t_final=1.0, dt=0.0), "dt"),
        (dict(t_final=1.0, inputs={"nope": 1.0}), "inputs"),
        (dict(t_final=1.0, x0=[1.0, 2.0]), "x0"),
        (dict(t_final=1.0, history=[1.0, 2.0]), "history"),
        (dict(t_final=1.0, save_every=0), "save_every"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        simulate(delayed_decay(), **kwargs)


def test_neutral_loop_refused():
    sys = DelaySystem([[-1.0]], [[1.0]], [[1.0]], B2=[[1.0]], C2=[[1.0]], D22=[[0.5]], tau=[0.1])
    with pytest.raises(DelayStructureError, match="retarded"):
        simulate(sys, 1.0)


@pytest.mark.parametrize("seed", range(6))
def test_fast_kernel_matches_the_slow_reference_on_random_systems(seed):
    """Random order (1-5), delays (1-3, on a 0.01 s grid), stiffness (eigenvalues to -300),
    sinusoid + constant inputs, constant history with a jump at t = 0.

    The reference (method of steps, DOP853 at rtol 1e-11) shares nothing with the fast path;
    1e-7 leaves room for its own error and for the fast path's O(dt^6) at rtol = 1e-9 (the
    precision of the default step before the accuracy target, which this bound was set for;
    the default rtol = 1e-6 is checked in test_default_rtol_is_met).
    """
    from quietloop._model._signal_base import Constant
    from quietloop.simulation._reference import simulate_reference

    rng = np.random.default_rng(seed)
    n, q = int(rng.integers(1, 6)), int(rng.integers(1, 4))
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = Q @ np.diag(-np.geomspace(0.5, rng.choice([5.0, 50.0, 300.0]), n)) @ Q.T
    tau = np.round(rng.uniform(0.1, 0.6, q), 2)
    sys = DelaySystem(A, rng.normal(size=(n, 2)), np.eye(n), B2=0.5 * rng.normal(size=(n, q)),
                      C2=rng.normal(size=(q, n)), D21=0.3 * rng.normal(size=(q, 2)), tau=tau,
                      inputs=["a", "b"])
    inputs = {"a": Sinusoids([1.0, 0.2], [3.0, 17.0], [0.1, 0.7]), "b": Constant(0.4)}
    x0 = rng.normal(size=n)
    hist = rng.normal(size=q)
    fast = simulate(sys, 3.0, inputs=inputs, x0=x0, history=hist, rtol=1e-9)
    times = fast.time[:: max(1, fast.time.size // 200)]
    ref = simulate_reference(sys, 3.0, times, inputs=inputs, x0=x0, history=hist)
    idx = np.searchsorted(fast.time, times)
    err = np.max(np.abs(fast.states[idx] - ref))
    assert err <= 1e-7 * max(1.0, np.abs(ref).max()), (n, q, tau, err)


# ------------------------------------------------------------------ summary and status
def test_summary_matches_sup_and_status_is_one_enum():
    from quietloop.simulation import RunSummary, Status

    sys_ = DelaySystem([[-1.0]], [[1.0]], [[1.0]], inputs=["u"], outputs=["y"])
    # x' = -x + 2 sin 3t from x(0) = -0.6 is exactly 2/sqrt(10) sin(3t - atan 3): no transient
    res = simulate(sys_, 6.0, inputs={"u": Sinusoids([2.0], [3.0])}, x0=[-0.6], dt=1e-3)
    s = res.summary((3.0, 6.0))
    assert isinstance(s, RunSummary) and s.status is Status.OK and s.status == "ok"
    assert s.sup["y"] == res.sup("y", 3.0, 6.0)
    # sampled peaks at dt = 1e-3 miss the true peak by at most (3 dt)^2 / 8 ~ 1e-6 relative
    assert s.sup["y"] == pytest.approx(2 / np.sqrt(10), rel=2e-6)
    # both half windows hold a full period: equal peaks, zero growth to that sampling error
    assert abs(s.growth_rate) < 1e-5
    assert s.to_dict()["status"] == "ok"


def test_summary_of_a_growing_run_measures_its_rate():
    sys_ = DelaySystem([[0.5]], [[0.0]], [[1.0]], inputs=["u"], outputs=["y"])
    res = simulate(sys_, 10.0, x0=[1.0], dt=1e-3)
    # x = e^{0.5 t} exactly (delay-free, zero input): the peak-ratio rate is 0.5 to rounding
    assert res.summary((4.0, 10.0)).growth_rate == pytest.approx(0.5, rel=1e-6)
    diverged = simulate(sys_, 100.0, x0=[1.0], dt=1e-2, threshold=1e6)
    s = diverged.summary((50.0, 100.0))
    assert s.status == "diverged" and not s.ok and np.isnan(s.sup["y"])
    assert s.growth_rate == pytest.approx(0.5, rel=1e-6)  # least-squares fit of an exact exponential


# ------------------------------------------------------------------ accuracy target (rtol)
def _law(order, h, r, alpha, d):
    from quietloop import DelayedDifferences, LowPassCascade, OutputFeedback

    return OutputFeedback(alpha, d, DelayedDifferences(h=h, order=order), LowPassCascade(r, 0.01, 1.0))


def _other_loops():
    """Loops beside the paper's, each closed by the law (certified stable, spectral abscissa
    in brackets): order 2 (-0.96), a lightly damped plant s^2 + 0.02 s + 4 under a weak law
    (-0.029 1/s), and the unstable plant s^3 - 0.5 s^2 + s - 1 (-0.57)."""
    from quietloop import Plant, Scenario

    def scn(name, Q, law):
        return Scenario(name=name, plant=Plant(Q=Q), law=law, w=Sinusoids([1.0], [500.0]),
                        f=Sinusoids([1.0], [1.0]), z0=(1.0,), t_final=20.0)

    return {"order2": scn("order2", (1.0, 1.0, 2.0), _law(2, 0.05, 3, 5.0, (1.0, 1.4))),
            "lightly_damped": scn("light", (1.0, 0.02, 4.0), _law(2, 0.03, 2, 0.3, (1.0, 0.15))),
            "unstable_plant": scn("unstable", (1.0, -0.5, 1.0, -1.0),
                                  _law(3, 0.04, 3, 8.0, (1.0, 2.0, 2.0)))}


def _peak_relative_error(res, ref):
    """max over the states of max_t |x - x_ref| / max_t |x_ref| on the common grid points."""
    k = round(res.dt / ref.dt)
    assert abs(res.dt - k * ref.dt) < 1e-12 * res.dt  # ref's grid holds every point of res
    n = min(res.time.size, ref.time[::k].size)
    np.testing.assert_allclose(res.time[:n], ref.time[::k][:n], rtol=0, atol=1e-12)
    err = np.max(np.abs(res.states[:n] - ref.states[::k][:n]), axis=0)
    return float(np.max(err / np.max(np.abs(ref.states), axis=0)))


def _accuracy_case(name):
    from quietloop import paper

    if name == "fig1":
        return paper.fig1_scenario()
    if name.startswith("table1"):
        return paper.table1_scenario(name.removeprefix("table1_"))
    return _other_loops()[name]


@pytest.mark.parametrize(("name", "interpolation"),
                         [("fig1", "quintic"), ("table1_proposed_r2", "quintic"),
                          ("table1_proposed_r5", "quintic"), ("order2", "quintic"),
                          ("lightly_damped", "quintic"), ("unstable_plant", "quintic"),
                          ("table1_proposed_r2", "cubic")])
def test_default_rtol_is_met(name, interpolation):
    """At the default rtol (1e-6) every state's max error over [0, 20] s is below rtol times
    that state's peak (the scale the target is relative to).

    Reference: the direct path at a quarter of the step.  At that step (about h / 200) its
    own error is below 1e-9 of the peaks (measured against the direct path at h / 1680, and
    the Fig. 1 and Table 1 ones against the stored JiTCDDE solutions, checked here too where
    the grids meet), three decades under the target; the model leaves the worst of these
    loops (Table 1, r = 2) at 0.2 (quintic) and 0.4 (cubic) of it.
    """
    from quietloop.simulation._accuracy import DEFAULT_RTOL

    scn = _accuracy_case(name)
    res = scn.simulate(interpolation=interpolation)
    assert res.ok and res.meta["rtol"] == DEFAULT_RTOL
    assert res.dt == default_step(scn.loop(), scn.t_final, interpolation=interpolation)
    ref = scn.simulate(dt=res.dt / 4, path="direct")
    err = _peak_relative_error(res, ref)
    print(f"{name} ({interpolation}): dt = {res.dt:.4g} s ({res.path}), max error / peak = {err:.3g}")
    assert err <= DEFAULT_RTOL, (res.dt, err)


@pytest.mark.parametrize("name", ["fig1", "table1_r2"])
def test_the_rtol_references_agree_with_jitcdde(name, stored_references):
    """The references of test_default_rtol_is_met (direct path, a quarter of the default
    step) against the stored JiTCDDE solutions where their grids meet (every 0.25 s on
    Fig. 1, every 1 s on r = 2): within 5e-9, two and a half decades under the accuracy
    target.  Measured: 4e-10 on Fig. 1 (JiTCDDE's own error at rtol 1e-11), 1.0e-9 on
    r = 2 (the direct path interpolates the 500 rad/s tone, filtered only twice, in the
    delay channel)."""
    scn = REFS.cases()[name]
    ref = {k.removeprefix(f"{name}_"): v for k, v in stored_references.items()
           if k.startswith(f"{name}_")}
    fine = scn.simulate(t_final=20.0, dt=default_step(scn.loop(), 20.0) / 4, path="direct")
    k = ref["times"] / fine.dt
    on_grid = np.abs(k - np.rint(k)) < 1e-6
    assert on_grid.sum() >= 20
    z = fine.states[np.rint(k[on_grid]).astype(int), scn.loop().states.index("plant.z0")]
    assert np.max(np.abs(z - ref["z0_rtol1e-11"][on_grid])) < 5e-9


def test_tighter_rtol_gives_a_smaller_step_and_a_smaller_error():
    """The step falls with rtol as rtol^(1/6) (quintic), and the error with it; each error
    stays below its target.  Reference: the direct path at a quarter of the smallest step."""
    scn = _accuracy_case("table1_proposed_r2").with_(t_final=5.0)
    loop = scn.loop()
    rtols = (1e-4, 1e-6, 1e-8)
    steps = [default_step(loop, 5.0, rtol=r) for r in rtols]
    assert steps[0] > steps[1] > steps[2]
    # each step is the model's, rounded down to divide h (0.05 s) into a 5-smooth count:
    # the ratio of two steps is 100^(1/6) = 2.15 up to that rounding (within 25% each way)
    assert all(1.6 < a / b < 2.7 for a, b in itertools.pairwise(steps))
    runs = [scn.simulate(rtol=r) for r in rtols]
    assert [r.dt for r in runs] == steps
    ref = scn.simulate(dt=steps[-1] / 4, path="direct")
    errs = [_peak_relative_error(r, ref) for r in runs]
    assert errs[0] > errs[1] > errs[2], errs
    assert all(e <= r for e, r in zip(errs, rtols, strict=True)), errs


def test_explicit_dt_wins_over_rtol():
    res = simulate(delayed_decay(), 2.0, x0=[1.0], history=1.0, dt=0.01, rtol=1e-3)
    assert res.dt == 0.01 and res.meta["rtol"] is None
    auto = simulate(delayed_decay(), 2.0, x0=[1.0], history=1.0, rtol=1e-3)
    assert auto.dt != 0.01 and auto.meta["rtol"] == 1e-3


@pytest.mark.parametrize("rtol", [0.0, -1e-6, 1.0, float("nan"), True, "1e-6"])
def test_bad_rtol_is_refused_by_name(rtol):
    with pytest.raises(ParameterError, match=r"^rtol="):
        simulate(delayed_decay(), 1.0, rtol=rtol)
    with pytest.raises(ParameterError, match=r"^rtol="):
        default_step(delayed_decay(), 1.0, rtol=rtol)
