"""Scenario files: the shipped Section 5 scenarios, round trips and every kind of bad input."""

from __future__ import annotations

import tomllib
from typing import Any

import numpy as np
import pytest

from quietloop._errors import ParameterError, ScenarioError
from quietloop._model._signal_base import Zero
from quietloop._model._signal_sampled import FunctionSignal, SampledSignal
from quietloop._model._signal_tones import BandLimitedNoise, Sinusoids
from quietloop._scenario._scenario import Scenario
from quietloop._scenario._scenario_file import (
    PACKAGED_SCENARIOS,
    dump_scenario_toml,
    load_scenario,
    packaged_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from quietloop.estimators import DelayedDifferences, HighGainObserver, LowPowerHighGainObserver

PAPER_BOX = {"q3": (-1.0, 0.1), "q2": (-2.0, 2.0), "q1": (-3.0, 3.0), "q0": (-1.0, 1.0)}
EXPECTED = ["fig1", "table1_hgo", "table1_lphgo", "table1_lphgo_injected",
            "table1_proposed_r2", "table1_proposed_r5"]


def minimal() -> dict[str, Any]:
    """A small valid scenario dict (a fresh copy each call)."""
    return {
        "name": "mini",
        "t_final": 5.0,
        "plant": {"Q": [1, 0, 1, 1, 0]},
        "controller": {
            "alpha": 7,
            "D": [0.5, 2, 1.5, 0.9],
            "estimator": {"type": "delayed_differences", "h": 0.05},
            "filter": {"r": 2, "mu": 0.01},
        },
    }


def bad(data: dict[str, Any], *needles: str) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    message = str(info.value)
    for needle in needles:
        assert needle in message, message
    return message


# ------------------------------------------------------------------ shipped files
def test_packaged_list_is_the_section5_set():
    # plus the design problems of `quietloop tune` (tested in test_design.py) and the non-paper
    # plant of the README (tested in test_any_plant.py) and the ACC benchmark's time-domain
    # problem (tested in test_acc_benchmark.py)
    assert list(PACKAGED_SCENARIOS) == sorted([*EXPECTED, "acc_benchmark", "tune_hgo", "tune_lphgo",
                                                    "tune_paper", "tune_paper_tuned",
                                                    "two_mass_spring"])
    for path in PACKAGED_SCENARIOS.values():
        assert path.is_file() and path.suffix == ".toml"


@pytest.mark.parametrize("name", EXPECTED)
def test_every_shipped_file_loads(name):
    s = packaged_scenario(name)
    assert isinstance(s, Scenario)
    assert s.name == name
    assert s.description and "(4" in s.description  # cites equation numbers
    assert s.t_final == 20.0
    assert s.z0 == (1.0, 0.0, 0.0, -1.0)
    assert dict(s.box.intervals) == PAPER_BOX
    assert s.law.alpha == 7.0 and s.law.d == (0.9, 1.5, 2.0, 0.5)
    assert load_scenario(PACKAGED_SCENARIOS[name]) == s


def test_fig1_has_the_printed_parameters():
    s = packaged_scenario("fig1")
    assert s.plant.Q == (1.0, 0.1, 2.0, 3.0, 1.0)
    assert s.plant.coefficients == {"q0": 1.0, "q1": 3.0, "q2": 2.0, "q3": 0.1, "k": 1.0}
    assert s.plant.R == (1.0,)
    assert s.f == Sinusoids((1.0,), (1.0,))
    assert s.w == Sinusoids((1.0, 1.0, 1.0), (500.0, 1000.0, 1e4))
    assert s.box.contains({n: s.plant.coefficients[n] for n in s.box.names})
    est = s.law.estimator
    assert isinstance(est, DelayedDifferences) and est.h == 0.05 and est.order == 4
    flt = s.law.filter
    assert flt.r == 5 and flt.mu == 0.01 and flt.sigma == (1.0,) * 5
    t = np.array([0.0, 0.1, 1.3])
    np.testing.assert_allclose(s.w(t), np.sin(500 * t) + np.sin(1000 * t) + np.sin(1e4 * t))


def test_table1_rows():
    plants = {packaged_scenario(n).plant.Q for n in EXPECTED[1:]}
    assert plants == {(1.0, 0.0, 1.0, 1.0, 0.0)}
    for name in EXPECTED[1:]:
        s = packaged_scenario(name)
        assert s.f == Zero() and s.w == Sinusoids((1.0,), (500.0,))
    hgo = packaged_scenario("table1_hgo").law
    assert isinstance(hgo.estimator, HighGainObserver) and hgo.filter is None
    assert hgo.estimator.ell == 110.0 and hgo.estimator.coefficients == (1.0, 0.35, 0.05, 0.0024)
    for name, inject in (("table1_lphgo", False), ("table1_lphgo_injected", True)):
        law = packaged_scenario(name).law
        assert isinstance(law.estimator, LowPowerHighGainObserver) and law.filter is None
        assert law.estimator.inject_input is inject and law.estimator.ell == 110.0
        assert law.estimator.gains == ((0.5, 0.16), (0.5, 0.0525), (0.5, 0.0171))
    for name, r in (("table1_proposed_r2", 2), ("table1_proposed_r5", 5)):
        law = packaged_scenario(name).law
        assert isinstance(law.estimator, DelayedDifferences) and law.estimator.h == 0.05
        assert law.filter.r == r and law.filter.mu == 0.01 and set(law.filter.sigma) == {1.0}


def test_unknown_packaged_name_lists_the_available_ones():
    with pytest.raises(ScenarioError) as info:
        packaged_scenario("fig2")
    assert "fig2" in str(info.value) and "table1_hgo" in str(info.value)


# ------------------------------------------------------------------- round trips
@pytest.mark.parametrize("name", EXPECTED)
def test_round_trip_dict_and_toml(name, tmp_path):
    s = packaged_scenario(name)
    d = scenario_to_dict(s)
    assert scenario_from_dict(d) == s
    assert scenario_to_dict(scenario_from_dict(d)) == d
    text = dump_scenario_toml(s)
    assert tomllib.loads(text) == d
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    assert load_scenario(path) == s


def test_round_trip_of_every_signal_and_option(tmp_path):
    data = minimal()
    data["description"] = 'quotes " and \\ backslash\tand a tab, ü'
    data["dt"] = 1e-4
    data["plant"].update({"R": [1, 2], "k": 2.5, "z0": [0.5]})
    data["controller"]["D"] = [2, 1.5, 0.9]  # gamma = 4 - 1
    data["controller"]["estimator"] = {"type": "low_power_high_gain", "ell": 50,
                                       "gains": [[0.5, 0.16], [0.5, 0.0525]],
                                       "inject_input": True, "k": 3}
    data["controller"]["filter"] = {"r": 3, "mu": 0.02, "sigma": [1, 2, 3]}
    data["box"] = {"k": [1, 4], "r0": [1.5, 2.5]}
    data["signals"] = {"w": {"type": "band_limited", "low": 100, "high": 1e3, "rms": 0.1,
                             "seed": 7, "components": 8},
                       "f": {"type": "sampled", "t": [0, 1, 2, 3], "values": [0, 1, 0, -1]}}
    s = scenario_from_dict(data)
    assert isinstance(s.w, BandLimitedNoise) and isinstance(s.f, SampledSignal)
    assert s.law.estimator.k == 3.0 and s.law.filter.sigma == (1.0, 2.0, 3.0)
    assert scenario_from_dict(scenario_to_dict(s)) == s
    path = tmp_path / "all.toml"
    path.write_text(dump_scenario_toml(s), encoding="utf-8")
    assert load_scenario(path) == s
    for sig in ({"type": "constant", "value": -2}, {"type": "zero"},
                {"type": "sinusoids", "amplitudes": [1], "frequencies": [3], "phases": [0.5]}):
        data["signals"]["w"] = sig
        s = scenario_from_dict(data)
        assert scenario_from_dict(tomllib.loads(dump_scenario_toml(s))) == s
    assert s.w == Sinusoids((1.0,), (3.0,), (0.5,))


def test_sampled_signal_from_csv_relative_to_the_toml_folder(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "w.csv").write_text("t,value\n0,0\n1,1\n2,4\n3,9\n", encoding="utf-8")
    text = dump_scenario_toml(scenario_from_dict(minimal()))
    text = text.replace('[signals.w]\ntype = "zero"\n',
                        '[signals.w]\ntype = "sampled"\nfile = "data/w.csv"\nkind = "linear"\n')
    assert "data/w.csv" in text
    path = tmp_path / "sampled.toml"
    path.write_text(text, encoding="utf-8")
    loaded = load_scenario(path)
    assert loaded.w == SampledSignal([0, 1, 2, 3], [0, 1, 4, 9], kind="linear")
    data = tomllib.loads(text)
    data["signals"]["w"]["file"] = "missing.csv"
    with pytest.raises(ScenarioError, match=r"signals\.w\.file"):
        scenario_from_dict(data, base_dir=tmp_path)


def test_function_signal_cannot_be_written():
    s = scenario_from_dict(minimal()).with_(w=FunctionSignal(np.sin))
    with pytest.raises(ScenarioError, match=r"signals\.w"):
        scenario_to_dict(s)


def test_defaults():
    s = scenario_from_dict(minimal())
    assert s.w == Zero() and s.f == Zero() and s.box is None and s.dt is None
    assert s.plant.R == (1.0,) and s.plant.k == 1.0 and s.z0 == ()
    assert s.law.filter.sigma == (1.0, 1.0)
    data = minimal()
    data["controller"]["estimator"] = {"type": "high_gain"}
    del data["controller"]["filter"]
    est = scenario_from_dict(data).law.estimator
    assert est.ell == 110.0 and est.coefficients == (1.0, 0.35, 0.05, 0.0024)
    data["controller"]["estimator"] = {"type": "low_power_high_gain"}
    est = scenario_from_dict(data).law.estimator
    assert est.gains == ((0.5, 0.16), (0.5, 0.0525), (0.5, 0.0171)) and not est.inject_input


# ------------------------------------------------------------------- bad inputs
def test_unknown_top_level_key():
    data = minimal()
    data["t_fnal"] = 3
    bad(data, "t_fnal", "t_final")  # names the key and lists the allowed ones


def test_unknown_nested_key():
    data = minimal()
    data["controller"]["filter"]["mux"] = 0.1
    bad(data, "controller.filter.mux", "'mu'", "'sigma'")


def test_unknown_key_for_the_signal_type():
    data = minimal()
    data["signals"] = {"w": {"type": "constant", "value": 1, "amplitudes": [1]}}
    bad(data, "signals.w.amplitudes", "'value'")


def test_missing_plant_Q():
    data = minimal()
    del data["plant"]["Q"]
    bad(data, "plant.Q", "missing")


def test_missing_controller_estimator():
    data = minimal()
    del data["controller"]["estimator"]
    bad(data, "controller.estimator", "missing")


def test_missing_required_table():
    data = minimal()
    del data["plant"]
    bad(data, "plant", "missing")


def test_wrong_type_t_final():
    data = minimal()
    data["t_final"] = "x"
    bad(data, "t_final", "'x'", "string", "number")


def test_wrong_type_nested():
    data = minimal()
    data["controller"]["filter"]["r"] = 2.5
    bad(data, "controller.filter.r", "2.5", "integer")
    data = minimal()
    data["plant"]["Q"] = [1, [2]]
    bad(data, "plant.Q", "array of numbers or expression strings")
    data = minimal()  # a string is an expression, and its names must be declared parameters
    data["plant"]["Q"] = [1, "a"]
    bad(data, "plant.Q[1]", "'a'", "not a declared parameter", "[parameters]")
    data = minimal()
    data["controller"] = 3
    bad(data, "controller", "table")


def test_unknown_signal_type():
    data = minimal()
    data["signals"] = {"f": {"type": "square"}}
    bad(data, "signals.f.type", "square", "sinusoids")


def test_unknown_estimator_type():
    data = minimal()
    data["controller"]["estimator"]["type"] = "kalman"
    bad(data, "controller.estimator.type", "kalman", "high_gain")


def test_constructor_error_names_the_key_path():
    data = minimal()
    data["controller"]["filter"]["mu"] = -1
    message = bad(data, "controller.filter.mu", "-1", "Fix:")
    with pytest.raises(ParameterError):  # still a ParameterError / ValueError
        scenario_from_dict(data)
    assert "must be a finite number > 0" in message  # the constructor's own text


@pytest.mark.parametrize(("section", "key", "value", "path"), [
    ("plant", "Q", [2, 1], "plant.Q"),
    ("plant", "k", -1, "plant.k"),
    ("plant", "z0", [1, 2, 3, 4, 5], "plant.z0"),
    ("controller", "alpha", 0, "controller.alpha"),
    ("controller", "D", [1, 1, -1, 1], "controller.D"),
])
def test_other_constructor_errors(section, key, value, path):
    data = minimal()
    data[section][key] = value
    bad(data, path)


def test_box_lower_above_upper():
    data = minimal()
    data["box"] = {"q2": [-2, 2], "q3": [0.1, -1]}
    bad(data, "box.q3", "lower bound")


def test_box_unknown_coefficient_and_bad_shape():
    data = minimal()
    data["box"] = {"q9": [0, 1]}
    bad(data, "box.q9", "q3")
    data["box"] = {"q3": [0, 1, 2]}
    bad(data, "box.q3", "[lower, upper]")


def test_d_length_must_match_relative_degree():
    data = minimal()
    data["controller"]["D"] = [2, 1.5, 0.9]
    bad(data, "controller.D", "gamma = n - m = 4")


def test_estimator_order_mismatch():
    data = minimal()
    data["controller"]["estimator"] = {"type": "high_gain", "coefficients": [2, 1]}
    bad(data, "controller.estimator.coefficients", "order 2")


def test_bad_dt_and_name():
    data = minimal()
    data["dt"] = 0
    bad(data, "dt")
    data = minimal()
    data["name"] = "a/b"
    bad(data, "name", "a/b")


def test_sampled_needs_exactly_one_form():
    data = minimal()
    data["signals"] = {"w": {"type": "sampled"}}
    bad(data, "signals.w", "neither")


def test_bad_toml_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = \n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"broken\.toml"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match=r"nope\.toml"):
        load_scenario(tmp_path / "nope.toml")


def test_errors_from_a_file_name_the_file(tmp_path):
    data = minimal()
    path = tmp_path / "s.toml"
    path.write_text(dump_scenario_toml(scenario_from_dict(data)).replace("mu = 0.01", "mu = -1"),
                    encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(path) in str(info.value) and "controller.filter.mu" in str(info.value)


def test_the_law_polynomial_is_written_highest_power_first_like_q_and_r():
    data = minimal()
    d_ascending = list(data["controller"]["D"])[::-1]
    assert scenario_from_dict(data).law.d == tuple(float(x) for x in d_ascending)
    # the old key d (lowest power first) is refused with the rewritten key as the fix
    data["controller"]["d"] = data["controller"].pop("D")[::-1]
    message = bad(data, "controller.d", "highest power first", "D = ")
    assert str(list(data["controller"]["d"])[::-1]) in message
    data = minimal()
    data["controller"]["D"] = [1.0, 2.0]
    bad(data, "controller.D", "highest power first")


def test_parameters_table_and_expressions():
    data = minimal()
    data["parameters"] = {"ks": {"nominal": 1.0, "range": [0.5, 2.0]}, "m": {"nominal": 1.0}}
    data["plant"] = {"Q": [1, 0, "2*ks/m", 0, 0], "k": "ks/m", "z0": [0, 1, 0, "-ks"]}
    data.pop("box", None)
    scn = scenario_from_dict(data)
    assert scn.box.names == ("ks",) and scn.box.is_physical
    assert scn.plant.Q == (1.0, 0.0, 2.0, 0.0, 0.0) and scn.plant.k == 1.0
    assert scn.z0_values() == (0.0, 1.0, 0.0, -1.0) and scn.z0_values([2.0])[3] == -2.0
    assert scn.box.plant_at([0.5]).Q == (1.0, 0.0, 1.0, 0.0, 0.0)
    assert scenario_from_dict(tomllib.loads(dump_scenario_toml(scn))) == scn  # round trip
    # a [box] entry beside [parameters] becomes a parameter named like its coefficient
    data["box"] = {"q0": [-0.1, 0.1]}
    both = scenario_from_dict(data)
    assert both.box.names == ("ks", "q0") and both.box.plant_at([1.0, 0.1]).Q[-1] == 0.1
    for change, needle in [
        ({"plant": {**data["plant"], "Q": [1, 0, "2*kz", 0, 0]}}, "plant.Q[2]"),
        ({"plant": {**data["plant"], "Q": [1, 0, "2*(ks", 0, 0]}}, "position"),
        ({"plant": {**data["plant"], "Q": [1, 0, "__import__('os')", 0, 0]}}, "plant.Q[2]"),
        ({"parameters": {"ks": {"nominal": 3.0, "range": [0.5, 2.0]}}}, "parameters.ks.nominal"),
        ({"parameters": {"ks": {"range": [2.0, 0.5]}}}, "parameters.ks.range"),
        ({"parameters": {"2ks": {"nominal": 1.0}}}, "parameters.2ks"),
        ({"parameters": {"ks": {"value": 1.0}}}, "parameters.ks.value"),
        ({"box": {"q2": [1.0, 3.0]}}, "box.q2"),  # q2 is already written as "2*ks/m"
        ({"plant": {**data["plant"], "Q": ["m", 0, "2*ks", 0, 0]}}, "monic"),
    ]:
        bad({**data, **change}, needle)


def test_a_packaged_name_given_as_a_path_points_to_packaged_scenario(tmp_path, monkeypatch):
    from quietloop._scenario._scenario_file import load_scenario

    monkeypatch.chdir(tmp_path)  # no file called fig1 here
    with pytest.raises(ScenarioError, match=r"packaged_scenario\('fig1'\)"):
        load_scenario("fig1")
    with pytest.raises(ScenarioError) as info:
        load_scenario("no_such_scenario")
    assert "packaged_scenario" not in str(info.value)
