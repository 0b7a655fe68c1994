"""The start-against-tuned table of a design: certificate, band gains, disturbance gain."""

from __future__ import annotations

import math
from typing import Any

from .._errors import QuietloopError
from .._model import OutputFeedback, closed_loop
from .._scenario import Scenario
from ..analysis import worst_case_band
from ._objective import resolve_certifier
from ._spec import DesignSpec

__all__ = ["certified_limits", "design_report"]


def design_report(scenario: Scenario, law: OutputFeedback, spec: DesignSpec,
                  certifier: Any = None) -> dict[str, Any]:
    """Rigorous margin and decay rate over the box, band-worst gains and the disturbance gain.

    Parameters
    ----------
    scenario : Scenario
        Plant (nominal) and box.
    law : OutputFeedback
        The design.
    spec : DesignSpec
        Supplies the band and the disturbance frequencies.
    certifier : module or object, optional
        As for :func:`~quietloop.tuning._tune.tune` (None: the default).

    Returns
    -------
    dict
        ``verdict``, ``reason`` (why it is inconclusive; empty otherwise), ``margin`` ([lo, hi]
        of m* at beta = 0), ``decay_rate`` ([lo, hi] of beta*, 1/s, or None, as the certifier
        gave them), ``decay_rate_certified`` (whether ``lo`` is proved) and
        ``decay_rate_reason`` (why not),
        ``band_worst`` (nominal, per output ``e0..``, ``u``),
        ``disturbance`` (nominal ``|f -> z0|`` over the spec's disturbance band, when given).
    """
    cert = resolve_certifier(certifier)
    out: dict[str, Any] = {}
    try:
        c = cert.robust_stability_margin(scenario.box, law, beta=0.0, scaling="nominal",
                                         rigorous=True)
        out["verdict"] = c.verdict
        out["reason"] = str(getattr(c, "reason", "") or "")
        out["margin"] = [float(c.margin[0]), float(c.margin[1])]
        dec = getattr(c, "decay_rate", None)
        out["decay_rate"] = None if dec is None else [float(dec.lower), float(dec.upper)]
        out["decay_rate_certified"] = None if dec is None else bool(dec.certified)
        out["decay_rate_reason"] = "" if dec is None else str(getattr(dec, "reason", "") or "")
    except QuietloopError as exc:
        out.update(verdict=f"not certified ({exc})", reason=str(exc), margin=None, decay_rate=None,
                   decay_rate_certified=None, decay_rate_reason="")
    loop = closed_loop(scenario.plant, law)
    outs = [f"e{i}" for i in range(scenario.plant.gamma)] + ["u"]
    wc = worst_case_band(loop, spec.band, "w", outs)
    out["band_worst"] = {o: float(wc.gain_worst[o]) for o in outs}
    if spec.disturbance is not None:
        lo, hi = spec.disturbance["band"]
        if lo == hi:
            g = abs(loop.select(inputs=["f"], outputs=["z0"]).transfer_matrix([lo])[0, 0, 0])
        else:
            g = worst_case_band(loop, (lo, hi), "f", "z0").gain_worst["z0"]
        out["disturbance"] = float(g) if math.isfinite(g) else None
    return out


def certified_limits(scenario: Scenario, law: OutputFeedback) -> dict[str, Any]:
    """Largest certified ``h`` and ``mu`` of a design, the others fixed (rigorous).

    Parameters
    ----------
    scenario : Scenario
        Supplies the box.
    law : OutputFeedback
        The design.

    Returns
    -------
    dict
        ``{"h": {...}, "mu": {...}}`` for the parameters the law has, each with
        ``design``, ``lower`` (proved robustly stable over the box; None when no value
        was proved, not even the scan's smallest), ``upper`` (a witness is unstable;
        ``inf`` when none was found up to the scan's limit), ``certified``,
        ``interval_proved`` (every value of it proved robustly stable; None when none was
        proved) and ``interval_complete`` (the whole interval asked for was proved), from
        :func:`quietloop.analysis._certificate._certified_margins.certified_margin`; or ``{"error": message}``
        when the margin cannot be formed (a controller outside the certificate's conditions).
    """
    from ..analysis import certified_margin, tunable_parameters

    out: dict[str, Any] = {}
    for p in ("h", "mu"):
        if p not in tunable_parameters(law):
            continue
        try:
            m = certified_margin(scenario.box, law, p)
        except QuietloopError as exc:
            out[p] = {"error": str(exc)}
            continue
        out[p] = {"design": m.design_value, "lower": m.lower, "upper": m.upper,
                  "certified": m.certified, "upper_confirmed": m.upper_confirmed,
                  "interval_proved": list(m.interval_proved) if m.interval_proved else None,
                  "interval_complete": m.interval_complete}
    return out
