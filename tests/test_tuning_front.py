"""The trade-off front of two objectives (``tuning.pareto_front`` / ``tune --pareto``) on a
real trade-off: peak |u| against settling time, with the real certificate.

The references are independent of the tuner: every point's figures are recomputed from a direct
simulation of its law (the settling time read off the samples by hand), and its proved line
(the decay margin) is re-certified by the certificate itself.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from quietloop._model._control import closed_loop, closed_loop_state
from quietloop.analysis import robust_stability_margin
from quietloop.simulation import simulate
from quietloop.tuning import load_design, pareto_front
from quietloop.tuning._front import dominates

#: a rate-damped double integrator z'' + a z' = u from z(0) = 1, a in [0.5, 1.5]: a larger loop
#: gain settles faster and asks for a larger |u| at the start, so the two objectives conflict
SMALL = '''
name = "small_front"
description = "z'' + a z' = u, a in [0.5, 1.5], from z(0) = 1"
t_final = 10.0

[parameters]
a = { nominal = 1.0, range = [0.5, 1.5] }

[plant]
Q = [1.0, "a", 0.0]
R = [1.0]
k = 1.0
z0 = [1.0, 0.0]

[signals.w]
type = "sinusoids"
amplitudes = [0.001]
frequencies = [800.0]

[controller]
alpha = 2.0
D = [1.0, 1.0]

[controller.estimator]
type = "delayed_differences"
h = 0.02

[controller.filter]
r = 2
mu = 0.002
sigma = 1.0

[design]
band = [700, 900]
starts = 1
screen = 1
polish = 0
max_evaluations = 20
global = false

[design.free]
alpha = [0.2, 20.0]
D = [0.25, 4.0]

[design.objective]
type = "peak"
outputs = { u = 1.0 }
over = "nominal"

[design.constraints]
decay_rate = 0.05

[design.constraints.settling]
time = 9.0
band = 0.05
'''

BAND = 0.05


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    path = tmp_path_factory.mktemp("front") / "small_front.toml"
    path.write_text(SMALL)
    return path, *load_design(path)


@pytest.fixture(scope="module")
def front(problem):
    _, scenario, spec = problem
    return pareto_front(scenario, spec, objectives=("peak:u", "settling"), levels=3, seed=0,
                        workers=1, progress=False)


def direct(scenario, law):
    """The nominal run of ``law``, built by hand (not through the tuner's run_at)."""
    loop = closed_loop(scenario.plant, law)
    x0 = closed_loop_state(loop, scenario.plant, list(scenario.z0))
    return simulate(loop, scenario.t_final, inputs={"w": scenario.w, "f": scenario.f}, x0=x0)


def settling_by_hand(t, z, band):
    """The last sample outside the band, then the band's crossing interpolated linearly."""
    out = np.flatnonzero(np.abs(z) > band)
    if out.size == 0:
        return 0.0
    i = out[-1]
    if i == len(z) - 1:
        return math.inf
    a, b = abs(z[i]), abs(z[i + 1])
    return float(t[i] + (t[i + 1] - t[i]) * (a - band) / (a - b))


def test_the_front_is_a_real_trade_off(front):
    values = [p.values for p in front.front]
    assert len(values) >= 4  # both end points and at least two levels survive
    assert all(not dominates(a, b) for a in values for b in values)
    peaks, settling = np.array(values).T
    assert np.all(np.diff(peaks) > 0) and np.all(np.diff(settling) < 0)
    assert peaks[-1] > 10 * peaks[0]  # the conflict is large, not rounding
    assert front.chosen is not None and 0 < front.chosen < len(values) - 1  # the knee is inside


def test_every_point_is_what_its_run_says(problem, front):
    _, scenario, _ = problem
    for p in front.front:
        res = direct(scenario, p.result.tuned.law)
        u, z = res.outputs["u"], res.outputs["z0"]
        # the same samples: equal to rounding
        assert p.values[0] == pytest.approx(float(np.max(np.abs(u))), rel=1e-12)
        expect = settling_by_hand(np.asarray(res.time), z, BAND)
        if p.values[1] > scenario.t_final:  # graded "not settled": the run ends outside the band
            assert abs(z[-1]) > BAND or not math.isfinite(expect)
        else:  # linear interpolation of the crossing, as stepinfo documents
            assert p.values[1] == pytest.approx(expect, rel=1e-9, abs=1e-12)


def test_every_level_is_met_and_every_proved_line_is_proved(problem, front):
    _, scenario, spec = problem
    for p in front.front:
        assert p.status == "met"
        if p.level is not None:
            assert p.values[1] <= p.level * (1 + 1e-12)
        proved = [c for c in p.result.evaluation.constraints if c.basis == "proved"]
        assert [c.name for c in proved] == ["margin at beta = 0.05"]
        cert = robust_stability_margin(scenario.box, p.result.tuned.law, beta=spec.decay_rate,
                                       rigorous=True)
        assert cert.verdict == "robustly stable", (p.level, cert.verdict)
        timed = [c for c in p.result.evaluation.constraints if c.name.startswith("settling")]
        assert all(c.basis == "simulation" for c in timed)  # nominal: one run, not a proof


def test_json_figure_and_table(front, tmp_path):
    data = front.to_dict()
    text = json.dumps(data, allow_nan=False)
    assert json.loads(text)["chosen_by"] == "knee"
    assert len(data["points"]) == len(front.front)
    assert any(s == [None, False] for s in (p["settled"] for p in data["points"])) == \
        any(p.values[1] > front.t_final for p in front.front)
    table = front.format()
    assert "peak:u (nominal)" in table and "margin at beta = 0.05: proved" in table
    ax = front.plot()
    png = Path(tmp_path) / "front.png"
    ax.figure.savefig(png)
    assert png.stat().st_size > 5000
    assert ax.get_yscale() == "log"  # the peaks span more than a factor 20


def test_bad_objectives_are_refused_by_name(problem):
    from quietloop._errors import ParameterError

    _, scenario, spec = problem
    with pytest.raises(ParameterError, match=r"objectives.*not a pair"):
        pareto_front(scenario, spec, objectives="peak:u")
    with pytest.raises(ParameterError, match="names one objective twice"):
        pareto_front(scenario, spec, objectives=("peak:u", "peak:u"))
    with pytest.raises(ParameterError, match="not an objective"):
        pareto_front(scenario, spec, objectives=("peak:u", "overshoot"))


def test_the_knee_counts_an_unsettled_time_at_t_final():
    """A graded 'unsettled' value is an order, not a time: taken as is it squeezes every
    settled point to one end of the scale and the knee lands at the slow end."""
    from quietloop.tuning._front import _knee

    # the ACC benchmark's front (peak |u|, settling s; the first unsettled in a 60 s run)
    values = [(1.0774, 900.0), (3.44, 58.755), (6.7856, 44.356), (9.3513, 32.3), (16.853, 22.775),
              (40.558, 12.0), (57404.0, 0.0)]
    assert _knee(values) == 1  # the old choice: next to the unsettled point
    assert _knee(values, (math.inf, 60.0)) == 5  # 40.6 at 12 s: where the front bends


def test_a_small_front_on_a_zoo_plant(tmp_path):
    """The zoo's lightly damped mass-spring (two uncertain physical parameters), its own [design]
    table replaced by peak |u| against the settling time: every point met, its decay line
    proved, no point dominating another."""
    zoo = (Path(__file__).with_name("zoo") / "lightly_damped.toml").read_text()
    design = '''
[design]
band = [480, 720]
starts = 1
screen = 1
polish = 0
max_evaluations = 15
global = false

[design.free]
alpha = [0.75, 12]
D = [0.25, 4.0]

[design.objective]
type = "peak"
outputs = { u = 1.0 }

[design.constraints]
decay_rate = 0.01

[design.constraints.settling]
time = 15.0
band = 0.05
'''
    path = tmp_path / "zoo_front.toml"
    path.write_text(zoo[: zoo.index("[design]")] + design)
    scenario, spec = load_design(path)
    front = pareto_front(scenario, spec, ("peak:u", "settling"), levels=2, seed=0, workers=1,
                         progress=False)
    values = [p.values for p in front.front]
    assert len(values) >= 3 and all(p.status == "met" for p in front.front)
    assert all(not dominates(a, b) for a in values for b in values)
    for p in front.front:
        decay = [c for c in p.result.evaluation.constraints if c.name.startswith("margin")]
        assert [c.basis for c in decay] == ["proved"]
