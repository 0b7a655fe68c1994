"""simulate_batch: shared-grid batch against single runs, failure reporting, certified verdicts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quietloop import ParameterError, paper
from quietloop._model._uncertainty import ParameterBox
from quietloop.campaign import _batch as batch_module
from quietloop.campaign import simulate_batch


@pytest.fixture(scope="module")
def fig1():
    return paper.fig1_scenario().with_(t_final=4.0)


def test_batch_equals_single_runs(fig1):
    pts = fig1.box.sample(3, seed=5)
    res = simulate_batch(fig1, points=pts, dt=1e-3, late_window=(2.0, 4.0), workers=1, save_every=1)
    for p, sup_e, sup_z in zip(pts, res.sup_e, res.sup_z, strict=True):
        single = fig1.with_(plant=fig1.box.plant_at(p)).simulate(dt=1e-3)
        # same grid, same kernel: only summation order may differ
        np.testing.assert_allclose(sup_e, [single.sup(f"e{i}", 2.0) for i in range(4)], rtol=1e-9)
        np.testing.assert_allclose(sup_z, [single.sup(f"z{i}", 2.0) for i in range(4)], rtol=1e-9)
    assert res.stable.all() and np.isnan(res.abscissa).all()
    assert set(res.path) == {"split"}


def test_two_workers_give_the_same_numbers(fig1):
    one = simulate_batch(fig1, samples=6, seed=2, dt=1e-3, workers=1, chunk=2)
    two = simulate_batch(fig1, samples=6, seed=2, dt=1e-3, workers=2, chunk=2)
    np.testing.assert_array_equal(one.sup_e, two.sup_e)


def test_the_worker_is_kept_for_the_next_batch_and_a_dead_one_is_replaced(fig1):
    """The second batch finds the first one's worker process; shutdown_workers ends it; a pool
    whose process died fails its batch by name and the next batch starts a new one."""
    import os
    import signal
    import time
    from concurrent.futures.process import BrokenProcessPool

    from quietloop.campaign import shutdown_workers
    from quietloop.simulation import _batch as sim_batch

    shutdown_workers()
    short = fig1.with_(t_final=1.0)
    first = simulate_batch(short, samples=8, seed=3, dt=1e-3, workers=2, chunk=1)
    pool = sim_batch._POOLS[1]
    pids = set(pool._processes)
    again = simulate_batch(short, samples=8, seed=3, dt=1e-3, workers=2, chunk=1)
    assert sim_batch._POOLS[1] is pool and set(pool._processes) == pids
    np.testing.assert_array_equal(first.sup_e, again.sup_e)
    for pid in pids:  # the worker dies: that batch fails, the pool is dropped
        os.kill(pid, signal.SIGKILL)
    time.sleep(0.5)  # the executor notices the death
    with pytest.raises(BrokenProcessPool):
        simulate_batch(short, samples=8, seed=3, dt=1e-3, workers=2, chunk=1)
    assert 1 not in sim_batch._POOLS
    after = simulate_batch(short, samples=8, seed=3, dt=1e-3, workers=2, chunk=1)
    np.testing.assert_array_equal(first.sup_e, after.sup_e)
    shutdown_workers()
    assert not sim_batch._POOLS


def test_workers_fork_only_while_no_other_thread_runs_and_both_give_the_same_numbers(fig1):
    """A forked worker has the library already; with another thread running (one could hold a
    lock the child would inherit) the workers are spawned.  Either way the numbers are the
    same."""
    import sys
    import threading

    from quietloop.campaign import shutdown_workers
    from quietloop.simulation._batch import start_method

    alone = threading.active_count() == 1
    assert start_method() == ("fork" if alone and sys.platform.startswith("linux") else "spawn")
    short = fig1.with_(t_final=1.0)
    shutdown_workers()
    first = simulate_batch(short, samples=6, seed=4, dt=1e-3, workers=2, chunk=1)
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert start_method() == "spawn"
        shutdown_workers()
        spawned = simulate_batch(short, samples=6, seed=4, dt=1e-3, workers=2, chunk=1)
    finally:
        release.set()
        other.join()
        shutdown_workers()
    np.testing.assert_array_equal(first.sup_e, spawned.sup_e)
    np.testing.assert_array_equal(first.growth_rate, spawned.growth_rate)


def test_diverging_plants_are_reported_and_do_not_stop_the_others():
    scn = paper.table1_scenario("lphgo").with_(t_final=30.0)
    box = ParameterBox(scn.plant, {"q3": (-0.01, 0.01)})
    res = simulate_batch(scn, box, samples=3, seed=0, workers=1, dt=1e-3)
    assert not res.stable.any() and set(res.status) <= {"diverged", "ok"}
    # growth of the envelope vs the rightmost eigenvalue (0.889 1/s at q3 = 0): two methods
    assert np.all(np.abs(res.growth_rate - 0.889) < 0.05)


def test_stability_is_decided_by_the_rightmost_root():
    # at this corner the r = 5 loop has abscissa +0.0677 1/s (tests/test_robust.py); a little
    # inside the box it is stable
    scn = paper.table1_scenario("proposed_r5").with_(t_final=6.0)
    corner = scn.box.plant_at({"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0})
    box = ParameterBox(corner, {"q3": (-1.0, 0.0)})
    sure = simulate_batch(scn, box, points=[[-1.0], [0.0]], dt=1e-3, workers=1)
    assert sure.verdict == "certificate" and sure.stable.tolist() == [False, True]
    roots = simulate_batch(scn, box, points=[[-1.0], [0.0]], dt=1e-3, workers=1, verdict="roots")
    assert roots.abscissa[0] == pytest.approx(0.0677, abs=1e-3) and not roots.stable[0]
    assert roots.abscissa[1] < 0 and roots.stable[1]


def test_bad_arguments(fig1):
    with pytest.raises(ParameterError, match="samples"):
        simulate_batch(fig1, samples=0)
    with pytest.raises(ParameterError, match="points"):
        simulate_batch(fig1, points=np.zeros((2, 3)))


def test_envelope_verdict_passes_the_two_slowly_growing_samples():
    """docs/guide/campaigns.md: of 300 samples of the box (``box.sample(300, seed=0)``), 2 are
    unstable, numbers 23 and 49, with abscissa 0.0017 and 0.0094 1/s; both pass the 20 s envelope test.  The
    batch's certified verdict finds both (over all 300: tests/test_argument.py)."""
    scn = paper.fig1_scenario()
    pts = scn.box.sample(300, seed=0)[[23, 49]]
    env = simulate_batch(scn, points=pts, dt=1e-3, late_window=(10, 20), workers=1,
                         verdict="envelope")
    assert env.stable.all()  # the simulation verdict is fooled: growth e^{0.0094 t} is too slow
    sure = simulate_batch(scn, points=pts, dt=1e-3, late_window=(10, 20), workers=1)
    assert sure.verdict == "certificate" and not sure.stable.any()
    roots = simulate_batch(scn, points=pts, dt=1e-3, late_window=(10, 20), workers=1,
                           verdict="roots")
    assert not roots.stable.any()
    # the guide's two digits; the certified roots are far more accurate than that
    np.testing.assert_allclose(roots.abscissa, [0.0017, 0.0094], atol=5e-5)


def test_the_verdict_is_one_swappable_function(fig1, monkeypatch):
    pts = fig1.box.sample(3, seed=7)
    env = simulate_batch(fig1, points=pts, dt=1e-3, workers=1, verdict="envelope")
    assert env.verdict == "envelope" and env.stable.all()
    # a stand-in for the certified test (same contract as point_stability): it decides alone,
    # the envelope verdict is kept beside it
    calls = []

    def stand_in(box, law, points):
        calls.append(np.array(points))
        return np.array([False, True, True])

    monkeypatch.setattr(batch_module, "_certified_test", lambda: stand_in)
    cert = simulate_batch(fig1, points=pts, dt=1e-3, workers=1)
    assert cert.verdict == "certificate" and cert.stable.tolist() == [False, True, True]
    assert cert.envelope_stable.all()
    np.testing.assert_array_equal(calls[0], pts)
    monkeypatch.setattr(batch_module, "_certified_test", lambda: None)
    with pytest.raises(ParameterError, match="verdict"):
        simulate_batch(fig1, points=pts, dt=1e-3, workers=1, verdict="certificate")


def test_campaign_points_run_on_the_batch_path(fig1):
    import tempfile
    from pathlib import Path

    from quietloop.campaign import Campaign, SerialExecutor, read_store, run_campaign

    camp = Campaign.build(fig1, samples=3, seed=4, chunk_size=3, dt=1e-3, late_window=(2.0, 4.0))

    with tempfile.TemporaryDirectory() as tmp:
        run_campaign(camp, Path(tmp) / "c.sqlite", SerialExecutor(), progress=False)
        cols = read_store(Path(tmp) / "c.sqlite").columns
    pts = np.column_stack([cols[n] for n in fig1.box.names])
    res = simulate_batch(fig1, points=pts, dt=1e-3, late_window=(2.0, 4.0), workers=1, save_every=1)
    # the same grid, path and kernel: equal to rounding
    np.testing.assert_allclose(np.column_stack([cols[f"sup_e{i}"] for i in range(4)]), res.sup_e,
                               rtol=1e-12)
    assert np.array_equal(cols["stable"].astype(bool), res.stable)


def test_loop_family_equals_closed_loop_at_every_point(fig1):
    from quietloop._model._control import closed_loop

    pts = fig1.box.sample(5, seed=8)
    from quietloop.simulation import _batch as stacked

    fam = stacked.LoopFamily(fig1.box, fig1.law, pts)
    assert fam.dirs is not None  # the paper loop is affine in q0..q3
    for p in pts:
        ref = closed_loop(fig1.box.plant_at(p), fig1.law)
        got = fam.at(p)
        for k in stacked._MATRICES:
            # affine in the coefficients: M(p0) + sum d_i dM_i reproduces them to rounding
            np.testing.assert_allclose(getattr(got, k), getattr(ref, k), rtol=0, atol=1e-12)


def test_a_plants_numbers_do_not_depend_on_its_task(fig1):
    """Tasks of 1, 3 and all 7 plants give the same summaries to the last bit (campaign
    resumes redo chunks of any make-up)."""
    pts = fig1.box.sample(7, seed=11)
    runs = [simulate_batch(fig1, points=pts, dt=2e-3, workers=1, chunk=c, verdict="envelope")
            for c in (1, 3, 7)]
    for other in runs[1:]:
        for name in ("sup_z", "sup_e", "sup_u", "growth_rate"):
            assert np.array_equal(getattr(runs[0], name), getattr(other, name), equal_nan=True), name


def test_the_batch_says_what_decided_each_plant():
    scn = paper.fig1_scenario(t_final=2.0)
    res = simulate_batch(scn, samples=6, seed=0, dt=1e-3, workers=1)
    assert res.decided_by is not None and len(res.decided_by) == 6
    assert set(res.decided_by) <= {"argument principle", "roots", "envelope (search)",
                                   "certificate", "invalid plant", "simulation diverged",
                                   "undecided"}
    assert res.to_dict()["decided_by"] == {str(k): int(v) for k, v in
                                           zip(*np.unique(res.decided_by, return_counts=True),
                                               strict=True)}


def test_points_given_as_the_box_get_a_clear_error():
    from quietloop import packaged_scenario
    from quietloop.campaign import simulate_batch

    s = packaged_scenario("table1_proposed_r2")
    with pytest.raises(ParameterError, match=r"box='ndarray': is not a ParameterBox.*points="):
        simulate_batch(s, s.box.lower[None, :])


def test_a_plant_that_diverges_before_the_late_window_is_reported_diverged():
    """Without kept states a run saves the late window only; one that diverged before it has
    no samples, and its summary used to read the last time of an empty array."""
    from quietloop import load_scenario
    from quietloop.campaign import simulate_batch

    scn = load_scenario(Path(__file__).with_name("zoo") / "two_mass_spring.toml").with_(t_final=20.0)
    res = simulate_batch(scn, points=np.array([[6.0], [1.0]]), workers=1)  # ks = 6: unstable
    assert list(res.status) == ["diverged", "ok"]
    assert res.t_end[0] < scn.t_final / 2 and np.isnan(res.growth_rate[0])
    assert not res.stable[0] and res.stable[1]
