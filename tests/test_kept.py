"""What the simulator keeps between calls changes no number: a run repeated with everything
kept equals, bit for bit, the same run after every cache was emptied."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quietloop import load_scenario, paper
from quietloop.simulation import clear_caches, kept, simulate


def _scenarios():
    yield "table1_r5", paper.table1_scenario("proposed_r5")
    for name in ("lead_zero", "two_mass_spring"):
        yield name, load_scenario(Path(__file__).parent / "zoo" / f"{name}.toml")


@pytest.mark.parametrize("name,scn", list(_scenarios()), ids=lambda v: v if isinstance(v, str) else "")
def test_kept_runs_equal_first_runs(name, scn):
    clear_caches()
    assert not any(kept().values())
    first = scn.simulate(t_final=5.0, save_every=7)
    assert kept()["a single loop's step propagator and weights (loop_steps)"] >= 1
    again = scn.simulate(t_final=5.0, save_every=7)  # everything kept
    # another initial state reuses the loop's step data and forced response
    loop, x0 = scn.loop(), np.full(scn.loop().n_states, 0.01)

    def other():
        return simulate(loop, 5.0, inputs={"w": scn.w, "f": scn.f}, x0=x0, dt=first.dt,
                        save_every=7)

    moved = other()
    clear_caches()
    cold = other()
    assert first.path == again.path
    np.testing.assert_array_equal(first.states, again.states)
    np.testing.assert_array_equal(moved.states, cold.states)
    for key in first.outputs:
        np.testing.assert_array_equal(first.outputs[key], again.outputs[key])
        np.testing.assert_array_equal(moved.outputs[key], cold.outputs[key])


def test_kept_arrays_cannot_be_changed_by_a_caller():
    from quietloop.simulation._split import loop_phasors
    from quietloop.simulation._weights import loop_steps

    loop = paper.table1_scenario("proposed_r5").loop()
    steps = loop_steps(np.asarray(loop.A)[None], np.asarray(loop.B2)[None], 0.002, 6, keep=True)
    X, _, _ = loop_phasors(loop, np.array([500.0]), np.ones((1, loop.n_inputs), dtype=complex))
    for a in (steps.E, *steps.weights, X):
        with pytest.raises(ValueError):
            a.flat[0] = 1.0


def test_threads_simulating_at_once_share_the_kept_data():
    """A design page's server simulates from several threads: the kept data stay whole and
    every thread gets the numbers of a run alone."""
    from concurrent.futures import ThreadPoolExecutor

    scn = paper.table1_scenario("proposed_r5")
    clear_caches()
    alone = scn.simulate(t_final=2.0, save_every=5).states
    clear_caches()
    with ThreadPoolExecutor(4) as pool:
        runs = list(pool.map(lambda _: scn.simulate(t_final=2.0, save_every=5).states, range(12)))
    for states in runs:
        np.testing.assert_array_equal(states, alone)
    assert 1 <= kept()["a single loop's step propagator and weights (loop_steps)"] <= 16
