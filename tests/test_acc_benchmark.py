"""The ACC benchmark's start-up spike and its explanation (``examples/acc_benchmark.py``).

The claim of the tuning guide: the spike of u in the first 0.2 s is the law's answer to the
kink that the impulse puts in x2 (a ramp from rest, seen through the filter and the delayed
differences with their zero history), so it barely depends on ks.  The reference is the law
applied to a ramp filtered by scipy, independent of the simulator.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import acc_benchmark as acc

from quietloop._scenario._scenario_file import packaged_scenario
from quietloop.tuning import load_design


@pytest.fixture(scope="module")
def scenario():
    return packaged_scenario("acc_benchmark")


def test_the_textbook_targets_are_the_spec(scenario):
    _, spec = load_design("acc_benchmark")
    assert spec.peak["limits"] == {"u": 1.0} and spec.peak["over"] == "box"
    assert spec.settling["time"] == 15.0 and spec.settling["band"] == 0.1
    assert spec.settling["over"] == "box"
    assert scenario.box.lower.tolist() == [0.5] and scenario.box.upper.tolist() == [2.0]


def test_the_spike_is_the_law_on_the_kink_whatever_ks(scenario):
    law = scenario.law
    t = np.linspace(0.0, 0.12, 241)  # the spike: the first trough of u
    kink = acc.kink_response(law, law.estimator.h, t)
    peaks = []
    for ks in (0.5, 1.0, 2.0):
        res = acc.run(scenario, ks, t_final=0.2)
        u = np.interp(t, res.time, res.outputs["u"])
        peaks.append(np.max(np.abs(u)))
        # over the spike the plant's own curvature (x2 is a ramp only to first order) is a few
        # per cent of it: measured 4.6 % of the peak, and the peaks within as much
        assert np.max(np.abs(u - kink)) < 0.06 * np.max(np.abs(kink)), ks
        assert np.max(np.abs(u)) == pytest.approx(np.max(np.abs(kink)), rel=0.06), ks
    assert max(peaks) / min(peaks) < 1.002  # a factor 4 in ks moves the peak by < 0.2 %


def test_the_kink_reference_is_right_on_a_known_case():
    """Without a filter stage of note (tau -> 0) the third difference of a ramp peaks at 1/h^2."""
    from dataclasses import replace

    law = packaged_scenario("acc_benchmark").law
    # D = (s + 1e-3)^3: the third difference alone, to 0.02 %
    law = replace(law, filter=replace(law.filter, mu=1e-6), alpha=1.0, d=(1e-9, 3e-6, 3e-3, 1.0))
    h = 0.05
    t = np.linspace(0, 4 * h, 4001)
    u = acc.kink_response(law, h, t)
    assert np.max(np.abs(u)) == pytest.approx(1 / h**2, rel=1e-3)
    assert t[np.argmax(np.abs(u))] == pytest.approx(h, abs=2e-4)
