"""Rounding, formally: the intervals the proofs enclose are built from their exact endpoints.

The mean-value form ``f(mid) + f'([lo, hi]) (omega - mid)`` needs a ball for ``omega - mid`` over
the whole interval.  The float midpoint ``0.5 (lo + hi)`` is rounded, so a radius of
``0.5 (hi - lo)`` (even times ``1 + 1e-15``) can miss an end; the balls here come from the
exact endpoints instead.
"""

from __future__ import annotations

import math

from flint import arb

from quietloop._scenario._scenario_file import load_scenario
from quietloop.analysis._characteristic._balls import interval_ball, offset_ball
from quietloop.analysis._characteristic._family import characteristic_family
from quietloop.analysis._characteristic._valueset import certify_line
from quietloop.analysis._characteristic._zero_count import family_cutoff, winding_count, winding_count_ball

ULP = 2.0**-52


def test_the_offset_ball_covers_both_ends_where_the_old_radius_did_not():
    lo, hi = 1.0, 1.0 + 3 * ULP  # the exact midpoint 1 + 1.5 ulp is not a float
    mid = 0.5 * (lo + hi)
    old = arb(0, 0.5 * (hi - lo) * (1 + 1e-15))
    exact_ends = (arb(lo) - arb(mid), arb(hi) - arb(mid))
    assert not all(old.contains(e) for e in exact_ends)  # the old form missed an end
    new = offset_ball(lo, hi, mid)
    assert all(new.contains(e) for e in exact_ends)
    ball = interval_ball(lo, hi)
    assert ball.contains(arb(lo)) and ball.contains(arb(hi))


def test_the_zero_count_is_a_ball_and_agrees_with_the_float_count():
    scn = load_scenario("src/quietloop/scenarios/table1_proposed_r2.toml")
    fam = characteristic_family(scn.box, scn.law)
    omega_cut = family_cutoff(fam, 1.0, 0.0)
    line = certify_line(fam, 1.0, 0.0, omega_cut)
    assert line.excluded
    ball = winding_count_ball(fam, 0.0, line)
    assert ball.lower() > -0.25 and ball.upper() < 0.25  # proved: no zero right of the axis
    assert float(ball.rad()) < 1e-6
    flt = winding_count(fam, 0.0, omega_cut, line.winding, line.top_value)
    assert math.isclose(flt, float(ball.mid()), abs_tol=1e-9)


def test_box_widths_are_never_rounded_down():
    """A float difference ``hi - ref`` may round below the exact width: the family's widths are
    rounded up instead, so a proof over them covers the whole box."""
    from fractions import Fraction

    from quietloop.analysis._characteristic._family_terms import _width_up

    rng = __import__("numpy").random.default_rng(0)
    down = 0
    for a, b in rng.uniform(-3, 3, size=(2000, 2)):
        exact = Fraction(float(a)) - Fraction(float(b))
        down += Fraction(a - b) < exact
        assert Fraction(_width_up(a, b)) >= exact
    assert down > 0  # the plain difference does round down on some of them
