"""simulate_batch: shared-grid batch against single runs, failure reporting, certified verdicts."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import ParameterError, paper
from quietloop.plant import ParameterBox
from quietloop.simulate import simulate_batch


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
    # the verdict is spectral: every sampled loop has a certified negative abscissa
    assert res.stable.all() and (res.abscissa < 0).all()


def test_two_workers_give_the_same_numbers(fig1):
    one = simulate_batch(fig1, samples=6, seed=2, dt=1e-3, workers=1, chunk=2)
    two = simulate_batch(fig1, samples=6, seed=2, dt=1e-3, workers=2, chunk=2)
    np.testing.assert_array_equal(one.sup_e, two.sup_e)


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
    assert sure.abscissa[0] == pytest.approx(0.0677, abs=1e-3) and not sure.stable[0]
    assert sure.abscissa[1] < 0 and sure.stable[1]


def test_bad_arguments(fig1):
    with pytest.raises(ParameterError, match="samples"):
        simulate_batch(fig1, samples=0)
    with pytest.raises(ParameterError, match="points"):
        simulate_batch(fig1, points=np.zeros((2, 3)))


def test_certify_argument_is_deprecated(fig1):
    with pytest.warns(DeprecationWarning, match="certify"):
        simulate_batch(fig1.with_(t_final=1.0), points=fig1.box.sample(1, seed=0), dt=1e-3,
                       workers=1, certify=True)


def test_without_a_verdict_the_batch_decides_nothing(fig1):
    pts = fig1.box.sample(2, seed=5)
    res = simulate_batch(fig1, points=pts, dt=1e-3, late_window=(2.0, 4.0), workers=1, stability=False)
    sure = simulate_batch(fig1, points=pts, dt=1e-3, late_window=(2.0, 4.0), workers=1)
    assert res.stable is None and np.isnan(res.fraction_unstable) and np.isnan(res.abscissa).all()
    # the same runs, so the same summaries where the verdict keeps them (every plant here)
    np.testing.assert_array_equal(res.sup_e[sure.stable], sure.sup_e[sure.stable])
    assert res.to_dict()["max_sup_e"] == sure.to_dict()["max_sup_e"]
