"""The argument-principle test's rounding: its bound against ball arithmetic, and the ball re-check.

The family ``chi = lambda + a + b e^{-5 lambda}`` (``x' = -a x - b x(t - 5)``) has its cutoff
near 650 rad/s, so ``omega tau`` reaches 3,250 on the grid: there the phase error of
``e^{-j omega tau}`` (rounding ``omega tau``, about ``u omega tau``) dominates the rounding.
"""

from __future__ import annotations

import math
import types

import flint
import numpy as np
import pytest
from flint import acb, arb

from quietloop.analysis._certificate import _argument as A
from quietloop.analysis._certificate import _argument_intervals as I
from quietloop.analysis._certificate import _argument_taylor as T
from quietloop.analysis._characteristic._family import quasi_polynomial_family
from quietloop.analysis._characteristic._zero_count import family_cutoff

TAU = 5.0
#: certified_points reads only the parameter names from the box when it is given the family
BOX = types.SimpleNamespace(names=("a", "b"))


@pytest.fixture(scope="module")
def fam():
    return quasi_polynomial_family(
        {0.0: [400.0, 1.0], TAU: [400.0]},
        {"a": {"value": 400.0, "interval": (200.0, 600.0), "terms": {0.0: [1.0]}},
         "b": {"value": 400.0, "interval": (300.0, 500.0), "terms": {TAU: [1.0]}}})


def hayes_stable(a: float, b: float) -> bool:
    """All roots of ``lambda + a + b e^{-lambda tau}`` in Re < 0 (Hayes 1950; a, b > 0 here)."""
    if a > abs(b):
        return True
    return b > abs(a) and TAU < math.acos(-a / b) / math.sqrt(b * b - a * a)


def test_the_rounding_bound_covers_the_float_error_at_large_omega_tau(fam):
    """At the 800 highest grid frequencies of one member, the float value and slope against
    their 128-bit ball values from the closed form (not from the family's tables): every error
    is within its bound.  The former constant bound ``64 (N + K + 4) u sum|terms|`` had no
    ``u omega tau`` term and fell short at 201 of these values and 599 of the slopes."""
    grid = fam.frequency_grid(family_cutoff(fam, 1.0, 0.0), 1500)
    w = grid[-800:]
    assert w[-1] * TAU > 3000
    a, b = 540.3, 497.1
    delta = np.array([[a - 400.0, b - 400.0]])
    val, dval, _, err, derr = T._combine(fam, delta, np.abs(delta), w)
    got_v, got_d = [], []
    with flint.ctx.workprec(128):
        for om, v, d in zip(w, val[0], dval[0], strict=True):
            s = acb(0, arb(om))
            e = (-s * arb(TAU)).exp()
            chi = s + arb(a) + arb(b) * e
            slope = acb(0, 1) * (1 - arb(TAU) * arb(b) * e)  # d chi(j omega) / d omega
            got_v.append(float(abs(acb(complex(v)) - chi).upper()))
            got_d.append(float(abs(acb(complex(d)) - slope).upper()))
    assert np.all(np.array(got_v) <= err[0])
    assert np.all(np.array(got_d) <= derr[0])
    # and the bound is not vacuous: the worst error reaches a good share of it (measured 0.64;
    # the bound counts every rounding at its worst, the errors are ~ u omega tau at most)
    assert np.max(np.array(got_v) / err[0]) > 0.2


def test_large_delay_family_agrees_with_the_closed_form(fam):
    # stable, stable, unstable (264 roots right of the axis, the splits near them cost 0.2 s)
    pts = np.array([[450.0, 400.0], [600.0, 300.0], [250.0, 300.0]])
    v = A.certified_points(BOX, None, pts, family=fam)
    assert v.certified.all()
    assert v.stable.tolist() == [hayes_stable(a, b) for a, b in pts]
    # the winding's rounding bound is far inside the pi/4 the count needs
    assert np.all(v.phase_error < 1e-3)


def test_close_intervals_are_decided_in_ball_arithmetic(fam, monkeypatch):
    """With a huge safety factor the intervals near the roots pass on the floats only with too
    little room; ball arithmetic decides them, and the verdicts stand."""
    pts = np.array([[450.0, 400.0], [410.0, 400.0]])
    plain = A.certified_points(BOX, None, pts, family=fam)
    assert plain.rechecked.tolist() == [0, 0]
    monkeypatch.setattr(T, "RECHECK", 1e11)
    strict = A.certified_points(BOX, None, pts, family=fam)
    assert strict.rechecked.min() > 0 and strict.certified.all()
    assert np.array_equal(strict.stable, plain.stable)


def test_the_ball_check_refuses_a_root_and_its_refusal_is_honoured(fam, monkeypatch):
    """``lambda + b e^{-5 lambda}`` with ``b = pi/10`` has its roots ``+-j pi/10`` on the axis (to
    the rounding of b): the ball check refuses the interval about it, and passes one clear of
    it with the float phase.  In the scan, a refusal sends the interval to be split."""
    b = math.pi / 10
    ball = I._Ball(fam, np.array([0.0, b]), np.array([400.0, 400.0]))
    assert ball.interval(0.31, 0.32) is None
    phase, bound = ball.interval(0.5, 0.51)
    w = np.array([0.5, 0.51])
    chi = 1j * w + b * np.exp(-1j * TAU * w)
    # the bound: the ball radius (~1e-38) and rounding the phase to a float (half an ulp)
    assert abs(phase - np.angle(chi[1] / chi[0])) < 1e-12 and bound < 1e-15
    pts = np.array([[450.0, 400.0], [410.0, 400.0]])
    monkeypatch.setattr(T, "RECHECK", 1e11)
    splits = []
    real_split = I._split

    def counting(*args):
        splits.append(args[1:3])
        return real_split(*args)

    monkeypatch.setattr(I, "_split", counting)
    with_ball = A.certified_points(BOX, None, pts, family=fam)
    n_with = len(splits)
    monkeypatch.setattr(I._Ball, "interval", lambda self, a, b: None)
    refused = A.certified_points(BOX, None, pts, family=fam)
    assert refused.rechecked.sum() == 0
    # every interval the ball passed before is now split instead (the splits recurse too)
    assert len(splits) - n_with >= with_ball.rechecked.sum()
    assert np.array_equal(refused.stable[refused.certified], with_ball.stable[refused.certified])
