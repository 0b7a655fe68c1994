"""The command line: each command, errors that name the key, the numbers written before any
printout or figure (whose failure gives exit status 3), certify's exit status (the verdict) and
options, simulate --at, export-c aliasing, --help."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from quietloop._scenario._scenario_file import PACKAGED_SCENARIOS, load_scenario
from quietloop.analysis._frequency._frequency import frequency_response
from quietloop.cli import main
from test_design import BASE as TINY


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


# ------------------------------------------------------------- simulate --at a point of the box
TWO_MASS = str(PACKAGED_SCENARIOS["two_mass_spring"])  # ks in [0.5, 2], q2 = 2 ks, k = ks


@pytest.mark.parametrize("at, inside, code", [("ks=2", True, 0), ("ks=3", False, 1)],
                         ids=["in-the-box", "outside"])
def test_simulate_at_a_point_of_the_box(tmp_path, capsys, at, inside, code):
    js = tmp_path / "s.json"
    assert main(["simulate", TWO_MASS, "--at", at, "--t-final", "1", "--json", str(js)]) == code
    data = json.loads(js.read_text())
    ks = float(at.partition("=")[2])
    assert data["at"] == {"ks": ks} and data["at_inside_box"] is inside
    plant = data["scenario"]["plant"]  # the member at the point: q2 = 2 ks, k = ks, z0 = -ks
    assert plant["Q"] == [1.0, 0.0, 2 * ks, 0.0, 0.0] and plant["k"] == ks
    assert plant["z0"] == [0.0, 1.0, 0.0, -ks]
    # the verdict is the member's: ks = 3 (outside [0.5, 2]) is unstable under this law
    assert data["stability"]["stable"] is inside
    text = capsys.readouterr().out
    assert ("(inside the box)" if inside else "outside the box (ks in [0.5, 2])") in text


def test_simulate_without_at_records_none(tmp_path):
    js = tmp_path / "s.json"
    assert main(["simulate", TWO_MASS, "--t-final", "0.5", "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert data["at"] is None and data["at_inside_box"] is None
    assert data["scenario"]["parameters"]["ks"]["nominal"] == 1.0  # the file's own scenario


@pytest.mark.parametrize("at, words", [
    ("kz=1", ["--at: kz=1.0", "is not a parameter of the box", "Fix: give one of ['ks']"]),
    ("ks=abc", ["ks='abc'", "is not a number", "e.g. --at ks=2"]),
    ("ks=nan", ["ks=nan", "is not a finite number", "Fix:"]),
    ("ks", ["--at='ks'", "is not NAME=VALUE", "Fix: write NAME=VALUE"]),
    ("ks=1=2", ["--at='ks=1=2'", "is not NAME=VALUE"]),
    ("ks=2,", ["--at='ks=2,'", "has an empty item"]),
    ("ks=2,ks=3", ["gives ks twice", "give each parameter once"]),
    ("ks=-1", ["point={'ks': -1.0}", "gives an invalid plant", "k=-1.0",
               "inside the box (ks in [0.5, 2])"]),
])
def test_simulate_at_bad_points_are_input_errors(capsys, at, words):
    assert main(["simulate", TWO_MASS, "--at", at]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quietloop simulate: error: ") and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_simulate_at_needs_a_box(tmp_path, capsys):
    from quietloop._scenario._scenario_file import dump_scenario_toml, packaged_scenario

    f = tmp_path / "nominal_only.toml"
    f.write_text(dump_scenario_toml(packaged_scenario("fig1").with_(box=None)))
    assert main(["simulate", str(f), "--at", "q3=0"]) == 2
    err = capsys.readouterr().err
    assert "box=None: is missing" in err and "[parameters]" in err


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
    # r = 5 is unstable (a witness): the set's verdict, and so the exit status, is negative
    assert main(["certify", *files, "--json", str(tmp_path / "c.json"), "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert "robustly stable" in text and "unstable" in text
    assert "unstable (exit status 1)" in text.splitlines()[-1]
    report = json.loads((tmp_path / "c.json").read_text())
    assert report["verdict"] == "unstable"
    data = report["designs"]
    verdicts = {k: v["certificate"]["verdict"] for k, v in data.items()}
    assert sorted(verdicts.values()) == ["robustly stable", "unstable"]
    for v in data.values():
        c = v["certificate"]
        assert c["margin"][0] <= c["margin"][1]
        assert c["method"] == "zero exclusion (exact)" and c["intervals"] > 0
    assert (out / "certificate.png").stat().st_size > 30_000


# ------------------------------------------------------ certify's exit status is the verdict
R2, R5 = (str(PACKAGED_SCENARIOS[n]) for n in ("table1_proposed_r2", "table1_proposed_r5"))


@pytest.mark.parametrize("files, verdict, code", [([R2], "robustly stable", 0),
                                                  ([R5], "unstable", 1)], ids=["r2", "r5"])
def test_certify_exits_with_the_verdict(tmp_path, capsys, files, verdict, code):
    # r = 2 is proved robustly stable over the paper's box, r = 5 unstable with a witness
    js = tmp_path / "c.json"
    assert main(["certify", *files, "--json", str(js), "--out", str(tmp_path)]) == code
    data = json.loads(js.read_text())
    assert data["verdict"] == verdict
    assert [d["certificate"]["verdict"] for d in data["designs"].values()] == [verdict]
    assert f"{verdict} (exit status {code})" in capsys.readouterr().out


@pytest.fixture
def r2_inconclusive(monkeypatch):
    """certify with the r = 2 certificate's verdict turned into "inconclusive" (the others real)."""
    import dataclasses

    import quietloop.analysis._certificate._certify_report as reports

    real = reports.robust_stability_margin

    def margin(box, law, **kwargs):
        cert = real(box, law, **kwargs)
        if cert.verdict != "robustly stable":
            return cert
        return dataclasses.replace(cert, verdict="inconclusive", reason="stubbed by the test")

    monkeypatch.setattr(reports, "robust_stability_margin", margin)


@pytest.mark.parametrize("files, code", [([R2], 4), ([R2, R5], 1)], ids=["alone", "with-r5"])
def test_certify_inconclusive_exits_4_unless_a_design_is_unstable(tmp_path, capsys,
                                                                   r2_inconclusive, files, code):
    js = tmp_path / "c.json"
    assert main(["certify", *files, "--json", str(js), "--out", str(tmp_path)]) == code
    data = json.loads(js.read_text())
    assert data["designs"]["table1_proposed_r2"]["certificate"]["verdict"] == "inconclusive"
    assert data["verdict"] == ("inconclusive" if code == 4 else "unstable")
    assert f"(exit status {code})" in capsys.readouterr().out


@pytest.mark.parametrize("verdicts, verdict", [
    (["robustly stable", "robustly stable"], "robustly stable"),
    (["robustly stable", "inconclusive"], "inconclusive"),
    (["inconclusive", "unstable", "robustly stable"], "unstable"),
    (["robustly stable", "something new"], "inconclusive"),  # never 0 without a proof
])
def test_the_report_verdict_is_the_worst_of_the_designs(verdicts, verdict):
    from types import SimpleNamespace

    from quietloop.app._reports import CertifyReport
    from quietloop.cli._certify import CERTIFY_STATUS

    rep = CertifyReport({str(i): SimpleNamespace(verdict=v) for i, v in enumerate(verdicts)}, {})
    assert rep.verdict == verdict
    assert CERTIFY_STATUS[verdict] == {"robustly stable": 0, "unstable": 1, "inconclusive": 4}[verdict]


@pytest.mark.parametrize("stub, code", [(False, 1), (True, 4)], ids=["unstable", "inconclusive"])
def test_a_negative_verdict_wins_over_a_failed_figure(tmp_path, capsys, monkeypatch, stub, code):
    from quietloop.app._reports import CertifyReport

    if stub:
        monkeypatch.setattr(CertifyReport, "verdict", property(lambda self: "inconclusive"))

    def broken(self):
        raise RuntimeError("no room on the canvas")

    monkeypatch.setattr(CertifyReport, "figure", broken)
    js = tmp_path / "c.json"
    assert main(["certify", R5, "--json", str(js), "--out", str(tmp_path)]) == code
    err = capsys.readouterr().err
    assert "no room on the canvas" in err and "exit status 3 unless" in err
    assert js.exists() and not (tmp_path / "certificate.png").exists()


# --------------------------------------------------- numbers first, whatever the figures do
ONLY_K = {"k": [0.5, 2.0]}
# q0 and q2 enter chi as real multiples of one complex number on the imaginary axis: the value set
# is a segment there, and at this box's critical frequency its four float corners are collinear to
# round-off only (the hull of the corners failed: Qhull's "QH6154 ... initial simplex is flat")
Q0_AND_Q2 = {"q0": [0.0, 0.5], "q2": [1.9, 2.1]}


def two_mass(tmp_path, box=ONLY_K):
    """Two unit masses and a spring, x2/u = k/(s^4 + 2 k s^2), under the paper's proposed r = 5
    controller (alpha = 7, d = 0.9, 1.5, 2, 0.5, delayed differences h = 0.05, mu = 0.01), noise
    at 500 and 2000 rad/s; written as a scenario file."""
    from quietloop._scenario._scenario_file import dump_scenario_toml, packaged_scenario, scenario_from_dict

    data = packaged_scenario("table1_proposed_r5").to_dict()
    data.update(name="two_mass", description="two unit masses and a spring", t_final=10.0,
                plant={"Q": [1.0, 0.0, 2.0, 0.0, 0.0], "k": 1.0}, box=box)
    data["signals"]["w"] = {"type": "sinusoids", "amplitudes": [1.0, 0.5],
                            "frequencies": [500.0, 2000.0]}
    path = tmp_path / "two_mass.toml"
    path.write_text(dump_scenario_toml(scenario_from_dict(data)))
    return path


@pytest.mark.parametrize("box", [ONLY_K, Q0_AND_Q2], ids=["only-k", "q0-and-q2"])
def test_certify_a_degenerate_value_set_writes_json_and_figure(tmp_path, capsys, box):
    from quietloop.analysis._certificate._certificate import robust_stability_margin

    f = two_mass(tmp_path, box)
    out = tmp_path / "out"
    assert main(["certify", str(f), "--json", str(tmp_path / "c.json"), "--out", str(out)]) == 0
    cert = json.loads((tmp_path / "c.json").read_text())["designs"]["two_mass"]["certificate"]
    scn = load_scenario(f)
    assert cert["margin"] == list(robust_stability_margin(scn.box, scn.law).margin)
    assert (out / "certificate.png").stat().st_size > 20_000
    assert "error" not in capsys.readouterr().err


def test_a_failing_figure_keeps_the_json_and_exits_3(tmp_path, capsys, monkeypatch):
    from quietloop.app._reports import CertifyReport

    def broken(self):
        raise RuntimeError("no room on the canvas")

    monkeypatch.setattr(CertifyReport, "figure", broken)
    js, out = tmp_path / "c.json", tmp_path / "out"
    assert main(["certify", str(two_mass(tmp_path)), "--json", str(js), "--out", str(out)]) == 3
    captured = capsys.readouterr()
    assert "no room on the canvas" in captured.err and "certificate.png" in captured.err
    assert "robustly stable" in captured.out  # the printout after the figure still ran
    assert json.loads(js.read_text())["designs"]["two_mass"]["certificate"]["verdict"]
    assert not (out / "certificate.png").exists()


def test_a_failing_printout_keeps_the_json_and_the_figure(tmp_path, capsys, monkeypatch):
    from quietloop.app._reports import CertifyReport

    monkeypatch.setattr(CertifyReport, "format", lambda self: f"{None:.3g}")
    js, out = tmp_path / "c.json", tmp_path / "out"
    assert main(["certify", str(two_mass(tmp_path)), "--json", str(js), "--out", str(out)]) == 3
    assert "NoneType" in capsys.readouterr().err
    assert js.exists() and (out / "certificate.png").exists()


def test_certify_passes_beta_scaling_and_slack(tmp_path):
    from quietloop.analysis._certificate._certificate import robust_stability_margin

    f = two_mass(tmp_path)
    js = tmp_path / "c.json"
    assert main(["certify", str(f), "--beta", "0.1", "--scaling", "center", "--slack", "0.01",
                 "--json", str(js), "--out", str(tmp_path)]) == 0
    cert = json.loads(js.read_text())["designs"]["two_mass"]["certificate"]
    assert cert["beta"] == 0.1 and cert["scaling"] == "center"
    scn = load_scenario(f)
    ref = robust_stability_margin(scn.box, scn.law, beta=0.1, scaling="center", slack=0.01)
    assert cert["margin"] == list(ref.margin)
    default = robust_stability_margin(scn.box, scn.law, beta=0.1, scaling="center")
    assert cert["margin"][0] < default.margin[0]  # the larger slack was used: a looser lower bound


def test_certify_bad_beta_is_an_input_error(tmp_path, capsys):
    assert main(["certify", str(two_mass(tmp_path)), "--beta", "1e6", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "beta" in err and "1000000.0" in err and "Fix:" in err


# ------------------------------------------------------------------------------ tune
TINY_DESIGN = """
[design]
band = [100.0, 300.0]
starts = 1
max_evaluations = 10
polish = 0

[design.free]
filter.mu = [0.01, 1.0]

[design.objective]
outputs = { e1 = 1.0 }
"""


@pytest.fixture
def fast_tune(tmp_path, monkeypatch):
    """A tiny [design] file; tune runs with the float stand-in certifier of test_design."""
    import importlib

    from quietloop._scenario._scenario_file import dump_scenario_toml, scenario_from_dict
    from standin_certificate import robust_stability_margin as standin

    class StandIn:
        @staticmethod
        def robust_stability_margin(box, law, beta=0.0, scaling="nominal", rigorous=False, **_):
            return standin(box, law, beta, points=600)

    module = importlib.import_module("quietloop.tuning._tune")
    real = module.tune
    rigged = lambda *a, **k: real(*a, **{**k, "certifier": StandIn(), "workers": 1,  # noqa: E731
                                         "executor": None})
    monkeypatch.setattr(module, "tune", rigged)  # what the front calls
    monkeypatch.setattr(importlib.import_module("quietloop.tuning"), "tune", rigged)  # the CLI's
    f = tmp_path / "tiny.toml"
    f.write_text(dump_scenario_toml(scenario_from_dict(TINY)) + TINY_DESIGN)  # test_design's tiny
    return f


def test_tune_prints_limits_that_were_not_certified_and_writes_everything(
        tmp_path, capsys, monkeypatch, fast_tune):
    import importlib

    report = importlib.import_module("quietloop.tuning")  # the face the command line reads
    calls = []

    def limits(scenario, law):  # what certified_limits returns when nothing is proved
        calls.append(law)
        return {"h": {"design": law.estimator.h, "lower": None, "upper": float("inf"),
                      "certified": False},
                "mu": {"design": law.filter.mu, "lower": None, "upper": 2 * law.filter.mu,
                       "certified": False}}

    monkeypatch.setattr(report, "certified_limits", limits)
    js = tmp_path / "t.json"
    code = main(["tune", str(fast_tune), "--out", str(tmp_path), "--json", str(js), "--quiet"])
    data = json.loads(js.read_text())
    assert code == (0 if data["status"] == "met" else 1)
    assert len(calls) == 2 and data["certified_limits"]["tuned"]["h"]["lower"] is None
    tuned = load_scenario(tmp_path / "tiny_tuned.toml")
    assert tuned.law.filter.mu == pytest.approx(data["tuned"]["law"]["filter"]["mu"], rel=1e-15)
    # the tuned file keeps the [design] table it was tuned for, and tunes again as it is
    import tomllib

    from quietloop.tuning import load_design

    written = tomllib.loads((tmp_path / "tiny_tuned.toml").read_text())["design"]
    assert written == tomllib.loads(fast_tune.read_text())["design"]
    again, spec = load_design(tmp_path / "tiny_tuned.toml")
    assert again.law == tuned.law and spec.band == tuple(written["band"])
    text = capsys.readouterr().out
    assert "no h certified" in text and "no unstable witness found" in text
    assert f"unstable at {2 * tuned.law.filter.mu:.5g} by the float estimate" in text


def test_tune_keeps_toml_and_json_when_the_figure_fails(tmp_path, capsys, monkeypatch, fast_tune):
    import importlib

    from quietloop.tuning._result import TuneResult

    def broken(self, ax=None):
        raise RuntimeError("matplotlib is out of ink")

    monkeypatch.setattr(TuneResult, "plot", broken)
    report = importlib.import_module("quietloop.tuning")  # the face the command line reads
    monkeypatch.setattr(report, "certified_limits", lambda scenario, law: {})
    js = tmp_path / "t.json"
    assert main(["tune", str(fast_tune), "--out", str(tmp_path), "--json", str(js), "--quiet"]) == 3
    assert "out of ink" in capsys.readouterr().err
    assert json.loads(js.read_text())["status"] in ("met", "infeasible")
    assert load_scenario(tmp_path / "tiny_tuned.toml").name == "tiny_tuned"


# -------------------------------------------------------------------------- export-c
def test_aliased_tones_are_the_ones_the_sampler_folds(tmp_path):
    from quietloop._scenario._scenario_file import scenario_from_dict
    from quietloop.cli._export import aliased_tones

    ts = 0.05
    scn = scenario_from_dict({**TINY, "signals": {  # test_design's tiny scenario, with tones
        "w": {"type": "sinusoids", "amplitudes": [1.0, 0.5, 0.2, 0.0],
              "frequencies": [500.0, 2000.0, 10.0, 900.0]},
        "f": {"type": "sinusoids", "amplitudes": [1.0], "frequencies": [70.0]}}})
    tones = aliased_tones(scn, ts)
    # 10 rad/s is below pi/Ts = 62.8 rad/s; 900 rad/s has amplitude 0
    assert [(t.signal, t.omega) for t in tones] == [("w", 500.0), ("w", 2000.0), ("f", 70.0)]
    k = np.arange(200)
    for t in tones:  # sampled, the tone and its alias are the same sequence, and the alias is slow
        np.testing.assert_allclose(np.cos(t.omega * k * ts), np.cos(t.alias * k * ts), atol=1e-9)
        assert 0 <= t.alias <= np.pi / ts
    assert aliased_tones(scn, 1e-3) == []  # pi/Ts = 3142 rad/s: nothing folds


def test_export_c_warns_about_aliasing(tmp_path, capsys):
    f = two_mass(tmp_path)
    # --force: whatever the sampled loop's verdict at these Ts, the files (and the summary) come
    assert main(["export-c", str(f), "--ts", "0.05", "-o", str(tmp_path / "c"),
                 "--no-loop-check", "--force"]) == 0
    captured = capsys.readouterr()
    for text in (captured.err, captured.out):
        assert "500 rad/s" in text and "2000 rad/s" in text and "pi/Ts = 62.8319" in text
        assert "anti-aliasing" in text and "smaller Ts" in text
    assert main(["export-c", str(f), "--ts", "0.001", "-o", str(tmp_path / "c2"),
                 "--no-loop-check", "--force"]) == 0
    assert "Nyquist" not in capsys.readouterr().err


# ---------------------------------------------------------------------------- --help
def test_help_is_plain_text_and_lists_the_exit_statuses():
    from quietloop.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(commands) == {"reproduce", "simulate", "analyze", "certify", "campaign",
                             "export-c", "tune", "designer"}
    for p in [parser, *commands.values()]:
        text = p.format_help()
        assert "`" not in text and ":func:" not in text, p.prog
        assert "exit status:" in text and "* 3: the numbers are written" in text, p.prog
        assert "* 4: ran, and the verdict is undecided" in text, p.prog
    assert "quietloop reproduce" in parser.format_help()
    certify = " ".join(commands["certify"].format_help().split())
    assert ("exit status tells the verdict: 0 when every design is robustly stable, 1 when any "
            "design is unstable (a witness), 4 when none is unstable but some are inconclusive"
            ) in certify
    assert "--at NAME=VALUE[,NAME=VALUE...]" in commands["simulate"].format_help()


def test_simulate_keeps_json_and_csv_when_the_figure_fails(tmp_path, capsys, monkeypatch):
    import quietloop.app

    def broken(*args, **kwargs):
        raise MemoryError("figure too large")

    monkeypatch.setattr(quietloop.app, "simulation_figure", broken)  # the face the CLI reads
    js, png, csv = tmp_path / "s.json", tmp_path / "s.png", tmp_path / "s.csv"
    code = main(["simulate", str(PACKAGED_SCENARIOS["table1_lphgo"]), "--t-final", "2",
                 "--json", str(js), "--png", str(png), "--csv", str(csv)])
    assert code == 3  # an unstable loop (else 1) whose figure failed: 3, the verdict is in the JSON
    assert "figure too large" in capsys.readouterr().err
    data = json.loads(js.read_text())
    assert data["stability"]["stable"] is False and data["stability"]["abscissa"] > 0
    assert csv.read_text().startswith("t,z0") and not png.exists()


def test_version_prints_the_package_version(capsys):
    import quietloop

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"quietloop {quietloop.__version__}"
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
    assert quietloop.__version__ == project["version"]  # one version, said twice


def test_the_json_goes_into_a_folder_that_does_not_exist_yet(tmp_path, monkeypatch, capsys):
    # `make demo` on a fresh checkout: `--json out/reproduce.json` before out/ exists
    from quietloop._errors import ParameterError
    from quietloop.cli._output import OutputSteps

    run = OutputSteps("demo")
    target = tmp_path / "new" / "deeper" / "r.json"
    assert run.write("--json", target, lambda p: p.write_text("{}")) == target
    assert target.read_text() == "{}"
    # a path whose folder would be a file is still the user's error, naming the option
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ParameterError, match=r"--json=.*cannot be written"):
        run.write("--json", blocker / "r.json", lambda p: p.write_text("{}"))


@pytest.mark.parametrize("argv", [
    ["tune", "tune_paper", "--json", "{f}/x.json"],
    ["certify", "--json", "{f}/sub/x.json"],
    ["simulate", "src/quietloop/scenarios/table1_proposed_r2.toml", "--png", "{f}/x.png"],
    ["analyze", "--out", "{f}/figs"],
])
def test_an_output_path_under_a_file_is_refused_before_the_work(argv, tmp_path, capsys):
    """A path under an existing file is an input error at once (exit 2, naming the option), not
    after the tune or the certificates ran and their numbers were lost."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    args = [a.replace("{f}", str(blocker)) for a in argv]
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert "which is a file" in err and "--" in err
    assert out == ""  # nothing ran: no table, no progress, no "done in"


# -------------------------------------------------------------------------- tune --pareto
def test_tune_pareto_writes_a_non_dominated_front_json_and_figure(tmp_path, capsys, fast_tune):
    from quietloop.tuning._front import dominates

    js = tmp_path / "p.json"
    code = main(["tune", str(fast_tune), "--pareto", "band_peak:e1", "band_peak:u", "--levels", "2",
                 "--out", str(tmp_path), "--json", str(js), "--quiet"])
    data = json.loads(js.read_text())
    assert data["objectives"] == ["band_peak:e1", "band_peak:u"] and data["chosen_by"] == "knee"
    pts = [tuple(p["objectives"]) for p in data["points"]]
    assert pts and data["chosen"] in range(len(pts))
    assert not any(dominates(a, b) for a in pts for b in pts)
    # the two end points, and 2 levels between them unless the end points agree on OBJ2
    assert len(data["levels"]) in (0, 2)
    assert len(pts) + len(data["infeasible"]) + data["dominated"] == 2 + len(data["levels"])
    chosen = data["points"][data["chosen"]]["status"]
    assert code == {"met": 0, "infeasible": 1, "undecided": 4}[chosen]
    assert (tmp_path / "tiny_pareto.png").stat().st_size > 1000
    assert "trade-off front: band_peak:e1 (nominal) against band_peak:u (nominal)" in capsys.readouterr().out


@pytest.mark.parametrize("objs, words", [(["peak", "u"], "names no output"),
                                         (["peak:nope", "u"], "not an output of the loop"),
                                         (["peak:u", "band_rms:e1"], "has no limit form"),
                                         (["peak:u", "settling"], "gives no settling band"),
                                         (["gain:u", "peak:e1"], "is not an objective")])
def test_tune_pareto_refuses_a_bad_objective(tmp_path, capsys, fast_tune, objs, words):
    code = main(["tune", str(fast_tune), "--pareto", *objs, "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--pareto" in err and words in err


@pytest.mark.parametrize("levels, words", [("0", "must be >= 1"), ("a,b", "neither a count"),
                                           ("1,-2", "numbers > 0"), ("x", "neither a count")])
def test_tune_pareto_refuses_bad_levels(tmp_path, capsys, fast_tune, levels, words):
    code = main(["tune", str(fast_tune), "--pareto", "band_peak:e1", "band_peak:u", "--levels",
                 levels, "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--levels" in err and words in err


def test_tune_pareto_takes_the_levels_themselves(tmp_path, fast_tune):
    js = tmp_path / "p.json"
    main(["tune", str(fast_tune), "--pareto", "band_peak:e1", "band_peak:u", "--levels", "0.5,2",
          "--json", str(js), "--out", str(tmp_path), "--quiet"])
    assert json.loads(js.read_text())["levels"] == [0.5, 2.0]
