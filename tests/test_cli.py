"""The command line: reproduce, simulate FILE, and errors that name the key."""

from __future__ import annotations

import json
import subprocess
import sys

from quietloop.cli import main
from quietloop.config import PACKAGED_SCENARIOS


def test_reproduce_writes_json_and_figure(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["reproduce", "--json", str(tmp_path / "r.json"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "unstable" in text and "Fig. 1" in text
    data = json.loads((tmp_path / "r.json").read_text())
    assert {r["row"] for r in data["table1"]} >= {"hgo", "lphgo", "proposed_r5"}
    assert (out / "fig1.png").stat().st_size > 20_000


def test_simulate_packaged_file(tmp_path, capsys):
    js, png, csv = tmp_path / "s.json", tmp_path / "s.png", tmp_path / "s.csv"
    code = main(["simulate", str(PACKAGED_SCENARIOS["table1_proposed_r5"]), "--t-final", "4",
                 "--json", str(js), "--png", str(png), "--csv", str(csv)])
    assert code == 0
    data = json.loads(js.read_text())
    assert data["status"] == "ok" and len(data["sup_e"]) == 4
    assert png.stat().st_size > 10_000
    assert csv.read_text().splitlines()[0].startswith("t,z0")


def test_unstable_scenario_exits_1(capsys):
    assert main(["simulate", str(PACKAGED_SCENARIOS["table1_lphgo"]), "--t-final", "30"]) == 1
    assert "unstable" in capsys.readouterr().out


def test_bad_file_names_the_key(tmp_path):
    text = PACKAGED_SCENARIOS["fig1"].read_text().replace("mu = 0.01", "mu = -0.01")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "quietloop.cli", "simulate", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "controller.filter.mu" in proc.stderr and "-0.01" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_certify_paper_designs_json_and_figure(tmp_path, capsys):
    out = tmp_path / "out"
    files = [str(PACKAGED_SCENARIOS[n]) for n in ("table1_proposed_r2", "table1_proposed_r5")]
    assert main(["certify", *files, "--json", str(tmp_path / "c.json"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "robustly stable" in text and "unstable" in text
    data = json.loads((tmp_path / "c.json").read_text())["designs"]
    verdicts = {k: v["certificate"]["verdict"] for k, v in data.items()}
    assert sorted(verdicts.values()) == ["robustly stable", "unstable"]
    for v in data.values():
        c = v["certificate"]
        assert c["margin"][0] <= c["margin"][1]
        assert c["method"] == "zero exclusion (exact)" and c["intervals"] > 0
    assert (out / "certificate.png").stat().st_size > 30_000
