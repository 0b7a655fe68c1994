"""The command line: reproduce, simulate FILE, and errors that name the key."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from quietloop.analysis.frequency import frequency_response
from quietloop.cli import main
from quietloop.config import PACKAGED_SCENARIOS, load_scenario


def test_reproduce_writes_json_and_figure(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["reproduce", "--json", str(tmp_path / "r.json"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "unstable" in text and "Fig. 1" in text
    data = json.loads((tmp_path / "r.json").read_text())
    rows = {r["row"]: r for r in data["table1"]}
    assert set(rows) >= {"hgo", "lphgo", "proposed_r5"}
    # the unstable row: its printed abscissa is the rightmost eigenvalue of the delay-free loop,
    # and its simulated growth rate agrees (0.3 % apart measured)
    assert rows["lphgo"]["abscissa"] == pytest.approx(0.8886, abs=1e-4)
    assert rows["lphgo"]["growth_rate"] == pytest.approx(rows["lphgo"]["abscissa"], rel=1e-2)
    assert (out / "fig1.png").stat().st_size > 20_000


def test_simulate_packaged_file(tmp_path, capsys):
    js, png, csv = tmp_path / "s.json", tmp_path / "s.png", tmp_path / "s.csv"
    code = main(["simulate", str(PACKAGED_SCENARIOS["table1_hgo"]), "--t-final", "40",
                 "--window-start", "30", "--json", str(js), "--png", str(png), "--csv", str(csv)])
    assert code == 0
    data = json.loads(js.read_text())
    assert data["status"] == "ok" and data["window"][0] == 30.0
    # the reported sup |e_i| over [30, 40] s is the steady sinusoid w = sin(500 t) through the
    # loop: |H_{w -> e_i}(j 500)| from the frequency response, exact delays, a different method.
    # 1 % covers sampling the peak on the grid and the decayed transient (as in test_reproduce)
    loop = load_scenario(PACKAGED_SCENARIOS["table1_hgo"]).loop()
    H = frequency_response(loop, [500.0], "w", [f"e{i}" for i in range(4)]).response[0, :, 0]
    np.testing.assert_allclose(data["sup_e"], np.abs(H), rtol=1e-2)
    assert png.stat().st_size > 10_000
    rows = csv.read_text().splitlines()
    assert rows[0].startswith("t,z0")
    t_last = float(rows[-1].split(",")[0])
    assert t_last >= 40.0  # the whole horizon is written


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
