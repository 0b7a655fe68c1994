"""The stacked split path beyond Fig. 1's family: a plant's numbers are the same to the last bit
alone, in any stack, in any order and through ``simulate`` (README: "a plant's numbers are the
same to the last bit in any stack").

The families are plants of the zoo with physical parameters (the two-mass spring, ks; the
lightly damped mass, c and ks), with members inside the box, members still rough at the first
switch (a later switch), and members outside it that grow (slowly, or past the threshold, so
that they are finished one by one).  ``tests/test_split_batch.py`` checks the same on Fig. 1's
box and on random loops.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quietloop._model._control import closed_loop, closed_loop_state
from quietloop.campaign import simulate_batch
from quietloop.simulation import simulate
from quietloop.simulation._engine import STENCIL_NODES
from quietloop.simulation._inputs import input_signals
from quietloop.simulation._loop_stack import LoopStack, forced_stack
from quietloop.simulation._run_grid import prepare_grid
from quietloop.simulation._split import input_tones, plan_split
from quietloop.simulation._stack import split_stack
from quietloop.tuning._file import load_design

ZOO = Path(__file__).parent / "zoo"
T_FINAL = 20.0
THRESHOLD = 1e3  # low, so that the growing members stop early
SAVE_EVERY = 10

#: extra points outside the box: (two-mass spring) ks = 0.2, 3, 6 have abscissae +0.16, +0.91
#: and +4.1 1/s (the last two cross the threshold); (lightly damped) c = -3 grows at +0.01 1/s
EXTRA = {"two_mass_spring": [[0.2], [3.0], [6.0]],
         "lightly_damped": [[-3.0, 1.0], [0.5, 0.01]]}


class Family:
    def __init__(self, name: str) -> None:
        self.scn, _ = load_design(ZOO / f"{name}.toml")
        box = self.scn.box
        self.inside = box.sample(5, 1)
        self.points = np.vstack([self.inside, EXTRA[name]])
        plants = [box.plant_at(p) for p in self.points]
        self.loops = [closed_loop(pl, self.scn.law) for pl in plants]
        self.x0s = np.array([closed_loop_state(lp, pl, list(self.scn.z0_values(p)))
                             for lp, pl, p in zip(self.loops, plants, self.points, strict=True)])
        self.inputs = {"w": self.scn.w, "f": self.scn.f}
        signals = input_signals(self.loops[0], self.inputs)
        self.dt = self.scn.law.estimator.h / 10
        self.grid = prepare_grid(self.loops[0], T_FINAL, self.dt, STENCIL_NODES["quintic"], None)
        self.omegas, self.U, _ = input_tones(self.loops[0], signals)
        forced, self.hist, why = plan_split(self.loops[0], signals, None)
        assert forced is not None, why
        self.stack = LoopStack.of(self.loops)

    def run(self, rows) -> object:
        rows = np.asarray(rows)
        sub = self.stack.take(rows)
        return split_stack(sub, self.grid, forced_stack(sub, self.omegas, self.U), self.hist,
                           self.x0s[rows], THRESHOLD, SAVE_EVERY)


@pytest.fixture(scope="module", params=list(EXTRA))
def family(request):
    fam = Family(request.param)
    fam.together = fam.run(np.arange(len(fam.points)))
    return fam


def _assert_member_equal(a, i, b, j) -> None:
    """Member i of stack output a and member j of b: every per-plant array, bit for bit."""
    for name in ("status", "k_end", "n_saved", "M", "t_switch"):
        np.testing.assert_array_equal(getattr(a, name)[i], getattr(b, name)[j], err_msg=name)
    np.testing.assert_array_equal(a.X[i], b.X[j], err_msg="X")
    np.testing.assert_array_equal(a.V[i], b.V[j], err_msg="V")


def test_the_family_covers_the_branches(family):
    out = family.together
    if family.scn.name.endswith("two_mass_spring"):
        # ks = 3 and 6 diverge (finished one by one), and members switch late (rough remainders)
        np.testing.assert_array_equal(out.status != 0, [False] * 6 + [True] * 2)
        assert (out.t_switch[:6] > out.t_switch.min()).sum() >= 2
    else:
        assert (out.status == 0).all()


def test_each_plant_alone_equals_its_row_of_the_stack(family):
    for p in range(len(family.points)):
        _assert_member_equal(family.run([p]), 0, family.together, p)


def test_the_stack_in_another_order_gives_the_same_rows(family):
    order = np.random.default_rng(3).permutation(len(family.points))
    assert (order != np.arange(order.size)).any()
    shuffled = family.run(order)
    for k, p in enumerate(order):
        _assert_member_equal(shuffled, k, family.together, p)


def test_simulate_gives_the_stacks_numbers(family):
    """``simulate`` runs a stack of one: its states are the stack's row, bit for bit."""
    out = family.together
    for p, loop in enumerate(family.loops):
        res = simulate(loop, T_FINAL, inputs=family.inputs, x0=family.x0s[p], dt=family.dt,
                       save_every=SAVE_EVERY, threshold=THRESHOLD)
        assert res.path == "split"
        n = int(out.n_saved[p])
        np.testing.assert_array_equal(res.states, out.X[p, :n])


def test_the_batch_summaries_do_not_depend_on_the_task(family):
    """simulate_batch over the box points, in tasks of 1 and of all: the same summaries."""
    runs = [simulate_batch(family.scn, points=family.inside, dt=family.dt, workers=1, chunk=c,
                           verdict="envelope") for c in (1, len(family.inside))]
    assert set(runs[0].path.tolist()) == {"split"}
    for name in ("sup_z", "sup_e", "sup_u", "growth_rate", "stable"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name), err_msg=name)
