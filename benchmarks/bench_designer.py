"""Slider to float panels: how long the designer page takes to show a moved design.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_designer.py``).  The paper's
r = 5 design (the page's default, t_final = 20 s); each move sets h or mu to a new value (a
new law each time, so nothing is reused from the move before), alternating around the
design.  Two figures:

* **server**: from the slider's value change (``widget.value = v``, what Panel does when the
  browser sends the move) until the page's float panels are updated: the input parsed and
  validated (the scenario loader), the float certificate (m* with its witness), the m*(omega)
  curve, the value set, the band-gain curves nominal and worst over the box, the two 20 s
  simulations (nominal and the witness's box corner), the Bokeh sources and every caption.
  Wall time (median and 90th percentile) and the process's CPU time, and each part's median.
* **browser** (when Chromium and Playwright are installed): from typing the value into the
  page's h field and pressing Enter until the margin panel's caption names it (the caption
  is the last thing a change updates): websocket, server, websocket and the browser's own
  redraw, in headless Chromium on this machine.  Each move waits for the previous one's
  proof, the page's background job, to finish, so that the figure is that of the float panels.
  The same is measured on a page that only echoes the typed number: the floor of the browser,
  the websocket and Panel on this machine.

Both run on this machine as it is (the load average is printed: the machine may be shared).
Writes ``benchmarks/designer_results.json``.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
MOVES = 30
TARGET_MS = 150.0


def _moves(n: int) -> list[tuple[str, float]]:
    """``n`` slider moves: h and mu in turn, each to a value it has not had."""
    out = []
    for i in range(n):
        k = (i // 2 + 1) * (1 if i % 4 < 2 else -1)
        out.append(("h", round(0.05 + 0.0001 * k, 6)) if i % 2 == 0 else
                   ("mu", round(0.01 + 0.00002 * k, 7)))
    return out


def _stats(values: list[float]) -> dict[str, float]:
    values = sorted(values)
    return {"median_ms": 1e3 * statistics.median(values),
            "p90_ms": 1e3 * values[min(len(values) - 1, int(0.9 * len(values)))],
            "min_ms": 1e3 * values[0], "n": len(values)}


def server_side(moves: int = MOVES) -> dict:
    """Time the slider path of a :class:`DesignerApp` without a browser."""
    from threadpoolctl import threadpool_limits

    from quietloop.designer import load_state
    from quietloop.designer._app import DesignerApp

    with threadpool_limits(1):
        app = DesignerApp(load_state(), worker=False, periodic=False)
        app.set_value("h", 0.05005)  # warm (a value no move uses): compiled code loaded
        wall, cpu, parts = [], [], {}
        for name, value in _moves(moves):
            widget = app._widgets[name, None]
            t0, c0 = time.perf_counter(), time.process_time()
            widget.value = value  # the watcher refreshes the float panels, as a slider move does
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            assert app.state.get(name) == value and not app._errors, app._errors
            for k, v in app.panels.seconds.items():
                parts.setdefault(k, []).append(v)
        app.close()
    out = {"wall": _stats(wall), "cpu": _stats(cpu),
           "parts_median_ms": {k: 1e3 * statistics.median(v) for k, v in parts.items()}}
    return out


def _browser():
    """``(sync_playwright, path of chromium)``, or None where Playwright or Chromium is missing."""
    chromium = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium")
                                            else None)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    return None if chromium is None else (sync_playwright, chromium)


def browser_side(moves: int = 12) -> dict | None:
    """Time typing h into the served page until its margin caption names the new value."""
    found = _browser()
    if found is None:
        return None
    sync_playwright, chromium = found
    sys.path.insert(0, str(HERE.parent / "tests"))
    from quietloop.designer import serve
    from test_designer_browser import _TEXT, FLAGS

    server = serve(port=0, open_browser=False, start=False, announce=lambda _line: None)
    threading.Thread(target=server.io_loop.start, daemon=True).start()
    url = f"http://127.0.0.1:{server.port}/"
    times = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=FLAGS)
            page = browser.new_page(viewport={"width": 1500, "height": 1400})
            page.goto(url)
            page.wait_for_selector(".ql-caption-margin", timeout=120_000)
            box = page.locator(".ql-p-h input:not([type=range])").first
            values = [v for n, v in _moves(2 * moves + 2) if n == "h"]
            for i, value in enumerate(values):
                box.fill(str(value))
                t0 = time.perf_counter()
                box.press("Enter")
                page.locator(".ql-caption-margin").first.evaluate(
                    "(e, want) => new Promise(done => { const text = " + _TEXT + ";"
                    " const check = () => text(e).includes(want) ? done() : "
                    "requestAnimationFrame(check); check(); })", f"h = {value},")
                if i >= 2:  # the first moves warm the page
                    times.append(time.perf_counter() - t0)
                # the next move waits for this one's proof (the page's background job), as a
                # person looking at the panels would: the figure is the float panels alone
                page.locator(".ql-verdict").first.evaluate(
                    "(e, want) => new Promise((done, fail) => { const text = " + _TEXT + ";"
                    " const t0 = Date.now(); const check = () => { const t = text(e);"
                    " if (t.includes('rigorous certificate') && t.includes(want)) done();"
                    " else if (Date.now() - t0 > 60000) fail(new Error('no proof: ' + t));"
                    " else setTimeout(check, 50); }; check(); })", f"h = {value},")
                page.wait_for_timeout(200)
            browser.close()
    finally:
        server.stop()
        server.io_loop.add_callback(server.io_loop.stop)  # the next server starts it again
        time.sleep(0.5)
    return _stats(times)


def echo_baseline(moves: int = 8) -> dict | None:
    """The same measurement on a page that only echoes the typed number: the floor of this
    machine's browser, websocket and Panel, for comparison."""
    found = _browser()
    if found is None:
        return None
    sync_playwright, chromium = found
    import panel as pn

    sys.path.insert(0, str(HERE.parent / "tests"))
    from test_designer_browser import _TEXT, FLAGS

    def page():
        field = pn.widgets.FloatInput(value=0.05, css_classes=["echo-in"])
        out = pn.pane.HTML("v = 0.05", css_classes=["echo-out"])
        field.param.watch(lambda e: setattr(out, "object", f"v = {e.new}"), "value")
        return pn.Column(field, out)

    server = pn.serve({"/": page}, port=0, address="127.0.0.1", show=False, start=False)
    server.start()
    threading.Thread(target=server.io_loop.start, daemon=True).start()
    times = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=FLAGS)
            page_ = browser.new_page()
            page_.goto(f"http://127.0.0.1:{server.port}/")
            page_.wait_for_selector(".echo-out", timeout=60_000)
            box = page_.locator(".echo-in input").first
            for i in range(moves + 2):
                value = round(0.06 + 0.01 * i, 3)
                box.fill(str(value))
                page_.wait_for_timeout(300)
                t0 = time.perf_counter()
                box.press("Enter")
                page_.locator(".echo-out").first.evaluate(
                    "(e, want) => new Promise(done => { const text = " + _TEXT + ";"
                    " const check = () => text(e).includes(want) ? done() : "
                    "requestAnimationFrame(check); check(); })", f"v = {value}")
                if i >= 2:
                    times.append(time.perf_counter() - t0)
            browser.close()
    finally:
        server.stop()
        server.io_loop.add_callback(server.io_loop.stop)  # the next server starts it again
        time.sleep(0.5)
    return _stats(times)


def main() -> dict:
    load_before = os.getloadavg()
    server = server_side()
    browser = browser_side()
    echo = echo_baseline()
    load_after = os.getloadavg()
    results = {"design": "table1_proposed_r5 (t_final 20 s)", "target_ms": TARGET_MS,
               "server": server, "browser": browser, "browser_echo_page": echo,
               "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                           "load_average_before": load_before, "load_average_after": load_after}}
    (HERE / "designer_results.json").write_text(json.dumps(results, indent=2))
    s = server["wall"]
    print(f"designer, slider -> float panels (paper's r = 5 design, {s['n']} moves, "
          f"load average {load_before[0]:.1f}):")
    print(f"  server: median {s['median_ms']:.0f} ms, p90 {s['p90_ms']:.0f} ms wall; "
          f"CPU median {server['cpu']['median_ms']:.0f} ms (target {TARGET_MS:.0f} ms)")
    print("  parts (median): " + ", ".join(f"{k} {v:.0f} ms" for k, v in server["parts_median_ms"].items()))
    if browser is not None:
        print(f"  browser end to end (type h, Enter, until the margin caption shows it): median "
              f"{browser['median_ms']:.0f} ms, p90 {browser['p90_ms']:.0f} ms ({browser['n']} moves)")
        if echo is not None:
            print(f"  ... the same on a page that only echoes the number (this machine's floor): "
                  f"median {echo['median_ms']:.0f} ms, p90 {echo['p90_ms']:.0f} ms")
    else:
        print("  browser: skipped (needs Chromium and Playwright)")
    return results


if __name__ == "__main__":
    main()
