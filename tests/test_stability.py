"""The one stability verdict: certified rightmost roots, one tolerance."""

from __future__ import annotations

import numpy as np
import pytest

from quietloop import DelaySystem, ParameterError, paper
from quietloop.analysis._certificate._stability import STABILITY_TOL, loop_stability, points_stability


def _scalar_dde(a: float, b: float, tau: float) -> DelaySystem:
    """x' = a x + b x(t - tau) as a DelaySystem."""
    return DelaySystem([[a]], np.zeros((1, 0)), np.zeros((0, 1)), B2=[[b]], C2=[[1.0]], tau=[tau])


def test_delay_free_verdict_is_the_eigenvalues():
    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    sys_ = DelaySystem(A, np.zeros((2, 0)), np.zeros((0, 2)))
    v = loop_stability(sys_)
    # closed form: eigenvalues -0.15 +- j sqrt(2 - 0.0225)
    assert v.stable and v.certified and v.abscissa == pytest.approx(-0.15, rel=1e-12)


def test_hayes_boundary_of_x_dot_minus_x_delayed():
    # x' = -b x(t - 1) is stable exactly for 0 < b < pi/2 (Hayes); at b = pi/2 the roots +-j pi/2
    # sit on the axis: within the tolerance, so the verdict is "not stable" and "not unstable"
    assert loop_stability(_scalar_dde(0.0, -1.0, 1.0)).stable
    edge = loop_stability(_scalar_dde(0.0, -np.pi / 2, 1.0))
    assert not edge.stable and not edge.unstable and abs(edge.abscissa) < STABILITY_TOL
    assert "marginal" in edge.message
    bad = loop_stability(_scalar_dde(0.0, -2.0, 1.0))
    assert bad.unstable and not bad.stable and "unstable" in bad.message


@pytest.mark.slow
def test_paper_corner_is_unstable():
    scn = paper.table1_scenario("proposed_r5")
    # +0.0677 1/s at the K2 corner (tests/test_robust.py, checked there against a 60 s run)
    (corner,) = points_stability(scn.box, scn.law, [[-1.0, -2.0, 3.0, 1.0]])
    # by default the argument principle decides: one complex pair right of the axis
    assert corner.unstable and corner.method == "argument principle"
    assert "unstable: 2 root(s)" in corner.message
    (roots,) = points_stability(scn.box, scn.law, [[-1.0, -2.0, 3.0, 1.0]], verdict=loop_stability)
    assert roots.unstable and roots.abscissa == pytest.approx(0.0677, abs=1e-3)
    assert "unstable" in roots.message


def test_bad_argument_names_the_parameter():
    with pytest.raises(ParameterError, match="loop="):
        loop_stability("not a loop")
