"""The page's export card: the scenario TOML, the certificate JSON and the C controller files.

The C files (``quietloop export-c``'s, zipped: :func:`~quietloop.designer._compute.c_export_zip`)
are built on request for the sample time ``Ts`` and the C name of the card's fields; once the
loop, ``Ts`` or the name they were built for changes, they are withdrawn (a download never
offers a controller of other inputs than the page shows).
"""

from __future__ import annotations

import io
from collections.abc import Callable
from typing import Any

import panel as pn

from .._errors import QuietloopError
from .._lib import dumps as strict_dumps
from ._compute import c_export_zip
from ._params import estimator_step
from ._state import DesignState
from ._views import Text, esc

__all__ = ["ExportCard"]


class ExportCard:
    """The export card of one page.

    Parameters
    ----------
    state : callable
        ``state()`` is the page's current :class:`DesignState` (an upload replaces it).
    certificate_json : callable
        ``certificate_json()`` is what ``quietloop certify --json`` writes for the current design
        (``--band`` too once its gains are proved), or None before the proof.

    Attributes
    ----------
    download_toml, download_json, download_c : panel.widgets.FileDownload
    ts : panel.widgets.FloatInput
        The sample time of the C files, s (empty: none given).
    c_name : panel.widgets.TextInput
    c_build : panel.widgets.Button
    status : Text
        What the C build did, or why the files on offer were withdrawn.
    """

    def __init__(self, state: Callable[[], DesignState],
                 certificate_json: Callable[[], Any]) -> None:
        self._state = state
        self._certificate_json = certificate_json
        self.download_toml = pn.widgets.FileDownload(callback=self.toml_file, filename="design.toml",
                                                     label="scenario TOML", color="primary",
                                                     css_classes=["ql-download-toml"], embed=False)
        self.download_json = pn.widgets.FileDownload(callback=self.json_file,
                                                     filename="certificate.json", embed=False,
                                                     label="certificate JSON", disabled=True,
                                                     css_classes=["ql-download-json"])
        self.ts = pn.widgets.FloatInput(label="sample time Ts [s] (must divide h)", value=None,
                                        css_classes=["ql-ts"], width=200)
        self.c_name = pn.widgets.TextInput(label="C name", value="quietloop_ctrl", width=150)
        self.c_build = pn.widgets.Button(label="build the C files", css_classes=["ql-c-build"])
        self.c_build.on_click(lambda _e: self.build_c())
        self.download_c = pn.widgets.FileDownload(file=None, filename="quietloop_ctrl_c.zip",
                                                  label="C controller (zip)", disabled=True,
                                                  css_classes=["ql-download-c"], embed=False)
        self.status = Text(css="ql-export-status")
        #: what the C files on offer were built for: (the loop's key, Ts, name); None: none on offer
        self._c_built_for: tuple[str, Any, str] | None = None
        self.ts.param.watch(lambda _e: self.check_c(), "value")
        self.c_name.param.watch(lambda _e: self.check_c(), "value")

    @property
    def card(self) -> pn.Card:
        """The card on the page."""
        return pn.Card(pn.Row(self.download_toml, self.download_json),
                       pn.Row(self.ts, self.c_name), pn.Row(self.c_build, self.download_c),
                       self.status.pane, title="Export", sizing_mode="stretch_width",
                       css_classes=["ql-card-export"])

    def default_ts(self, state: DesignState) -> None:
        """Give the Ts field a tenth of the estimator's step (the delayed differences' ``h``),
        if it is empty and the estimator has one."""
        step = estimator_step(state.data.get("controller", {}).get("estimator"))
        if step is not None and self.ts.value is None:
            self.ts.value = step / 10

    def toml_file(self) -> io.BytesIO:
        """The design as a scenario TOML (what ``quietloop designer`` and ``certify`` read)."""
        return io.BytesIO(self._state().to_toml().encode("utf-8"))

    def json_file(self) -> io.BytesIO:
        """``quietloop certify --json`` of the design (``--band`` too once its gains are proved)."""
        return io.BytesIO(strict_dumps(self._certificate_json(), indent=2).encode("utf-8"))

    def _c_inputs(self) -> tuple[str, Any, str]:
        return self._state().key("loop"), self.ts.value, self.c_name.value

    def check_c(self) -> None:
        """Withdraw the C files on offer once an input they depend on has changed."""
        if self._c_built_for is None or self._c_built_for == self._c_inputs():
            return
        self._c_built_for = None
        self.download_c.disabled = True
        self.download_c.file = None
        self.status.object = ("the C files built before are withdrawn: the inputs have changed "
                              "since. Build them again for the present inputs.")

    def build_c(self) -> None:
        """Build the C files for the present design, Ts and name (or say why they cannot be)."""
        state = self._state()
        self.download_c.disabled = True
        self._c_built_for = None
        try:
            data, names, ts = c_export_zip(state.scenario(), self.ts.value, self.c_name.value)
        except QuietloopError as exc:
            self.status.object = f"C export failed: <code>{esc(exc)}</code>"
            return
        self.download_c.file = io.BytesIO(data)
        self.download_c.filename = f"{self.c_name.value}_c.zip"
        self.download_c.disabled = False
        self._c_built_for = self._c_inputs()
        self.status.object = (f"C files of {esc(state.label())} at Ts = {ts:g} s: " + ", ".join(names))
