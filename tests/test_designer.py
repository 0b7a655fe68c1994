"""The designer's state and logic without a browser (the browser walk is test_designer_browser.py).

The URL query and the exported TOML give back the same design; bad input is an error that
names the key path, shown on the page, after which the page works again; the page's verdict
is ``quietloop certify``'s on the TOML it exports, words and bracket; two sessions share
nothing; the tuner's result loads into the inputs and a tune can be cancelled; the C export
is a zip of the ``export-c`` files.
"""

from __future__ import annotations

import dataclasses
import html
import io
import json
import re
import subprocess
import sys
import time
import zipfile
from urllib.parse import parse_qs

import pytest

import quietloop as ql
from quietloop import ScenarioError
from quietloop.deploy import certify_sampled
from quietloop.designer import DesignState, float_panels, load_state, verdict_head
from quietloop.designer._compute import proof_job, sampled_head

pn = pytest.importorskip("panel")

from quietloop.designer._app import DesignerApp  # noqa: E402


@pytest.fixture(scope="module")
def r5() -> DesignState:
    return load_state()  # the paper's r = 5 design, the page's default


def _app(state: DesignState, **kw) -> DesignerApp:
    kw.setdefault("worker", False)
    return DesignerApp(state.copy(), periodic=False, **kw)


def _proof(state: DesignState) -> dict:
    out = {}
    proof_job(state.data, state.source, state.band(), emit=lambda kind, p: out.setdefault(kind, p))
    return out["proof"]


def _text(pane) -> str:
    """A pane's text without its HTML."""
    return html.unescape(re.sub(r"<[^>]+>", "", pane.object))


def _wait(app: DesignerApp, done, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, "the worker did not finish in time"
        app.tick()
        time.sleep(0.05)


# ------------------------------------------------------------------ state, query, files
def test_the_default_is_the_papers_r5_design(r5):
    assert r5.data["name"] == "table1_proposed_r5"
    v = r5.values()
    assert (v["alpha"], v["h"], v["mu"], v["r"], v["sigma"]) == (7.0, 0.05, 0.01, 5, 1.0)
    assert v["D"] == [0.5, 2.0, 1.5, 0.9] and v["band"] == [400.0, 600.0]
    assert r5.scenario() == ql.packaged_scenario("table1_proposed_r5")


def test_the_issues_query_reads_and_the_query_round_trips(r5):
    s = r5.copy()
    assert s.apply_query(parse_qs("alpha=7.5&h=0.0456&mu=0.012&r=4")) == []
    assert (s.get("alpha"), s.get("h"), s.get("mu"), s.get("r")) == (7.5, 0.0456, 0.012, 4)
    s.set("sigma", "1, 1.5, 2, 1, 0.5")
    s.set("D", [0.6, 2.1, 1.4, 0.95])
    s.set("band", "300, 700.5")
    back = r5.copy()
    assert back.apply_query(parse_qs(s.query())) == []
    assert back.values() == s.values() and back.key() == s.key()
    assert s.query().startswith("alpha=7.5&D=0.6%2C+2.1%2C+1.4%2C+0.95&h=0.0456&r=4&mu=0.012&")


def test_an_observers_own_parameters_are_inputs_and_round_trip():
    s = load_state("table1_lphgo")
    names = [p.name for p in s.parameters]
    assert names == ["alpha", "D", "ell", "gains", "inject_input", "band", "t_final"]
    s.set("ell", "150")
    s.set("inject_input", "true")
    s.set("gains", "[[0.5, 0.2], [0.5, 0.06], [0.5, 0.02]]")
    back = load_state("table1_lphgo")
    assert back.apply_query(parse_qs(s.query())) == []
    assert back.values() == s.values()
    assert back.scenario().law.estimator.ell == 150.0


def test_the_exported_toml_reloads_to_the_same_state(r5):
    s = r5.copy()
    s.set("h", 0.0456)
    s.set("band", [350.0, 650.0])
    text = s.to_toml()
    back = DesignState.from_toml(text, source="design.toml")
    assert back.values() == s.values()
    assert back.key() == s.key()
    assert ql.load_scenario  # the file is a scenario file the CLI reads, [design] included
    scn, spec = ql.tuning.load_design(_write(text))
    assert scn == s.scenario() and spec.band == (350.0, 650.0)


def _write(text: str):
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "design.toml"
    path.write_text(text)
    return path


# ------------------------------------------------------------------ bad input
def test_bad_input_names_the_key_path_value_and_fix(r5):
    s = r5.copy()
    s.set("mu", -1)
    with pytest.raises(ScenarioError, match=r"controller\.filter\.mu: mu=-1(\.0)?: must be a finite "
                                            r"number > 0\. Fix: "):
        s.scenario()
    with pytest.raises(ScenarioError, match=r"h='abc': is not a number\. Fix: give "
                                            r"controller\.estimator\.h as a number"):
        s.set("h", "abc")
    with pytest.raises(ScenarioError, match=r"ell=None: is not a design parameter of this scenario"):
        s.set("ell", 3)
    assert r5.copy().apply_query({"foo": ["1"]})[0].startswith("URL query: foo=None: is not a design "
                                                               "parameter")
    with pytest.raises(ScenarioError, match=r"plant text\): is not valid TOML"):
        s.set_plant_text("[plant\nQ = 1")
    with pytest.raises(ScenarioError, match=r"controller: is not a table of the plant editor"):
        s.set_plant_text("[controller]\nalpha = 1")
    s = r5.copy()
    s.set_design_text('[design]\nband = [400.0, 600.0]\n[design.free]\n"filter.mu" = [0.02, 0.05]\n'
                      '[design.objective]\noutputs = { e3 = 1.0 }\n')
    with pytest.raises(ScenarioError, match=r"design\.free"):
        s.design_spec()
    s.set("band", "600, 400")
    with pytest.raises(ScenarioError, match=r"design\.band: band=\[600\.0, 400\.0\]: must be"):
        s.band()


def test_the_page_reads_no_file_an_upload_or_the_plant_text_names(r5, tmp_path):
    secret = tmp_path / "w.csv"
    secret.write_text("t,value\n0,1\n1,2\n2,2\n3,1\n")

    def sampled(text: str, path: str) -> str:
        return re.sub(r"\[signals\.w\].*?(?=\[signals\.f\])",
                      f'[signals.w]\ntype = "sampled"\nfile = "{path}"\n\n', text, flags=re.S)

    s = r5.copy()
    s.set_plant_text(sampled(s.plant_text(), str(secret)))
    with pytest.raises(ScenarioError, match=r"signals\.w\.file: file=.*the designer reads no file"):
        s.scenario()
    with pytest.raises(ScenarioError, match=r"upload\.toml: signals\.w\.file"):
        DesignState.from_toml(sampled(r5.to_toml(), str(secret)), source="upload.toml")
    # the file the designer is started with may name one: its samples arrive inline
    start = tmp_path / "start.toml"
    start.write_text(sampled(r5.to_toml(), "w.csv"))
    state = load_state(start)
    assert state.data["signals"]["w"]["values"] == [1.0, 2.0, 2.0, 1.0] and state.scenario()


def test_the_page_shows_bad_input_keeps_the_panels_marked_stale_and_recovers(r5):
    app = _app(r5)
    good = app.gain_table.object
    app.set_value("mu", "-1")
    assert app.error.visible and "controller.filter.mu" in app.error.object
    assert app.verdict_parts["head"].startswith("input error")
    assert _text(app.captions["gains"]).startswith("⚠ stale")
    assert "μ = 0.01," in _text(app.captions["gains"])  # what the stale panel was computed for
    assert app.download_toml.disabled
    app.set_value("mu", 0.01)
    assert not app.error.visible and app.gain_table.object == good
    assert _text(app.captions["gains"]).startswith("band gains, float, computed for")
    # a plant text that the loader rejects, then a good one
    app.plant_text.value = app.plant_text.value.replace("q3 = [\n    -1.0,", "q3 = [\n    1.0,")
    app._apply_plant_text()
    assert app.error.visible and "box.q3" in app.error.object
    app.plant_text.value = r5.plant_text()
    app._apply_plant_text()
    assert not app.error.visible
    app.close()


def test_the_float_panels_say_what_they_are_and_what_they_lack(r5):
    p = float_panels(r5.scenario(), r5.band())
    assert p.estimate is not None and not p.estimate.rigorous
    assert verdict_head(p.estimate) == "unstable by the float estimate m* ≈ 0.926245 (not a proof)"
    assert p.vertex == {"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0}  # the witness's corner
    assert set(p.gain_nominal) == set(p.gain_worst) == {"e0", "e1", "e2", "e3", "u"}
    assert p.band_peak["e3"][0] == pytest.approx(35.36, rel=2e-3)  # docs/guide/tuning.md: nominal 35.4
    assert set(p.traces) == {"nominal", "vertex"} and not p.errors
    s = r5.copy()
    s.set_plant_text(s.plant_text().split("[box]")[0])  # no box: nothing to certify
    p = float_panels(s.scenario(), s.band())
    assert p.estimate is None and p.errors[0].startswith("certificate: the scenario has no [box]")
    assert p.gain_nominal and not p.gain_worst and "nominal" in p.traces


# ------------------------------------------------------------------ the proof is certify's
@pytest.mark.parametrize("h, verdict", [(0.05, "unstable"), (0.0456, "robustly stable")])
def test_the_pages_verdict_is_certify_on_the_exported_toml(r5, h, verdict):
    from quietloop.app import certify

    s = r5.copy()
    s.set("h", h)
    proof = _proof(s)
    scn = ql.load_scenario(_write(s.to_toml()))
    rep = certify({scn.name: scn})
    cert = rep.certificates[scn.name]
    assert proof["verdict"] == cert.verdict == verdict
    assert proof["message"] == cert.message  # the same words and the same bracket
    printed = rep.format().splitlines()
    assert f"  {proof['message']}" in printed
    if verdict == "unstable":
        witness = next(line for line in printed if line.startswith("  witness: "))
        assert proof["head"] == f"unstable (witness {witness.removeprefix('  witness: ')})"
    else:
        assert proof["head"] == "robustly stable (proof)"
    ours, theirs = proof["json"], json.loads(json.dumps(rep.to_dict()))
    for d in (ours, theirs):
        d["designs"][scn.name]["certificate"].pop("seconds")
    assert json.loads(json.dumps(ours)) == theirs  # the certificate JSON of `certify --json`


def test_the_proved_band_gains_are_certify_band_and_fill_the_table(r5, monkeypatch):
    import dataclasses

    import quietloop.designer._compute as compute
    from quietloop.designer._jobs import Job, Message

    real = compute.certify_designs

    def certify(designs, band=None, **kw):  # the proof of the bounds is slow: its result, stubbed
        rep = real(designs, **kw)
        if band is None:
            return rep
        gains = {o: {"lower": 1.0, "upper": 1.005, "omega": 500.0, "params": {}, "certified": True}
                 for o in ("e0", "e1", "e2", "e3", "u")}
        return dataclasses.replace(rep, gains={k: gains for k in designs}, band=band)

    monkeypatch.setattr(compute, "certify_designs", certify)
    s = r5.copy()
    s.set("h", 0.0456)
    out = {}
    proof_job(s.data, s.source, s.band(), True, True, emit=lambda kind, p: out.setdefault(kind, p))
    assert out["proof"]["verdict"] == "robustly stable"
    assert out["gains"]["json"]["designs"][s.data["name"]]["band"] == [400.0, 600.0]
    app = _app(s)
    app.prove_gains.value = True
    loop = app.state.key("loop")
    job = Job(1, "proof", loop, time.monotonic())
    app._job_meta[1] = {"gain_key": app._gain_key(), "label": app.state.label()}
    app._handle(Message(job, "proof", out["proof"]))
    assert "pending" in _text(app.gain_table)
    app._handle(Message(job, "gains", out["gains"]))
    assert _text(app.gain_table).count("≤ 1.005") == 5
    exported = json.loads(app.export.json_file().getvalue())
    assert exported["designs"][s.data["name"]]["gains"]["e3"]["upper"] == 1.005
    app.close()


# ------------------------------------------------------------------ sessions and jobs
def test_a_bad_url_query_entry_is_shown_and_the_rest_applies(r5):
    app = DesignerApp(r5.copy(), query={"h": ["0.0456"], "foo": ["1"], "mu": ["x"]}, worker=False,
                      periodic=False)
    assert app.state.get("h") == 0.0456 and app.state.get("mu") == 0.01
    assert app.error.visible and app.error.alert_type == "warning"
    assert "foo=None: is not a design parameter" in app.error.object and "mu='x'" in app.error.object
    assert not app._errors and "h = 0.0456," in _text(app.captions["margin"])  # computed
    app.close()


def test_two_sessions_share_no_state(r5):
    a, b = _app(r5), _app(r5)
    a.set_value("h", 0.0456)
    assert b.state.get("h") == 0.05 and r5.get("h") == 0.05
    assert "h = 0.0456," in _text(a.captions["margin"])
    assert "h = 0.05," in _text(b.captions["margin"])
    assert a.figures is not b.figures and a.state.data["controller"] is not b.state.data["controller"]
    a.close(), b.close()


def test_the_proof_runs_in_the_worker_and_a_stale_result_is_not_shown(r5):
    app = _app(r5, worker=True, debounce=0.0)
    _wait(app, lambda: app.proofs)
    v = app.verdict_parts
    assert v["head"] == next(iter(app.proofs.values()))["head"] and v["colour"] == "proof-bad"
    assert v["head"].startswith("unstable (witness q3 = ")
    assert "h = 0.05," in v["for"] and "unstable (witness q3 = " in _text(app.verdict)
    app.set_value("h", 0.0456)  # the remembered proof is of another design: the estimate shows
    v = app.verdict_parts
    assert v["head"].startswith("robustly stable by the float estimate") and v["colour"] == "estimate"
    assert re.search("proof: (pending|running)", v["for"])
    _wait(app, lambda: len(app.proofs) == 2)
    assert app.verdict_parts["head"] == "robustly stable (proof)"
    assert app.verdict_parts["colour"] == "proof-ok"
    app.set_value("h", 0.05)  # back to a proved design: its proof shows at once
    assert app.verdict_parts["head"].startswith("unstable (witness")
    app.close()


def test_the_tune_loads_its_result_into_the_inputs_and_can_be_cancelled(r5):
    app = _app(r5, worker=True, debounce=1e9)  # no proof: the tune alone
    app.design_text.value = ('[design]\nband = [400.0, 600.0]\nstarts = 1\nscreen = 1\npolish = 0\n'
                             'max_evaluations = 10\n[design.free]\nalpha = [1.75, 28.0]\n'
                             '"filter.mu" = [0.0025, 0.04]\n[design.objective]\n'
                             'outputs = { e3 = 1.0 }\n')
    app.start_tune()
    assert app.progress.visible and app.cancel_button.disabled is False
    _wait(app, lambda: app.worker.job is None, timeout=120)
    assert re.match(r"tune (met|infeasible) in ", _text(app.tune_status)), _text(app.tune_status)
    tuned = app.state.values()
    assert (tuned["alpha"], tuned["mu"]) != (7.0, 0.01)
    assert app._widgets["alpha", None].value == tuned["alpha"]  # the sliders show it
    assert app._widgets["mu", None].value == tuned["mu"]
    app.design_text.value = app.design_text.value.replace("max_evaluations = 10", "max_evaluations = 600")
    app.start_tune()
    time.sleep(0.5)
    app.cancel_tune()
    assert app.worker.job is None and _text(app.tune_status).startswith("tune cancelled after")
    assert app.state.values() == tuned  # a cancelled tune changes nothing
    app.close()


def test_the_c_export_is_a_zip_of_the_export_c_files(r5):
    app = _app(r5)
    assert app.ts.value == pytest.approx(0.005)  # h / 10
    app.export.build_c()
    assert not app.download_c.disabled, _text(app.export_status)
    names = zipfile.ZipFile(io.BytesIO(app.download_c.file.getvalue())).namelist()
    assert sorted(names) == ["quietloop_ctrl.c", "quietloop_ctrl.h"]
    app.ts.value = 0.003  # does not divide h
    app.export.build_c()
    assert app.download_c.disabled and _text(app.export_status).startswith("C export failed: ")
    app.close()


@pytest.fixture(scope="module")
def r2() -> DesignState:
    return load_state("table1_proposed_r2")  # the paper's r = 2 design: robustly stable


@pytest.fixture(scope="module")
def r2_sampled(r2) -> dict:
    """``certify_sampled`` of the r = 2 design at Ts = h/10 (stable) and h/2 (proved unstable)."""
    scn = r2.scenario()
    return {ts: certify_sampled(scn.box, scn.law, ts, "double", margin=False) for ts in (0.005, 0.025)}


def test_the_sampled_verdict_says_what_certify_sampled_proved(r2_sampled):
    ok, bad = r2_sampled[0.005], r2_sampled[0.025]
    assert (ok.verdict, bad.verdict) == ("robustly stable", "unstable")
    assert sampled_head(ok) == (f"sampled at Ts = 0.005 s (double): robustly stable — every "
                                f"eigenvalue inside |z| <= {ok.rho_bound:.5g} "
                                f"(decay >= {ok.decay_rate:.3g} 1/s)")
    assert 0.999 < ok.rho_bound < 1 and f"{ok.rho_bound:.5g}" == "0.99945"
    w = bad.witness
    assert w.outside >= 1
    assert sampled_head(bad) == ("sampled at Ts = 0.025 s (double): unstable — witness "
                                 + ", ".join(f"{k} = {v:.6g}" for k, v in w.params.items())
                                 + f": {w.outside} eigenvalue(s) outside the unit disk (proved), "
                                 f"spectral radius {w.spectral_radius:.6g}")
    lost = dataclasses.replace(ok, verdict="inconclusive", rho_bound=None, decay_rate=None,
                               reason="the proof on |z| = 1 ran out of pieces")
    assert sampled_head(lost) == ("sampled at Ts = 0.005 s (double): inconclusive — the proof on "
                                  "|z| = 1 ran out of pieces")


def test_the_page_shows_the_sampled_verdict_for_its_ts_and_never_a_stale_one(r2, r2_sampled):
    app = _app(r2, worker=True, debounce=0.0)
    assert app.ts.value == pytest.approx(0.005)  # h / 10
    assert "proof pending" in app.sampled.parts["head"]  # after the continuous proof
    _wait(app, lambda: not app.sampled.pending)
    assert app.verdict_parts["head"] == "robustly stable (proof)"
    assert app.sampled.parts["head"] == sampled_head(r2_sampled[0.005])
    assert app.sampled.parts["colour"] == "proof-ok" and "h = 0.05," in app.sampled.parts["for"]
    assert _text(app.sampled.pane).startswith(app.sampled.parts["head"])
    app.ts.value = 0.025  # h / 2: not the result for h / 10, then the proof of h / 2
    assert "proof pending" in app.sampled.parts["head"] and "0.025 s" in app.sampled.parts["head"]
    _wait(app, lambda: not app.sampled.pending)
    assert app.sampled.parts["head"] == sampled_head(r2_sampled[0.025])
    assert app.sampled.parts["colour"] == "proof-bad"
    app.set_value("mu", 0.012)  # another design: the result for mu = 0.01 is not shown
    assert "proof pending" in app.sampled.parts["head"]
    app.set_value("mu", 0.01)  # back: remembered, shown at once
    assert app.sampled.parts["head"] == sampled_head(r2_sampled[0.025])
    app.ts.value = 0.003  # does not divide h: the loader's error, nothing computed
    assert app.sampled.parts["head"] == "sample time Ts = 0.003 s: the sampled loop is not checked"
    assert "does not divide the delay h = 0.05 s" in app.sampled.parts["for"]
    assert not app.sampled.pending
    app.ts.value = None
    assert app.sampled.parts["head"] == "no sample time given: the sampled loop is not checked"
    app.ts.value = 0.005
    app.set_value("mu", -1)
    assert app.sampled.parts["head"] == "input error: the sampled loop is not checked"
    app.close()


# ------------------------------------------------------------------ entry points
def test_ql_designer_is_the_notebook_function_and_the_package():
    import quietloop.designer

    assert ql.designer is quietloop.designer and callable(ql.designer)
    layout = ql.designer("table1_proposed_r5", worker=False, periodic=False)
    assert isinstance(layout, pn.Row) and layout.app.state.get("h") == 0.05
    layout.app.close()


def test_importing_the_package_does_not_import_panel():
    code = "import sys, quietloop as ql; ql.designer.DesignState; print('panel' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"


def test_the_cli_has_the_designer_command():
    from quietloop.cli import build_parser

    args = build_parser().parse_args(["designer", "fig1", "--port", "0", "--no-browser"])
    assert (args.file, args.port, args.no_browser, args.address) == ("fig1", 0, True, "127.0.0.1")
    assert args.func.__name__ == "cmd_designer"


@pytest.mark.slow
def test_the_page_runs_in_a_notebook_kernel():
    """``ql.designer(scenario)`` displays in a cell, and its proof arrives while the kernel idles."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell("import quietloop as ql\n"
                                  "layout = ql.designer('table1_proposed_r5')\nlayout"),
        nbformat.v4.new_code_cell(
            "import asyncio\napp = layout.app\nfor _ in range(600):\n"
            "    if app.proofs:\n        break\n    await asyncio.sleep(0.1)\n"
            "print(app.verdict_parts['head'])\napp.close()"),
    ]
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    shown = nb.cells[0].outputs[-1]["data"]
    assert "application/vnd.holoviews_exec.v0+json" in shown  # a live Panel view
    printed = "".join(o.get("text", "") for o in nb.cells[1].outputs)
    assert printed.startswith("unstable (witness q3 = -0.926245"), printed
