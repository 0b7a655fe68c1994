"""A control engineer's own plant through the command line: the two-mass spring of the issue.

Two unit masses and a spring of uncertain stiffness ks in [0.5, 2], written with [parameters]
(ks enters q2 = 2 ks and the gain), a unit impulse on mass 2 as the initial state, noise at
500 and 2000 rad/s.  Every step exits 0 and writes its files: certify, tune with a peak-|u|
constraint, simulate, export-c, and a campaign that samples the physical parameter.
"""

from __future__ import annotations

import json
import tomllib

import pytest

from quietloop._scenario._scenario_file import PACKAGED_SCENARIOS, load_scenario
from quietloop.cli import main

PACKAGED = PACKAGED_SCENARIOS["two_mass_spring"]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The packaged problem with a budget of a few evaluations (the start already meets it)."""
    text = PACKAGED.read_text()
    design = text.index("[design]")
    tiny = text[:design] + """[design]
band = [400.0, 2200.0]
starts = 1
screen = 1
polish = 0
max_evaluations = 10

[design.free]
alpha = [2.0, 20.0]

[design.objective]
outputs = { u = 1.0 }
over = "box"

[design.constraints]
decay_rate = 0.01

[design.constraints.peak]
u = 2000.0
over = "box"
samples = 2
"""
    path = tmp_path_factory.mktemp("two_mass") / "two_mass_spring.toml"
    path.write_text(tiny)
    return path


def test_the_packaged_file_states_the_engineers_problem():
    scn = load_scenario(PACKAGED)
    assert scn.box.is_physical and scn.box.names == ("ks",)
    assert scn.plant.Q == (1.0, 0.0, 2.0, 0.0, 0.0) and scn.plant.k == 1.0
    at = scn.box.plant_at([0.5])
    assert at.Q == (1.0, 0.0, 1.0, 0.0, 0.0) and at.k == 0.5  # one parameter, two places
    assert scn.z0_values() == (0.0, 1.0, 0.0, -1.0) and scn.z0_values([2.0])[3] == -2.0
    data = tomllib.loads(PACKAGED.read_text())
    assert data["design"]["constraints"]["peak"]["over"] == "box"


def test_certify_simulate_tune_export_each_exit_0_and_write_their_files(small, tmp_path):
    out = tmp_path / "out"
    assert main(["certify", str(small), "--json", str(tmp_path / "c.json"), "--out", str(out)]) == 0
    cert = json.loads((tmp_path / "c.json").read_text())["designs"]["two_mass_spring"]["certificate"]
    assert cert["verdict"] == "robustly stable" and (out / "certificate.png").is_file()
    assert main(["simulate", str(small), "--json", str(tmp_path / "s.json"),
                 "--png", str(tmp_path / "s.png")]) == 0
    run = json.loads((tmp_path / "s.json").read_text())
    assert run["status"] == "ok" and (tmp_path / "s.png").is_file()
    assert main(["tune", str(small), "--json", str(tmp_path / "t.json"), "--out", str(out),
                 "--workers", "1", "--quiet"]) == 0
    tuned = json.loads((tmp_path / "t.json").read_text())
    assert tuned["status"] == "met"
    lines = {c["name"]: c for c in tuned["tuned"]["constraints"]}
    assert lines["peak |u| box"]["basis"] == "search" and "ks" in lines["peak |u| box"]["where"]
    tuned_toml = out / "two_mass_spring_tuned.toml"
    assert load_scenario(tuned_toml).box.is_physical  # the tuned file keeps [parameters]
    h = load_scenario(tuned_toml).law.estimator.h
    assert main(["export-c", str(tuned_toml), "--ts", str(h / 10), "-o", str(tmp_path / "c")]) == 0
    assert {p.suffix for p in (tmp_path / "c").iterdir()} >= {".c", ".h"}


def test_a_campaign_samples_the_physical_parameter(tmp_path):
    campaign = tmp_path / "tm.toml"
    campaign.write_text(f"""[campaign]
scenario_file = "{PACKAGED}"
name = "two_mass_box"
samples = 6
seed = 1
t_final = 2.0
chunk_size = 3

[campaign.box]
ks = [0.6, 1.8]
""")
    out = tmp_path / "out"
    assert main(["campaign", str(campaign), "--store", str(tmp_path / "s.sqlite"), "--workers", "1",
                 "--out", str(out), "--no-progress", "--no-plot"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] == 6 and set(summary["influence"]) == {"ks"}
    ks = [row["ks"] for row in summary["worst_growth"]]
    assert len(set(ks)) == len(ks) and all(0.6 <= v <= 1.8 for v in ks)  # drawn in the new range
