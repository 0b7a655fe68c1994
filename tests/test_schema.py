"""The one table reader of quietloop._scenario (_table, _values, _toml_files), and the three file readers
that share it."""

from __future__ import annotations

import inspect
import re
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from quietloop._errors import ParameterError, ScenarioError
from quietloop._scenario import _table, _toml_files, _values
from quietloop._scenario._scenario_file import PACKAGED_SCENARIOS, scenario_from_dict
from quietloop._scenario._table import Table
from quietloop._scenario._toml_files import flatten, packaged_files, read_toml
from quietloop._scenario._values import NAME_RE, is_integer, is_name, is_number, is_numbers, type_name
from quietloop.campaign._file import PACKAGED_CAMPAIGNS, campaign_from_dict
from quietloop.tuning._spec import design_spec_from_dict


def raised(fn: Any) -> str:
    with pytest.raises(ScenarioError) as info:
        fn()
    return str(info.value)


# ------------------------------------------------------------------ keys
def test_an_unknown_key_is_named_with_its_path_and_the_allowed_keys():
    t = Table({"mu": 0.01, "colour": "red"}, "controller.filter", "s.toml")
    assert raised(lambda: t.only(("r", "mu", "sigma"))) == (
        "s.toml: controller.filter.colour='red': is not a known key of [controller.filter]. "
        "Fix: remove or rename it; the allowed keys are ['r', 'mu', 'sigma'].")
    assert t.unknown(("r", "mu", "sigma")) == ["colour"]
    t.only(("mu", "colour"))  # nothing unknown: no error


def test_the_top_level_and_the_reason_are_named():
    t = Table({"x": 1}, "", "<dict>")
    assert raised(lambda: t.only(("name",), ' for type = "zero"')) == (
        "<dict>: x=1: is not a known key of the top level for type = \"zero\". "
        "Fix: remove or rename it; the allowed keys are ['name'].")


def test_a_wrong_type_is_named_with_its_type_and_an_example():
    t = Table({"h": "0.05", "r": 2.0, "on": 1}, "controller.estimator", "f.toml")
    assert raised(lambda: t.require("h", "number")) == (
        "f.toml: controller.estimator.h='0.05': has type string, expected a number. "
        "Fix: write e.g. h = 1.0.")
    assert "r=2.0: has type float, expected an integer" in raised(lambda: t.get("r", "integer"))
    assert "on=1: has type integer, expected a boolean" in raised(lambda: t.get("on", "boolean"))
    assert t.get("h") == "0.05"  # no kind: not checked
    assert t.get("absent", "number", 3.0) == 3.0


def test_a_missing_key_is_named_with_its_table():
    t = Table({}, "plant", "<dict>")
    assert raised(lambda: t.require("Q", "numbers")) == (
        "<dict>: plant.Q: required key is missing from [plant]. Fix: add Q = [1.0, 2.0] "
        "(an array of numbers).")
    assert raised(lambda: t.require("est", "table", " with type")) == (
        "<dict>: plant.est: required key is missing from [plant]. Fix: add a [plant.est] table "
        "with type.")
    assert str(t.missing("x", "add x = 1", located=False)) == (
        "<dict>: plant.x: required key is missing. Fix: add x = 1.")
    assert str(t.missing("y", "add a [plant.y] table", what="table", located=False)) == (
        "<dict>: plant.y: required table is missing. Fix: add a [plant.y] table.")


def test_nested_tables_carry_the_key_path_and_the_source():
    data = {"controller": {"estimator": {"type": "delayed_differences", "h": [0.05]}}}
    top = Table(data, "", "fig1.toml", base_dir="/base")
    est = top.table("controller").table("estimator")
    assert (est.path, est.source, est.base_dir) == ("controller.estimator", "fig1.toml", Path("/base"))
    assert est.key("h") == "controller.estimator.h" and est.label == "[controller.estimator]"
    assert re.fullmatch(r"fig1\.toml: controller\.estimator\.h=\[0\.05\]: has type array, "
                        r"expected a number\. Fix: write e\.g\. h = 1\.0\.",
                        raised(lambda: est.require("h", "number")))
    assert top.optional_table("signals") is None
    assert "controller=3: has type integer, expected a table" in raised(
        lambda: Table({"controller": 3}).table("controller"))
    assert est.read((("type", "string", True), ("h", "numbers", False), ("x", "number", False))) == \
        {"type": "delayed_differences", "h": [0.05]}


def test_sub_tables_read_as_empty_unless_required():
    top = Table({"free": None, "objective": 3}, "design", "d")
    assert top.sub("free").data == {} and top.sub("absent").path == "design.absent"
    assert raised(lambda: top.sub("free", required=True)) == (
        "d: design.free: required table is missing. Fix: add a [design.free] table.")
    assert raised(lambda: top.sub("objective")) == (
        "d: design.objective=3: is not a table. Fix: write a [design.objective] table.")


def test_values_intervals_integers_and_the_table_itself():
    t = Table({}, "design", "d")
    assert t.interval("band", [1, 2.5], "fix") == (1.0, 2.5)
    assert "design.band=[2, 1]: is inverted (lower > upper). Fix: write [1, 2]." in raised(
        lambda: t.interval("band", [2, 1], "fix"))
    assert "is not a pair [lower, upper] of finite numbers" in raised(
        lambda: t.interval("band", [1, float("inf")], "fix"))
    assert t.positive("Ts", 1, "fix") == 1.0 and isinstance(t.positive("Ts", 1, "fix"), float)
    assert "design.Ts=True: must be a finite number > 0" in raised(lambda: t.positive("Ts", True, "f"))
    assert t.integer("seed", 0, 0, "f") == 0
    assert "design.seed=-1: must be an integer >= 0. Fix: f." in raised(
        lambda: t.integer("seed", -1, 0, "f"))
    assert "must be an integer >= 0" in raised(lambda: t.integer("seed", np.int64(3), 0, "f"))
    assert t.integer("seed", np.int64(3), 0, "f", numpy=True) == 3
    assert str(t.invalid(None, {}, "is empty", "add one")) == "d: design={}: is empty. Fix: add one."


def test_a_constructor_error_is_prefixed_with_the_key_path():
    t = Table({}, "controller.filter", "s")
    with pytest.raises(ScenarioError) as info, t.building(fields={"mu": "controller.filter.mu"}):
        raise ParameterError("mu=-1: must be > 0. Fix: use mu > 0.")
    assert str(info.value) == "s: controller.filter.mu: mu=-1: must be > 0. Fix: use mu > 0."
    with pytest.raises(ScenarioError) as info, t.building():
        raise ParameterError("sigma=0: bad. Fix: no.")
    assert str(info.value) == "s: controller.filter: sigma=0: bad. Fix: no."
    with pytest.raises(ScenarioError) as info, Table({}).building():
        raise ParameterError("x")
    assert str(info.value) == "<dict>: <top level>: x"


def test_relative_files_are_resolved_against_the_base_dir(tmp_path):
    assert Table({}, base_dir=tmp_path).resolve("w.csv") == tmp_path / "w.csv"
    assert Table({}, base_dir=tmp_path).resolve("/abs/w.csv") == Path("/abs/w.csv")
    assert Table({}).resolve("w.csv") == Path("w.csv")


# ------------------------------------------------------------------ predicates and helpers
def test_the_predicates():
    assert is_number(1) and is_number(2.5) and is_number(float("nan")) and not is_number(True)
    assert not is_number("1") and not is_number(None) and not is_number(np.int64(1))
    assert is_number(np.int64(1), numpy=True) and is_number(np.float32(1), numpy=True)
    assert not is_number(np.bool_(True), numpy=True)
    assert not is_number(float("inf"), finite=True) and is_number(-3, finite=True)
    assert is_integer(3) and not is_integer(3.0) and not is_integer(False)
    assert not is_integer(np.int32(3)) and is_integer(np.int32(3), numpy=True)
    assert is_numbers([1, 2.0]) and is_numbers(()) and not is_numbers([1, True]) and not is_numbers(1)
    assert is_name("fig1_box-2.b") and not is_name("") and not is_name("a b") and not is_name(3)
    assert NAME_RE.fullmatch("a.b-c_d")


@pytest.mark.parametrize(("value", "name"), [
    (True, "boolean"), (1, "integer"), (1.0, "float"), ("s", "string"), ([1], "array"),
    ((1,), "array"), ({}, "table"), (None, "NoneType"),
])
def test_type_names_are_the_toml_ones(value, name):
    assert type_name(value) == name


def test_flatten_gives_dotted_keys_in_order():
    nested = {"filter": {"mu": [1, 2], "r": [1, 3]}, "alpha": [1, 5], "estimator.h": [0.1, 0.2],
              "empty": {}, "deep": {"a": {"b": 1}}}
    assert flatten(nested) == {"filter.mu": [1, 2], "filter.r": [1, 3], "alpha": [1, 5],
                               "estimator.h": [0.1, 0.2], "deep.a.b": 1}
    assert list(flatten(nested)) == ["filter.mu", "filter.r", "alpha", "estimator.h", "deep.a.b"]
    assert flatten({"b": 1}, "a.") == {"a.b": 1} and flatten({}) == {}


def test_packaged_files_lists_the_toml_files_of_a_package_folder(tmp_path, monkeypatch):
    pkg = tmp_path / "schema_probe_pkg"
    (pkg / "data" / "d.toml").mkdir(parents=True)  # a folder named like a file: not listed
    (pkg / "__init__.py").write_text("")
    for name in ("b.toml", "a.toml", "c.txt"):
        (pkg / "data" / name).write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    found = packaged_files("data", package="schema_probe_pkg")
    assert list(found) == ["a", "b"] and found["a"] == pkg / "data" / "a.toml"
    assert list(packaged_files("data", package="schema_probe_pkg", suffix=".txt")) == ["c"]
    assert packaged_files("nothing_here", package="schema_probe_pkg") == {}
    # the shipped scenarios and campaigns are these lists
    assert packaged_files("scenarios") == PACKAGED_SCENARIOS and "fig1" in PACKAGED_SCENARIOS
    assert packaged_files("campaign") == PACKAGED_CAMPAIGNS and list(PACKAGED_CAMPAIGNS) == ["fig1"]


def test_read_toml_names_the_file_and_the_fix(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text('a = 1\n[b]\nc = "d"\n')
    assert read_toml(good, "fix") == {"a": 1, "b": {"c": "d"}}
    broken = tmp_path / "broken.toml"
    broken.write_text("a = \n")
    assert re.fullmatch(rf"{re.escape(str(broken))}: is not valid TOML \(.*\)\. Fix: correct the "
                        r"syntax at that position\.", raised(lambda: read_toml(broken, "fix")))
    assert raised(lambda: read_toml(broken, "fix", syntax_fix="do x")).endswith("Fix: do x.")
    missing = tmp_path / "missing.toml"
    assert raised(lambda: read_toml(missing, "give a file", shown="missing")).startswith(
        "path='missing': cannot be read (")


def test_every_function_and_method_of_the_modules_documents_its_parameters():
    numpydoc = pytest.importorskip("numpydoc.docscrape")
    functions = [obj for module in (_table, _toml_files, _values)
                 for name, obj in vars(module).items()
                 if inspect.isfunction(obj) and obj.__module__ == module.__name__
                 and not name.startswith("_")]
    functions += [m for name, m in vars(Table).items() if inspect.isfunction(m)
                  and not name.startswith("_")]
    functions += [Table]
    assert len(functions) > 20
    for fn in functions:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            doc = numpydoc.ClassDoc(fn) if inspect.isclass(fn) else numpydoc.FunctionDoc(fn)
        documented = {n.strip() for p in doc["Parameters"] for n in p.name.split(",")}
        params = [p for p in inspect.signature(fn).parameters if p != "self"]
        assert set(params) <= documented, (fn.__qualname__, params, documented)
        assert fn is Table or doc["Returns"] or doc["Yields"] or doc["Raises"], fn.__qualname__


# ------------------------------------------------------------------ the three readers share it
SCENARIO = {"name": "mini", "t_final": 5.0, "plant": {"Q": [1, 0, 1, 1, 0]},
            "controller": {"alpha": 7, "D": [0.5, 2, 1.5, 0.9],
                           "estimator": {"type": "delayed_differences", "h": 0.05}}}


def _design() -> tuple[dict[str, Any], Any]:
    data = tomllib.loads(PACKAGED_SCENARIOS["tune_paper"].read_text(encoding="utf-8"))
    design = data.pop("design")
    return design, scenario_from_dict(data)


def _scenario_reader() -> None:
    scenario_from_dict({**SCENARIO, "controller": {**SCENARIO["controller"], "colour": 1}},
                       source="S")


def _campaign_reader() -> None:
    campaign_from_dict({"campaign": {"scenario": "fig1", "samples": 2, "colour": 1}}, source="C")


def _design_reader() -> None:
    design, scenario = _design()
    design_spec_from_dict({**design, "colour": 1}, scenario, source="D")


READERS = [(_scenario_reader, "S", "controller"), (_campaign_reader, "C", "campaign"),
           (_design_reader, "D", "design")]


@pytest.mark.parametrize(("reader", "source", "path"), READERS)
def test_the_three_readers_refuse_an_unknown_key_in_one_shape(reader, source, path):
    message = raised(reader)
    shape = (rf"{source}: {path}\.colour=1: is not a known key of \[{path}\]\. "
             r"Fix: remove or rename it; the allowed keys are \[('[A-Za-z_]+'(, )?)+\]\.")
    assert re.fullmatch(shape, message), message
    allowed = tuple(re.findall(r"'([A-Za-z_]+)'", message.split("allowed keys are")[1]))
    assert "colour" not in allowed
    # the very text the shared reader writes for that table and those allowed keys
    assert message == raised(lambda: Table({"colour": 1}, path, source).only(allowed))


@pytest.mark.parametrize(("reader", "source", "path"), READERS)
def test_the_three_readers_check_their_keys_through_the_shared_table(reader, source, path,
                                                                     monkeypatch):
    seen: list[tuple[str, str]] = []
    only = Table.only

    def spy(self: Table, allowed: tuple[str, ...], why: str = "") -> None:
        seen.append((self.source, self.path))
        only(self, allowed, why)

    monkeypatch.setattr(Table, "only", spy)
    raised(reader)
    assert seen[-1] == (source, path)
