"""Multi-parameter physical plants (tests/zoo_physical), written as an engineer writes them.

Masses, stiffnesses, resistances, inductances, inertias: the coefficients are products *and
quotients* of the parameters (e.g. ``k = "ks/(m1*m2)"``).  Here each one must load, have a valid
nominal plant, and the independent oracle (tests/oracle.py, no quietloop.analysis) must find on a
dense grid of its box what the file's ``# oracle:`` comment line says: ``robustly stable on the
grid``, or ``unstable at name=value, ...`` (the grid's worst member).  The set holds both kinds,
so the comparison with the certificate will not be vacuous.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from oracle import dense_verdict, verdict_at
from quietloop._model._plant import Plant
from quietloop._scenario._scenario_file import dump_scenario_toml, scenario_from_dict
from quietloop.tuning._file import load_design

PHYSICAL = sorted((Path(__file__).parent / "zoo_physical").glob("*.toml"))
POINTS_PER_AXIS = 7  # 343 members for three parameters, the vertices among them
_CLAIM = re.compile(r"^# oracle: (.+?)\s*$", re.MULTILINE)
_QUOTIENT = re.compile(r"/\s*\(?\s*[A-Za-z_]")  # a division by a parameter (or a group of them)


def claimed_verdict(path: Path) -> tuple[str, dict[str, float] | None]:
    """The file's ``# oracle:`` line: ``("stable", None)`` or ``("unstable", {name: value})``."""
    lines = _CLAIM.findall(path.read_text())
    assert len(lines) == 1, f"{path.name}: expected one '# oracle:' line, found {lines}"
    text = lines[0]
    if text == "robustly stable on the grid":
        return "stable", None
    m = re.fullmatch(r"unstable at (.+)", text)
    assert m, f"{path.name}: cannot read the oracle line {text!r}"
    pairs = (item.split("=") for item in m.group(1).split(","))
    return "unstable", {name.strip(): float(value) for name, value in pairs}


@pytest.fixture(scope="module", params=PHYSICAL, ids=[p.stem for p in PHYSICAL])
def physical(request):
    scenario, spec = load_design(request.param)
    return request.param, scenario, spec


def test_the_set_has_a_stable_and_an_unstable_design():
    assert len(PHYSICAL) >= 3
    kinds = [claimed_verdict(p)[0] for p in PHYSICAL]
    assert "stable" in kinds and "unstable" in kinds


def test_the_file_loads_and_the_nominal_plant_is_valid(physical):
    _, scn, spec = physical
    box = scn.box
    assert box is not None and box.is_physical and box.dimension >= 3
    assert isinstance(scn.plant, Plant) and scn.plant == box.plant_at(box.nominal_point)
    assert scn.law.order == scn.plant.gamma and scn.law.filter is not None
    assert 1 <= spec.max_evaluations <= 10  # a small budget, as in tests/zoo
    # written as an engineer writes it: quotients and products of the parameters, and a
    # parameter in two coefficients at once
    exprs = [e for e in box.model.coefficients().values() if not e.is_constant]
    assert any(_QUOTIENT.search(e.text) for e in exprs), [e.text for e in exprs]
    assert any("*" in e.text for e in exprs), [e.text for e in exprs]
    assert any(sum(p in e.names for e in exprs) >= 2 for p in box.names)
    # the plant is valid at every vertex (k > 0, finite coefficients), and so is z0
    for v in box.vertices():
        plant = box.plant_at(v)
        assert plant.k > 0 and plant.n == scn.plant.n
        assert np.all(np.isfinite(scn.z0_values(v)))
    # the file round-trips
    assert scenario_from_dict(tomllib.loads(dump_scenario_toml(scn))) == scn


def test_the_dense_verdict_is_as_the_file_says(physical):
    path, scn, _ = physical
    kind, point = claimed_verdict(path)
    stable, worst, abscissa = dense_verdict(scn, POINTS_PER_AXIS)
    assert verdict_at(scn, scn.box.nominal_point).stable  # the zoo simulates the nominal member
    if kind == "stable":
        assert stable and abscissa < 0, (path.stem, worst, abscissa)
        return
    assert not stable and abscissa > 0, (path.stem, worst, abscissa)
    assert set(point) == set(scn.box.names)
    assert worst == pytest.approx(point, rel=1e-12), (path.stem, worst, point)
    named = verdict_at(scn, point)
    assert not named.stable and named.abscissa == pytest.approx(abscissa)
