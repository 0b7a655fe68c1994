"""The published JSON Schemas (docs/schema) hold for what certify and tune write.

Both files are strict JSON (a parser that rejects NaN and Infinity reads them) and validate
against their schema; the schemas themselves are valid Draft 2020-12 schemas.
"""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from quietloop.cli import main
from test_cli import fast_tune  # noqa: F401 - the tiny design, tuned with test_design's stand-in

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "docs" / "schema"


def _strict(path: Path) -> dict:
    def refuse(constant: str) -> None:
        pytest.fail(f"{path.name}: non-strict JSON constant {constant}")
    return json.loads(path.read_text(), parse_constant=refuse)


def _schema(name: str) -> dict:
    schema = json.loads((SCHEMAS / name).read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return schema


def test_certify_json_validates(tmp_path):
    out = tmp_path / "c.json"
    scen = ROOT / "src/quietloop/scenarios"
    main(["certify", str(scen / "table1_proposed_r2.toml"), str(scen / "table1_proposed_r5.toml"),
          "--json", str(out), "--out", str(tmp_path), "--quiet"])
    data = _strict(out)
    jsonschema.validate(data, _schema("certify.schema.json"))
    assert data["verdict"] == "unstable"  # r5 has a witness


def test_tune_json_validates(tmp_path, fast_tune, monkeypatch):  # noqa: F811
    import importlib

    report = importlib.import_module("quietloop.tuning")  # the face the command line reads
    monkeypatch.setattr(report, "certified_limits", lambda scenario, law: {})
    out = tmp_path / "t.json"
    main(["tune", str(fast_tune), "--json", str(out), "--out", str(tmp_path), "--quiet"])
    jsonschema.validate(_strict(out), _schema("tune.schema.json"))


def test_certify_sampled_json_validates_and_the_exit_status_is_the_verdict(tmp_path):
    scen = ROOT / "src/quietloop/scenarios"
    schema = _schema("certify_sampled.schema.json")
    r2 = str(scen / "table1_proposed_r2.toml")
    out = tmp_path / "s.json"
    assert main(["certify", r2, "--ts", "0.005", "--json", str(out), "--quiet"]) == 0
    data = _strict(out)
    jsonschema.validate(data, schema)
    assert data["verdict"] == "robustly stable"
    assert main(["certify", r2, "--ts", "0.025", "--json", str(out), "--quiet"]) == 1  # h/2
    data = _strict(out)
    jsonschema.validate(data, schema)
    assert data["designs"]["table1_proposed_r2"]["witness"]["outside"] >= 1
    assert main(["certify", r2, "--ts", "0.003", "--quiet"]) == 2  # does not divide h
    assert main(["certify", r2, "--ts-scan", "--n-max", "3", "--json", str(out), "--quiet"]) == 0
    data = _strict(out)
    jsonschema.validate(data, schema)
    assert [r["verdict"] for r in data["designs"]["table1_proposed_r2"]["rows"]] == [
        "unstable", "unstable", "robustly stable"]


def test_tune_pareto_json_validates(tmp_path, fast_tune):  # noqa: F811
    out = tmp_path / "p.json"
    main(["tune", str(fast_tune), "--pareto", "band_peak:e1", "band_peak:u", "--levels", "2",
          "--json", str(out), "--out", str(tmp_path), "--quiet"])
    jsonschema.validate(_strict(out), _schema("pareto.schema.json"))
