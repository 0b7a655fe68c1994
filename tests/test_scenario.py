"""Scenario.at: the scenario at one point of its box (the member there), for looking at a
certificate's witness without editing the file; the checks at that boundary."""

from __future__ import annotations

import dataclasses

import pytest

from quietloop._errors import ParameterError
from quietloop._scenario._scenario_file import packaged_scenario


@pytest.fixture(scope="module")
def two_mass():
    """Two masses and a spring: ks in [0.5, 2] enters q2 = 2 ks, k = ks and z0[3] = -ks."""
    return packaged_scenario("two_mass_spring")


def test_at_gives_the_member_and_leaves_the_scenario_alone(two_mass):
    before = two_mass.to_dict()
    stiff = two_mass.at({"ks": 2.0})
    assert stiff.plant.coefficients["q2"] == 4.0 and stiff.plant.k == 2.0
    assert stiff.plant == two_mass.box.plant_at({"ks": 2.0})
    assert stiff.z0 == (0.0, 1.0, 0.0, -2.0) == two_mass.z0_values({"ks": 2.0})
    assert stiff.box is None and stiff.name == two_mass.name and stiff.law == two_mass.law
    assert two_mass.to_dict() == before and two_mass.plant.k == 1.0  # the original is unchanged
    with pytest.raises(dataclasses.FrozenInstanceError):
        stiff.plant = two_mass.plant
    assert two_mass.at([2.0]) == stiff  # an array in box.names order is the same point
    assert two_mass.at({}).plant == two_mass.plant  # nothing given: the nominal member


def test_at_keeps_the_other_coordinates_nominal_and_allows_points_outside():
    r5 = packaged_scenario("table1_proposed_r5")  # a coefficient box: q3, q2, q1, q0
    assert r5.box_point({"q1": 2.5}) == {"q3": 0.0, "q2": 1.0, "q1": 2.5, "q0": 0.0}
    member = r5.at({"q1": 2.5, "q0": 5.0})  # q0 = 5 lies outside [-1, 1]: allowed
    assert member.plant.Q == (1.0, 0.0, 1.0, 2.5, 5.0) and member.z0 == r5.z0
    assert not r5.box.contains(r5.box_point({"q0": 5.0}))


def test_at_the_witness_simulates_its_growth():
    from quietloop.analysis._certificate._certificate import robust_stability_margin
    from quietloop.analysis._certificate._stability import loop_stability

    r5 = packaged_scenario("table1_proposed_r5")
    cert = robust_stability_margin(r5.box, r5.law)
    assert cert.verdict == "unstable"
    assert loop_stability(r5.at(cert.witness.params).loop()).unstable


@pytest.mark.parametrize("values, words", [
    ({"kz": 1.0}, ["kz=1.0", "is not a parameter of the box", "['ks']"]),
    ({"ks": "2"}, ["ks='2'", "is not a finite number"]),
    ({"ks": True}, ["ks=True", "bool"]),
    ({"ks": float("inf")}, ["ks=inf", "is not a finite number"]),
    ({"ks": 0.0}, ["point={'ks': 0.0}", "gives an invalid plant", "ks in [0.5, 2]"]),
    ([1.0, 2.0], ["has shape (2,)", "['ks']"]),
])
def test_at_bad_points_name_the_parameter_the_value_and_the_fix(two_mass, values, words):
    with pytest.raises(ParameterError) as exc:
        two_mass.at(values)
    for w in words:
        assert w in str(exc.value)
    assert "Fix:" in str(exc.value)


def test_a_fixed_parameter_is_not_a_coordinate_of_the_box():
    from quietloop._scenario._scenario_file import scenario_from_dict

    data = packaged_scenario("two_mass_spring").to_dict()
    data["parameters"]["m2"] = {"nominal": 1.0}  # fixed: no range, so not part of the box
    data["plant"]["Q"][2] = "ks + ks / m2"
    scn = scenario_from_dict(data)
    with pytest.raises(ParameterError, match=r"m2=0.5: is a fixed parameter .*give one of \['ks'\]"):
        scn.at({"m2": 0.5})
    assert scn.at({"ks": 2.0}).plant.coefficients["q2"] == 4.0


def test_at_needs_a_box():
    fig1 = packaged_scenario("fig1").with_(box=None)
    with pytest.raises(ParameterError, match="box=None: is missing"):
        fig1.at({"q3": 0.0})
