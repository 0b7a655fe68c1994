"""The designer page in a real browser: headless Chromium (Debian's ``chromium``) driven by Playwright.

One walk through the page, as a user would: the server is started as ``quietloop designer
--no-browser --port 0``; the paper's r = 5 design loads and its proof says "unstable";
h = 0.0456 (past the certified h margin 0.04553, true m* about 1.0009) is typed in and the
proof says "robustly stable"; the page's verdict equals ``quietloop certify`` on the TOML it
exports; moving mu changes the band-gain panel; a bad value shows its error and the page goes
on working; a tune starts and is cancelled; the page's URL reopens the same design in a
second tab, which shares no state with the first; the exported TOML, uploaded there, reloads
the same state.  A second page (``page2``, shared by the other tests: issue 27 items 12-15,
then the sampled verdict) checks that the plots have units, fitting titles, the margin's dip
below 1 and a clipped u(t); that a change marks the results stale in the browser before the
server answers and a drag computes its end only; that the C files are withdrawn when h
changes; that a bad value leaves the slider's range sane; and, on the paper's r = 2 design,
that the sampled verdict beside the continuous one is ``certify_sampled``'s at Ts = h/10
(robustly stable) and h/2 (unstable).
Screenshots go to ``out/designer_*.png``.

``make test`` installs Chromium when it is missing; without it this test is skipped, saying so.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import quietloop as ql
from quietloop._lib._strict_json import dumps as strict_dumps
from quietloop.app import certify
from quietloop.deploy import certify_sampled
from quietloop.designer._compute import sampled_head

pytest.importorskip("panel")
playwright_api = pytest.importorskip("playwright.sync_api")

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "out"
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium")
                                        else None)
#: the flags that work on a machine without network access (without the background-networking
#: ones Chromium's own connections are refused and it stalls)
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage"]
#: how long a step may take (the first proof includes the worker's start)
WAIT = 60_000

if CHROMIUM is None:
    pytest.skip("Chromium not found (Debian package `chromium`; `make test` installs it)",
                allow_module_level=True)

#: the text of an element, shadow roots included (Panel renders each model in its own)
_TEXT = """e => {
  const text = n => {
    if (n.nodeType === 3) return n.textContent;
    if (n.nodeType !== 1 && n.nodeType !== 11) return '';
    if (n.tagName === 'STYLE' || n.tagName === 'SCRIPT') return '';
    let t = n.shadowRoot ? text(n.shadowRoot) : '';
    for (const c of n.childNodes) t += text(c);
    return t;
  };
  return text(e).replace(/\\s+/g, ' ').trim();
}"""


@pytest.fixture(scope="module")
def server():
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-c", "from quietloop.cli import main; raise SystemExit(main())",
                             "designer", "--no-browser", "--port", "0"], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url, seen = None, []
    deadline = time.monotonic() + 120
    while url is None and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        m = re.search(r"quietloop designer: serving \S+ on (http://127\.0\.0\.1:\d+/)", line)
        url = m.group(1) if m else None
    assert url, "the server printed no URL:\n" + "".join(seen)
    yield url
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:  # pragma: no cover
        proc.kill()


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


def text(page, css: str) -> str:
    return page.locator(css).first.evaluate(_TEXT)


def wait_text(page, css: str, pattern: str, timeout: float = WAIT) -> str:
    """Wait until the element's text matches ``pattern`` (a regex); return the text."""
    deadline = time.monotonic() + timeout / 1000
    last = ""
    while time.monotonic() < deadline:
        try:
            last = text(page, css)
        except playwright_api.Error:
            last = ""
        if re.search(pattern, last):
            return last
        page.wait_for_timeout(100)
    raise AssertionError(f"{css}: {pattern!r} not seen within {timeout / 1000:g} s; last text: {last!r}")


def set_field(page, css: str, value: str) -> None:
    """Type a value into the number or text field of the widget with class ``css``."""
    box = page.locator(f"{css} input:not([type=range]):not([type=file])").first
    box.fill(value)
    box.press("Enter")


def open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1500, "height": 1500}, accept_downloads=True)
    page.goto(url)
    page.wait_for_selector(".ql-verdict-head", timeout=WAIT)
    return page


def shot(page, name: str) -> Path:
    OUT.mkdir(exist_ok=True)
    path = OUT / f"designer_{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path


def test_the_designer_page_in_a_browser(server, browser, tmp_path):
    page = open_page(browser, server)
    # the paper's r = 5 design: the proof finds the witness
    head = wait_text(page, ".ql-verdict-head", r"unstable \(witness q3 = ")
    assert "h = 0.05," in text(page, ".ql-verdict-for")
    assert "r = 5" in text(page, ".ql-caption-margin")
    shot(page, "r5_unstable")

    # h = 0.0456: robustly stable, proved
    set_field(page, ".ql-p-h", "0.0456")
    wait_text(page, ".ql-caption-margin", r"h = 0\.0456,")
    head = wait_text(page, ".ql-verdict-head", r"robustly stable \(proof\)")
    line = text(page, ".ql-verdict-line")
    assert "h = 0.0456," in text(page, ".ql-verdict-for")
    assert re.search(r"m\* in \[1\.000\d+, 1\.00\d+\]", line), line
    assert "h=0.0456" in page.url
    shot(page, "h0456_robust")

    # the page's verdict is `quietloop certify` on the TOML the page exports
    with page.expect_download() as dl:
        page.locator(".ql-download-toml button").first.click()
    toml_path = tmp_path / "design.toml"
    dl.value.save_as(toml_path)
    scn = ql.load_scenario(toml_path)
    rep = certify({scn.name: scn})
    cert = rep.certificates[scn.name]
    assert cert.verdict == "robustly stable" and head.startswith(cert.verdict)
    assert line == cert.message
    assert f"  {line}" in rep.format().splitlines()
    with page.expect_download() as dl:
        page.locator(".ql-download-json button").first.click()
    exported = json.loads(Path(dl.value.path()).read_text())
    # the download is strict JSON (a missing upper end is null): so is the comparison
    ours = json.loads(strict_dumps(rep.to_dict()))["designs"][scn.name]
    theirs = exported["designs"][scn.name]
    for entry in (ours, theirs):
        entry["certificate"].pop("seconds")
    assert theirs == ours

    # mu moves the band gains
    before = text(page, ".ql-gains-table")
    set_field(page, ".ql-p-mu", "0.005")
    wait_text(page, ".ql-caption-gains", r"μ = 0\.005,")
    after = text(page, ".ql-gains-table")
    assert after != before

    # a bad value: the error names the key path, and the page keeps working
    set_field(page, ".ql-p-mu", "-1")
    err = wait_text(page, ".ql-error", r"controller\.filter\.mu")
    assert "must be a finite number > 0" in err
    assert re.search(r"stale", text(page, ".ql-caption-gains"))
    shot(page, "bad_input")
    set_field(page, ".ql-p-mu", "0.01")
    wait_text(page, ".ql-caption-gains", r"^band gains, float, computed for .*μ = 0\.01,")
    wait_text(page, ".ql-verdict-head", r"robustly stable \(proof\)")  # remembered, shown at once

    # a tune starts, shows its progress, and is cancelled
    page.locator(".ql-tune button").first.click()
    wait_text(page, ".ql-tune-status", r"tune running")
    page.locator(".ql-cancel button").first.click()
    wait_text(page, ".ql-tune-status", r"tune cancelled")
    wait_text(page, ".ql-verdict-head", r"robustly stable \(proof\)")

    # the page's URL reopens the same design in another tab (a shared link) ...
    link = page.url
    assert re.search(r"[?&]h=0\.0456(&|$)", link) and re.search(r"[?&]mu=0\.01(&|$)", link), link
    other = open_page(browser, link)
    wait_text(other, ".ql-verdict-head", r"robustly stable \(proof\)")
    assert text(other, ".ql-verdict-line") == line
    # ... and the two tabs share no state
    set_field(other, ".ql-p-mu", "0.02")
    wait_text(other, ".ql-caption-gains", r"μ = 0\.02,")
    assert "μ = 0.01," in text(page, ".ql-caption-gains")
    # the exported TOML, uploaded, reloads to the same state
    other.locator(".ql-upload input[type=file]").first.set_input_files(str(toml_path))
    wait_text(other, ".ql-caption-gains", r"μ = 0\.01,")
    wait_text(other, ".ql-verdict-head", r"robustly stable \(proof\)")
    assert text(other, ".ql-verdict-line") == line
    assert text(other, ".ql-caption-gains") == text(page, ".ql-caption-gains")
    for p in (page, other):
        p.close()


#: the page's Bokeh figures as the browser has them: title and its width in its own font, the
#: plot's outer width, the y-axis labels, the y range and the text annotations
_FIGURES = """() => {
  const out = [];
  for (const d of Bokeh.documents) {
    const ms = d._all_models ?? d.all_models;
    for (const m of (ms.values ? ms.values() : Object.values(ms))) {
      if (!(m.title && typeof m.title.text === 'string' && m.left && m.y_range)) continue;
      const c = document.createElement('canvas').getContext('2d');
      c.font = `${m.title.text_font_style} ${m.title.text_font_size} ${m.title.text_font}`;
      out.push({title: m.title.text, title_px: c.measureText(m.title.text).width, width: m.outer_width,
                ylabels: m.left.filter(a => 'axis_label' in a).map(a => a.axis_label),
                y0: m.y_range.start, y1: m.y_range.end,
                notes: m.center.filter(a => typeof a.text === 'string').map(a => a.text)});
    }
  }
  return out;
}"""
#: how many results of the page carry the stale mark, and the margin caption's text, read at once
_STALE = """() => {
  let found = 0, caption = '';
  const text = n => n.nodeType === 3 ? n.textContent : (n.nodeType !== 1 && n.nodeType !== 11) ||
    n.tagName === 'STYLE' ? '' : (n.shadowRoot ? text(n.shadowRoot) : '') +
    Array.from(n.childNodes, text).join('');
  const walk = r => { for (const el of r.querySelectorAll('*')) {
    if (el.classList.contains('ql-stale')) found += 1;
    if (el.classList.contains('ql-caption-margin')) caption = text(el);
    if (el.shadowRoot) walk(el.shadowRoot); } };
  walk(document);
  return [found, caption];
}"""
#: from now on, every 5 ms, note the first moment results are marked stale and the caption then
_WATCH = "() => { window.qlSeen = null; const read = " + _STALE + """;
  const id = setInterval(() => { const [n, c] = read(); if (n) { window.qlSeen = [n, c];
    clearInterval(id); } }, 5); }"""


def stale_count(page) -> int:
    return page.evaluate(_STALE)[0]


def handle_range(page, css: str) -> tuple[float, float]:
    """The slider's (start, end), as its handle's aria attributes say."""
    h = page.locator(f"{css} .noUi-handle").first
    return float(h.get_attribute("aria-valuemin")), float(h.get_attribute("aria-valuemax"))


@pytest.fixture(scope="module")
def page2(server, browser):
    """A second page of the paper's r = 5 design, shared by the tests of issue 27 (items 12-15)."""
    page = open_page(browser, server)
    wait_text(page, ".ql-verdict-head", r"unstable \(witness q3 = ")
    yield page
    page.close()


def test_the_plots_have_units_fitting_titles_the_dip_below_1_and_a_clipped_u(page2):
    page = page2
    # 15: every y-axis has its unit, the titles fit, the margin's axis reaches below m* = 1,
    # and u(t)'s start-up peak is clipped, its size stated in the plot
    figs = page.evaluate(_FIGURES)
    assert len(figs) == 5, figs
    for f in figs:
        assert all(re.search(r"\[.+\]", lab) for lab in f["ylabels"]), f  # a unit, in brackets
        assert f["title_px"] <= f["width"] - 60, f  # 60 px: the y-axis and its label
    margin = next(f for f in figs if f["title"].startswith("stability margin"))
    assert margin["y0"] < 0.9, margin  # r = 5's dip to m* = 0.93 is inside
    u = next(f for f in figs if f["title"].startswith("u(t)"))
    note = next((n for n in u["notes"] if n.startswith("peak |u|")), "")
    peak = re.match(r"peak \|u\| = (\S+) at t = \d\.\d{3} s, clipped$", note)
    assert peak and u["y1"] < float(peak.group(1)) / 5, u



def test_a_change_marks_the_results_stale_at_once_and_a_drag_computes_its_end_only(page2):
    page = page2
    # 13: a typed value marks the results stale in the browser before the server answers ...
    page.evaluate(_WATCH)
    set_field(page, ".ql-p-h", "0.0456")
    wait_text(page, ".ql-caption-margin", r"h = 0\.0456,")
    marked, caption = page.evaluate("() => window.qlSeen") or (0, "")
    assert marked >= 5 and "h = 0.05," in caption, (marked, caption)  # marked before the answer
    wait_text(page, ".ql-caption-margin", r"h = 0\.0456,")
    deadline = time.monotonic() + 10
    while stale_count(page) and time.monotonic() < deadline:
        page.wait_for_timeout(50)
    assert stale_count(page) == 0  # ... and the mark goes once the page is recomputed
    # ... and a drag computes its end only, not each step on the way
    box = page.locator(".ql-p-h .noUi-handle").first.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    seen, marked = set(), 0
    for i in range(1, 13):
        page.mouse.move(x + 3 * i, y)
        page.wait_for_timeout(120)
        seen.add(re.search(r"h = ([^,]+),", text(page, ".ql-caption-margin")).group(1))
        marked = max(marked, stale_count(page))
    page.mouse.up()
    assert seen == {"0.0456"} and marked >= 5, (seen, marked)
    final = wait_text(page, ".ql-caption-margin", r"h = (?!0\.0456,)[^,]+,")
    h_end = re.search(r"h = ([^,]+),", final).group(1)
    # 15: no float noise in what the page writes (the drag's end is a multiple of the step)
    assert re.fullmatch(r"0\.0\d{1,4}", h_end), final
    assert not re.search(r"\d{9,}", text(page, ".ql-verdict") + final + page.url), final
    shot(page, "after_drag")



def test_the_c_files_are_withdrawn_when_an_input_changes(page2):
    page = page2
    # 12: the C files built for h = 0.0456 are withdrawn when h changes
    set_field(page, ".ql-p-h", "0.0456")
    wait_text(page, ".ql-caption-margin", r"h = 0\.0456,")
    set_field(page, ".ql-ts", "0.00456")
    page.locator(".ql-c-build button").first.click()
    wait_text(page, ".ql-export-status", r"C files of .*h = 0\.0456,")
    download = page.locator(".ql-download-c button").first
    assert download.is_enabled()
    set_field(page, ".ql-p-h", "0.0912")
    wait_text(page, ".ql-caption-margin", r"h = 0\.0912,")
    wait_text(page, ".ql-export-status", r"withdrawn")
    assert download.is_disabled()



def test_a_bad_value_leaves_the_sliders_range_sane(page2):
    page = page2
    # 14: a rejected h, then a good one: the slider has its range back
    set_field(page, ".ql-p-h", "0.0456")
    wait_text(page, ".ql-caption-margin", r"^m\*.*h = 0\.0456,")
    start, end = handle_range(page, ".ql-p-h")
    set_field(page, ".ql-p-h", "-1")
    wait_text(page, ".ql-error", r"controller\.estimator\.h")
    set_field(page, ".ql-p-h", "0.0456")
    wait_text(page, ".ql-caption-margin", r"^m\*.*h = 0\.0456,")
    assert handle_range(page, ".ql-p-h") == (start, end) and start >= 0
    assert page.locator(".ql-p-h input:not([type=range])").first.input_value() == "0.0456"
    # ... and alpha = 1e9 (accepted: unstable), then 7: not a slider from 0 to 4e9
    set_field(page, ".ql-p-alpha", "1e9")
    wait_text(page, ".ql-caption-margin", r"α = 1e\+09,")
    set_field(page, ".ql-p-alpha", "7")
    wait_text(page, ".ql-caption-margin", r"α = 7,")
    assert handle_range(page, ".ql-p-alpha")[1] <= 100
    shot(page, "ranges_restored")


def test_the_sampled_verdict_beside_the_continuous_one_is_certify_sampled(page2, tmp_path):
    page = page2
    # the paper's r = 2 design (robustly stable), sampled at Ts = h/10 and at h/2
    set_field(page, ".ql-p-h", "0.05")
    wait_text(page, ".ql-caption-margin", r"h = 0\.05,")
    set_field(page, ".ql-p-r", "2")
    wait_text(page, ".ql-caption-margin", r"r = 2,")
    wait_text(page, ".ql-verdict-head", r"robustly stable \(proof\)")
    # the API on the TOML the page exports: what the page must say
    with page.expect_download() as dl:
        page.locator(".ql-download-toml button").first.click()
    toml_path = tmp_path / "r2.toml"
    dl.value.save_as(toml_path)
    scn = ql.load_scenario(toml_path)
    assert scn.law.filter.r == 2 and scn.law.estimator.h == 0.05
    certs = {ts: certify_sampled(scn.box, scn.law, ts, "double", margin=False) for ts in (0.005, 0.025)}
    assert (certs[0.005].verdict, certs[0.025].verdict) == ("robustly stable", "unstable")

    set_field(page, ".ql-ts", "0.005")
    head = wait_text(page, ".ql-sampled-head", r"Ts = 0\.005 s \(double\): robustly stable")
    assert head == sampled_head(certs[0.005])
    assert "r = 2," in text(page, ".ql-sampled-for")
    page.locator(".ql-verdict").first.scroll_into_view_if_needed()  # the field had the focus
    shot(page, "r2_sampled_stable")
    # h/2: the pane is marked stale in the browser, then says what certify_sampled proved
    page.evaluate(_WATCH)
    set_field(page, ".ql-ts", "0.025")
    head = wait_text(page, ".ql-sampled-head", r"Ts = 0\.025 s \(double\): unstable")
    assert head == sampled_head(certs[0.025])
    assert (page.evaluate("() => window.qlSeen") or (0, ""))[0] >= 1  # marked before the answer
    assert text(page, ".ql-verdict-head") == "robustly stable (proof)"  # the continuous loop's
    page.locator(".ql-verdict").first.scroll_into_view_if_needed()  # the field had the focus
    shot(page, "r2_sampled_unstable")
