"""The certificate's figures: value sets drawn as what they are (polygon, segment, point)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from quietloop.analysis._certificate._certificate_plot import draw_value_set, plot_certificate, value_set


class Family:
    """The part of a CharacteristicFamily that value_set reads: c + sum_i t_i g_i, t_i in [-w-, w+]."""

    def __init__(self, c, g, w_minus, w_plus):
        self.c, self.g = complex(c), np.asarray(g, dtype=complex)
        self.w_minus, self.w_plus = np.asarray(w_minus, float), np.asarray(w_plus, float)

    def evaluate(self, s):
        return {"c": np.array([self.c]), "g": self.g[None, :]}


def corners(fam, m):
    return np.array([fam.c + m * np.dot(t, fam.g)
                     for t in itertools.product(*zip(-fam.w_minus, fam.w_plus, strict=True))])


@pytest.mark.parametrize("seed", range(40))
def test_polygon_is_the_hull_of_the_corners_counter_clockwise(seed):
    rng = np.random.default_rng(seed)
    p = int(rng.integers(2, 7))
    g = rng.normal(size=p) + 1j * rng.normal(size=p)
    if p > 2 and seed % 2:
        g[1] = -0.7 * g[0]  # two parallel generators: their edges merge into one
    fam = Family(1 + 2j, g, rng.uniform(0, 2, p), rng.uniform(0, 2, p))
    m = rng.uniform(0.1, 3)
    pts = value_set(fam, 1.0, m)
    xy = corners(fam, m)
    ref = xy[ConvexHull(np.column_stack([xy.real, xy.imag])).vertices]  # ccw in 2-D
    assert len(pts) == len(ref)
    start = int(np.argmin(np.abs(ref - pts[0])))
    np.testing.assert_allclose(np.roll(ref, -start), pts, atol=1e-9)


def test_parallel_generators_give_the_segment_between_the_extreme_corners():
    d = 2 - 1j
    fam = Family(1 + 2j, [1.0 * d, -3.0 * d, 0.25 * d * (1 + 1e-15j)], [0.1, 0.5, 1.0], [0.1, 1.5, 2.0])
    pts = value_set(fam, 1.0)
    assert len(pts) == 2 and pts[0].real < pts[1].real
    xy = corners(fam, 1.0)
    along = ((xy - fam.c) / d).real  # each corner's position along the line
    np.testing.assert_allclose(pts, fam.c + d * np.array([along.min(), along.max()]), rtol=1e-12)
    # every corner lies on the segment
    assert np.all(np.abs(((xy - pts[0]) / (pts[1] - pts[0])).imag) < 1e-9)


def test_one_generator_is_a_segment_and_no_width_a_point():
    fam = Family(3 - 1j, [1 + 1j], [0.5], [2.0])
    np.testing.assert_allclose(value_set(fam, 1.0, m=2.0), [3 - 1j - (1 + 1j), 3 - 1j + 4 * (1 + 1j)])
    np.testing.assert_allclose(value_set(fam, 1.0, m=0.0), [3 - 1j])
    np.testing.assert_allclose(value_set(Family(5j, [1.0, 2j], [0.0, 0.0], [0.0, 0.0]), 1.0), [5j])


def test_degenerate_value_sets_are_drawn():
    import matplotlib.figure

    ax = matplotlib.figure.Figure().subplots()
    draw_value_set(ax, np.array([0, 1 + 1j]), "C0", "box")
    draw_value_set(ax, np.array([2j]), "C1", "box")
    draw_value_set(ax, np.array([0, 1, 1j]), "C2", "box")
    labels = [h.get_label() for h in ax.get_legend_handles_labels()[0]]
    assert labels == ["box (a segment)", "box (a point)", "box"]


def test_plot_certificate_of_a_family_whose_value_set_is_a_segment(tmp_path):
    from quietloop._scenario._scenario_file import packaged_scenario, scenario_from_dict
    from quietloop.analysis._certificate._certificate import robust_stability_margin

    # x2/u = k/(s^4 + 2 k s^2) with q0 and q2 uncertain: on the imaginary axis both generators
    # are real multiples of one complex number (the hull of the corners raised QH6154 here)
    data = packaged_scenario("table1_proposed_r5").to_dict()
    data.update(plant={"Q": [1.0, 0.0, 2.0, 0.0, 0.0], "k": 1.0},
                box={"q0": [0.0, 0.5], "q2": [1.9, 2.1]})
    scn = scenario_from_dict(data)
    cert = robust_stability_margin(scn.box, scn.law, decay_rate=False)
    assert len(value_set(cert.family, cert.critical_omega, 1.0, cert.beta)) == 2
    plot_certificate(cert).savefig(tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 20_000
