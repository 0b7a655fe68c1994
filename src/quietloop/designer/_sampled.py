"""The page's verdict on the sampled loop: the deployed controller at the export card's ``Ts``.

Beside the continuous loop's verdict, the page shows whether the loop that the C files close
(the plant under a zero-order hold at ``Ts`` with exactly the discrete controller ``export-c``
writes) is robustly stable over the box: :func:`~quietloop.deploy.certify_sampled`, run in the
session's worker (:func:`~quietloop.designer._compute.sampled_job`) after the continuous
proof.  Its results are remembered per design, ``Ts`` and precision; one for other inputs than
the page's is never shown (the browser marks the pane stale at once on a change, see
:mod:`~quietloop.designer._stale`, and the server then shows what holds for the new inputs).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from typing import Any

from .._errors import QuietloopError
from .._scenario import Scenario
from ._compute import sampled_head
from ._jobs import Message, SessionWorker
from ._stale import RESULT_CLASS, RESULT_CSS
from ._state import DesignState
from ._views import COLOURS, Text, esc

__all__ = ["PRECISION", "SAMPLED_CLASS", "SampledVerdict"]

#: the C files' arithmetic the page proves: the export card writes ``double`` (it offers no
#: ``float``), so the sampled loop is proved with the coefficients as doubles
PRECISION = "double"
#: the pane's own class: a change of ``Ts`` marks it alone stale
SAMPLED_CLASS = "ql-result-sampled"
#: how many sampled verdicts a session remembers
_CACHE = 32


class SampledVerdict:
    """The sampled loop's verdict pane of one page, and the results it has had.

    Attributes
    ----------
    pane : Text
        Class ``ql-sampled`` (head ``ql-sampled-head``, what it is for ``ql-sampled-for``).
    parts : dict of str to str
        What the pane shows as plain text: ``head``, ``for`` and ``colour``.
    results : OrderedDict
        By :meth:`key`: ``{"cert"`` (a SampledCertificate or None), ``"error"``, ``"label"}``.
    ts : float or None
        The Ts field, as :meth:`set_inputs` last saw it.
    now : str or None
        :meth:`key` of the present inputs (None: no valid ones).
    ts_error : str
        Why :attr:`ts` is not a sample time of the present design ("" where it is).
    """

    def __init__(self) -> None:
        self.pane = Text(css="ql-sampled", stylesheets=RESULT_CSS)
        self.pane.pane.css_classes = [*self.pane.pane.css_classes, RESULT_CLASS, SAMPLED_CLASS]
        self.parts: dict[str, str] = {}
        self.results: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self.ts: float | None = None
        self.now: str | None = None
        self.ts_error = ""
        self._labels: dict[int, str] = {}

    def set_inputs(self, state: DesignState, scn: Scenario | None, ts: float | None) -> None:
        """Note the present inputs.

        Parameters
        ----------
        state : DesignState
        scn : Scenario or None
            Its scenario (None: the inputs have an error).
        ts : float or None
            The Ts field.
        """
        self.ts = ts
        self.ts_error = "" if scn is None or ts is None else self.check_ts(scn, ts)
        self.now = (None if scn is None or ts is None or self.ts_error
                    else self.key(state.key("loop"), ts))

    @property
    def pending(self) -> bool:
        """The present inputs are valid and their verdict is not known yet."""
        return self.now is not None and self.now not in self.results

    def maybe_start(self, worker: SessionWorker, state: DesignState, proved: bool) -> None:
        """Start the proof of the present inputs' sampled loop, when it is due.

        It is due when the inputs are valid, it is not known yet, the continuous loop's proof
        is done (``proved``) and the worker is idle; a stale sampled proof that has run 3 s is
        cancelled (not worth waiting for).

        Parameters
        ----------
        worker : SessionWorker
        state : DesignState
        proved : bool
            The continuous loop's proof of the present design is done.
        """
        if not self.pending:
            return
        job = worker.job
        if job is not None:
            if job.name == "sampled" and job.key != self.now and time.monotonic() - job.started > 3.0:
                worker.cancel()
            return
        if proved:
            job = worker.submit("sampled", self.now, state.data, state.source, float(self.ts),
                                PRECISION)
            self._labels[job.id] = state.label()

    def handle(self, msg: Message) -> None:
        """Take a message of a ``"sampled"`` job of the worker.

        Parameters
        ----------
        msg : Message
        """
        label = self._labels.get(msg.job.id, "?")
        if msg.kind in ("done", "error"):
            self._labels.pop(msg.job.id, None)
        if msg.kind == "sampled":
            self.store(msg.job.key, msg.payload, label=label)
        elif msg.kind == "error":
            self.store(msg.job.key, None, error=msg.payload, label=label)

    def status(self, worker: SessionWorker | None, proved: bool, debounce: float) -> str:
        """Where the present inputs' proof stands while it is not known.

        Parameters
        ----------
        worker : SessionWorker or None
        proved : bool
            The continuous loop's proof of the present design is done.
        debounce : float
            Seconds the inputs must rest before a proof starts.

        Returns
        -------
        str
        """
        if worker is None:
            return "off (no worker)"
        job = worker.job
        if job is not None and job.name == "tune":
            return "waits for the tune to finish (or cancel it)"
        if job is not None and job.name == "sampled" and job.key == self.now:
            return "running"
        if not proved:
            return "pending (starts after the continuous loop's proof)"
        return f"pending (starts when the inputs rest {debounce:g} s)"

    @staticmethod
    def key(loop_key: str, ts: float) -> str:
        """What a sampled verdict depends on: the loop, ``Ts`` and the precision.

        Parameters
        ----------
        loop_key : str
            ``DesignState.key("loop")``.
        ts : float

        Returns
        -------
        str
        """
        return f"{loop_key}|ts={float(ts)!r}|{PRECISION}"

    @staticmethod
    def check_ts(scn: Scenario, ts: Any) -> str:
        """Why ``ts`` cannot be the sampled loop's sample time ("" where it can).

        The check of :func:`~quietloop.deploy.discretize_law` (that of the C export): a finite
        ``Ts > 0`` that divides h.

        Parameters
        ----------
        scn : Scenario
        ts : float or None

        Returns
        -------
        str
        """
        from ..deploy import discretize_law

        try:
            discretize_law(scn.law, ts, warn=False)
        except QuietloopError as exc:
            return str(exc)
        return ""

    def store(self, key: str, cert: Any = None, error: str = "", label: str = "") -> None:
        """Remember a result (a certificate, or the error of its job).

        Parameters
        ----------
        key : str
            :meth:`key` of the inputs it was computed for.
        cert : SampledCertificate, optional
        error : str, optional
        label : str, optional
            The parameter values it was computed for.
        """
        self.results[key] = {"cert": cert, "error": error, "label": label}
        self.results.move_to_end(key)
        while len(self.results) > _CACHE:
            self.results.popitem(last=False)

    def show(self, input_error: bool = False, status: str = "") -> None:
        """Show what holds for the present inputs (:meth:`set_inputs`).

        Parameters
        ----------
        input_error : bool, optional
            The page's inputs have an error.
        status : str, optional
            Where the proof stands (:meth:`status`), when it is not known yet.
        """
        ts, ts_error = self.ts, self.ts_error
        res = self.results.get(self.now) if self.now is not None else None
        if input_error:
            parts = {"head": "input error: the sampled loop is not checked", "for": "",
                     "colour": "error"}
        elif ts is None:
            parts = {"head": "no sample time given: the sampled loop is not checked",
                     "for": "give Ts in the export card to check the loop the C files close",
                     "colour": "error"}
        elif ts_error:
            parts = {"head": f"sample time Ts = {ts:g} s: the sampled loop is not checked",
                     "for": ts_error, "colour": "error"}
        elif res is None:
            parts = {"head": f"sampled at Ts = {ts:g} s ({PRECISION}): proof {status}", "for": "",
                     "colour": "estimate"}
        elif res["cert"] is None:
            parts = {"head": f"sampled at Ts = {ts:g} s ({PRECISION}): the proof failed",
                     "for": res["error"], "colour": "proof-unknown"}
        else:
            cert = res["cert"]
            parts = {"head": sampled_head(cert),
                     "for": (f"the loop the C controller closes, over the box (certify_sampled, "
                             f"margin not bracketed), computed for {res['label']} in "
                             f"{cert.seconds:.2f} s"),
                     "colour": {"robustly stable": "proof-ok", "unstable": "proof-bad"}.get(
                         cert.verdict, "proof-unknown")}
        self.parts = parts
        self.pane.object = sampled_html(parts)


def sampled_html(parts: dict[str, str]) -> str:
    """The sampled verdict's card.

    Parameters
    ----------
    parts : dict
        ``head``, ``for`` and ``colour`` (a key of :data:`~quietloop.designer._views.COLOURS`).

    Returns
    -------
    str
    """
    return (f"<div class='ql-sampled-box' style='background: {COLOURS[parts['colour']]}; "
            "padding: 4px 12px; border-radius: 6px; margin-top: 4px'>"
            f"<div class='ql-sampled-head' style='font-weight: bold'>{esc(parts['head'])}</div>"
            f"<div class='ql-sampled-for' style='font-size: 0.85em'>{esc(parts['for'])}</div></div>")
