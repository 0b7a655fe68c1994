"""The designer page (Panel): inputs, live float panels, the background proofs, tune and export.

One :class:`DesignerApp` per browser session (or notebook cell): its own
:class:`~quietloop.designer._state.DesignState`, figures and worker process, so that two
tabs share nothing.  On every change of an input the float panels are recomputed at once
(:func:`~quietloop.designer._compute.float_panels`) and every panel says which parameter
values it shows; once the inputs rest for :attr:`DesignerApp.debounce` seconds the rigorous
certificate runs in the session's worker and, if the design has not changed meanwhile,
replaces the estimate with its verdict; then the same worker proves the sampled loop that the
C files close at the export card's Ts (:mod:`~quietloop.designer._sampled`), shown beside it.
Input errors are shown on the page with the loader's key path; nothing an input does stops the
server.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import panel as pn

from .._errors import QuietloopError
from ._compute import FloatPanels, float_panels, save_every, verdict_head
from ._export import ExportCard
from ._jobs import SessionWorker
from ._params import Parameter, parse_value
from ._plots import Figures
from ._sampled import SAMPLED_CLASS, SampledVerdict
from ._stale import RESULT_CLASS, RESULT_CSS, Freshness, mark_on_change
from ._state import DesignState
from ._views import TABLE_CSS, Text, caption_html, esc, gain_table_html, verdict_html
from ._widgets import SliderField, parameter_widgets, text_area

__all__ = ["DesignerApp"]

#: how many proofs a session remembers (moving back to a proved design shows it at once)
_PROOF_CACHE = 32


class DesignerApp:
    """The page of one session.

    Parameters
    ----------
    state : DesignState
        The design to start from (used as is: pass a copy to share a base).
    query : mapping, optional
        URL query parameters to apply first (``{"h": ["0.0456"]}``); errors are shown.
    worker : bool, optional
        Run the proof and the tuner in a worker process (default); False: never (tests of
        the float panels, the benchmark).
    periodic : bool, optional
        Poll the worker from a Panel periodic callback (default); False: call :meth:`tick`.
    debounce : float, optional
        Seconds the inputs must rest before the proof starts.
    """

    def __init__(self, state: DesignState, *, query: Mapping[str, Any] | None = None,
                 worker: bool = True, periodic: bool = True, debounce: float = 0.7) -> None:
        self.state = state
        self.debounce = float(debounce)
        self.worker = SessionWorker() if worker else None
        self.proofs: OrderedDict[str, dict] = OrderedDict()
        self.gains: dict[str, dict[str, dict]] = {}
        self.panels: FloatPanels | None = None
        self.panels_key = ""
        self.panels_label = ""
        self.last_update_seconds = math.nan
        self._changed = time.monotonic()
        self._text_errors: dict[str, str] = {}
        self._query_notes: list[str] = []
        self._errors: list[str] = []
        self._last_query = ""
        self._tune_note = ""
        self._widgets: dict[tuple[str, int | None], Any] = {}
        self._job_meta: dict[int, dict[str, Any]] = {}
        self._build()
        if query:
            errors = self.state.apply_query(query)
            self._rebuild_inputs()
            self._query_notes = errors  # shown, but the rest of the query and the page work
        if self.worker is not None:
            self.worker.start()
        self.refresh()
        self._periodic = None
        if periodic:
            self._periodic = pn.state.add_periodic_callback(self.tick, period=200)
            doc = pn.state.curdoc
            if doc is not None and doc.session_context is not None:
                pn.state.on_session_destroyed(lambda _ctx: self.close())

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        #: the verdict's parts as plain text: head, line (certify's message), report (its other
        #: lines), for (what it was computed for), and its colour
        self.verdict_parts: dict[str, str] = {}
        self.verdict = Text(css="ql-verdict", stylesheets=RESULT_CSS)
        self.verdict.pane.css_classes = [*self.verdict.pane.css_classes, RESULT_CLASS]
        self.fresh = Freshness()
        self.sampled = SampledVerdict()
        self.error = pn.pane.Alert("", alert_type="danger", visible=False, css_classes=["ql-error"],
                                   sizing_mode="stretch_width")
        self.captions = {k: Text(css=f"ql-caption-{k}") for k in ("margin", "value", "gains", "time")}
        self.gain_table = Text(css="ql-gains-table", stylesheets=TABLE_CSS)
        self.prove_gains = pn.widgets.Checkbox(label="also prove the band gains over the box (as "
                                               "quietloop certify --band; about 1 s per output)",
                                               value=False, css_classes=["ql-prove-gains"])
        self.prove_gains.param.watch(lambda _e: self._show_gains(), "value")
        self.inputs = pn.Column(sizing_mode="stretch_width")
        self.plant_text = text_area("plant, box, parameters and signals (TOML)", "ql-plant-text",
                                    height=260)
        self.plant_apply = pn.widgets.Button(label="apply the plant text", color="primary",
                                             css_classes=["ql-plant-apply"])
        self.plant_apply.on_click(lambda _e: self._apply_plant_text())
        mark_on_change(self.plant_apply, prop="clicks")
        self.upload = pn.widgets.FileInput(accept=".toml", css_classes=["ql-upload"])
        mark_on_change(self.upload)
        self.upload.param.watch(self._on_upload, "value")
        self._build_tune()
        self._build_export()
        self.figure_row = pn.Column(sizing_mode="stretch_width")
        self._rebuild_inputs()
        self._rebuild_figures()

    def _build_tune(self) -> None:
        self.design_text = text_area("[design] table (the spec quietloop tune reads)",
                                     "ql-design-text", height=300)
        self.design_text.param.watch(lambda e: self._on_design_text(e.new), "value")
        self.tune_button = pn.widgets.Button(label="tune", color="success",
                                             css_classes=["ql-tune"])
        self.cancel_button = pn.widgets.Button(label="cancel", color="danger", disabled=True,
                                               css_classes=["ql-cancel"])
        self.tune_button.on_click(lambda _e: self.start_tune())
        self.cancel_button.on_click(lambda _e: self.cancel_tune())
        self.progress = pn.indicators.Progress(value=0, max=1, active=False, visible=False,
                                               sizing_mode="stretch_width", css_classes=["ql-progress"])
        self.tune_status = Text("no tune run yet", css="ql-tune-status")
        self.tune_summary = pn.pane.Markdown("", visible=False, styles={"font-family": "monospace",
                                                                         "font-size": "0.8em"})

    def _build_export(self) -> None:
        self.export = ExportCard(lambda: self.state, self._certificate_json)
        # the card's widgets, by the names the page has always had
        self.download_toml, self.download_json = self.export.download_toml, self.export.download_json
        self.ts, self.download_c, self.export_status = (self.export.ts, self.export.download_c,
                                                        self.export.status)
        self.ts.param.watch(lambda _e: self._on_ts(), "value")
        mark_on_change(self.ts, only=SAMPLED_CLASS)  # Ts changes the sampled verdict alone

    def _rebuild_inputs(self) -> None:
        """The input widgets of the current state (after an upload, a tune, a query)."""
        self._widgets = {}
        for p in self.state.parameters:
            for w, index in parameter_widgets(p, self.state.get(p.name)):
                w.param.watch(lambda e, p=p, index=index: self._on_input(p, index, e.new), "value")
                self._widgets[p.name, index] = w
        self.inputs.objects = list(self._widgets.values())
        self.plant_text.value = self.state.plant_text()
        self._set_design_text()
        self.export.default_ts(self.state)

    def _set_design_text(self) -> None:
        self._own_design_text = self.state.design_text()
        self.design_text.value = self._own_design_text

    def _rebuild_figures(self) -> None:
        try:
            gamma = self.state.scenario().plant.gamma
        except QuietloopError:
            gamma = len(self.state.get("D") or [0])
        outputs = [f"e{i}" for i in range(gamma)] + ["u"]
        if getattr(self, "figures", None) is not None and self.figures.outputs == outputs:
            return
        self.figures = f = Figures(outputs)

        def card(title: str, key: str, *objs: Any) -> pn.Card:
            return pn.Card(self.captions[key].pane, *objs, title=title, sizing_mode="stretch_width",
                           collapsible=False, css_classes=[f"ql-card-{key}", RESULT_CLASS],
                           stylesheets=RESULT_CSS)

        def plot(fig: Any) -> pn.pane.Bokeh:
            return pn.pane.Bokeh(fig, sizing_mode="stretch_width")

        self.figure_row.objects = [
            pn.Row(card("Margin over the box", "margin", plot(f.margin)),
                   card("Value set", "value", plot(f.value)), sizing_mode="stretch_width"),
            pn.Row(card("Noise band gains", "gains", plot(f.gains), self.gain_table.pane,
                        self.prove_gains),
                   card("Time response", "time", plot(f.z), plot(f.u)), sizing_mode="stretch_width"),
        ]

    @property
    def sidebar(self) -> pn.Column:
        """The inputs: scenario upload, design parameters, the plant editor."""
        return pn.Column(
            "### Scenario", self.upload,
            "### Design parameters", self.inputs,
            pn.Card(self.plant_text, self.plant_apply, title="plant, box and signals",
                    collapsed=True, sizing_mode="stretch_width"),
            sizing_mode="stretch_width")

    @property
    def main(self) -> pn.Column:
        """The verdict, the live panels, tune and export."""
        tune = pn.Card(self.design_text, pn.Row(self.tune_button, self.cancel_button), self.progress,
                       self.tune_status.pane, self.tune_summary, title="Tune (quietloop tune)",
                       sizing_mode="stretch_width", css_classes=["ql-card-tune"])
        return pn.Column(self.verdict.pane, self.sampled.pane.pane, self.fresh.widget, self.error,
                         self.figure_row,
                         pn.Row(tune, self.export.card, sizing_mode="stretch_width"),
                         sizing_mode="stretch_width")

    @property
    def layout(self) -> pn.Row:
        """Sidebar and main side by side (what a notebook shows)."""
        return pn.Row(pn.Column(self.sidebar, width=340), self.main, sizing_mode="stretch_width")

    def page(self) -> Any:
        """The served page: a Bootstrap template with the inputs in its sidebar."""
        name = self.state.data.get("name", "")
        return pn.template.BootstrapTemplate(title=f"quietloop designer: {name}", sidebar=[self.sidebar],
                                             main=[self.main], sidebar_width=360,
                                             header_background="#2f4f6f")

    # ------------------------------------------------------------------ inputs
    def _on_input(self, p: Parameter, index: int | None, value: Any) -> None:
        key = f"{p.name}[{index}]" if index is not None else p.name
        self._text_errors.pop(key, None)
        self._query_notes = []  # said once; the inputs now show what applies
        try:
            if index is None:
                self.state.set(p.name, value)
            else:
                current = self.state.get(p.name)
                current = list(current) if isinstance(current, list) else [current]
                current[index] = value
                self.state.set(p.name, current)
        except QuietloopError as exc:
            self._text_errors[key] = str(exc)
        self.refresh()

    def set_value(self, name: str, value: Any) -> None:
        """Set a design parameter as the page's field would (for notebooks, tests, benchmarks).

        Parameters
        ----------
        name : str
            A parameter of :attr:`DesignState.parameters`.
        value : object
            Its value or text.
        """
        p = self.state.parameter(name)
        widget = self._widgets.get((name, None))
        if widget is not None and not isinstance(widget, pn.widgets.TextInput):
            widget.value = parse_value(p, value)  # the widget's watcher refreshes, as a slider move
            return
        self._on_input(p, None, value)
        self._rebuild_inputs()

    def _apply_plant_text(self) -> None:
        self._text_errors.pop("plant text", None)
        try:
            self.state.set_plant_text(self.plant_text.value)
        except QuietloopError as exc:
            self._text_errors["plant text"] = str(exc)
        self._rebuild_figures()
        self.refresh()

    def _on_design_text(self, text: str) -> None:
        if text == getattr(self, "_own_design_text", None):
            return
        try:
            self.state.set_design_text(text)
            self._own_design_text = text
            self._tune_note = ""
            if self._widgets.get(("band", 0)) is not None and \
                    self._widgets["band", 0].value != (self.state.get("band") or [None])[0]:
                self._rebuild_inputs()
            elif self._widgets.get(("band", 1)) is not None and \
                    self._widgets["band", 1].value != (self.state.get("band") or [None, None])[1]:
                self._rebuild_inputs()
            self.refresh()
        except QuietloopError as exc:
            self._tune_note = f"the [design] text is not used: {exc}"
        self._show_tune_status()

    def _on_upload(self, event: Any) -> None:
        if not event.new:
            return
        name = self.upload.filename or "upload.toml"
        try:
            text = bytes(event.new).decode("utf-8")
            state = DesignState.from_toml(text, source=name)
        except UnicodeDecodeError as exc:
            self._text_errors["upload"] = f"{name}: is not UTF-8 text ({exc}). Fix: upload a TOML file."
        except QuietloopError as exc:
            self._text_errors["upload"] = str(exc)
        else:
            self._text_errors.clear()
            self._query_notes = []
            self.state = state
            self.ts.value = None
            self._rebuild_inputs()
            self._rebuild_figures()
        self.refresh()

    # ------------------------------------------------------------------ the live panels
    def refresh(self) -> None:
        """Recompute the float panels for the current input, or show why it cannot be.

        Every change of the page is sent to the browser in one message when it is done.
        """
        with pn.io.hold():
            self._refresh()
        self.fresh.bump()  # in a message after the results': the browser takes its stale mark off

    def _settle_sliders(self, good: bool) -> None:
        """The sliders at the values the page has (or, after a rejected value, where they were)."""
        for (name, index), w in self._widgets.items():
            if isinstance(w, SliderField):
                v = self.state.get(name)
                w.settle(v[index] if index is not None and isinstance(v, list) else v, good)

    def _refresh(self) -> None:
        self._changed = time.monotonic()
        self.export.check_c()
        errors = list(self._text_errors.values())
        scn = band = None
        if not errors:
            try:
                scn, band = self.state.scenario(), self.state.band()
            except QuietloopError as exc:
                errors.append(str(exc))
        self._errors = errors
        self.sampled.set_inputs(self.state, scn, self.ts.value)
        self.download_toml.disabled = bool(errors)
        if errors:
            self.error.alert_type = "danger"
            self.error.object = "**Input error** (nothing is computed until it is fixed):\n\n" + \
                "\n\n".join(f"`{e}`" for e in errors)
            self.error.visible = True
            self._show_captions()
            self._show_verdict()
            return
        self.error.alert_type = "danger"
        self.error.visible = bool(self._query_notes)
        if self._query_notes:
            self.error.alert_type = "warning"
            self.error.object = "**Not applied** (the rest is):\n\n" + \
                "\n\n".join(f"`{e}`" for e in self._query_notes)
        t0 = time.perf_counter()
        every = save_every(scn.t_final, self.panels.dt) if self.panels is not None else 1
        try:
            panels = float_panels(scn, band, every=every)
        except Exception as exc:  # the page says so and keeps serving
            self._errors = [f"the float panels failed: {type(exc).__name__}: {exc}"]
            self.error.alert_type = "danger"
            self.error.object = f"**Error**: `{self._errors[0]}`"
            self.error.visible = True
            self._show_verdict()
            return
        self.figures.update(panels)
        self._settle_sliders(True)
        self.panels, self.panels_key = panels, self.state.key()
        self.panels_label = self.state.label("band", "t_final")
        self.download_toml.filename = f"{scn.name}.toml"
        self._show_gains()
        self._show_verdict()
        self._show_captions()
        self.last_update_seconds = time.perf_counter() - t0

    def _show_captions(self) -> None:
        stale = self.panels_key != self.state.key() or bool(self._errors)
        for key, pane in self.captions.items():
            pane.object = caption_html(key, self.panels_label, self.panels, stale)

    def _show_gains(self) -> None:
        if self.panels is None:
            return
        proved = (self.gains.get(self._gain_key()) or {}).get("gains", {})
        verdict = (self.proofs.get(self.state.key("loop")) or {}).get("verdict")
        self.gain_table.object = gain_table_html(self.panels, proved, verdict, self.prove_gains.value)

    def _show_verdict(self) -> None:
        proof = self.proofs.get(self.state.key("loop")) if not self._errors else None
        if proof is not None:
            colour = {"robustly stable": "proof-ok", "unstable": "proof-bad"}.get(proof["verdict"],
                                                                                 "proof-unknown")
            parts = {"head": proof["head"], "line": proof["message"],
                     "report": "\n".join(ln for ln in proof.get("report", []) if ln != proof["message"]),
                     "for": f"rigorous certificate (as quietloop certify), computed for "
                            f"{proof['label']} in {proof['seconds']:.2f} s"}
        elif self._errors:
            colour = "error"
            parts = {"head": "input error: no verdict for the current input", "line": "", "report": "",
                     "for": f"the panels below are stale: computed for {self.panels_label or '—'}"}
        else:
            colour = "estimate"
            est = self.panels.estimate if self.panels is not None else None
            notes = self.panels.errors if self.panels is not None else []
            parts = {"head": verdict_head(est) if est is not None else "no certificate",
                     "line": est.message if est is not None else
                     "; ".join(e for e in notes if e.startswith("certificate")),
                     "report": "", "for": f"float estimate for {self.panels_label}; proof: "
                                          f"{self._proof_status()}"}
        self.download_json.disabled = proof is None or proof.get("json") is None
        self.verdict_parts = {**parts, "colour": colour}
        self.verdict.object = verdict_html(self.verdict_parts)
        self._show_sampled()

    def _proof_status(self) -> str:
        job = self.worker.job if self.worker is not None else None
        if self.worker is None:
            return "off (no worker)"
        if job is not None and job.name == "tune":
            return "waits for the tune to finish (or cancel it)"
        if job is not None and job.name == "proof" and job.key == self.state.key("loop"):
            return "running"
        return f"pending (starts when the inputs rest {self.debounce:g} s)"

    # ------------------------------------------------------------------ the sampled loop
    def _on_ts(self) -> None:
        """The Ts field changed: the sampled verdict for it (in one message), then the mark off."""
        with pn.io.hold():
            self.sampled.set_inputs(self.state, None if self._errors else self.state.scenario(),
                                    self.ts.value)
            self._show_sampled()
        self.fresh.bump()

    def _show_sampled(self) -> None:
        proved = self.proofs.get(self.state.key("loop")) is not None
        self.sampled.show(bool(self._errors), self.sampled.status(self.worker, proved, self.debounce))

    # ------------------------------------------------------------------ background jobs
    def _gain_key(self) -> str:
        return self.state.key("loop", "band")

    def tick(self) -> None:
        """Poll the worker, start the proof when the inputs rest, keep the URL current."""
        if self.worker is None:
            return
        with pn.io.hold():
            self._tick()

    def _tick(self) -> None:
        for msg in self.worker.poll():
            self._handle(msg)
        idle = time.monotonic() - self._changed
        if not self._errors and idle >= self.debounce:
            self._maybe_prove()
            self.sampled.maybe_start(self.worker, self.state,
                                     self.proofs.get(self.state.key("loop")) is not None)
            query = self.state.query()
            if query != self._last_query and pn.state.location is not None:
                self._last_query = query
                pn.state.location.search = "?" + query
        if self.worker.job is not None and self.worker.job.name == "tune":
            self._show_tune_status()
        if self.proofs.get(self.state.key("loop")) is None and not self._errors:
            self._show_verdict()
        elif self.sampled.pending:
            self._show_sampled()

    def _maybe_prove(self) -> None:
        loop = self.state.key("loop")
        job = self.worker.job
        proof = self.proofs.get(loop)
        need_gains = (self.prove_gains.value and proof is not None
                      and proof["verdict"] == "robustly stable" and self._gain_key() not in self.gains)
        if proof is not None and not need_gains:
            return
        if job is not None:
            if job.name == "proof" and job.key != loop and time.monotonic() - job.started > 3.0:
                self.worker.cancel()  # a stale proof that takes long: not worth waiting for
            else:
                return
        band = self.state.band()
        job = self.worker.submit("proof", loop, self.state.data, self.state.source, band,
                                 not need_gains, self.prove_gains.value)
        self._job_meta[job.id] = {"gain_key": self._gain_key(), "label": self.state.label()}
        if self.prove_gains.value:
            self.gains.setdefault(self._gain_key(), {})  # asked once per design and band

    def _handle(self, msg: Any) -> None:
        job, kind, payload = msg.job, msg.kind, msg.payload
        if job.name == "sampled":
            self.sampled.handle(msg)
            self._show_sampled()
            return
        if job.name == "proof":
            meta = self._job_meta.get(job.id, {"gain_key": "", "label": "?"})
            if kind in ("done", "error"):
                self._job_meta.pop(job.id, None)
            if kind == "proof":
                payload["label"] = meta["label"]
                self.proofs[job.key] = payload
                self.proofs.move_to_end(job.key)
                while len(self.proofs) > _PROOF_CACHE:
                    self.proofs.popitem(last=False)
            elif kind == "gains":
                self.gains[meta["gain_key"]] = payload
            elif kind == "error":
                self.proofs[job.key] = {"verdict": "error", "head": "the proof failed",
                                        "message": payload, "label": meta["label"],
                                        "seconds": time.monotonic() - job.started, "json": None}
            if job.key == self.state.key("loop"):
                self._show_verdict()
                self._show_gains()
            return
        if kind == "progress":
            self.progress.max = max(int(payload["total"]), 1)
            self.progress.value = min(int(payload["done"]), self.progress.max)
        elif kind == "tuned":
            self.state.set_controller(payload["controller"])
            self._tune_note = (f"tune {payload['status']} in {payload['seconds']:.1f} s; the tuned "
                               "design is loaded into the inputs")
            self.tune_summary.object = "```\n" + payload["summary"] + "\n```"
            self.tune_summary.visible = True
            self._rebuild_inputs()
            self.refresh()
        elif kind == "error":
            self._tune_note = f"tune failed: {payload}"
        if kind in ("done", "error"):
            self._tune_finished()

    # ------------------------------------------------------------------ tune
    def start_tune(self) -> None:
        """Start ``quietloop tune`` on the current design and its ``[design]`` table."""
        if self.worker is None:
            return
        try:
            self.state.design_spec()
        except QuietloopError as exc:
            self._tune_note = f"cannot tune: {exc}"
            self._show_tune_status()
            return
        if self.worker.job is not None:
            if self.worker.job.name == "tune":
                return
            self.worker.cancel()  # the proof is started again after the tune
        self.worker.submit("tune", self.state.key(), self.state.data, self.state.source)
        self._tune_note = ""
        self.progress.value, self.progress.max = 0, 1
        self.progress.visible = self.progress.active = True
        self.tune_button.disabled, self.cancel_button.disabled = True, False
        self._show_tune_status()

    def cancel_tune(self) -> None:
        """Cancel a running tune (its process is stopped at once)."""
        if self.worker is not None and self.worker.job is not None and self.worker.job.name == "tune":
            job = self.worker.cancel()
            self._tune_note = f"tune cancelled after {time.monotonic() - job.started:.1f} s"
            self._tune_finished()

    def _tune_finished(self) -> None:
        self.progress.active = False
        self.tune_button.disabled, self.cancel_button.disabled = False, True
        self._show_tune_status()

    def _show_tune_status(self) -> None:
        job = self.worker.job if self.worker is not None else None
        if job is not None and job.name == "tune":
            text = (f"tune running: {self.progress.value} of {self.progress.max} local runs done, "
                    f"{time.monotonic() - job.started:.1f} s")
        else:
            text = self._tune_note or "no tune run yet"
        self.tune_status.object = esc(text)

    # ------------------------------------------------------------------ export
    def _certificate_json(self) -> Any:
        """``quietloop certify --json`` of the design (``--band`` too once its gains are proved)."""
        proof = self.proofs.get(self.state.key("loop")) or {}
        return (self.gains.get(self._gain_key()) or {}).get("json") or proof.get("json")

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Stop the periodic callback and the worker (the session is over)."""
        if self._periodic is not None:
            self._periodic.stop()
            self._periodic = None
        if self.worker is not None:
            self.worker.close()
