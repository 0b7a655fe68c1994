"""An uncertified root decides nothing: not stable, not unstable, and it says so.

The root search is replaced by a stand-in that fails (raises :class:`RootSearchError` with an
uncertified spectrum, as the real search does when it cannot certify), and every verdict
built on the roots is checked to come out unknown.
"""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import paper
from quietloop._model._uncertainty import ParameterBox
from quietloop.analysis._certificate import _argument as argument
from quietloop.analysis._certificate import _certificate as certificate
from quietloop.analysis._certificate import _robust as robust
from quietloop.analysis._certificate import _stability as stability
from quietloop.analysis._characteristic._roots import STABILITY_TOL, RootSearchError, RootsResult
from quietloop.campaign import _batch as batch_module
from quietloop.campaign._batch import BatchResult, stability_verdict

WITNESS = {"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0}


def failing_search(abscissa: float):
    """A root search that cannot certify: its uncertified estimate is ``abscissa``."""
    def search(loop, **kw):
        spec = RootsResult([complex(abscissa, 1.0), complex(abscissa, -1.0)], [1e-3, 1e-3],
                           [False, False], 20, certified=False)
        raise RootSearchError("rightmost_roots: could not be certified (stand-in)", spec)

    return search


@pytest.fixture(scope="module")
def r5():
    return paper.table1_scenario("proposed_r5")


@pytest.fixture(scope="module")
def thin(r5):
    """A thin box at the corner where the r = 5 design loses stability (tests/test_robust.py)."""
    return ParameterBox(r5.box.plant_at(WITNESS), {"q3": (-1.0, -0.95), "q1": (2.9, 3.0)})


@pytest.mark.parametrize("estimate", [-0.5, 0.5])
def test_a_failed_search_gives_no_abscissa(r5, monkeypatch, estimate):
    monkeypatch.setattr(stability, "spectral_abscissa", failing_search(estimate))
    res = stability.loop_stability(r5.loop())
    assert not res.certified and not res.stable and not res.unstable
    assert np.isnan(res.abscissa) and f"{estimate:.6g}" in res.message
    assert res.message.startswith("unknown")
    point = np.array([WITNESS[n] for n in r5.box.names])
    assert np.isnan(robust.loop_abscissa(r5.box, r5.law, point))
    assert np.isnan(certificate.loop_abscissa_at(r5.box, r5.law)(WITNESS))


def test_an_unconfirmed_root_does_not_make_the_search_unstable(r5, thin, monkeypatch):
    # every point's search fails with an estimate right of the axis: it confirms nothing
    monkeypatch.setattr(stability, "spectral_abscissa", failing_search(0.5))
    rep = robust.robust_stability(thin, r5.law, samples=0, search_starts=0)
    assert rep.verdict == "undecided" and not rep.unstable and rep.undecided == 4
    assert "undecided" in rep.message and np.isnan(rep.worst_abscissa)
    # unknown points beside certified ones: the worst certified one decides, the rest are counted
    values = iter([np.nan, -0.2, np.nan, -0.1])
    rep = robust.robust_stability(thin, r5.law, samples=0, search_starts=0,
                                  evaluate=lambda p: next(values))
    assert rep.verdict == "no instability found" and rep.worst_abscissa == -0.1
    assert rep.undecided == 2 and "2 of 4 points undecided" in rep.message


def test_roots_verdict_of_the_batch_needs_a_certified_abscissa_beyond_the_tolerance(
        r5, thin, monkeypatch):
    pts = np.array([[-1.0, 2.9], [-1.0, 3.0], [-0.95, 2.9], [-0.95, 3.0]])
    # certified but within the tolerance of the axis, unknown, certified unstable, stable
    values = dict(zip(map(tuple, pts), [-0.1 * STABILITY_TOL, np.nan, 0.3, -0.3], strict=True))
    import quietloop.analysis

    # the batch reads it from the analysis package's face
    monkeypatch.setattr(quietloop.analysis, "loop_abscissa", lambda box, law, p: values[tuple(p)])
    finished = np.ones(4, bool)
    stable, absc, decided = stability_verdict(thin, r5.law, pts, finished, finished, "roots")
    assert decided == "roots" and stable.tolist() == [False, False, False, True]
    *_, labels = stability_verdict(thin, r5.law, pts, finished, finished, "roots", per_plant=True)
    assert labels.tolist() == ["undecided", "undecided", "roots", "roots"]
    # through the real root search: a failed search at a stable-looking estimate is not stable
    monkeypatch.undo()
    monkeypatch.setattr(stability, "spectral_abscissa", failing_search(-0.5))
    stable, absc, _, labels = stability_verdict(thin, r5.law, pts[:1], finished[:1], finished[:1],
                                                "roots", per_plant=True)
    assert not stable[0] and np.isnan(absc[0]) and labels.tolist() == ["undecided"]


def test_the_batch_says_which_test_decided_each_plant(fig1, monkeypatch):
    """Plant 0: the argument principle is made to fail and the roots fail too; plant 1: the
    argument principle fails and the roots decide (a stand-in search certifies -0.25 1/s);
    plant 2: the argument principle decides."""
    pts = fig1.box.sample(3, seed=7)
    real_points = argument.certified_points

    def partial(box, law, points, **kw):
        v = real_points(box, law, points, **kw)
        keep = np.array([False, False, True])
        return argument.PointStabilityResult(v.stable & keep, v.certified & keep,
                                             np.where(keep, v.zeros, np.nan))

    calls = []

    def search(loop, **kw):
        calls.append(loop)
        return failing_search(-0.5)(loop) if len(calls) == 1 else -0.25

    monkeypatch.setattr(argument, "certified_points", partial)
    monkeypatch.setattr(stability, "spectral_abscissa", search)
    finished = np.ones(3, bool)
    stable, _, decided, labels = stability_verdict(fig1.box, fig1.law, pts, finished,
                                                   finished, "auto", per_plant=True)
    assert decided == "certificate" and len(calls) == 2
    assert labels.tolist() == ["undecided", "roots", "argument principle"]
    assert stable.tolist() == [False, True, True]  # the fig1 samples of seed 7 are stable
    # with the argument principle deciding all: a run that diverged is not stable whatever the
    # test, and is labelled so
    monkeypatch.setattr(argument, "certified_points", real_points)
    stable, _, _, labels = stability_verdict(fig1.box, fig1.law, pts, np.array([True, True, False]),
                                             finished, "auto", per_plant=True)
    assert labels.tolist() == ["argument principle"] * 2 + ["simulation diverged"]
    assert stable.tolist() == [True, True, False] and len(calls) == 2
    # a stand-in test with the boolean contract is labelled as such
    monkeypatch.setattr(batch_module, "_certified_test", lambda: lambda box, law, p: np.ones(3, bool))
    *_, labels = stability_verdict(fig1.box, fig1.law, pts, finished, finished, "auto",
                                   per_plant=True)
    assert labels.tolist() == ["certificate"] * 3


def test_batch_result_counts_undecided_plants_apart():
    n = 4
    res = BatchResult(names=("q0",), points=np.zeros((n, 1)), status=np.array(["ok"] * n),
                      stable=np.array([True, False, False, False]), sup_z=np.ones((n, 1)),
                      sup_e=np.ones((n, 1)), growth_rate=np.full(n, np.nan), t_end=np.ones(n),
                      abscissa=np.full(n, np.nan), late_window=(0.5, 1.0), dt=0.01,
                      verdict="certificate",
                      decided_by=np.array(["argument principle", "roots", "undecided",
                                           "undecided"]))
    assert res.undecided.tolist() == [False, False, True, True]
    assert res.fraction_unstable == 0.25 and res.fraction_undecided == 0.5
    d = res.to_dict()
    assert d["decided_by"] == {"argument principle": 1, "roots": 1, "undecided": 2}
    assert d["fraction_undecided"] == 0.5


def test_roots_result_verdicts_use_the_tolerance():
    near = RootsResult([complex(-0.1 * STABILITY_TOL, 0.0)], [0.0], [True], 10)
    assert not near.stable and not near.unstable
    far = RootsResult([complex(-1e-3, 0.0)], [0.0], [True], 10)
    assert far.stable and not far.unstable
    right = RootsResult([complex(0.2, 1.0), complex(0.2, -1.0)], [0.0, 0.0], [True, True], 10)
    assert right.unstable and not right.stable
    unconfirmed = RootsResult([complex(0.2, 0.0)], [1e-3], [False], 10, certified=False)
    assert not unconfirmed.unstable and not unconfirmed.stable
